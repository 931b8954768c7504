/* CPU cycles of the codec on the ATmega2560, run under simavr (cycle-accurate) by
 * `hil bench proto`: encoding one SAMPLE (struct -> wire frame) and decoding one
 * (70 bytes fed one by one to the parser, then payload -> struct), as the firmware
 * does them. Timer 1 counts CPU cycles (no prescaler); each measured step is well below
 * its 65536-cycle range. Prints one line on UART0 and stops the simulation. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "../proto_codec.h"

#define ROUNDS 16u

static proto_parser_t parser;
static uint8_t tx[PROTO_MAX_WIRE];
volatile uint32_t sink;

static void put(char c)
{
    while (!(UCSR0A & (1 << UDRE0))) {
    }
    UDR0 = (uint8_t)c;
}

static void say(const char *s)
{
    while (*s) put(*s++);
}

static void say_num(uint32_t n)
{
    char b[11];
    uint8_t i = 0;
    do {
        b[i++] = (char)('0' + n % 10u);
        n /= 10u;
    } while (n);
    while (i) put(b[--i]);
}

int main(void)
{
    proto_sample_t s;
    proto_sample_t out = {0};
    uint32_t encode_cycles = 0;
    uint32_t decode_cycles = 0;
    size_t n = 0;
    UCSR0B = (1 << TXEN0);
    TCCR1A = 0;
    TCCR1B = (1 << CS10); /* clk/1 */
    proto_parser_init(&parser);
    for (uint8_t r = 0; r < ROUNDS; r++) {
        s.t_us = 2000ul * r;
        s.n_imu = 4; /* the planar 3-RPR's shape */
        s.n_act = 3;
        for (uint8_t k = 0; k < 24; k++) s.imu[k] = (int16_t)((k & 1) ? 16384 + 37 * r : -3 * k - r);
        for (uint8_t k = 0; k < 3; k++) {
            s.pot[k] = (uint16_t)(500 + 7 * k + r);
            s.drive[k] = (int8_t)(k * 20 - 20);
        }
        s.state = 0x0F;

        uint16_t t0 = TCNT1;
        uint8_t len = proto_sample_encode(&s, PROTO_FRAME_PAYLOAD(tx));
        n = proto_frame_finish(tx, PROTO_ID_SAMPLE, 0, r, len);
        uint16_t t1 = TCNT1;
        encode_cycles += (uint16_t)(t1 - t0);

        proto_frame_t f;
        uint8_t got = 0;
        t0 = TCNT1;
        for (size_t i = 0; i < n; i++) {
            if (proto_parser_feed(&parser, tx[i], &f) && proto_sample_decode(&out, f.payload, f.payload_len)) got++;
        }
        t1 = TCNT1;
        decode_cycles += (uint16_t)(t1 - t0);
        sink += out.t_us + got;
    }
    say("encode_cycles ");
    say_num(encode_cycles / ROUNDS);
    say(" decode_cycles ");
    say_num(decode_cycles / ROUNDS);
    say(" wire_bytes ");
    say_num((uint32_t)n);
    say(" frames ");
    say_num(parser.counters.frames);
    put('\n');
    cli();
    sleep_cpu();
    return 0;
}
