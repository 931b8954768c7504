/* The on-board estimators of the generalised 3-RPS / 3-RRS scheme (dynamics-3rps-3rrs, Fig. 3) in
 * single-precision float (Table 2 rows 5-7 for these kinds), the equations and conventions of
 * the host's chain (hil.core.estimation, angles in degrees, rates in deg/s as there; the pose in
 * mm and deg):
 *   each leg's angle about its base revolute axis from the IMU on its hinged body (a 3-RPS's
 *   leg, a 3-RRS's crank) and its rate, observe.hinge_angle / hinge_rate; the platform's roll
 *   and pitch and their Euler rates, observe.platform_tilt / platform_rates;
 *   one complementary or Kalman filter per angle column (filters.c); a body without an IMU (a
 *   3-RRS's coupler, which the kind does not need) keeps NaN columns, as on the host;
 *   the orientation-based pose, the kinds' forward_orientation (hil/core/kinematics/
 *   _rs3_forward.py, rrs3.py): x, y and yaw from the three constraints at the measured roll and
 *   pitch (ThreeLegRS.complete_pose: the 3x4 system's null vector), then the height by least
 *   squares of the platform joints' distances from the leg lines (prismatic legs), or as the
 *   mean of the legs' heights where |B_i - K_i| = N with the knee K_i at the crank angle
 *   (rotary knees, RIG_RS3_KNEES);
 *   Newton-Raphson on eq. (4)'s three platform-side distances in the leg angles with a fixed
 *   number of iterations, warm-started, the kinds' forward_nr (a 3-RRS's potentiometer lengths
 *   are its equivalent legs; eq. (8) then eq. (1) is the identity on their domain, which is
 *   checked).
 * It implements onboard.h and compiles to nothing for a rig of another kind. */
#ifndef ESTIMATORS_RS3_H
#define ESTIMATORS_RS3_H

#include <stdbool.h>
#include <stdint.h>

#define RS3_LEG_COUNT 3u
#define RS3_SENSED_COUNT 4u /* the legs' hinged bodies, then the platform */
#define RS3_POSE_COUNT 6u   /* x, y, z mm; roll, pitch, yaw */

/* Leg `leg`'s angle theta (rad, [-pi, pi)) and sc = (sin theta, cos theta) from the raw
 * accelerometer counts of its hinged body; false below accel_min_g; NaN when the reading has no
 * component in the hinge's plane. */
bool rs3_hinge_angle(uint8_t leg, const int16_t accel_raw[3], float *theta_rad, float sc[2]);
/* The pose (x, y, z mm; roll, pitch, yaw rad) from the legs' theta and the platform's roll and
 * pitch (rad) over the legs of `leg_mask` (bit k = leg k + 1); `sc` (or NULL: computed here) the
 * (sine, cosine) of the three thetas, roll and pitch; false (pose untouched) where the kind's
 * forward_orientation gives NaN. */
bool rs3_orientation_pose(const float theta[RS3_LEG_COUNT], float roll, float pitch, const float sc[][2],
                          uint8_t leg_mask, float pose[RS3_POSE_COUNT]);
/* Exactly `iterations` Newton steps on the equivalent leg lengths (mm) from the leg angles
 * `theta` (rad, updated in place), then the pose of the result (mm, rad); returns the largest
 * platform-side distance error (mm), NaN when a step was singular (theta and pose then hold
 * nothing usable). */
float rs3_nr_steps(const float length_mm[RS3_LEG_COUNT], float theta[RS3_LEG_COUNT], uint8_t iterations,
                   float pose[RS3_POSE_COUNT]);

#endif
