#include "clock.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

/* Timer5 overflows every 65536 ticks = 32768 us; the ISR counts overflows. */
static volatile uint32_t overflow_count;

ISR(TIMER5_OVF_vect) { overflow_count++; }

void clock_init(void)
{
    TCCR5A = 0;
    TCCR5B = (1u << CS51); /* clk/8: 2 ticks per microsecond at 16 MHz */
    TCNT5 = 0;
    TIFR5 = (1u << TOV5);
    TIMSK5 = (1u << TOIE5);
}

uint32_t clock_now_us(void)
{
    uint32_t high;
    uint16_t ticks;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        high = overflow_count;
        ticks = TCNT5;
        /* An overflow that happened after interrupts were masked is still
         * pending: count it if the counter has already wrapped. */
        if ((TIFR5 & (1u << TOV5)) && ticks < 0x8000u) {
            high++;
        }
    }
    return (high << 15) | (uint32_t)(ticks >> 1);
}
