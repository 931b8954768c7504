/* The on-board loop solve's cost, cycle by cycle (`hil bench loops-onboard`, hil/perf/loops_onboard.py):
 * estimators_loops.c built for a rig's generated header, its parts timed on Timer1 at the CPU clock
 * and printed as "name cycles" lines over UART0 (1 Mbaud), then "end". Inputs: the potentiometer
 * counts of the rig's home assembly (RIG_LOOPS_HOME_Q through the actuators' scale), nudged by
 * BENCH_NUDGE counts a sample (alternately up and down) as the pots' noise moves them.
 * It includes the module's source to reach its static parts; it is not part of any image. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdio.h>

#include "../estimators_loops.c"

#ifndef BENCH_NUDGE
#define BENCH_NUDGE 2
#endif
#define BENCH_SAMPLES 8

static int put(char c, FILE *f)
{
    (void)f;
    while (!(UCSR0A & (1u << UDRE0))) {
    }
    UDR0 = (uint8_t)c;
    return 0;
}

static FILE uart = FDEV_SETUP_STREAM(put, NULL, _FDEV_SETUP_WRITE);
static volatile uint16_t overflows;

ISR(TIMER1_OVF_vect) { overflows++; }

static uint32_t cycles(void)
{
    uint8_t sreg = SREG;
    cli();
    uint16_t t = TCNT1, o = overflows;
    if ((TIFR1 & (1u << TOV1)) && t < 0x8000u) {
        o++;
    }
    SREG = sreg;
    return ((uint32_t)o << 16) | t;
}

static void report(const char *name, uint32_t c) { printf("%s %lu\n", name, (unsigned long)c); }

int main(void)
{
    UCSR0A = 1u << U2X0;
    UBRR0 = 1; /* 1 Mbaud at 16 MHz */
    UCSR0B = 1u << TXEN0;
    UCSR0C = 3u << UCSZ00;
    stdout = &uart;
    TCCR1B = 1u << CS10; /* the CPU clock */
    TIMSK1 = 1u << TOIE1;
    sei();

    static const float min_mm[RIG_ACTUATOR_COUNT] = RIG_ACTUATOR_MIN_LENGTH_MM;
    static const float mm_per_count[RIG_ACTUATOR_COUNT] = RIG_ACTUATOR_MM_PER_COUNT;
    float home[N_VARS], g[N_UNKNOWN], dr[N_UNKNOWN], pose[6];
    uint16_t pot[RIG_ACTUATOR_COUNT];
    memcpy_P(home, home_q, sizeof home);
    for (uint8_t k = 0; k < RIG_ACTUATOR_COUNT; k++) {
        pot[k] = (uint16_t)((home[actuated[k]] - min_mm[k]) / mm_per_count[k] + 0.5f);
    }
    uint32_t t0, t1;
    /* the parts, at the home assembly */
    t0 = cycles();
    trig_of(home);
    t1 = cycles();
    report("trig", t1 - t0);
    t0 = cycles();
    evaluate(home, false, g);
    t1 = cycles();
    report("walk", t1 - t0);
    t0 = cycles();
    evaluate(home, true, g);
    t1 = cycles();
    report("walk_twists", t1 - t0);
    t0 = cycles();
    form_normal();
    t1 = cycles();
    report("normal", t1 - t0);
    t0 = cycles();
    bool ok = cholesky();
    t1 = cycles();
    report("cholesky", ok ? t1 - t0 : 0u);
    t0 = cycles();
    factor_solve(g, dr);
    t1 = cycles();
    report("solve", t1 - t0);
    t0 = cycles();
    platform_pose(home, pose);
    t1 = cycles();
    report("pose", t1 - t0);
    /* whole samples through onboard.h: the cold start, then samples whose counts move */
    onboard_reset();
    t0 = cycles();
    onboard_nr(pot, pose);
    t1 = cycles();
    report("sample_cold", t1 - t0);
    for (uint8_t n = 0; n < BENCH_SAMPLES; n++) {
        for (uint8_t k = 0; k < RIG_ACTUATOR_COUNT; k++) {
            pot[k] = (uint16_t)(pot[k] + ((k + n) % 2u ? BENCH_NUDGE : -BENCH_NUDGE));
        }
        t0 = cycles();
        onboard_nr(pot, pose);
        t1 = cycles();
        report(pose[0] == pose[0] ? "sample_moved" : "sample_failed", t1 - t0);
    }
    t0 = cycles();
    onboard_nr(pot, pose);
    t1 = cycles();
    report("sample_same", t1 - t0);
    printf("end\n");
    for (;;) {
    }
}
