#include "estimators.h"

#include <math.h>

#include "rig_config.h"

/* The planar 3-RPR's estimators; a rig of another kind has none (rows 5-7 refused). */
#if RIG_ONBOARD_ESTIMATORS

#define RAD_TO_DEG 57.29577951308232f

/* Per body (leg1, leg2, leg3, platform): R_body_sensor of its IMU as, for body x, y, z,
 * the sensor axis and its sign (a signed permutation; see gen_rig_config.py). */
static const int8_t body_axes[ESTIMATOR_BODY_COUNT][3][2] = RIG_BODY_AXES;
static const float gyro_lsb_dps[ESTIMATOR_BODY_COUNT] = RIG_BODY_GYRO_LSB_DPS;
static const float complementary_tau[ESTIMATOR_BODY_COUNT] = RIG_COMPLEMENTARY_TAU;
static const float kalman_q_angle[ESTIMATOR_BODY_COUNT] = RIG_KALMAN_Q_ANGLE;
static const float kalman_q_bias[ESTIMATOR_BODY_COUNT] = RIG_KALMAN_Q_BIAS;
static const float kalman_r[ESTIMATOR_BODY_COUNT] = RIG_KALMAN_R;
static const float base_joint_mm[ESTIMATOR_LEG_COUNT][2] = RIG_BASE_JOINTS_MM;
static const float platform_joint_mm[ESTIMATOR_LEG_COUNT][2] = RIG_PLATFORM_JOINTS_MM;

float estimator_wrap_deg(float angle_deg)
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

float estimator_accel_angle_deg(uint8_t body, const int16_t accel_raw[3])
{
    /* f_b = R_body_sensor . f_s (body x and y); the LSB scale cancels in atan2. */
    const int8_t (*axis)[2] = body_axes[body];
    float fbx = (float)accel_raw[axis[0][0]];
    float fby = (float)accel_raw[axis[1][0]];
    if (axis[0][1] < 0) {
        fbx = -fbx;
    }
    if (axis[1][1] < 0) {
        fby = -fby;
    }
    return estimator_wrap_deg((RIG_UP_ANGLE_RAD - atan2f(fby, fbx)) * RAD_TO_DEG);
}

float estimator_body_rate_dps(uint8_t body, const int16_t gyro_raw[3])
{
    const int8_t *axis = body_axes[body][2];
    float rate = (float)gyro_raw[axis[0]] * gyro_lsb_dps[body];
    return axis[1] < 0 ? -rate : rate;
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

float complementary_update(orientation_filter_t *filter, uint8_t body, float accel_deg, float rate_dps, float dt_s)
{
    float continuous = unwrap(filter, accel_deg);
    if (!filter->initialised) {
        filter->angle_deg = continuous;
        filter->initialised = true;
    } else {
        float tau = complementary_tau[body];
        /* eq. (4): tau (phi(i-1) + omega dt) + (1 - tau) phi_acc */
        filter->angle_deg = tau * filter->angle_deg + (tau * rate_dps * dt_s + (1.0f - tau) * continuous);
    }
    return estimator_wrap_deg(filter->angle_deg);
}

float kalman_update(orientation_filter_t *filter, uint8_t body, float accel_deg, float rate_dps, float dt_s)
{
    float z = unwrap(filter, accel_deg);
    if (!filter->initialised) {
        filter->angle_deg = z;
        filter->bias_dps = 0.0f;
        filter->p00 = RIG_KALMAN_P0_ANGLE;
        filter->p01 = 0.0f;
        filter->p11 = RIG_KALMAN_P0_BIAS;
        filter->initialised = true;
        return estimator_wrap_deg(z);
    }
    /* eq. (5) a priori: x- = F x+ + B omega with F = [[1, -dt], [0, 1]], B = [dt, 0];
     * P- = F P+ F^T + Q (P symmetric: p01 = p10). */
    float x0 = filter->angle_deg + dt_s * (rate_dps - filter->bias_dps);
    float p01 = filter->p01 - dt_s * filter->p11;
    float p00 = filter->p00 - dt_s * (filter->p01 + p01) + kalman_q_angle[body];
    float p11 = filter->p11 + kalman_q_bias[body];
    /* eq. (6) with H = [1, 0]: S = P-00 + R, K = P-[:, 0] / S; one division. */
    float r = kalman_r[body];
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
    return estimator_wrap_deg(filter->angle_deg);
}

bool lls_pose(const float leg_angle_rad[ESTIMATOR_LEG_COUNT], float gamma_rad, uint8_t leg_mask, pose_t *out)
{
    /* With n_k = (-sin phi_k, cos phi_k) and q_k = a_k - R(gamma) b_k, each leg gives
     * n_k . p = n_k . q_k; the normal equations (18) reduce to 2x2 (hil.core.estimation.lls). */
    float cg = cosf(gamma_rad), sg = sinf(gamma_rad);
    float sxx = 0.0f, sxy = 0.0f, syy = 0.0f, cx = 0.0f, cy = 0.0f;
    for (uint8_t k = 0; k < ESTIMATOR_LEG_COUNT; k++) {
        if (!(leg_mask & (1u << k))) {
            continue;
        }
        float nx = -sinf(leg_angle_rad[k]), ny = cosf(leg_angle_rad[k]);
        float bx = platform_joint_mm[k][0], by = platform_joint_mm[k][1];
        float qx = base_joint_mm[k][0] - (cg * bx - sg * by);
        float qy = base_joint_mm[k][1] - (sg * bx + cg * by);
        float nq = nx * qx + ny * qy;
        sxx += nx * nx;
        sxy += nx * ny;
        syy += ny * ny;
        cx += nx * nq;
        cy += ny * nq;
    }
    float det = sxx * syy - sxy * sxy;
    float tr = sxx + syy;
    float disc = tr * tr - 4.0f * det;
    if (disc < 0.0f) {
        disc = 0.0f;
    }
    float root = sqrtf(disc);
    float lmin = 0.5f * (tr - root), lmax = 0.5f * (tr + root);
    /* condition number lmax / lmin within (0, limit], without dividing */
    if (!(lmin > 0.0f) || !(lmax <= RIG_LLS_COND_LIMIT * lmin)) {
        return false;
    }
    float inv_det = 1.0f / det;
    out->x_mm = (syy * cx - sxy * cy) * inv_det;
    out->y_mm = (sxx * cy - sxy * cx) * inv_det;
    out->gamma_rad = gamma_rad;
    return true;
}

void nr_track_reset(nr_track_t *track)
{
    static const float guess[3] = RIG_NR_INITIAL_GUESS;
    track->guess.x_mm = guess[0];
    track->guess.y_mm = guess[1];
    track->guess.gamma_rad = guess[2];
    track->cold = true;
}

/* [-pi, pi), as hil.core.kinematics.planar_3rpr.wrap_angle */
static float wrap_rad(float angle_rad)
{
    const float pi = 3.14159265358979f, two_pi = 6.28318530717959f;
    while (angle_rad >= pi) {
        angle_rad -= two_pi;
    }
    while (angle_rad < -pi) {
        angle_rad += two_pi;
    }
    return angle_rad;
}

static bool nr_solve(const float length_mm[ESTIMATOR_LEG_COUNT], const pose_t *guess, uint8_t iterations, pose_t *out)
{
    /* hil.core.kinematics.planar_3rpr.forward_nr: F_k = (|d_k|^2 - rho_k^2) / 2 with
     * d_k = p + R b_k - a_k, gradient (d_x, d_y, d_y Rb_x - d_x Rb_y); stop when every
     * length error is below the tolerance or after `iterations` steps. */
    float x = guess->x_mm, y = guess->y_mm, g = guess->gamma_rad;
    uint8_t steps = 0;
    bool converged = false;
    for (;;) {
        float c = cosf(g), s = sinf(g);
        float j[3][3], f[3], worst_mm = 0.0f;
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
            if (!(error_mm <= worst_mm)) {
                worst_mm = error_mm; /* a NaN stays */
            }
        }
        if (worst_mm < RIG_NR_TOL_MM) {
            converged = true;
            break;
        }
        if (steps >= iterations || worst_mm != worst_mm) {
            break;
        }
        /* Cramer's rule for J . delta = f, as the host's _solve3 */
        float c00 = j[1][1] * j[2][2] - j[1][2] * j[2][1];
        float c01 = j[1][2] * j[2][0] - j[1][0] * j[2][2];
        float c02 = j[1][0] * j[2][1] - j[1][1] * j[2][0];
        float det = j[0][0] * c00 + j[0][1] * c01 + j[0][2] * c02;
        float n0 = sqrtf(j[0][0] * j[0][0] + j[0][1] * j[0][1] + j[0][2] * j[0][2]);
        float n1 = sqrtf(j[1][0] * j[1][0] + j[1][1] * j[1][1] + j[1][2] * j[1][2]);
        float n2 = sqrtf(j[2][0] * j[2][0] + j[2][1] * j[2][1] + j[2][2] * j[2][2]);
        if (!(fabsf(det) > RIG_NR_SINGULAR_LIMIT * n0 * n1 * n2)) {
            break;
        }
        float inv = 1.0f / det;
        x -= (f[0] * c00 + f[1] * (j[0][2] * j[2][1] - j[0][1] * j[2][2]) + f[2] * (j[0][1] * j[1][2] - j[0][2] * j[1][1])) * inv;
        y -= (f[0] * c01 + f[1] * (j[0][0] * j[2][2] - j[0][2] * j[2][0]) + f[2] * (j[0][2] * j[1][0] - j[0][0] * j[1][2])) * inv;
        g -= (f[0] * c02 + f[1] * (j[0][1] * j[2][0] - j[0][0] * j[2][1]) + f[2] * (j[0][0] * j[1][1] - j[0][1] * j[1][0])) * inv;
        steps++;
    }
    out->x_mm = x;
    out->y_mm = y;
    out->gamma_rad = wrap_rad(g);
    return converged;
}

bool nr_track_update(nr_track_t *track, const float length_mm[ESTIMATOR_LEG_COUNT], pose_t *out)
{
    uint8_t iterations = track->cold ? RIG_NR_INITIAL_ITERATIONS : RIG_NR_ITERATIONS;
    bool converged = nr_solve(length_mm, &track->guess, iterations, out);
    if (converged) {
        /* only a converged pose becomes the next guess, as hil.core.estimation.pipeline */
        track->guess = *out;
        track->cold = false;
    }
    return converged;
}

#endif /* RIG_ONBOARD_ESTIMATORS */
