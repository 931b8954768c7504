/* A loop file's direct kinematics on board: see estimators_loops.h. */
#include "estimators_loops.h"

#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "onboard.h"
#include "rig_config.h"

#if defined(RIG_ONBOARD_KIND_LOOPS)

#include <avr/pgmspace.h>
#include <avr/wdt.h>

#define N_VARS RIG_LOOPS_VARS
#define N_UNKNOWN RIG_LOOPS_UNKNOWNS
#define N_CONSTRAINTS RIG_LOOPS_CONSTRAINTS
#define RAD_TO_DEG 57.29577951308232f
#define CONSTANT_CODE 0x80u
/* A result the next sample may start from: near enough closure that Newton's steps are sound
 * (the 6-UPS's reuse rule); beyond it the track restarts from the home assembly. */
#define ACCEPT_MM (100.0f * RIG_LOOPS_TOL_MM)

#if RIG_ONBOARD_POSE_COUNT != 6u || RIG_ACTUATOR_COUNT > N_VARS
#error "rig_config.h does not describe a spatial loop file"
#endif

typedef struct {
    uint8_t code; /* 0-5: the elementary motion along a, alpha, b, beta, c, gamma; 0x80 | i: constant i */
    uint8_t var;
    int8_t sign;
} factor_t;

static const uint8_t chain_first[N_CONSTRAINTS + 2u] = RIG_LOOPS_FIRST; /* the circuits, then the platform path */
static const factor_t chain[] PROGMEM = RIG_LOOPS_FACTORS;
static const float constants[RIG_LOOPS_CONSTANT_COUNT][12] PROGMEM = RIG_LOOPS_CONSTANT_MATRICES;
static const float home_q[N_VARS] PROGMEM = RIG_LOOPS_HOME_Q;
static const uint16_t constant_nonzero[RIG_LOOPS_CONSTANT_COUNT] = RIG_LOOPS_CONSTANT_NONZERO;
static const int8_t column_of[N_VARS] = RIG_LOOPS_COLUMN;
static const uint8_t rotation_var[N_VARS] = RIG_LOOPS_ROTATION;
static const uint8_t actuated[RIG_ACTUATOR_COUNT] = RIG_LOOPS_ACTUATED;

/* the sines and cosines of every rotation variable at the current iterate, once a step */
static float var_sin[N_VARS], var_cos[N_VARS];

static void trig_of(const float *q)
{
    for (uint8_t v = 0; v < N_VARS; v++) {
        if (rotation_var[v]) {
            var_sin[v] = sinf(q[v]);
            var_cos[v] = cosf(q[v]);
        }
    }
}

static void identity(float m[12])
{
    memset(m, 0, 12 * sizeof(float));
    m[0] = m[5] = m[10] = 1.0f;
}

/* p = p * k for the constant i (3x4 affine, row-major), over k's nonzero entries only */
static void times_constant(float p[12], uint8_t i)
{
    float k[12], out[12];
    memcpy_P(k, constants[i], sizeof k);
    uint16_t nz = constant_nonzero[i];
    for (uint8_t r = 0; r < 3u; r++) {
        const float *pr = p + 4u * r;
        for (uint8_t c = 0; c < 4u; c++) {
            float sum = c == 3u ? pr[3] : 0.0f;
            for (uint8_t m = 0; m < 3u; m++) {
                if (nz & (1u << (4u * m + c))) {
                    sum += pr[m] * k[4u * m + c];
                }
            }
            out[4u * r + c] = sum;
        }
    }
    memcpy(p, out, sizeof out);
}

/* p = p * M for one elementary motion: a rotation about an axis mixes two columns of p, a
 * translation along one adds a column to p's translation (loop_solver.c's elementary) */
static void times_motion(float p[12], uint8_t slot, float value, float s, float c)
{
    uint8_t axis = slot >> 1;
    if (slot & 1u) {
        uint8_t i = (uint8_t)((axis + 1u) % 3u), j = (uint8_t)((axis + 2u) % 3u);
        for (uint8_t r = 0; r < 3u; r++) {
            float a = p[4u * r + i], b = p[4u * r + j];
            p[4u * r + i] = a * c + b * s;
            p[4u * r + j] = b * c - a * s;
        }
    } else {
        for (uint8_t r = 0; r < 3u; r++) {
            p[4u * r + 3u] += p[4u * r + axis] * value;
        }
    }
}

static void walk_factor(float p[12], const factor_t *f, const float *q)
{
    if (f->code & CONSTANT_CODE) {
        times_constant(p, (uint8_t)(f->code & ~CONSTANT_CODE));
    } else if (f->code & 1u) {
        float s = var_sin[f->var];
        times_motion(p, f->code, 0.0f, f->sign < 0 ? -s : s, var_cos[f->var]);
    } else {
        times_motion(p, f->code, f->sign < 0 ? -q[f->var] : q[f->var], 0.0f, 1.0f);
    }
}

static void read_factor(uint8_t index, factor_t *f) { memcpy_P(f, &chain[index], sizeof *f); }

/* The twist (omega, v) of P Q P^-1 for the factor f at the product P before it, times the sign,
 * added to t: a rotation's omega = R e_axis and v = p x omega, a translation's v = R e_axis. */
static void add_twist(const float p[12], const factor_t *f, float t[6])
{
    uint8_t axis = f->code >> 1;
    float ax = p[axis], ay = p[4u + axis], az = p[8u + axis];
    if (f->sign < 0) { /* the sign is +-1: a negation, not three products */
        ax = -ax;
        ay = -ay;
        az = -az;
    }
    if (f->code & 1u) {
        t[0] += ax;
        t[1] += ay;
        t[2] += az;
        t[3] += p[7] * az - p[11] * ay;
        t[4] += p[11] * ax - p[3] * az;
        t[5] += p[3] * ay - p[7] * ax;
    } else {
        t[3] += ax;
        t[4] += ay;
        t[5] += az;
    }
}

/* Per circuit, at the last evaluation with twists: the unknowns it moves (bit per column), their
 * twists (omega, v) and the translation of its product D; the Cholesky factor of the normal
 * matrix; circuit 0's product where the platform path leaves it (the last walk). */
static float twists[N_CONSTRAINTS][N_UNKNOWN][6];
static uint16_t present_of[N_CONSTRAINTS];
static float origin_of[N_CONSTRAINTS][3];
static float factor_n[N_UNKNOWN][N_UNKNOWN];
static float inverse_pivot[N_UNKNOWN]; /* 1 / L_ii: a float division costs several products */
static float platform_prefix[12];

/* Walks every circuit at q (trig_of(q) done) and returns the residual (mm): the largest closure
 * entry of C = E - D (eq. 10), translations divided by the length scale L as in loop_solver.c.
 * With `with_twists` it also keeps each unknown's twist and returns g = B^T C (eq. 12's right side).
 *
 * B's column for the variable of factor i is the top three rows of dD/dq = sign P_i Q S_i (eq. 8,
 * P_i the product before the factor, S_i from it on) = sign T_i D with T_i = P_i Q P_i^-1 (Q
 * commutes with its own motion): a twist [[W, v], [0, 0]], W = [omega]x, so the forward walk keeps
 * (omega, v) of each unknown and needs none of loop_solver.c's suffix products. A column's product
 * with C is sum_{r,m} T[r][m] H[m][r] with H = D diag(1, 1, 1, 1/L) C^T. Circuits that start with
 * the first one's factors (RIG_LOOPS_SHARED_PREFIX) continue from its product and twists there. */
static float evaluate(const float *q, bool with_twists, float g[N_UNKNOWN])
{
    float shared_p[12];
    uint16_t shared_present = 0;
    const float w_t = 1.0f / RIG_LOOPS_LENGTH_SCALE;
    float residual = 0.0f;
    memset(g, 0, sizeof(float) * N_UNKNOWN);
    for (uint8_t k = 0; k < N_CONSTRAINTS; k++) {
        uint16_t present = 0;
        float p[12];
        uint8_t i = chain_first[k];
        if (k == 0u) {
            identity(p);
        } else { /* the first circuit's state after the shared factors */
            memcpy(p, shared_p, sizeof p);
            present = shared_present;
            i = (uint8_t)(i + RIG_LOOPS_SHARED_PREFIX);
        }
        for (; i < chain_first[k + 1u]; i++) {
            if (k == 0u) {
                if (i == RIG_LOOPS_PATH_SHARED) {
                    memcpy(platform_prefix, p, sizeof p);
                }
                if (i == RIG_LOOPS_SHARED_PREFIX) {
                    memcpy(shared_p, p, sizeof p);
                    shared_present = present;
                    for (uint8_t k2 = 1; k2 < N_CONSTRAINTS && with_twists; k2++) {
                        memcpy(twists[k2], twists[0], sizeof twists[0]);
                    }
                }
            }
            factor_t f;
            read_factor(i, &f);
            if (with_twists && !(f.code & CONSTANT_CODE) && column_of[f.var] >= 0) {
                uint8_t j = (uint8_t)column_of[f.var];
                if (!(present & (1u << j))) {
                    memset(twists[k][j], 0, sizeof twists[k][j]);
                    present |= (uint16_t)(1u << j);
                }
                add_twist(p, &f, twists[k][j]);
            }
            walk_factor(p, &f, q);
        }
        float c[12], h[4][3];
        for (uint8_t e = 0; e < 12u; e++) {
            float target = (e == 0u || e == 5u || e == 10u) ? 1.0f : 0.0f;
            c[e] = (e & 3u) == 3u ? (target - p[e]) * w_t : target - p[e];
            float a = fabsf(c[e]);
            if (!(a <= residual)) {
                residual = a; /* NaN propagates */
            }
        }
        if (!with_twists) {
            continue;
        }
        present_of[k] = present;
        origin_of[k][0] = p[3];
        origin_of[k][1] = p[7];
        origin_of[k][2] = p[11];
        for (uint8_t m = 0; m < 3u; m++) {
            for (uint8_t r = 0; r < 3u; r++) {
                h[m][r] = p[4u * m] * c[4u * r] + p[4u * m + 1u] * c[4u * r + 1u] + p[4u * m + 2u] * c[4u * r + 2u] +
                          p[4u * m + 3u] * w_t * c[4u * r + 3u];
            }
        }
        for (uint8_t r = 0; r < 3u; r++) {
            h[3][r] = w_t * c[4u * r + 3u];
        }
        for (uint8_t j = 0; j < N_UNKNOWN; j++) {
            if (present & (1u << j)) {
                const float *t = twists[k][j];
                /* W = [[0, -w2, w1], [w2, 0, -w0], [-w1, w0, 0]], v in column 3 */
                g[j] += t[0] * (h[1][2] - h[2][1]) + t[1] * (h[2][0] - h[0][2]) + t[2] * (h[0][1] - h[1][0]) +
                        t[3] * h[3][0] + t[4] * h[3][1] + t[5] * h[3][2];
            }
        }
    }
    return residual * RIG_LOOPS_LENGTH_SCALE;
}

/* B^T B of eq. (12) from the kept twists, into factor_n's lower triangle. With D = [[R, p], [0, 1]]
 * and R orthogonal (a product of rigid motions), the weighted product of two columns is
 *   <T_i D, T_j D> = tr(W_i W_j^T) + u_i . u_j / L^2 = 2 omega_i . omega_j + u_i . u_j / L^2,
 *   u = omega x p + v (the twist's velocity at D's origin):
 * the same matrix as forming B (loop_solver.c), at 6 products a pair instead of 12. */
static void form_normal(void)
{
    static float scaled[N_UNKNOWN][6]; /* sqrt 2 omega, u / L */
    const float w_t = 1.0f / RIG_LOOPS_LENGTH_SCALE;
    memset(factor_n, 0, sizeof factor_n);
    for (uint8_t k = 0; k < N_CONSTRAINTS; k++) {
        uint16_t present = present_of[k];
        const float *o = origin_of[k];
        for (uint8_t j = 0; j < N_UNKNOWN; j++) {
            if (!(present & (1u << j))) {
                continue;
            }
            const float *t = twists[k][j];
            float *sc = scaled[j];
            sc[0] = 1.41421356237f * t[0];
            sc[1] = 1.41421356237f * t[1];
            sc[2] = 1.41421356237f * t[2];
            sc[3] = (t[1] * o[2] - t[2] * o[1] + t[3]) * w_t;
            sc[4] = (t[2] * o[0] - t[0] * o[2] + t[4]) * w_t;
            sc[5] = (t[0] * o[1] - t[1] * o[0] + t[5]) * w_t;
            for (uint8_t i = 0; i <= j; i++) {
                if (present & (1u << i)) {
                    const float *si = scaled[i];
                    factor_n[j][i] += si[0] * sc[0] + si[1] * sc[1] + si[2] * sc[2] + si[3] * sc[3] + si[4] * sc[4] +
                                      si[5] * sc[5];
                }
            }
        }
    }
}

/* Cholesky of factor_n's lower triangle in place (loop_solver.c's, with the float floor); false
 * when a pivot is below RIG_LOOPS_PIVOT_RATIO of the largest diagonal entry (singular) */
static bool cholesky(void)
{
    float max_diag = 0.0f;
    for (uint8_t i = 0; i < N_UNKNOWN; i++) {
        if (factor_n[i][i] > max_diag) {
            max_diag = factor_n[i][i];
        }
    }
    const float floor_value = RIG_LOOPS_PIVOT_RATIO * (max_diag > 1e-30f ? max_diag : 1e-30f);
    for (uint8_t i = 0; i < N_UNKNOWN; i++) {
        for (uint8_t j = 0; j <= i; j++) {
            float sum = factor_n[i][j];
            for (uint8_t k = 0; k < j; k++) {
                sum -= factor_n[i][k] * factor_n[j][k];
            }
            if (i == j) {
                if (!(sum > floor_value)) {
                    return false;
                }
                factor_n[i][i] = sqrtf(sum);
                inverse_pivot[i] = 1.0f / factor_n[i][i];
            } else {
                factor_n[i][j] = sum * inverse_pivot[j];
            }
        }
    }
    return true;
}

/* dr = (L L^T)^-1 g with the kept factor */
static void factor_solve(const float g[N_UNKNOWN], float dr[N_UNKNOWN])
{
    for (uint8_t i = 0; i < N_UNKNOWN; i++) {
        float sum = g[i];
        for (uint8_t k = 0; k < i; k++) {
            sum -= factor_n[i][k] * dr[k];
        }
        dr[i] = sum * inverse_pivot[i];
    }
    for (int8_t i = (int8_t)N_UNKNOWN - 1; i >= 0; i--) {
        float sum = dr[i];
        for (uint8_t k = (uint8_t)(i + 1); k < N_UNKNOWN; k++) {
            sum -= factor_n[k][i] * dr[k];
        }
        dr[i] = sum * inverse_pivot[i];
    }
}

/* The least-squares steps of eq. (12), B^T B formed and factorised at every iterate: Newton's
 * method as the paper iterates it. (Reusing the last factor across steps, a chord method, contracts
 * the tripod's closure error only ~10-fold a step between two samples, where Newton's step closes it
 * to the float floor: three chord steps cost more than one Newton step.) */
void loops_solve(float *q, uint8_t max_iterations, loops_result_t *out)
{
    float g[N_UNKNOWN], dr[N_UNKNOWN];
    uint8_t it = 0;
    float residual;
    bool moved = true, need_twists = true;
    out->status = 0;
    for (;;) {
        /* a cold start's steps outlast the hardware watchdog's 250 ms (main.c); each is bounded */
        wdt_reset();
        if (moved) {
            trig_of(q);
        }
        bool may_step = it < max_iterations;
        /* a sample's first evaluation keeps the twists (a new sample's counts mostly need a step);
         * after a Newton step, which mostly closes the loops, the residual is walked alone first */
        bool with_twists = may_step && need_twists;
        residual = evaluate(q, with_twists, g);
        moved = false;
        if (!isfinite(residual)) {
            out->status = LOOPS_STATUS_NOT_FINITE;
            break;
        }
        if (residual <= RIG_LOOPS_TOL_MM || !may_step) {
            out->status = residual <= RIG_LOOPS_TOL_MM ? LOOPS_STATUS_CONVERGED : LOOPS_STATUS_MAX_ITER;
            break;
        }
        if (!with_twists) {
            need_twists = true; /* walk again at this iterate for the step */
            continue;
        }
        need_twists = false;
        form_normal();
        if (!cholesky()) {
            out->status = LOOPS_STATUS_SINGULAR;
            break;
        }
        factor_solve(g, dr);
        for (uint8_t v = 0; v < N_VARS; v++) {
            if (column_of[v] >= 0) {
                q[v] += dr[(uint8_t)column_of[v]];
            }
        }
        moved = true;
        it++;
    }
    out->residual_mm = residual;
    out->iterations = it;
}

/* The platform's pose at the q of the last evaluate (x, y, z mm; roll, pitch, yaw rad, R = Rz Ry Rx):
 * the base-to-platform path leaves circuit 0 after RIG_LOOPS_PATH_SHARED factors; the rest is walked. */
static void platform_pose(const float *q, float pose[6])
{
    float p[12];
    memcpy(p, platform_prefix, sizeof p);
    for (uint8_t i = (uint8_t)(chain_first[N_CONSTRAINTS] + RIG_LOOPS_PATH_SHARED);
         i < chain_first[N_CONSTRAINTS + 1u]; i++) {
        factor_t f;
        read_factor(i, &f);
        walk_factor(p, &f, q);
    }
    /* hil.core.loops.motion.pose_of_transform */
    float s = -p[8];
    s = s > 1.0f ? 1.0f : (s < -1.0f ? -1.0f : s);
    pose[0] = p[3];
    pose[1] = p[7];
    pose[2] = p[11];
    pose[3] = atan2f(p[9], p[10]);
    pose[4] = asinf(s);
    pose[5] = atan2f(p[4], p[0]);
}

/* --- onboard.h ----------------------------------------------------------------------------- */

static float track_q[N_VARS];
static bool track_cold;

void onboard_reset(void)
{
    memcpy_P(track_q, home_q, sizeof track_q);
    track_cold = true;
}

void onboard_orientation(work_filter_t filter, bool with_pose, const int16_t *imu, float dt_s,
                         float angle_deg[ONBOARD_ANGLE_COUNT], float pose[ONBOARD_POSE_COUNT])
{
    /* rows 5-6 are refused for this kind (work_modes.h): nothing to compute, the outputs stay NaN */
    (void)filter;
    (void)with_pose;
    (void)imu;
    (void)dt_s;
    (void)angle_deg;
    (void)pose;
}

void onboard_nr(const uint16_t *pot, float pose[ONBOARD_POSE_COUNT])
{
    static const float min_mm[RIG_ACTUATOR_COUNT] = RIG_ACTUATOR_MIN_LENGTH_MM;
    static const float mm_per_count[RIG_ACTUATOR_COUNT] = RIG_ACTUATOR_MM_PER_COUNT;
    float q[N_VARS];
    memcpy(q, track_q, sizeof q);
    for (uint8_t k = 0; k < RIG_ACTUATOR_COUNT; k++) {
        q[actuated[k]] = min_mm[k] + (float)pot[k] * mm_per_count[k]; /* as hil.core.rig.pot_to_length_mm */
    }
    loops_result_t result;
    loops_solve(q, track_cold ? RIG_NR_INITIAL_ITERATIONS : RIG_NR_ITERATIONS, &result);
    if (result.status & (LOOPS_STATUS_SINGULAR | LOOPS_STATUS_NOT_FINITE) || !(result.residual_mm <= ACCEPT_MM)) {
        onboard_reset(); /* flagged by NaN; the next sample starts again from the home assembly */
        return;
    }
    float rad[6];
    platform_pose(q, rad);
    for (uint8_t i = 0; i < 3u; i++) {
        pose[i] = rad[i];
        pose[3u + i] = rad[3u + i] * RAD_TO_DEG;
    }
    memcpy(track_q, q, sizeof q);
    if (result.status & LOOPS_STATUS_CONVERGED) {
        track_cold = false;
    }
}

#endif /* RIG_ONBOARD_KIND_LOOPS */
