/* Actuator outputs (PWM duty + direction pin per leg) and the on-device length
 * controller that enforces the stroke and speed limits of the rig. */
#ifndef MOTORS_H
#define MOTORS_H

#include <stdint.h>

#include "rig_config.h"

#define MOTOR_COUNT RIG_ACTUATOR_COUNT /* up to 6 channels (board_pins.h) */

void motors_init(void);
/* Drives each leg: -127..127, sign is direction (positive extends). */
void motors_apply(const int8_t drive[MOTOR_COUNT]);
void motors_stop(void);

/* Clamps a length setpoint into the stroke of leg `leg`, in micrometres. */
int32_t control_clamp_target_um(uint8_t leg, int32_t target_um);
/* Proportional length control of one leg with the drive capped so the leg
 * cannot exceed the speed limit, and zeroed when it would push past an end stop. */
int8_t control_drive(uint8_t leg, int32_t target_um, int32_t length_um);

#endif
