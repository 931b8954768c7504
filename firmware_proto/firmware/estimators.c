#include "estimators.h"

#include <math.h>

#include "rig_config.h"

static const float r_body_sensor[ESTIMATOR_IMU_COUNT][3][3] = RIG_IMU_R_BODY_SENSOR;
static const float gyro_lsb_rad_s[ESTIMATOR_IMU_COUNT] = RIG_IMU_GYRO_LSB_RAD_S;
static const float complementary_tau[ESTIMATOR_IMU_COUNT] = RIG_COMPLEMENTARY_TAU;
static const float kalman_q_angle[ESTIMATOR_IMU_COUNT] = RIG_KALMAN_Q_ANGLE;
static const float kalman_q_rate[ESTIMATOR_IMU_COUNT] = RIG_KALMAN_Q_RATE;
static const float kalman_r[ESTIMATOR_IMU_COUNT] = RIG_KALMAN_R;
static const float base_joint_mm[ESTIMATOR_LEG_COUNT][2] = RIG_BASE_JOINTS_MM;
static const float platform_joint_mm[ESTIMATOR_LEG_COUNT][2] = RIG_PLATFORM_JOINTS_MM;

float estimator_wrap_rad(float angle_rad)
{
    /* [-pi, pi), as hil.rig.wrap_rad. The angles wrapped here lie within a few
     * turns, so conditional steps replace floor modulo (a float division). */
    const float pi = 3.141592653589793f, two_pi = 6.283185307179586f;
    while (angle_rad >= pi) {
        angle_rad -= two_pi;
    }
    while (angle_rad < -pi) {
        angle_rad += two_pi;
    }
    return angle_rad;
}

float estimator_accel_angle_rad(uint8_t imu, const int16_t raw[6])
{
    /* f_b = R_body_sensor . f_s; the common LSB scale cancels in atan2. */
    const float (*r)[3] = r_body_sensor[imu];
    float fx = (float)raw[0], fy = (float)raw[1], fz = (float)raw[2];
    float fbx = r[0][0] * fx + r[0][1] * fy + r[0][2] * fz;
    float fby = r[1][0] * fx + r[1][1] * fy + r[1][2] * fz;
    return estimator_wrap_rad(RIG_UP_ANGLE_RAD - atan2f(fby, fbx));
}

float estimator_body_rate_rad_s(uint8_t imu, const int16_t raw[6])
{
    const float (*r)[3] = r_body_sensor[imu];
    float wz = r[2][0] * (float)raw[3] + r[2][1] * (float)raw[4] + r[2][2] * (float)raw[5];
    return wz * gyro_lsb_rad_s[imu];
}

void orientation_filter_reset(orientation_filter_t *filter)
{
    filter->angle_rad = 0.0f;
    filter->rate_bias_rad_s = 0.0f;
    filter->p[0][0] = filter->p[0][1] = filter->p[1][0] = filter->p[1][1] = 0.0f;
    filter->initialised = false;
}

float complementary_update(orientation_filter_t *filter, uint8_t imu, float accel_angle_rad,
                           float rate_rad_s, float dt_s)
{
    if (!filter->initialised) {
        filter->angle_rad = accel_angle_rad;
        filter->initialised = true;
        return filter->angle_rad;
    }
    float tau = complementary_tau[imu];
    /* eq. (4) */
    filter->angle_rad = tau * (filter->angle_rad + rate_rad_s * dt_s) + (1.0f - tau) * accel_angle_rad;
    return filter->angle_rad;
}

float kalman_update(orientation_filter_t *filter, uint8_t imu, float accel_angle_rad, float rate_rad_s,
                    float dt_s)
{
    if (!filter->initialised) {
        filter->angle_rad = accel_angle_rad;
        filter->rate_bias_rad_s = 0.0f;
        filter->p[0][0] = filter->p[0][1] = filter->p[1][0] = filter->p[1][1] = 0.0f;
        filter->initialised = true;
        return filter->angle_rad;
    }
    float (*p)[2] = filter->p;
    /* eq. (5), prediction: x- = F x+ + B w with F = [[1, -dt], [0, 1]], B = [dt, 0];
     * P- = F P+ F^T + Q (P stays symmetric, so p[1][0] mirrors p[0][1]). */
    filter->angle_rad += dt_s * (rate_rad_s - filter->rate_bias_rad_s);
    float dt_p11 = dt_s * p[1][1];
    float p01 = p[0][1] - dt_p11;
    float p00 = p[0][0] - dt_s * (p[0][1] + p01) + kalman_q_angle[imu];
    float p11 = p[1][1] + kalman_q_rate[imu];
    /* eq. (6): H = [1, 0], S = P-00 + R, K = P- H^T / S; one division. */
    float inv_s = 1.0f / (p00 + kalman_r[imu]);
    float k0 = p00 * inv_s;
    float k1 = p01 * inv_s;
    float innovation = accel_angle_rad - filter->angle_rad;
    filter->angle_rad += k0 * innovation;
    filter->rate_bias_rad_s += k1 * innovation;
    /* P+ = P- - K S K^T = P- - K (P- H^T)^T */
    p[0][0] = p00 - k0 * p00;
    p[0][1] = p[1][0] = p01 - k0 * p01;
    p[1][1] = p11 - k1 * p01;
    return filter->angle_rad;
}

bool lls_pose(const float leg_angle_rad[ESTIMATOR_LEG_COUNT], float gamma_rad, uint8_t leg_mask,
              pose_t *out)
{
    /* In the plane r~ has one informative row, (r x v)_z = r_x v_y - r_y v_x, and
     * the z column of A decouples, so eq. (19) reduces to 2x2 normal equations
     * A_bar x = c_bar summed over the chosen legs (eqs. 18, 21, 22). */
    float cg = cosf(gamma_rad), sg = sinf(gamma_rad);
    float n00 = 0.0f, n01 = 0.0f, n11 = 0.0f, b0 = 0.0f, b1 = 0.0f;
    uint8_t used = 0;
    for (uint8_t k = 0; k < ESTIMATOR_LEG_COUNT; k++) {
        if (!(leg_mask & (1u << k))) {
            continue;
        }
        used++;
        float rx = cosf(leg_angle_rad[k]), ry = sinf(leg_angle_rad[k]);
        /* v = p_1J_k1 - R2 . p_2J_k2 */
        float vx = base_joint_mm[k][0] - (cg * platform_joint_mm[k][0] - sg * platform_joint_mm[k][1]);
        float vy = base_joint_mm[k][1] - (sg * platform_joint_mm[k][0] + cg * platform_joint_mm[k][1]);
        float ax = -ry, ay = rx; /* row of A_k: (r x x)_z */
        float c = rx * vy - ry * vx;
        n00 += ax * ax;
        n01 += ax * ay;
        n11 += ay * ay;
        b0 += ax * c;
        b1 += ay * c;
    }
    float det = n00 * n11 - n01 * n01;
    if (used < 2u || fabsf(det) < 1e-6f) {
        return false;
    }
    out->x_mm = (n11 * b0 - n01 * b1) / det;
    out->y_mm = (n00 * b1 - n01 * b0) / det;
    out->gamma_rad = gamma_rad;
    return true;
}

bool nr_pose(const float length_mm[ESTIMATOR_LEG_COUNT], pose_t *guess, uint8_t iterations)
{
    /* Same terms and stopping rule as hil.kinematics.planar_3rpr.forward_nr:
     * F_k = (|d_k|^2 - rho_k^2) / 2 with d_k = p + R b_k - a_k, gradient
     * (d_x, d_y, d . (J R b_k)); stop when every length error is below RIG_NR_TOL_MM
     * or after `iterations` steps. */
    float x = guess->x_mm, y = guess->y_mm, g = guess->gamma_rad;
    uint8_t steps = 0;
    for (;;) {
        float c = cosf(g), s = sinf(g);
        float j[3][3], f[3], worst_error_mm = 0.0f;
        for (uint8_t k = 0; k < ESTIMATOR_LEG_COUNT; k++) {
            float bx = platform_joint_mm[k][0], by = platform_joint_mm[k][1];
            float rbx = c * bx - s * by, rby = s * bx + c * by;
            float dx = x + rbx - base_joint_mm[k][0];
            float dy = y + rby - base_joint_mm[k][1];
            float d2 = dx * dx + dy * dy;
            f[k] = 0.5f * (d2 - length_mm[k] * length_mm[k]);
            j[k][0] = dx;
            j[k][1] = dy;
            j[k][2] = dy * rbx - dx * rby;
            float error_mm = fabsf(sqrtf(d2) - length_mm[k]);
            if (!(error_mm <= worst_error_mm)) {
                worst_error_mm = error_mm; /* NaN propagates */
            }
        }
        if (worst_error_mm < RIG_NR_TOL_MM) {
            break;
        }
        if (steps >= iterations || worst_error_mm != worst_error_mm) {
            break;
        }
        /* Cramer's rule for J . delta = f, as the host's _solve3. */
        float c00 = j[1][1] * j[2][2] - j[1][2] * j[2][1];
        float c01 = j[1][2] * j[2][0] - j[1][0] * j[2][2];
        float c02 = j[1][0] * j[2][1] - j[1][1] * j[2][0];
        float det = j[0][0] * c00 + j[0][1] * c01 + j[0][2] * c02;
        float n0 = sqrtf(j[0][0] * j[0][0] + j[0][1] * j[0][1] + j[0][2] * j[0][2]);
        float n1 = sqrtf(j[1][0] * j[1][0] + j[1][1] * j[1][1] + j[1][2] * j[1][2]);
        float n2 = sqrtf(j[2][0] * j[2][0] + j[2][1] * j[2][1] + j[2][2] * j[2][2]);
        if (!(fabsf(det / (n0 * n1 * n2)) > RIG_NR_SINGULAR_LIMIT)) {
            return false;
        }
        float inv = 1.0f / det;
        float ddx = (f[0] * c00 + f[1] * (j[0][2] * j[2][1] - j[0][1] * j[2][2]) +
                     f[2] * (j[0][1] * j[1][2] - j[0][2] * j[1][1])) * inv;
        float ddy = (f[0] * c01 + f[1] * (j[0][0] * j[2][2] - j[0][2] * j[2][0]) +
                     f[2] * (j[0][2] * j[1][0] - j[0][0] * j[1][2])) * inv;
        float ddg = (f[0] * c02 + f[1] * (j[0][1] * j[2][0] - j[0][0] * j[2][1]) +
                     f[2] * (j[0][0] * j[1][1] - j[0][1] * j[1][0])) * inv;
        x -= ddx;
        y -= ddy;
        g -= ddg;
        steps++;
    }
    guess->x_mm = x;
    guess->y_mm = y;
    guess->gamma_rad = estimator_wrap_rad(g);
    return true;
}
