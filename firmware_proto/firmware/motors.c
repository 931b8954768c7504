#include "motors.h"

#include <avr/io.h>

#include "board_pins.h"
#include "rig_config.h"

static const int32_t min_length_um[MOTOR_COUNT] = RIG_ACTUATOR_MIN_LENGTH_UM;
static const int32_t stroke_um[MOTOR_COUNT] = RIG_ACTUATOR_STROKE_UM;
/* Drive 127 moves a leg at its max_speed_mm_s; the cap scales the speed limit
 * into a drive limit. */
static const uint8_t drive_cap[MOTOR_COUNT] = RIG_ACTUATOR_DRIVE_CAP;

void motors_init(void)
{
    MOTOR_DIR_PORT &= (uint8_t)~MOTOR_DIR_MASK;
    MOTOR_DIR_DDR |= MOTOR_DIR_MASK;
    OCR4A = 0;
    OCR4B = 0;
    OCR4C = 0;
    /* Timer4 8-bit phase-correct PWM, non-inverting on OC4A/B/C, clk/1: 31.4 kHz. */
    TCCR4A = (1u << COM4A1) | (1u << COM4B1) | (1u << COM4C1) | (1u << WGM40);
    TCCR4B = (1u << CS40);
    MOTOR_PWM_DDR |= MOTOR_PWM_MASK;
#if MOTOR_COUNT > 3
    OCR3A = 0;
    OCR3B = 0;
    OCR3C = 0;
    TCCR3A = (1u << COM3A1) | (1u << COM3B1) | (1u << COM3C1) | (1u << WGM30);
    TCCR3B = (1u << CS30);
    MOTOR_PWM2_DDR |= MOTOR_PWM2_MASK;
#endif
}

static uint8_t duty_of(int8_t drive)
{
    int16_t magnitude = drive < 0 ? -(int16_t)drive : drive;
    if (magnitude > 127) {
        magnitude = 127;
    }
    /* 255 / 127 = 2 + 1/127: 2 |d| + |d| / 64 reaches 255 at 127 without a division, and
     * round(duty * 127 / 255) gives |d| back for every drive. */
    return (uint8_t)(2 * magnitude + (magnitude >> 6));
}

void motors_apply(const int8_t drive[MOTOR_COUNT])
{
    uint8_t direction = 0;
    for (uint8_t i = 0; i < MOTOR_COUNT; i++) {
        if (drive[i] < 0) {
            direction |= (uint8_t)(1u << i);
        }
    }
    MOTOR_DIR_PORT = (uint8_t)((MOTOR_DIR_PORT & (uint8_t)~MOTOR_DIR_MASK) | direction);
    /* one compare register per channel; channels the rig does not have stay at 0 */
    OCR4A = duty_of(drive[0]);
#if MOTOR_COUNT > 1
    OCR4B = duty_of(drive[1]);
#endif
#if MOTOR_COUNT > 2
    OCR4C = duty_of(drive[2]);
#endif
#if MOTOR_COUNT > 3
    OCR3A = duty_of(drive[3]);
#endif
#if MOTOR_COUNT > 4
    OCR3B = duty_of(drive[4]);
#endif
#if MOTOR_COUNT > 5
    OCR3C = duty_of(drive[5]);
#endif
}

void motors_stop(void)
{
    static const int8_t zero[MOTOR_COUNT] = {0};
    motors_apply(zero);
}

int32_t control_clamp_target_um(uint8_t leg, int32_t target_um)
{
    int32_t low = min_length_um[leg];
    int32_t high = low + stroke_um[leg];
    if (target_um < low) {
        return low;
    }
    if (target_um > high) {
        return high;
    }
    return target_um;
}

int8_t control_drive(uint8_t leg, int32_t target_um, int32_t length_um)
{
    int32_t error_um = control_clamp_target_um(leg, target_um) - length_um;
    if (error_um > -RIG_CONTROL_DEADBAND_UM && error_um < RIG_CONTROL_DEADBAND_UM) {
        return 0;
    }
    /* Full drive at RIG_CONTROL_FULL_DRIVE_ERROR_UM of error, linear below, rounded
     * like the emulator's controller; the gain is 127 / full-drive error in Q16
     * (a 32-bit division would cost ~600 cycles per leg). */
    int32_t drive = (error_um * RIG_CONTROL_GAIN_Q16 + 32768L) >> 16;
    int32_t cap = drive_cap[leg];
    if (drive > cap) {
        drive = cap;
    } else if (drive < -cap) {
        drive = -cap;
    }
    int32_t low = min_length_um[leg];
    int32_t high = low + stroke_um[leg];
    if ((drive > 0 && length_um >= high) || (drive < 0 && length_um <= low)) {
        return 0;
    }
    return (int8_t)drive;
}
