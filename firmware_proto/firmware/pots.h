/* The three leg potentiometers on ADC0-ADC2, converted continuously by an interrupt
 * chain (0, 1, 2, 0, ...; 104 us per conversion at the 125 kHz ADC clock), so a
 * sample never waits for the ADC: it takes each channel's latest conversion, at
 * most 3 x 104 us old. */
#ifndef POTS_H
#define POTS_H

#include <stdint.h>

#define POT_COUNT 3u

/* Starts the conversion chain (interrupts must be enabled for it to run). */
void pots_init(void);
/* Copies the latest raw 10-bit value of each channel; waits only before the first
 * full round after boot. */
void pots_latest(uint16_t out[POT_COUNT]);

#endif
