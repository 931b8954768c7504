/* The 6-UPS's on-board estimators in single-precision float (Table 2 rows 5-7 for the kind),
 * the equations and conventions of the host's chain (hil.core.estimation, angles in degrees,
 * rates in deg/s as there; the pose in mm and deg):
 *   U-joint angles (u1, u2) of each leg and their rates from its IMU, observe.ujoint_angles /
 *   ujoint_rates; the platform's roll and pitch and their Euler rates, observe.platform_tilt /
 *   platform_rates;
 *   one complementary or Kalman filter per angle column (filters.c);
 *   the orientation-based pose, the kind's forward_orientation (hil/core/kinematics/
 *   _stewart_6ups_orientation.py): least squares of the platform joints' distances from the
 *   measured leg lines, linear in (t, cos yaw, sin yaw), minimised on cos^2 + sin^2 = 1 exactly
 *   by its secular equation, with the second branch and the yaw warm start;
 *   Newton-Raphson on the six lengths with a fixed number of iterations, warm-started, the
 *   kind's forward_nr (_stewart_6ups_newton.py).
 * It implements onboard.h; the orientation-based pose itself is estimators_6ups_pose.c. Both
 * compile to nothing for a rig of another kind. */
#ifndef ESTIMATORS_6UPS_H
#define ESTIMATORS_6UPS_H

#include <stdbool.h>
#include <stdint.h>

#define UPS_LEG_COUNT 6u
#define UPS_BODY_COUNT 7u   /* leg1..leg6, platform */
#define UPS_ANGLE_COUNT 14u /* (u1, u2) per leg, roll, pitch: the kind's body_angles order */
#define UPS_POSE_COUNT 6u   /* x, y, z mm; roll, pitch, yaw */

/* Body angles (rad) from the raw accelerometer counts of body `body` (x, y, z), and their sines
 * and cosines sc = (sin a0, cos a0, sin a1, cos a1) (a leg: u1, u2; the platform: roll, pitch),
 * which the rates and the pose need; false (angles NaN) when the reading is below
 * accel_min_g. An angle gravity cannot give here (an axis along gravity) is NaN. */
bool ups_accel_angles(uint8_t body, const int16_t accel_raw[3], float angle_rad[2], float sc[4]);
/* The two angle rates (deg/s) of body `body` from its raw gyro counts and the accelerometer
 * angles' sc, as observe.ujoint_rates (u1', u2') and observe.platform_rates (roll', pitch'). */
void ups_angle_rates(uint8_t body, const int16_t gyro_raw[3], const float sc[4], float rate_dps[2]);
/* Exactly `iterations` Newton steps on the lengths (mm) from `pose` (updated in place, mm and
 * rad, angles wrapped); returns the largest length error of the result (mm), NaN when a step
 * was singular (pose then untouched from that step on). */
float ups_nr_steps(const float length_mm[UPS_LEG_COUNT], float pose[UPS_POSE_COUNT], uint8_t iterations);

#endif
