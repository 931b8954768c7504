/* On-board estimators in single-precision float, mirroring hil.estimation:
 * accelerometer angle (eq. 3, general form of docs/architecture.md),
 * complementary filter (eq. 4), 2-state Kalman filter (eqs. 5-6),
 * linear least-squares pose (eqs. 7-19, any subset of legs as eqs. 21-22)
 * and Newton-Raphson pose from leg lengths. Angles are radians here. */
#ifndef ESTIMATORS_H
#define ESTIMATORS_H

#include <stdbool.h>
#include <stdint.h>

#define ESTIMATOR_IMU_COUNT 4u /* legs 1-3, platform */
#define ESTIMATOR_LEG_COUNT 3u

typedef struct {
    float angle_rad;
    float rate_bias_rad_s; /* Kalman only */
    float p[2][2];         /* Kalman covariance */
    bool initialised;
} orientation_filter_t;

typedef struct {
    float x_mm;
    float y_mm;
    float gamma_rad;
} pose_t;

/* Wraps to [-pi, pi). */
float estimator_wrap_rad(float angle_rad);
/* Eq. (3), general form: body angle of IMU `imu` from its raw accelerometer. */
float estimator_accel_angle_rad(uint8_t imu, const int16_t raw[6]);
/* Body angular rate about z from the raw gyroscope, rad/s. */
float estimator_body_rate_rad_s(uint8_t imu, const int16_t raw[6]);

void orientation_filter_reset(orientation_filter_t *filter);
/* Eq. (4); the first update initialises from the accelerometer angle. */
float complementary_update(orientation_filter_t *filter, uint8_t imu, float accel_angle_rad,
                           float rate_rad_s, float dt_s);
/* Eqs. (5)-(6); the first update initialises from the accelerometer angle. */
float kalman_update(orientation_filter_t *filter, uint8_t imu, float accel_angle_rad, float rate_rad_s,
                    float dt_s);

/* Eqs. (7)-(19) with the legs in leg_mask (bit k-1 = leg k, at least two). */
bool lls_pose(const float leg_angle_rad[ESTIMATOR_LEG_COUNT], float gamma_rad, uint8_t leg_mask,
              pose_t *out);
/* Newton-Raphson on the leg lengths from *guess, `iterations` steps; *guess is
 * updated in place. Returns false if the Jacobian became singular. */
bool nr_pose(const float length_mm[ESTIMATOR_LEG_COUNT], pose_t *guess, uint8_t iterations);

#endif
