/* On-board estimators in single-precision float, the same equations and conventions
 * as hil.core.estimation (angles in degrees, rates in deg/s, as there):
 *   accelerometer angle, eq. (3) in the general form of docs/architecture.md;
 *   complementary filter, eq. (4); 2-state Kalman filter, eqs. (5)-(6) (filters.c), with
 *   each body's gains;
 *   linear least-squares pose over a leg set, eqs. (7)-(22) (planar 2x2 normal
 *   equations, rejected above a condition number);
 *   Newton-Raphson pose from leg lengths, warm-started, as hil.core.kinematics.forward_nr. */
#ifndef ESTIMATORS_H
#define ESTIMATORS_H

#include <stdbool.h>
#include <stdint.h>

#include "filters.h"

#define ESTIMATOR_BODY_COUNT 4u /* leg1, leg2, leg3, platform */
#define ESTIMATOR_LEG_COUNT 3u

typedef struct {
    float x_mm;
    float y_mm;
    float gamma_rad;
} pose_t;

typedef struct {
    pose_t guess;
    bool cold; /* no converged sample yet: use the initial iteration count */
} nr_track_t;

float estimator_wrap_deg(float angle_deg);
/* Eq. (3) for body `body` from its IMU's raw accelerometer counts (accel x, y, z). */
float estimator_accel_angle_deg(uint8_t body, const int16_t accel_raw[3]);
/* Body rate about the plane normal, deg/s, from raw gyro counts (gyro x, y, z). */
float estimator_body_rate_dps(uint8_t body, const int16_t gyro_raw[3]);

/* Eq. (4); returns the wrapped filtered angle (deg). The first update starts at phi_acc. */
float complementary_update(orientation_filter_t *filter, uint8_t body, float accel_deg, float rate_dps, float dt_s);
/* Eqs. (5)-(6); returns the wrapped filtered angle (deg). The first update starts at phi_acc. */
float kalman_update(orientation_filter_t *filter, uint8_t body, float accel_deg, float rate_dps, float dt_s);

/* LLS over the legs in leg_mask (bit k-1 = leg k); angles in radians. False when
 * the normal equations are rank-deficient or worse conditioned than the limit. */
bool lls_pose(const float leg_angle_rad[ESTIMATOR_LEG_COUNT], float gamma_rad, uint8_t leg_mask, pose_t *out);

void nr_track_reset(nr_track_t *track);
/* One warm-started sample: iterates from the track's guess; a converged pose, or an
 * iterate whose length error is below RIG_NR_REUSE_LIMIT_MM, becomes the next guess.
 * Returns true if converged (*out is the pose either way). */
bool nr_track_update(nr_track_t *track, const float length_mm[ESTIMATOR_LEG_COUNT], pose_t *out);

#endif
