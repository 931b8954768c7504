#include "uart0.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#if UART0_RX_BUFFER_SIZE != 256u || UART0_TX_BUFFER_SIZE != 256u
#error "the ring indices are uint8_t and wrap at 256"
#endif

static uint8_t rx_buffer[UART0_RX_BUFFER_SIZE];
static volatile uint8_t rx_head;
static volatile uint8_t rx_tail;
static uint8_t tx_buffer[UART0_TX_BUFFER_SIZE];
static volatile uint8_t tx_head;
static volatile uint8_t tx_tail;
static volatile uint32_t rx_errors;

ISR(USART0_RX_vect)
{
    uint8_t status = UCSR0A;
    uint8_t byte = UDR0;
    if (status & ((1u << FE0) | (1u << DOR0))) {
        rx_errors++;
    }
    uint8_t head = rx_head;
    uint8_t next = (uint8_t)(head + 1u);
    if (next == rx_tail) {
        rx_errors++;
        return;
    }
    rx_buffer[head] = byte;
    rx_head = next;
}

/* One interrupt per transmitted byte, every 160 cycles at 1 Mbaud, so it is written by
 * hand: the compiler's version also saves r0, r1 and RAMPZ, which this code does not touch
 * (LD through Z ignores RAMPZ on the ATmega2560), about 9 cycles more per byte.
 * Same logic as C: if the ring is empty disable UDRIE0, else send tx_buffer[tx_tail++]. */
ISR(USART0_UDRE_vect, ISR_NAKED)
{
    __asm__ __volatile__(
        "push r24\n\t"
        "in r24, __SREG__\n\t"
        "push r24\n\t"
        "push r25\n\t"
        "push r30\n\t"
        "push r31\n\t"
        "lds r30, %[tail]\n\t"
        "lds r25, %[head]\n\t"
        "cp r30, r25\n\t"
        "breq 1f\n\t"
        "mov r25, r30\n\t"
        "ldi r31, 0\n\t"
        "subi r30, lo8(-(%[buf]))\n\t"
        "sbci r31, hi8(-(%[buf]))\n\t"
        "ld r24, Z\n\t"
        "sts %[udr], r24\n\t"
        "inc r25\n\t"
        "sts %[tail], r25\n\t"
        "rjmp 2f\n"
        "1:\n\t"
        "lds r24, %[ucsrb]\n\t"
        "andi r24, %[not_udrie]\n\t"
        "sts %[ucsrb], r24\n"
        "2:\n\t"
        "pop r31\n\t"
        "pop r30\n\t"
        "pop r25\n\t"
        "pop r24\n\t"
        "out __SREG__, r24\n\t"
        "pop r24\n\t"
        "reti\n\t"
        :
        : [tail] "i"(&tx_tail), [head] "i"(&tx_head), [buf] "i"(tx_buffer), [udr] "n"(_SFR_MEM_ADDR(UDR0)),
          [ucsrb] "n"(_SFR_MEM_ADDR(UCSR0B)), [not_udrie] "n"(0xFF & ~(1 << UDRIE0)));
}

void uart0_init(void)
{
    UCSR0A = (1u << U2X0);
#ifdef PROFILE_PAPER
    /* Serial.begin(115200) as the Arduino core sets it: U2X, UBRR 16, 117647 baud (+2.1 %) */
    UBRR0 = 16;
#else
    UBRR0 = 1; /* 16 MHz / (8 * (1 + 1)) = 1 Mbaud, 0 % error */
#endif
    UCSR0C = (1u << UCSZ01) | (1u << UCSZ00);
    UCSR0B = (1u << RXEN0) | (1u << TXEN0) | (1u << RXCIE0);
}

bool uart0_read(uint8_t *byte)
{
    bool got = false;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (rx_tail != rx_head) {
            uint8_t tail = rx_tail;
            *byte = rx_buffer[tail];
            rx_tail = (uint8_t)(tail + 1u);
            got = true;
        }
    }
    return got;
}

uint16_t uart0_tx_free(void)
{
    uint8_t used = (uint8_t)(tx_head - tx_tail); /* single-byte reads are atomic */
    return (uint16_t)(UART0_TX_BUFFER_SIZE - 1u - used);
}

bool uart0_write(const uint8_t *data, uint16_t len)
{
    if (len > uart0_tx_free()) {
        return false;
    }
    /* Only this function moves tx_head, so the copy needs no lock; the ISR
     * sees the new head once it is published below. */
    uint8_t head = tx_head;
    for (uint16_t i = 0; i < len; i++) {
        tx_buffer[head++] = data[i];
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        tx_head = head;
        UCSR0B |= (1u << UDRIE0);
    }
    return true;
}

uint32_t uart0_rx_errors(void)
{
    uint32_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = rx_errors; }
    return n;
}
