/* Arduino Mega 2560 wiring of the bench (see docs/firmware.md, "Wiring"); the counts come
 * from the rig (rig_config.h): the 3-RPR uses IMUs 1-4, pots A0-A2 and motors 1-3, the
 * 6-UPS IMUs 1-7, pots A0-A5 and motors 1-6.
 * Every pin the firmware touches is named here, so the virtual board and a real
 * board are wired from one table. */
#ifndef BOARD_PINS_H
#define BOARD_PINS_H

#include <avr/io.h>

#include "rig_config.h"

/* Potentiometer of actuator k on A(k-1) (ADC0 upwards, AVCC reference). */
#define POT_ADC_CHANNEL_FIRST 0u

/* MPU-9250 AD0 select lines, digital pins 22-29 = PA0-PA7 (IMU k on PA(k-1)). The selected IMU is
 * driven low (answers at 0x68), the others high (0x69), as in the reference rig. */
#define IMU_AD0_PORT PORTA
#define IMU_AD0_DDR DDRA
#define IMU_AD0_MASK ((uint8_t)((1u << RIG_IMU_COUNT) - 1u))

/* Motor drivers: motors 1-3 PWM on OC4A/OC4B/OC4C = digital 6/7/8 (PH3-PH5), Timer4, motors
 * 4-6 on OC3A/OC3B/OC3C = digital 5/2/3 (PE3-PE5), Timer3, both in 8-bit phase-correct mode;
 * direction of motor k on PC(k-1), digital 37 downwards (1 = retract). */
#define MOTOR_DIR_PORT PORTC
#define MOTOR_DIR_DDR DDRC
#define MOTOR_DIR_MASK ((uint8_t)((1u << RIG_ACTUATOR_COUNT) - 1u))
#define MOTOR_PWM_DDR DDRH
#define MOTOR_PWM_MASK ((1u << PH3) | (1u << PH4) | (1u << PH5))
#define MOTOR_PWM2_DDR DDRE
#define MOTOR_PWM2_MASK ((1u << PE3) | (1u << PE4) | (1u << PE5))

#endif
