#include "filters.h"

#include <math.h>

float filter_wrap_deg(float angle_deg)
{
    /* [-180, 180), as hil.core.estimation.accel.wrap_deg. Angles wrapped here lie within
     * a few turns, so conditional steps replace floor modulo (a float division). */
    while (angle_deg >= 180.0f) {
        angle_deg -= 360.0f;
    }
    while (angle_deg < -180.0f) {
        angle_deg += 360.0f;
    }
    return angle_deg;
}

void orientation_filter_reset(orientation_filter_t *filter)
{
    filter->unwrap_last_deg = 0.0f;
    filter->unwrap_turns = 0.0f;
    filter->angle_deg = 0.0f;
    filter->bias_dps = 0.0f;
    filter->p00 = filter->p01 = filter->p11 = 0.0f;
    filter->initialised = false;
}

/* hil.core.estimation.accel.UnwrapState: whole turns keep consecutive angles within 180 deg. */
static float unwrap(orientation_filter_t *filter, float angle_deg)
{
    if (filter->initialised) {
        float step_deg = angle_deg - filter->unwrap_last_deg;
        /* round(step / 360) is 0 for |step| <= 180 (ties to even), the usual case */
        if (fabsf(step_deg) > 180.0f) {
            /* times 1/360 instead of a division; only exact half turns could round differently */
            filter->unwrap_turns -= (float)lrintf(step_deg * (1.0f / 360.0f));
        }
    }
    filter->unwrap_last_deg = angle_deg;
    return angle_deg + 360.0f * filter->unwrap_turns;
}

float filter_complementary(orientation_filter_t *filter, float tau, float accel_deg, float rate_dps, float dt_s)
{
    float continuous = unwrap(filter, accel_deg);
    if (!filter->initialised) {
        filter->angle_deg = continuous;
        filter->initialised = true;
    } else {
        /* eq. (4): tau (phi(i-1) + omega dt) + (1 - tau) phi_acc */
        filter->angle_deg = tau * filter->angle_deg + (tau * rate_dps * dt_s + (1.0f - tau) * continuous);
    }
    return filter_wrap_deg(filter->angle_deg);
}

float filter_kalman(orientation_filter_t *filter, const kalman_gains_t *gains, float accel_deg, float rate_dps,
                    float dt_s)
{
    float z = unwrap(filter, accel_deg);
    if (!filter->initialised) {
        filter->angle_deg = z;
        filter->bias_dps = 0.0f;
        filter->p00 = gains->p0_angle;
        filter->p01 = 0.0f;
        filter->p11 = gains->p0_bias;
        filter->initialised = true;
        return filter_wrap_deg(z);
    }
    /* eq. (5) a priori: x- = F x+ + B omega with F = [[1, -dt], [0, 1]], B = [dt, 0];
     * P- = F P+ F^T + Q (P symmetric: p01 = p10). */
    float x0 = filter->angle_deg + dt_s * (rate_dps - filter->bias_dps);
    float p01 = filter->p01 - dt_s * filter->p11;
    float p00 = filter->p00 - dt_s * (filter->p01 + p01) + gains->q_angle;
    float p11 = filter->p11 + gains->q_bias;
    /* eq. (6) with H = [1, 0]: S = P-00 + R, K = P-[:, 0] / S; one division. */
    float r = gains->r;
    float inv_s = 1.0f / (p00 + r);
    float k0 = p00 * inv_s;
    float k1 = p01 * inv_s;
    float innovation = z - x0;
    filter->angle_deg = x0 + k0 * innovation;
    filter->bias_dps += k1 * innovation;
    /* P+ = P- - K S K^T with K S = P-[:, 0]: p00 (1 - k0) = k0 R, p01 (1 - k0) = k1 R */
    filter->p00 = k0 * r;
    filter->p01 = k1 * r;
    filter->p11 = p11 - k1 * p01;
    return filter_wrap_deg(filter->angle_deg);
}
