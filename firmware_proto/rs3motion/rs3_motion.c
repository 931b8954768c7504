/* The generalised 3-RPS / 3-RRS scheme's motion on its constraint: see rs3_motion.h. Each
 * function follows its numpy reference term by term (the comments name it); 3x3 systems are
 * solved by LU with partial pivoting, as LAPACK's gesv behind numpy.linalg.solve. */
#include "rs3_motion.h"

#include <math.h>

#define A_(g, i, c) ((g)[3 * (i) + (c)])
#define P_(g, i, c) ((g)[9 + 3 * (i) + (c)])
#define T_(g, i, c) ((g)[18 + 3 * (i) + (c)])
#define E_(g, i, c) ((g)[27 + 3 * (i) + (c)])
#define CHAR_MM(g) ((g)[36])

static const double PI = 3.14159265358979323846;

static void cross(const double a[3], const double b[3], double out[3])
{
    double o0 = a[1] * b[2] - a[2] * b[1];
    double o1 = a[2] * b[0] - a[0] * b[2];
    double o2 = a[0] * b[1] - a[1] * b[0];
    out[0] = o0;
    out[1] = o1;
    out[2] = o2;
}

static double dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* LU with partial pivoting of m (in place); 1 where a pivot is zero or not finite */
static int lu3(double m[3][3], int piv[3])
{
    for (int k = 0; k < 3; k++) {
        int p = k;
        double best = fabs(m[k][k]);
        for (int i = k + 1; i < 3; i++) {
            if (fabs(m[i][k]) > best) {
                best = fabs(m[i][k]);
                p = i;
            }
        }
        piv[k] = p;
        if (!(best > 0.0) || !isfinite(best))
            return 1;
        if (p != k) {
            for (int j = 0; j < 3; j++) {
                double t = m[k][j];
                m[k][j] = m[p][j];
                m[p][j] = t;
            }
        }
        double inv = 1.0 / m[k][k];
        for (int i = k + 1; i < 3; i++)
            m[i][k] *= inv;
        for (int i = k + 1; i < 3; i++)
            for (int j = k + 1; j < 3; j++)
                m[i][j] -= m[i][k] * m[k][j];
    }
    return 0;
}

static void lu3_solve(double lu[3][3], const int piv[3], double b[3])
{
    for (int k = 0; k < 3; k++) {
        if (piv[k] != k) {
            double t = b[k];
            b[k] = b[piv[k]];
            b[piv[k]] = t;
        }
    }
    for (int j = 0; j < 3; j++)
        for (int i = j + 1; i < 3; i++)
            b[i] -= b[j] * lu[i][j];
    for (int j = 2; j >= 0; j--) {
        b[j] /= lu[j][j];
        for (int i = 0; i < j; i++)
            b[i] -= b[j] * lu[i][j];
    }
}

/* interface.rotation_rpy */
static void rotation_rpy(double roll, double pitch, double yaw, double R[3][3])
{
    double cr = cos(roll), sr = sin(roll), cp = cos(pitch), sp = sin(pitch), cy = cos(yaw), sy = sin(yaw);
    R[0][0] = cy * cp;
    R[0][1] = cy * sp * sr - sy * cr;
    R[0][2] = cy * sp * cr + sy * sr;
    R[1][0] = sy * cp;
    R[1][1] = sy * sp * sr + cy * cr;
    R[1][2] = sy * sp * cr - cy * sr;
    R[2][0] = -sp;
    R[2][1] = cp * sr;
    R[2][2] = cp * cr;
}

/* one pose's rotation, its platform joints R p_i and the directions ux = R e_x, uy = Rz e_y */
typedef struct {
    double R[3][3];
    double rp[3][3];
    double ux[3], uy[3];
} frame_t;

static void frame_of(const double *g, const double *pose, frame_t *f)
{
    rotation_rpy(pose[3], pose[4], pose[5], f->R);
    for (int i = 0; i < 3; i++)
        for (int c = 0; c < 3; c++)
            f->rp[i][c] = P_(g, i, 0) * f->R[c][0] + P_(g, i, 1) * f->R[c][1] + P_(g, i, 2) * f->R[c][2];
    for (int c = 0; c < 3; c++)
        f->ux[c] = f->R[c][0];
    f->uy[0] = -sin(pose[5]);
    f->uy[1] = cos(pose[5]);
    f->uy[2] = 0.0;
}

/* _rs3._platform_rates: w = roll' ux + pitch' uy + yaw' ez, alpha its derivative */
static void platform_rates(const frame_t *f, const double *pd, const double *pdd, double w[3], double alpha[3])
{
    double r0 = pd[3], r1 = pd[4], r2 = pd[5];
    double a0 = pdd[3], a1 = pdd[4], a2 = pdd[5];
    double ez[3] = {0.0, 0.0, 1.0};
    double turn[3], ux_dot[3], uy_dot[3], yaw_ez[3];
    for (int c = 0; c < 3; c++) {
        w[c] = r0 * f->ux[c] + r1 * f->uy[c] + r2 * ez[c];
        turn[c] = r1 * f->uy[c] + r2 * ez[c];
        yaw_ez[c] = r2 * ez[c];
    }
    cross(turn, f->ux, ux_dot);
    cross(yaw_ez, f->uy, uy_dot);
    for (int c = 0; c < 3; c++)
        alpha[c] = a0 * f->ux[c] + a1 * f->uy[c] + a2 * ez[c] + r0 * ux_dot[c] + r1 * uy_dot[c];
}

/* the constraint rows' matrix in (x', y', yaw'), M_i = [t_ix, t_iy, t_i . (ez x R p_i)], factored */
static int constraint_lu(const double *g, const frame_t *f, double lu[3][3], int piv[3])
{
    for (int i = 0; i < 3; i++) {
        double ezrp[3] = {-f->rp[i][1], f->rp[i][0], 0.0};
        double t[3] = {T_(g, i, 0), T_(g, i, 1), T_(g, i, 2)};
        lu[i][0] = t[0];
        lu[i][1] = t[1];
        lu[i][2] = dot(t, ezrp);
    }
    return lu3(lu, piv);
}

/* _rs3.ThreeLegRS.complete_motion: the dependent entries (x, y, yaw) of rates and accels from
 * the independent ones (z, roll, pitch; the others ignored), in place */
static void complete_motion(const double *g, const frame_t *f, double lu[3][3], const int piv[3],
                            double rates[6], double accels[6])
{
    double part[6] = {0.0, 0.0, rates[2], rates[3], rates[4], 0.0};
    double zero[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    double w0[3], a_unused[3], b[3];
    platform_rates(f, part, zero, w0, a_unused);
    for (int i = 0; i < 3; i++) {
        double t[3] = {T_(g, i, 0), T_(g, i, 1), T_(g, i, 2)}, wr[3];
        cross(w0, f->rp[i], wr);
        b[i] = -(dot(t, wr) + t[2] * part[2]);
    }
    lu3_solve(lu, piv, b);
    rates[0] = b[0];
    rates[1] = b[1];
    rates[5] = b[2];
    double apart[6] = {0.0, 0.0, accels[2], accels[3], accels[4], 0.0};
    double w[3], a0[3], rhs[3];
    platform_rates(f, rates, apart, w, a0);
    for (int i = 0; i < 3; i++) {
        double t[3] = {T_(g, i, 0), T_(g, i, 1), T_(g, i, 2)}, ar[3], wr[3], wwr[3], sum[3];
        cross(a0, f->rp[i], ar);
        cross(w, f->rp[i], wr);
        cross(w, wr, wwr);
        for (int c = 0; c < 3; c++)
            sum[c] = ar[c] + wwr[c];
        rhs[i] = -(dot(t, sum) + t[2] * apart[2]);
    }
    lu3_solve(lu, piv, rhs);
    accels[0] = rhs[0];
    accels[1] = rhs[1];
    accels[5] = rhs[2];
}

/* |pose_xyz + R p_i - a_i| of one pose (leg_lengths) */
static void leg_lengths(const double *g, const double *pose, double L[3])
{
    frame_t f;
    frame_of(g, pose, &f);
    for (int i = 0; i < 3; i++) {
        double d0 = pose[0] + f.rp[i][0] - A_(g, i, 0);
        double d1 = pose[1] + f.rp[i][1] - A_(g, i, 1);
        double d2 = pose[2] + f.rp[i][2] - A_(g, i, 2);
        L[i] = sqrt(d0 * d0 + d1 * d1 + d2 * d2);
    }
}

/* T (6x3), the pose rates of unit rates of z, roll, pitch (inverse.tangent_map), and
 * Js = length_jacobian . T (3x3) at an assembled pose */
static void tangent_and_jacobian(const double *g, const double *pose, const frame_t *f, double lu[3][3],
                                 const int piv[3], double T[6][3], double Js[3][3])
{
    for (int j = 0; j < 3; j++) {
        double rate[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, acc[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
        rate[2 + j] = 1.0;
        complete_motion(g, f, lu, piv, rate, acc);
        for (int r = 0; r < 6; r++)
            T[r][j] = rate[r];
    }
    double ez[3] = {0.0, 0.0, 1.0};
    for (int i = 0; i < 3; i++) {
        double d[3], n[3], rn[3], row[6];
        for (int c = 0; c < 3; c++)
            d[c] = pose[c] + f->rp[i][c] - A_(g, i, c);
        double len = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        for (int c = 0; c < 3; c++)
            n[c] = d[c] / len;
        cross(f->rp[i], n, rn);
        /* _rs3._rows: [n, (Rp x n) . ux, (Rp x n) . uy, (Rp x n) . ez] */
        row[0] = n[0];
        row[1] = n[1];
        row[2] = n[2];
        row[3] = dot(rn, f->ux);
        row[4] = dot(rn, f->uy);
        row[5] = dot(rn, ez);
        for (int j = 0; j < 3; j++) {
            double s = 0.0;
            for (int r = 0; r < 6; r++)
                s += row[r] * T[r][j];
            Js[i][j] = s;
        }
    }
}

/* plant_dynamics._lengths_acceleration: the lengths' second difference along
 * p(t) = p + p' t + p''/2 t^2 */
static void lengths_acceleration(const double *g, const double *pose, const double *rates, const double *accels,
                                 double h, double out[3])
{
    double plus[6], minus[6], Lp[3], L0[3], Lm[3];
    for (int c = 0; c < 6; c++) {
        double half = 0.5 * h * h * accels[c];
        plus[c] = pose[c] + h * rates[c] + half;
        minus[c] = pose[c] - h * rates[c] + half;
    }
    leg_lengths(g, plus, Lp);
    leg_lengths(g, pose, L0);
    leg_lengths(g, minus, Lm);
    for (int i = 0; i < 3; i++)
        out[i] = (Lp[i] - 2.0 * L0[i] + Lm[i]) / (h * h);
}

/* T . x (6) + add (6) */
static void tangent_apply(double T[6][3], const double x[3], const double *add, double out[6])
{
    for (int r = 0; r < 6; r++) {
        out[r] = T[r][0] * x[0] + T[r][1] * x[1] + T[r][2] * x[2];
        if (add)
            out[r] += add[r];
    }
}

static void fill_nan(double *v, int n)
{
    for (int i = 0; i < n; i++)
        v[i] = NAN;
}

int32_t rs3m_pose_derivatives(const double *g, int32_t n, const double *pose, const double *ldot,
                              const double *lddot, double step_s, double *pose_dot, double *pose_ddot)
{
    int32_t bad = 0;
    for (int32_t k = 0; k < n; k++) {
        const double *p = pose + 6 * k;
        double *pd = pose_dot + 6 * k, *pdd = pose_ddot + 6 * k;
        frame_t f;
        double lu[3][3], T[6][3], Js[3][3], jlu[3][3];
        int piv[3], jpiv[3];
        frame_of(g, p, &f);
        if (constraint_lu(g, &f, lu, piv)) {
            fill_nan(pd, 6);
            fill_nan(pdd, 6);
            bad++;
            continue;
        }
        tangent_and_jacobian(g, p, &f, lu, piv, T, Js);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                jlu[i][j] = Js[i][j];
        if (lu3(jlu, jpiv)) {
            fill_nan(pd, 6);
            fill_nan(pdd, 6);
            bad++;
            continue;
        }
        double x[3] = {ldot[3 * k], ldot[3 * k + 1], ldot[3 * k + 2]};
        lu3_solve(jlu, jpiv, x);
        tangent_apply(T, x, 0, pd);
        double rates[6], acc0[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
        for (int c = 0; c < 6; c++)
            rates[c] = pd[c];
        complete_motion(g, &f, lu, piv, rates, acc0);
        double l0dd[3], y[3];
        lengths_acceleration(g, p, rates, acc0, step_s, l0dd);
        for (int i = 0; i < 3; i++)
            y[i] = lddot[3 * k + i] - l0dd[i];
        lu3_solve(jlu, jpiv, y);
        tangent_apply(T, y, acc0, pdd);
    }
    return bad;
}

void rs3m_leg_motion(const double *g, int32_t n, const double *pose, const double *pose_dot,
                     const double *pose_ddot, double *theta, double *theta_d, double *theta_dd, double *L,
                     double *L_d, double *L_dd, double *rot, double *omega, double *alpha)
{
    for (int32_t k = 0; k < n; k++) {
        const double *p = pose + 6 * k, *pd = pose_dot + 6 * k, *pdd = pose_ddot + 6 * k;
        frame_t f;
        double w[3], al[3];
        frame_of(g, p, &f);
        platform_rates(&f, pd, pdd, w, al);
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++)
                rot[9 * k + 3 * r + c] = f.R[r][c];
        for (int c = 0; c < 3; c++) {
            omega[3 * k + c] = w[c];
            alpha[3 * k + c] = al[c];
        }
        /* ThreeLegRS.leg_motion: d = r0 + Rp - a, d' = r0' + w x Rp, d'' = r0'' + alpha x Rp + w x (w x Rp) */
        for (int i = 0; i < 3; i++) {
            double d[3], wr[3], ar[3], wwr[3], dd[3], ddd[3], e[3] = {E_(g, i, 0), E_(g, i, 1), E_(g, i, 2)};
            for (int c = 0; c < 3; c++)
                d[c] = p[c] + f.rp[i][c] - A_(g, i, c);
            cross(w, f.rp[i], wr);
            cross(al, f.rp[i], ar);
            cross(w, wr, wwr);
            for (int c = 0; c < 3; c++) {
                dd[c] = pd[c] + wr[c];
                ddd[c] = pdd[c] + ar[c] + wwr[c];
            }
            double h = dot(d, e), hd = dot(dd, e), hdd = dot(ddd, e);
            double v = d[2], vd = dd[2], vdd = ddd[2];
            double D = h * h + v * v;
            double N = v * hd - h * vd;
            theta[3 * k + i] = atan2(h, v);
            theta_d[3 * k + i] = N / D;
            theta_dd[3 * k + i] = ((v * hdd - h * vdd) * D - N * 2 * (h * hd + v * vd)) / (D * D);
            double len = sqrt(dot(d, d));
            double ld = dot(d, dd) / len;
            L[3 * k + i] = len;
            L_d[3 * k + i] = ld;
            L_dd[3 * k + i] = (dot(dd, dd) + dot(d, ddd) - ld * ld) / len;
        }
    }
}

/* --- the force model: FastDynamicsRS.actuator_forces_fast, one row ------------------------ */

/* det of the 3x3 matrix with columns u, v, w (actuator_forces_fast's `det`) */
static double det_cols(const double u[3], const double v[3], const double w[3])
{
    return (u[0] * (v[1] * w[2] - v[2] * w[1]) + u[1] * (v[2] * w[0] - v[0] * w[2])
            + u[2] * (v[0] * w[1] - v[1] * w[0]));
}

/* the pose completed from s (complete_pose with the yaw nearest 0): R and x0, y0 (m); 0 or
 * RS3M_UNASSEMBLED */
static int complete_independent(const double *g, const double *s, double R[3][3], double *x0, double *y0,
                                double *cos_yaw, double *sin_yaw)
{
    double cr = cos(s[1]), sr = sin(s[1]), cp = cos(s[2]), sp = sin(s[2]);
    double Q[3][3] = {{cp, sp * sr, sp * cr}, {0.0, cr, -sr}, {-sp, cp * sr, cp * cr}};
    double q[3][3], A[3], B[3], tx[3], ty[3];
    int ok = 1;
    for (int i = 0; i < 3; i++) {
        for (int r = 0; r < 3; r++)
            q[r][i] = Q[r][0] * P_(g, i, 0) + Q[r][1] * P_(g, i, 1) + Q[r][2] * P_(g, i, 2);
        tx[i] = T_(g, i, 0);
        ty[i] = T_(g, i, 1);
        A[i] = tx[i] * q[0][i] + ty[i] * q[1][i];
        B[i] = ty[i] * q[0][i] - tx[i] * q[1][i];
        double ta = T_(g, i, 0) * A_(g, i, 0) + T_(g, i, 1) * A_(g, i, 1) + T_(g, i, 2) * A_(g, i, 2);
        double rhs = ta - T_(g, i, 2) * q[2][i];
        if (!(fabs(rhs) < 1e-9 * (1 + CHAR_MM(g))))
            ok = 0;
    }
    double null[4] = {det_cols(ty, A, B), -det_cols(tx, A, B), det_cols(tx, ty, B), -det_cols(tx, ty, A)};
    double scale = hypot(null[2], null[3]);
    double big = 0.0;
    for (int j = 0; j < 4; j++)
        if (fabs(null[j]) > big)
            big = fabs(null[j]);
    if (!(scale > 1e-12 * big))
        ok = 0;
    double sign = (null[2] / scale < 0) ? -1.0 : 1.0;
    double cy = sign * null[2] / scale, sy = sign * null[3] / scale;
    double yaw = atan2(sy, cy);
    *x0 = sign * null[0] / scale / 1000;
    *y0 = sign * null[1] / scale / 1000;
    /* interface.wrap_angle: floor modulo, as Python's % */
    double m = fmod(yaw + PI, 2.0 * PI);
    if (m < 0)
        m += 2.0 * PI;
    yaw = m - PI;
    cy = cos(yaw);
    sy = sin(yaw);
    *cos_yaw = cy;
    *sin_yaw = sy;
    for (int c = 0; c < 3; c++) {
        R[0][c] = cy * Q[0][c] - sy * Q[1][c];
        R[1][c] = sy * Q[0][c] + cy * Q[1][c];
        R[2][c] = Q[2][c];
    }
    return ok ? 0 : RS3M_UNASSEMBLED;
}

int32_t rs3m_independent_lengths(const double *g, const double *s, double *L_m)
{
    double R[3][3], x0, y0, cy, sy;
    int status = complete_independent(g, s, R, &x0, &y0, &cy, &sy);
    for (int i = 0; i < 3; i++) {
        double d[3];
        double rho[3];
        for (int r = 0; r < 3; r++)
            rho[r] = R[r][0] * (P_(g, i, 0) / 1000) + R[r][1] * (P_(g, i, 1) / 1000) + R[r][2] * (P_(g, i, 2) / 1000);
        d[0] = x0 + rho[0] - A_(g, i, 0) / 1000;
        d[1] = y0 + rho[1] - A_(g, i, 1) / 1000;
        d[2] = s[0] / 1000 + rho[2] - A_(g, i, 2) / 1000;
        L_m[i] = status ? NAN : sqrt(dot(d, d));
    }
    return status;
}

/* _rs3_dynamics.leg_generalised_forces over the packed chain, one leg */
static void leg_forces(const double *chain, int leg, double theta, double td, double tdd, double Ld, double Ldd,
                       double g_r, double g_z, double *q_theta, double *q_len)
{
    int n_ang = (int)chain[0];
    const double *c = chain + 1;
    double phi_d[RS3M_CHAIN_MAX], phi_dd[RS3M_CHAIN_MAX], phi_b1[RS3M_CHAIN_MAX], phi_s[RS3M_CHAIN_MAX],
        phi_c[RS3M_CHAIN_MAX];
    for (int k = 0; k < n_ang; k++, c += 9) {
        double beta = c[leg], b1 = c[3 + leg], b2 = c[6 + leg];
        double p = theta + beta;
        phi_s[k] = sin(p);
        phi_c[k] = cos(p);
        phi_d[k] = td + b1 * Ld;
        phi_dd[k] = tdd + b1 * Ldd + b2 * Ld * Ld;
        phi_b1[k] = b1;
    }
    int n_bod = (int)c[0];
    c += 1;
    double qt = 0.0, ql = 0.0;
    for (int b = 0; b < n_bod; b++) {
        double mass = c[0], inertia = c[1];
        int k_body = (int)c[2], n_terms = (int)c[3];
        c += 4;
        double acc_r = 0.0, acc_z = 0.0, dth_r = 0.0, dth_z = 0.0, dl_r = 0.0, dl_z = 0.0;
        for (int t = 0; t < n_terms; t++, c += 10) {
            int k = (int)c[0];
            double r = c[1 + leg], r1 = c[4 + leg], r2 = c[7 + leg];
            double pd = phi_d[k], pdd = phi_dd[k], b1 = phi_b1[k], s = phi_s[k], co = phi_c[k];
            double rd = r1 * Ld, rdd = r1 * Ldd + r2 * Ld * Ld;
            double tang = 2 * rd * pd + r * pdd, norm = rdd - r * pd * pd;
            acc_r = acc_r + norm * s + tang * co;
            acc_z = acc_z + norm * co - tang * s;
            dth_r = dth_r + r * co;
            dth_z = dth_z - r * s;
            dl_r = dl_r + r1 * s + r * b1 * co;
            dl_z = dl_z + r1 * co - r * b1 * s;
        }
        double fr = mass * (acc_r - g_r), fz = mass * (acc_z - g_z);
        double pdd_b = phi_dd[k_body], b1_b = phi_b1[k_body];
        qt = qt + fr * dth_r + fz * dth_z + inertia * pdd_b;
        ql = ql + fr * dl_r + fz * dl_z + inertia * pdd_b * b1_b;
    }
    *q_theta = qt;
    *q_len = ql;
}

/* inverse of a 3x3 matrix by the adjugate (_rs3_dynamics._inverse3), applied to b */
static void inverse3_apply(double m[3][3], const double b[3], double out[3])
{
    double c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    double c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    double c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    double inv_det = 1.0 / (m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02);
    double inv[3][3] = {
        {c00 * inv_det, (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * inv_det, (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * inv_det},
        {c01 * inv_det, (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * inv_det, (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * inv_det},
        {c02 * inv_det, (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * inv_det, (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * inv_det},
    };
    for (int r = 0; r < 3; r++)
        out[r] = inv[r][0] * b[0] + inv[r][1] * b[1] + inv[r][2] * b[2];
}


/* FastDynamicsRS.actuator_forces_fast for one row (s, s', s'') of (z mm, roll, pitch rad) */
static int forces_row(const double *g, const double *chain, double M, const double *per_m, const double *grav,
                      const double *s, const double *sd, const double *sdd, double F[3])
{
    double R[3][3], x0, y0, cy, sy;
    int status = complete_independent(g, s, R, &x0, &y0, &cy, &sy);
    double rho[3][3], t[3][3], e[3][3], k[3][3], Mc[3][3];
    for (int i = 0; i < 3; i++) {
        for (int r = 0; r < 3; r++)
            rho[i][r] = R[r][0] * (P_(g, i, 0) / 1000) + R[r][1] * (P_(g, i, 1) / 1000) + R[r][2] * (P_(g, i, 2) / 1000);
        for (int c = 0; c < 3; c++) {
            t[i][c] = T_(g, i, c);
            e[i][c] = E_(g, i, c);
        }
        cross(rho[i], t[i], k[i]); /* rho_i x t_i */
        Mc[i][0] = t[i][0];
        Mc[i][1] = t[i][1];
        Mc[i][2] = k[i][2];
    }
    /* rates: the constraint rows in (x', y', yaw') per unit rate of z, roll, pitch */
    double ux[3] = {R[0][0], R[1][0], R[2][0]}, uy[3] = {-sy, cy, 0.0};
    double rhs0[3], rhs1[3], rhs2[3], dep[3][3];
    for (int i = 0; i < 3; i++) {
        rhs0[i] = -t[i][2];
        rhs1[i] = -dot(k[i], ux);
        rhs2[i] = -dot(k[i], uy);
    }
    inverse3_apply(Mc, rhs0, dep[0]);
    inverse3_apply(Mc, rhs1, dep[1]);
    inverse3_apply(Mc, rhs2, dep[2]);
    double v_unit[3][3] = {{dep[0][0], dep[0][1], 1.0}, {dep[1][0], dep[1][1], 0.0}, {dep[2][0], dep[2][1], 0.0}};
    double w_unit[3][3] = {{0.0, 0.0, dep[0][2]}, {ux[0], ux[1], ux[2] + dep[1][2]}, {uy[0], uy[1], dep[2][2]}};
    double sdm[3] = {sd[0] / 1000, sd[1], sd[2]}, sddm[3] = {sdd[0] / 1000, sdd[1], sdd[2]};
    double w[3];
    for (int c = 0; c < 3; c++)
        w[c] = 0.0 + w_unit[0][c] * sdm[0] + w_unit[1][c] * sdm[1] + w_unit[2][c] * sdm[2];
    double yaw_d = 0.0 + dep[0][2] * sdm[0] + dep[1][2] * sdm[1] + dep[2][2] * sdm[2];
    /* accelerations: the twice differentiated constraints, the same matrix */
    double turn[3] = {sdm[2] * uy[0], sdm[2] * uy[1], yaw_d}, ux_d[3];
    cross(turn, ux, ux_d);
    double uy_d[3] = {-yaw_d * uy[1], yaw_d * uy[0], 0.0};
    double alpha_k[3];
    for (int c = 0; c < 3; c++)
        alpha_k[c] = sddm[1] * ux[c] + sddm[2] * uy[c] + sdm[1] * ux_d[c] + sdm[2] * uy_d[c];
    double ww = dot(w, w), acc_rhs[3], dd2[3];
    for (int i = 0; i < 3; i++) {
        double wrho = dot(w, rho[i]), wwr[3];
        for (int c = 0; c < 3; c++)
            wwr[c] = w[c] * wrho - rho[i][c] * ww;
        acc_rhs[i] = -(t[i][2] * sddm[0] + dot(k[i], alpha_k) + dot(t[i], wwr));
    }
    inverse3_apply(Mc, acc_rhs, dd2);
    double a0[3] = {dd2[0], dd2[1], sddm[0]};
    double alpha[3] = {alpha_k[0], alpha_k[1], alpha_k[2] + dd2[2]};
    /* the legs: d = r0 + rho - a, its rates and accelerations; theta, L and their partials */
    double q_theta[3], q_len[3], th_unit[3][3], l_unit[3][3];
    for (int i = 0; i < 3; i++) {
        double d[3] = {x0 + rho[i][0] - A_(g, i, 0) / 1000, y0 + rho[i][1] - A_(g, i, 1) / 1000,
                       s[0] / 1000 + rho[i][2] - A_(g, i, 2) / 1000};
        double h = e[i][0] * d[0] + e[i][1] * d[1] + e[i][2] * d[2], vz = d[2];
        double D = h * h + vz * vz;
        double L = sqrt(dot(d, d));
        double dd[3] = {0.0, 0.0, 0.0};
        for (int j = 0; j < 3; j++) {
            double wr[3], u[3];
            cross(w_unit[j], rho[i], wr);
            for (int c = 0; c < 3; c++)
                u[c] = v_unit[j][c] + wr[c];
            th_unit[j][i] = (vz * (e[i][0] * u[0] + e[i][1] * u[1] + e[i][2] * u[2]) - h * u[2]) / D;
            l_unit[j][i] = dot(d, u) / L;
            for (int c = 0; c < 3; c++)
                dd[c] = dd[c] + u[c] * sdm[j];
        }
        double wr[3], ar[3], wwr2[3], ddd[3];
        cross(w, rho[i], wr);
        cross(alpha, rho[i], ar);
        cross(w, wr, wwr2);
        for (int c = 0; c < 3; c++)
            ddd[c] = a0[c] + ar[c] + wwr2[c];
        double hd = e[i][0] * dd[0] + e[i][1] * dd[1] + e[i][2] * dd[2], vzd = dd[2];
        double hdd = e[i][0] * ddd[0] + e[i][1] * ddd[1] + e[i][2] * ddd[2], vzdd = ddd[2];
        double theta = atan2(h, vz);
        double td = (vz * hd - h * vzd) / D;
        double tdd = (vz * hdd - h * vzdd) / D - 2 * td * (h * hd + vz * vzd) / D;
        double Ld = dot(d, dd) / L;
        double Ldd = (dot(dd, dd) + dot(d, ddd) - Ld * Ld) / L;
        double g_r = e[i][0] * grav[0] + e[i][1] * grav[1] + e[i][2] * grav[2];
        leg_forces(chain, i, theta, td, tdd, Ld, Ldd, g_r, grav[2], &q_theta[i], &q_len[i]);
    }
    /* the platform: a plate, in its own frame */
    double r1 = CHAR_MM(g) / 1000;
    double Ix = M * r1 * r1 / 4, Iz = M * r1 * r1 / 2;
    double wb[3], ab[3];
    for (int c = 0; c < 3; c++) {
        wb[c] = R[0][c] * w[0] + R[1][c] * w[1] + R[2][c] * w[2];
        ab[c] = R[0][c] * alpha[0] + R[1][c] * alpha[1] + R[2][c] * alpha[2];
    }
    double iw[3] = {Ix * wb[0], Ix * wb[1], Iz * wb[2]}, wxiw[3];
    cross(wb, iw, wxiw);
    double moment[3] = {Ix * ab[0] + wxiw[0], Ix * ab[1] + wxiw[1], Iz * ab[2] + wxiw[2]};
    double force[3];
    for (int c = 0; c < 3; c++)
        force[c] = M * (a0[c] - grav[c]);
    double q[3], Jt[3][3];
    for (int j = 0; j < 3; j++) {
        double wbj[3];
        for (int c = 0; c < 3; c++)
            wbj[c] = R[0][c] * w_unit[j][0] + R[1][c] * w_unit[j][1] + R[2][c] * w_unit[j][2];
        double legs = q_theta[0] * th_unit[j][0] + q_len[0] * l_unit[j][0];
        legs += q_theta[1] * th_unit[j][1] + q_len[1] * l_unit[j][1];
        legs += q_theta[2] * th_unit[j][2] + q_len[2] * l_unit[j][2];
        q[j] = dot(force, v_unit[j]) + dot(moment, wbj) + legs;
        for (int i = 0; i < 3; i++)
            Jt[j][i] = per_m[i] * l_unit[j][i];
    }
    /* J^T F = Q with J_ij = du_i/dL_i dL_i'/ds_j' (actuator values in SI) */
    inverse3_apply(Jt, q, F);
    if (status) {
        F[0] = F[1] = F[2] = NAN;
    }
    return status;
}

int32_t rs3m_actuator_forces(const double *g, const double *chain, double mass_kg, const double *per_m,
                             const double *gravity, int32_t n, const double *s, const double *s_dot,
                             const double *s_ddot, double *forces)
{
    int32_t bad = 0;
    for (int32_t k = 0; k < n; k++)
        bad += forces_row(g, chain, mass_kg, per_m, gravity, s + 3 * k, s_dot + 3 * k, s_ddot + 3 * k,
                          forces + 3 * k) != 0;
    return bad;
}

int32_t rs3m_affine_forces(const double *g, const double *chain, double mass_kg, const double *per_m,
                           const double *gravity, const double *pose, const double *pose_dot, double step_s,
                           double *A, double *b)
{
    /* plant_dynamics.affine_forces: F at (s, s', 0), (s, 0, 0) and (s, 0, e_j) */
    double s[3] = {pose[2], pose[3], pose[4]}, sd[3] = {pose_dot[2], pose_dot[3], pose_dot[4]};
    double zero[3] = {0.0, 0.0, 0.0}, F0[3], F1[3], Fj[3][3];
    int status = forces_row(g, chain, mass_kg, per_m, gravity, s, sd, zero, F0);
    status |= forces_row(g, chain, mass_kg, per_m, gravity, s, zero, zero, F1);
    for (int j = 0; j < 3; j++) {
        double unit[3] = {0.0, 0.0, 0.0};
        unit[j] = 1.0;
        status |= forces_row(g, chain, mass_kg, per_m, gravity, s, zero, unit, Fj[j]);
    }
    double As[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            As[i][j] = Fj[j][i] - F1[i];
    frame_t f;
    double lu[3][3], T[6][3], Js[3][3], jlu[3][3];
    int piv[3], jpiv[3];
    frame_of(g, pose, &f);
    if (!status && constraint_lu(g, &f, lu, piv))
        status = RS3M_SINGULAR;
    if (!status) {
        tangent_and_jacobian(g, pose, &f, lu, piv, T, Js);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                jlu[i][j] = Js[i][j];
        if (lu3(jlu, jpiv))
            status = RS3M_SINGULAR;
    }
    if (status) {
        fill_nan(A, 9);
        fill_nan(b, 3);
        return status;
    }
    double rates[6], acc0[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, l0dd[3];
    for (int c = 0; c < 6; c++)
        rates[c] = pose_dot[c];
    complete_motion(g, &f, lu, piv, rates, acc0);
    lengths_acceleration(g, pose, pose_dot, acc0, step_s, l0dd);
    /* A = A_s Js^-1: the inverse's columns from the LU, as numpy.linalg.inv */
    double inv[3][3];
    for (int j = 0; j < 3; j++) {
        double col[3] = {0.0, 0.0, 0.0};
        col[j] = 1.0;
        lu3_solve(jlu, jpiv, col);
        for (int i = 0; i < 3; i++)
            inv[i][j] = col[i];
    }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            A[3 * i + j] = As[i][0] * inv[0][j] + As[i][1] * inv[1][j] + As[i][2] * inv[2][j];
    for (int i = 0; i < 3; i++)
        b[i] = F0[i] - (A[3 * i] * l0dd[0] + A[3 * i + 1] * l0dd[1] + A[3 * i + 2] * l0dd[2]);
    return 0;
}

void rs3m_bodies(const double *g, int32_t n, int32_t n_bodies, const int32_t *body_legs, const double *angle,
                 const double *rate, const double *accel, const double *platform_rot, const double *platform_omega,
                 const double *platform_alpha, double *rot, double *omega, double *alpha)
{
    int32_t nb = n_bodies + 1;
    for (int32_t k = 0; k < n; k++) {
        for (int32_t b = 0; b < n_bodies; b++) {
            int leg = body_legs[b];
            double c = cos(angle[k * n_bodies + b]), s = sin(angle[k * n_bodies + b]);
            double t[3] = {T_(g, leg, 0), T_(g, leg, 1), T_(g, leg, 2)}, x[3], y[3];
            /* _leg_rotations: x = s e_k + c e_z, y = t_k x x, columns x, y, t_k */
            for (int r = 0; r < 3; r++)
                x[r] = s * E_(g, leg, r) + c * (r == 2 ? 1.0 : 0.0);
            cross(t, x, y);
            double *R = rot + 9 * (k * nb + b);
            for (int r = 0; r < 3; r++) {
                R[3 * r] = x[r];
                R[3 * r + 1] = y[r];
                R[3 * r + 2] = t[r];
                omega[3 * (k * nb + b) + r] = rate[k * n_bodies + b] * t[r];
                alpha[3 * (k * nb + b) + r] = accel[k * n_bodies + b] * t[r];
            }
        }
        for (int r = 0; r < 9; r++)
            rot[9 * (k * nb + n_bodies) + r] = platform_rot[9 * k + r];
        for (int r = 0; r < 3; r++) {
            omega[3 * (k * nb + n_bodies) + r] = platform_omega[3 * k + r];
            alpha[3 * (k * nb + n_bodies) + r] = platform_alpha[3 * k + r];
        }
    }
}

void rs3m_leg_angles(const double *g, int32_t n, const double *pose, double *theta, double *L)
{
    for (int32_t k = 0; k < n; k++) {
        const double *p = pose + 6 * k;
        frame_t f;
        frame_of(g, p, &f);
        for (int i = 0; i < 3; i++) {
            double d[3], e[3] = {E_(g, i, 0), E_(g, i, 1), E_(g, i, 2)};
            for (int c = 0; c < 3; c++)
                d[c] = p[c] + f.rp[i][c] - A_(g, i, c);
            theta[3 * k + i] = atan2(dot(d, e), d[2]);
            L[3 * k + i] = sqrt(dot(d, d));
        }
    }
}

void rs3m_triangle_angles(int32_t n_pairs, const double *a, const double *b, int32_t n, const double *L,
                          const double *L_d, const double *L_dd, double *angle, double *rate, double *accel)
{
    for (int32_t j = 0; j < n_pairs; j++) {
        double k = (a[j] * a[j] - b[j] * b[j]) / (2 * a[j]);
        for (int32_t i = 0; i < n; i++) {
            /* rrs3._angle_terms: c = cos of the angle, c1 = dc/dL, c2 = d2c/dL2 */
            double l = L[i];
            double c = k / l + l / (2 * a[j]);
            double c1 = -k / (l * l) + 1 / (2 * a[j]);
            double c2 = 2 * k / (l * l * l);
            double sq = sqrt(1 - c * c);
            double d1 = -c1 / sq;
            double d2 = -c2 / sq - c1 * c1 * c / (sq * sq * sq);
            angle[j * n + i] = acos(c);
            rate[j * n + i] = d1 * L_d[i];
            accel[j * n + i] = d2 * L_d[i] * L_d[i] + d1 * L_dd[i];
        }
    }
}
