/* Microsecond device clock from Timer5 (16-bit, clk/8 = 0.5 us per tick). */
#ifndef CLOCK_H
#define CLOCK_H

#include <stdint.h>

void clock_init(void);
/* Device time in microseconds; wraps at 2^32 like SAMPLE.t_us. Safe with
 * interrupts on or off. */
uint32_t clock_now_us(void);

#endif
