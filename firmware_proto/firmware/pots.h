/* The three leg potentiometers on ADC0-ADC2 (104 us per conversion at the 125 kHz
 * ADC clock), converted by an interrupt chain in one of two ways:
 *   per sample: a round of the three channels starts with the sample and runs while
 *     the IMUs are read on the bus (work modes that read IMUs), fresh and free;
 *   continuous: rounds follow each other (modes without IMUs, which have no bus time
 *     to hide the conversions behind); a sample takes the latest round, at most
 *     3 x 104 us old. */
#ifndef POTS_H
#define POTS_H

#include <stdbool.h>
#include <stdint.h>

#include "rig_config.h"

#define POT_COUNT RIG_ACTUATOR_COUNT /* one per actuator, ADC0 upwards */
/* Rigs whose potentiometers read 11 or 12 bits (adc_bits) oversample each channel 4^n times and
 * decimate (pots.c, AVR121): a round is 4^n times longer (6 pots x 16 x 104 us = 10 ms at 12 bits).
 * 10-bit rigs keep one conversion a reading. */
#ifdef RIG_POT_OVERSAMPLE_BITS
#define POT_OVERSAMPLE_BITS RIG_POT_OVERSAMPLE_BITS
#else
#define POT_OVERSAMPLE_BITS 0u
#endif

void pots_init(void);
/* Selects continuous conversion (true) or one round per pots_start (false). */
void pots_set_continuous(bool continuous);
/* Per-sample mode: starts a round (no effect in continuous mode). */
void pots_start(void);
/* Copies the raw values (10 bits, or the rig's adc_bits when oversampled) of the round started by pots_start (waiting for it),
 * or of the latest complete round in continuous mode. */
void pots_read(uint16_t out[POT_COUNT]);

#endif
