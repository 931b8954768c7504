#include "pots.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "board_pins.h"

static volatile uint16_t results[POT_COUNT];
static volatile uint8_t channel;
static volatile uint8_t rounds_done; /* saturating count of complete rounds */
static volatile bool converting;
static volatile bool continuous;

static void start_channel(uint8_t index)
{
    ADMUX = (uint8_t)((1u << REFS0) | ((POT_ADC_CHANNEL_FIRST + index) & 0x07u)); /* AVCC reference */
    ADCSRA |= (1u << ADSC);
}

#if POT_OVERSAMPLE_BITS
/* AVR121: 4^n conversions of one channel summed, then shifted right by n, give n more bits when
 * the input carries about 1 LSB of noise (a pot's and the converter's own). The sum is taken at
 * each code's centre (+ half an LSB a conversion: the converter truncates) and rounded. */
#define POT_OVERSAMPLES (1u << (2u * POT_OVERSAMPLE_BITS))
#define POT_DECIMATION_BIAS ((POT_OVERSAMPLES >> 1) + (1u << (POT_OVERSAMPLE_BITS - 1u)))
static uint16_t oversample_sum;
static uint8_t oversample_count;
#endif

ISR(ADC_vect)
{
    uint8_t low = ADCL; /* ADCL first: it latches ADCH */
    uint8_t high = ADCH;
    uint8_t index = channel;
#if POT_OVERSAMPLE_BITS
    oversample_sum = (uint16_t)(oversample_sum + (((uint16_t)high << 8) | low)); /* 16 x 1023 fits */
    if (++oversample_count < POT_OVERSAMPLES) {
        ADCSRA |= (1u << ADSC); /* the same channel again */
        return;
    }
    results[index] = (uint16_t)((oversample_sum + POT_DECIMATION_BIAS) >> POT_OVERSAMPLE_BITS);
    oversample_sum = 0;
    oversample_count = 0;
#else
    results[index] = (uint16_t)(((uint16_t)high << 8) | low);
#endif
    index++;
    if (index == POT_COUNT) {
        index = 0;
        if (rounds_done < 255u) {
            rounds_done++;
        }
        if (!continuous) {
            channel = 0;
            converting = false;
            return;
        }
    }
    channel = index;
    start_channel(index);
}

static void start_round(void)
{
    converting = true;
    channel = 0;
    start_channel(0);
}

void pots_init(void)
{
    DIDR0 = (uint8_t)(((1u << POT_COUNT) - 1u) << POT_ADC_CHANNEL_FIRST);
    ADCSRB &= (uint8_t)~(1u << MUX5);
    /* ADC clock 16 MHz / 128 = 125 kHz, within the 50-200 kHz band for 10 bits. */
    ADCSRA = (1u << ADEN) | (1u << ADIE) | (1u << ADPS2) | (1u << ADPS1) | (1u << ADPS0);
    rounds_done = 0;
    continuous = true;
    start_round();
}

void pots_set_continuous(bool on)
{
    if (on == continuous) {
        return;
    }
    if (!on) {
        continuous = false; /* the running round is the last; the ISR then stops */
        while (converting) {
        }
        return;
    }
    while (converting) {
    }
    continuous = true;
    start_round();
}

void pots_start(void)
{
    if (continuous) {
        return;
    }
    while (converting) {
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { rounds_done = 0; }
    start_round();
}

void pots_read(uint16_t out[POT_COUNT])
{
    while (rounds_done == 0) {
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        for (uint8_t i = 0; i < POT_COUNT; i++) {
            out[i] = results[i];
        }
    }
}
