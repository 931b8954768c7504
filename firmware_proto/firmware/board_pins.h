/* Arduino Mega 2560 wiring of the 3-RPR bench (see docs/firmware.md, "Wiring").
 * Every pin the firmware touches is named here, so the virtual board and a real
 * board are wired from one table. */
#ifndef BOARD_PINS_H
#define BOARD_PINS_H

#include <avr/io.h>

/* Potentiometers of legs 1-3 on A0-A2 (ADC0-ADC2, AVCC reference). */
#define POT_ADC_CHANNEL_FIRST 0u

/* MPU-9250 AD0 select lines, digital pins 22-25 = PA0-PA3. The selected IMU is
 * driven low (answers at 0x68), the others high (0x69), as in the reference rig. */
#define IMU_AD0_PORT PORTA
#define IMU_AD0_DDR DDRA
#define IMU_AD0_MASK 0x0Fu

/* Motor shield: PWM on OC4A/OC4B/OC4C = digital 6/7/8 (PH3-PH5), Timer4 in
 * 8-bit phase-correct mode; direction on digital 37/36/35 = PC0-PC2 (1 = retract). */
#define MOTOR_DIR_PORT PORTC
#define MOTOR_DIR_DDR DDRC
#define MOTOR_DIR_MASK 0x07u
#define MOTOR_PWM_DDR DDRH
#define MOTOR_PWM_MASK ((1u << PH3) | (1u << PH4) | (1u << PH5))

#endif
