#include "estimators.h"

#include <math.h>

#include "onboard.h"
#include "rig_config.h"

/* The planar 3-RPR's estimators (other kinds have their own module, onboard.h). */
#if defined(RIG_ONBOARD_KIND_3RPR)

#define RAD_TO_DEG 57.29577951308232f
/* the paper profile's Newton-Raphson: Table 2's row 7 ran exactly three iterations (issue 15) */
#define PAPER_NR_ITERATIONS 3u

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

float estimator_wrap_deg(float angle_deg) { return filter_wrap_deg(angle_deg); }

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

float complementary_update(orientation_filter_t *filter, uint8_t body, float accel_deg, float rate_dps, float dt_s)
{
    return filter_complementary(filter, complementary_tau[body], accel_deg, rate_dps, dt_s);
}

float kalman_update(orientation_filter_t *filter, uint8_t body, float accel_deg, float rate_dps, float dt_s)
{
    const kalman_gains_t gains = {kalman_q_angle[body], kalman_q_bias[body], kalman_r[body], RIG_KALMAN_P0_ANGLE,
                                  RIG_KALMAN_P0_BIAS};
    return filter_kalman(filter, &gains, accel_deg, rate_dps, dt_s);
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

static bool nr_solve(const float length_mm[ESTIMATOR_LEG_COUNT], const pose_t *guess, uint8_t iterations, pose_t *out,
                     float *residual_mm)
{
    /* hil.core.kinematics.planar_3rpr.forward_nr: F_k = (|d_k|^2 - rho_k^2) / 2 with
     * d_k = p + R b_k - a_k, gradient (d_x, d_y, d_y Rb_x - d_x Rb_y); stop when every
     * length error is below the tolerance or after `iterations` steps. *residual_mm is the
     * returned iterate's largest length error (NaN stays NaN). */
    float x = guess->x_mm, y = guess->y_mm, g = guess->gamma_rad;
    uint8_t steps = 0;
    bool converged = false;
    float worst_mm = 0.0f;
    for (;;) {
        float c = cosf(g), s = sinf(g);
        float j[3][3], f[3];
        worst_mm = 0.0f;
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
#ifdef PROFILE_PAPER
        /* the paper's row 7: exactly `iterations` steps, converged or not (its sketch had no test) */
        if (steps >= iterations || worst_mm != worst_mm) {
            converged = worst_mm < RIG_NR_TOL_MM;
            break;
        }
#else
        if (worst_mm < RIG_NR_TOL_MM) {
            converged = true;
            break;
        }
        if (steps >= iterations || worst_mm != worst_mm) {
            break;
        }
#endif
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
    *residual_mm = worst_mm;
    return converged;
}

bool nr_track_update(nr_track_t *track, const float length_mm[ESTIMATOR_LEG_COUNT], pose_t *out)
{
#ifdef PROFILE_PAPER
    uint8_t iterations = PAPER_NR_ITERATIONS; /* also from the cold guess */
#else
    uint8_t iterations = track->cold ? RIG_NR_INITIAL_ITERATIONS : RIG_NR_ITERATIONS;
#endif
    float residual_mm;
    bool converged = nr_solve(length_mm, &track->guess, iterations, out, &residual_mm);
    /* The next guess, as hil.core.estimation.chain._nr_track_step: the converged pose, or an
     * unconverged iterate that nearly closes the loops (a slowly converging stretch near a
     * singularity still keeps up with the motion; keeping the last converged pose there loses
     * the track for good), else the previous guess. NaN is never below the limit. */
    if (converged || residual_mm < RIG_NR_REUSE_LIMIT_MM) {
        track->guess = *out;
    }
    if (converged) {
        track->cold = false;
    }
    return converged;
}

/* --- onboard.h, the interface main.c calls --- */

#define DEG_PER_RAD 57.295779513082320f
#define DEG_TO_RAD 0.017453292519943295f

static orientation_filter_t filters[ESTIMATOR_BODY_COUNT];
static nr_track_t nr_track;

void onboard_reset(void)
{
    for (uint8_t i = 0; i < ESTIMATOR_BODY_COUNT; i++) {
        orientation_filter_reset(&filters[i]);
    }
    nr_track_reset(&nr_track);
}

void onboard_orientation(work_filter_t filter, bool with_pose, const int16_t *imu, float dt_s,
                         float angle_deg[ONBOARD_ANGLE_COUNT], float pose[ONBOARD_POSE_COUNT])
{
    static const uint8_t body_imu[ESTIMATOR_BODY_COUNT] = RIG_BODY_IMU;
    for (uint8_t j = 0; j < ESTIMATOR_BODY_COUNT; j++) {
        const int16_t *raw = &imu[6u * body_imu[j]];
        float a = estimator_accel_angle_deg(j, raw);
        if (filter == WORK_FILTER_COMPLEMENTARY) {
            a = complementary_update(&filters[j], j, a, estimator_body_rate_dps(j, raw + 3), dt_s);
        } else if (filter == WORK_FILTER_KALMAN) {
            a = kalman_update(&filters[j], j, a, estimator_body_rate_dps(j, raw + 3), dt_s);
        }
        angle_deg[j] = a;
    }
    if (!with_pose) {
        return;
    }
    float angle_rad[ESTIMATOR_BODY_COUNT];
    for (uint8_t j = 0; j < ESTIMATOR_BODY_COUNT; j++) {
        angle_rad[j] = angle_deg[j] * DEG_TO_RAD;
    }
    pose_t p;
    if (lls_pose(angle_rad, angle_rad[3], RIG_LLS_LEG_MASK, &p)) {
        pose[0] = p.x_mm;
        pose[1] = p.y_mm;
        pose[2] = angle_deg[3];
    }
}

void onboard_nr(const uint16_t *pot, float pose[ONBOARD_POSE_COUNT])
{
    static const float min_mm[ESTIMATOR_LEG_COUNT] = RIG_ACTUATOR_MIN_LENGTH_MM;
    static const float mm_per_count[ESTIMATOR_LEG_COUNT] = RIG_ACTUATOR_MM_PER_COUNT;
    float length_mm[ESTIMATOR_LEG_COUNT];
    for (uint8_t i = 0; i < ESTIMATOR_LEG_COUNT; i++) {
        length_mm[i] = min_mm[i] + (float)pot[i] * mm_per_count[i]; /* as hil.core.rig.pot_to_length_mm */
    }
    pose_t p;
    nr_track_update(&nr_track, length_mm, &p);
    pose[0] = p.x_mm;
    pose[1] = p.y_mm;
    pose[2] = p.gamma_rad * DEG_PER_RAD;
}

#endif /* RIG_ONBOARD_KIND_3RPR */
