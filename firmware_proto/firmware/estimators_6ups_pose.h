/* The 6-UPS's orientation-based pose on board in single precision, the kind's
 * forward_orientation (hil/core/kinematics/_stewart_6ups_orientation.py): least squares of the
 * platform joints' distances from the measured leg lines, linear in (t, cos yaw, sin yaw),
 * minimised on cos^2 + sin^2 = 1 exactly by its secular equation, with the second branch, the
 * actuators' range and the yaw warm start. Part of estimators_6ups.c's Table 2 rows 6a-6c. */
#ifndef ESTIMATORS_6UPS_POSE_H
#define ESTIMATORS_6UPS_POSE_H

#include <stdbool.h>
#include <stdint.h>

#include "estimators_6ups.h"

/* The rig's base and platform joints b_k, p_k (mm), which Newton-Raphson on the lengths shares */
extern const float ups_base_mm[UPS_LEG_COUNT][3];
extern const float ups_plat_mm[UPS_LEG_COUNT][3];

/* The orientation-based pose from the 14 angles (rad; `sc`: their sines and cosines as
 * ups_accel_angles gives them, body by body, or NULL to compute them) over the legs in
 * leg_mask (bit k-1 = leg k): pose (x, y, z mm, roll, pitch, yaw rad) and whether the
 * actuators can reach it. yaw_guess_rad picks between two branches that fit equally. False
 * (pose untouched) when an angle is NaN or the leg lines fix no pose (the host's
 * DK_INVALID_INPUT, DK_SINGULAR). */
bool ups_orientation_pose(const float angle_rad[UPS_ANGLE_COUNT], const float sc[UPS_BODY_COUNT][4], uint8_t leg_mask,
                          float yaw_guess_rad, float pose[UPS_POSE_COUNT], bool *reachable);
#endif
