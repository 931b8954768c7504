/* One-angle orientation filters in single-precision float, the equations and conventions of
 * hil.core.estimation (angles in degrees, rates in deg/s, as there), shared by every kind's
 * on-board estimators (each passes its angle column's gains from the generated rig_config.h):
 *   complementary filter, eq. (4); 2-state Kalman filter, eqs. (5)-(6); both on the
 *   continuously unwrapped accelerometer angle, output wrapped to [-180, 180). */
#ifndef FILTERS_H
#define FILTERS_H

#include <stdbool.h>

typedef struct {
    float unwrap_last_deg;
    float unwrap_turns;
    float angle_deg; /* filter state on the unwrapped angle */
    float bias_dps;  /* Kalman only */
    float p00, p01, p11;
    bool initialised;
} orientation_filter_t;

typedef struct {
    float q_angle, q_bias, r;  /* Q = diag(q_angle, q_bias) deg^2, R deg^2 */
    float p0_angle, p0_bias;   /* P0 = diag(p0_angle, p0_bias) */
} kalman_gains_t;

float filter_wrap_deg(float angle_deg);
void orientation_filter_reset(orientation_filter_t *filter);
/* Eq. (4); returns the wrapped filtered angle (deg). The first update starts at phi_acc. */
float filter_complementary(orientation_filter_t *filter, float tau, float accel_deg, float rate_dps, float dt_s);
/* Eqs. (5)-(6); returns the wrapped filtered angle (deg). The first update starts at phi_acc. */
float filter_kalman(orientation_filter_t *filter, const kalman_gains_t *gains, float accel_deg, float rate_dps,
                    float dt_s);

#endif
