/* Every real solution of eq. (4) of the generalised 3-RPS / 3-RRS scheme: the C99 form of
 * hil/core/kinematics/_rs3_forward.py's `forward_all_reference`, step for step (see its
 * docstring for the method): a scan over theta_1 on which theta_2 and theta_3 are the branches
 * of legs 2 and 3's circle-sphere intersections, candidates at the sign changes of the legs
 * 2-3 distance, at the parabola's roots about its local minima and at the branches' turning
 * points, each polished by Newton in (theta_1, theta_2, theta_3). NaN flows through every test
 * the way numpy's does (a comparison with NaN is false, np.sign(NaN) is NaN). */
#include <math.h>

#include "rs3_dk.h"

#define N_LEGS 3
#define SCAN_FIELDS 7 /* theta_1, ratio_2, ratio_3, g of the 4 branch pairs */
#define NEWTON_ITERATIONS 30
#define NEWTON_TOL_MM 1e-10
#define KEEP_TOL_MM 1e-6
#define SAME_RAD 1e-7

typedef struct {
    double a[N_LEGS][3], e[N_LEGS][3], d2[3], platform_frame[3][3], platform_centre[3], p[N_LEGS][3];
} geometry;

static void unpack(const double *geom, geometry *g) {
    for (int i = 0; i < N_LEGS; i++)
        for (int k = 0; k < 3; k++) {
            g->a[i][k] = geom[3 * i + k];
            g->e[i][k] = geom[9 + 3 * i + k];
            g->p[i][k] = geom[33 + 3 * i + k];
        }
    for (int m = 0; m < 3; m++) g->d2[m] = geom[18 + m];
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) g->platform_frame[r][c] = geom[21 + 3 * r + c];
        g->platform_centre[r] = geom[30 + r];
    }
}

static const double PI = 3.14159265358979323846;

static double sign_of(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : (x == 0 ? 0.0 : x)); }

/* numpy's maximum: NaN wins */
static double max_nan(double x, double y) { return (x != x || y != y) ? NAN : (x > y ? x : y); }

static double clip_unit(double x) { return x < -1 ? -1.0 : (x > 1 ? 1.0 : x); }

/* the interface's wrap_angle, Python's float modulo: [-pi, pi) */
static double wrap_angle(double x) {
    double r = fmod(x + PI, 2.0 * PI);
    if (r < 0) r += 2.0 * PI;
    return r - PI;
}

static int valid_ratio(double r) { return fabs(r) <= 1; }

/* legs 2 and 3 at theta_1: ratio C/rho and the two branches phi +- acos(C/rho) of
 * P sin(theta_j) + Q cos(theta_j) = C, i.e. |B_j - B_1|^2 = |p_j - p_1|^2 */
static void branches(const geometry *g, const double *L, double th1, double ratio[2], double plus[2],
                     double minus[2]) {
    double s = sin(th1), c = cos(th1), B1[3];
    for (int k = 0; k < 3; k++) B1[k] = g->a[0][k] + L[0] * (s * g->e[0][k] + c * (k == 2 ? 1.0 : 0.0));
    for (int j = 1; j <= 2; j++) {
        double w[3];
        for (int k = 0; k < 3; k++) w[k] = g->a[j][k] - B1[k];
        double P = 2 * L[j] * (w[0] * g->e[j][0] + w[1] * g->e[j][1] + w[2] * g->e[j][2]);
        double Q = 2 * L[j] * w[2];
        double C = g->d2[j - 1] - (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) - L[j] * L[j];
        double r = C / hypot(P, Q), phi = atan2(P, Q), ac = acos(clip_unit(r));
        ratio[j - 1] = r;
        plus[j - 1] = phi + ac;
        minus[j - 1] = phi - ac;
    }
}

/* |B_2 - B_3|^2 - |p_2 - p_3|^2 from the sines and cosines of theta_2, theta_3 (the scan
 * takes each branch's once for its two branch pairs) */
static double third_distance_sc(const geometry *g, const double *L, double sin2, double cos2, double sin3,
                                double cos3) {
    double s2 = L[1] * sin2, s3 = L[2] * sin3;
    double dx = g->a[1][0] - g->a[2][0] + s2 * g->e[1][0] - s3 * g->e[2][0];
    double dy = g->a[1][1] - g->a[2][1] + s2 * g->e[1][1] - s3 * g->e[2][1];
    double dz = g->a[1][2] - g->a[2][2] + L[1] * cos2 - L[2] * cos3;
    return dx * dx + dy * dy + dz * dz - g->d2[2];
}

static double third_distance(const geometry *g, const double *L, double th2, double th3) {
    return third_distance_sc(g, L, sin(th2), cos(th2), sin(th3), cos(th3));
}

/* Newton on the three distances in theta (the reference's _nr_angles for one sample): at most
 * `iterations` steps, stopped below tol_mm, at a non-finite residual or a singular Jacobian
 * (*singular set); returns the largest distance error (mm) at the last iterate */
static double newton_steps(const geometry *g, const double *L, double th[3], int iterations, double tol_mm,
                           int *steps, int *singular) {
    static const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    double dist[3], err = NAN;
    for (int m = 0; m < 3; m++) dist[m] = sqrt(g->d2[m]);
    *steps = 0;
    *singular = 0;
    for (int it = 0; it <= iterations; it++) {
        double s[3], c[3], ls[3], B[3][3], F[3], D[3][3];
        for (int k = 0; k < N_LEGS; k++) {
            s[k] = sin(th[k]);
            c[k] = cos(th[k]);
            ls[k] = L[k] * s[k];
            B[k][0] = g->a[k][0] + ls[k] * g->e[k][0];
            B[k][1] = g->a[k][1] + ls[k] * g->e[k][1];
            B[k][2] = g->a[k][2] + L[k] * c[k];
        }
        err = 0;
        for (int m = 0; m < 3; m++) {
            int i = pairs[m][0], j = pairs[m][1];
            for (int k = 0; k < 3; k++) D[m][k] = B[i][k] - B[j][k];
            F[m] = D[m][0] * D[m][0] + D[m][1] * D[m][1] + D[m][2] * D[m][2] - g->d2[m];
            double sq = F[m] + g->d2[m];
            err = max_nan(err, fabs(sqrt(sq != sq ? sq : (sq > 0 ? sq : 0)) - dist[m]));
        }
        if (err < tol_mm || !isfinite(err) || it == iterations) break;
        double dB[3][3];
        for (int k = 0; k < N_LEGS; k++) {
            double lc = L[k] * c[k];
            dB[k][0] = lc * g->e[k][0];
            dB[k][1] = lc * g->e[k][1];
            dB[k][2] = -ls[k];
        }
#define DOT(u, v) ((u)[0] * (v)[0] + (u)[1] * (v)[1] + (u)[2] * (v)[2])
        /* rows: pair (1,2) -> (A, Bq, 0), (1,3) -> (C, 0, Dq), (2,3) -> (0, E, G) */
        double A = 2 * DOT(D[0], dB[0]), Bq = -2 * DOT(D[0], dB[1]);
        double C = 2 * DOT(D[1], dB[0]), Dq = -2 * DOT(D[1], dB[2]);
        double E = 2 * DOT(D[2], dB[1]), G = -2 * DOT(D[2], dB[2]);
#undef DOT
        double det = -A * Dq * E - Bq * C * G;
        double scale = hypot(A, Bq) * hypot(C, Dq) * hypot(E, G);
        if (!(fabs(det) > 1e-12 * scale)) {
            *singular = 1;
            break;
        }
        double inv = 1.0 / det;
        th[0] -= (-Dq * E * F[0] - Bq * G * F[1] + Bq * Dq * F[2]) * inv;
        th[1] -= (-C * G * F[0] + A * G * F[1] - A * Dq * F[2]) * inv;
        th[2] -= (C * E * F[0] - A * E * F[1] - Bq * C * F[2]) * inv;
        (*steps)++;
    }
    return err;
}

static double newton(const geometry *g, const double *L, double th[3]) {
    int steps, singular;
    return newton_steps(g, L, th, NEWTON_ITERATIONS, NEWTON_TOL_MM, &steps, &singular);
}

typedef struct {
    double *theta, *err;
    int32_t n, cap, overflow;
} solutions;

static void polish(const geometry *g, const double *L, const double start[3], solutions *out) {
    double th[3] = {start[0], start[1], start[2]};
    double err = newton(g, L, th);
    if (!(err < KEEP_TOL_MM) || !isfinite(th[0]) || !isfinite(th[1]) || !isfinite(th[2])) return;
    if (out->n == out->cap) {
        out->overflow = 1;
        return;
    }
    for (int k = 0; k < 3; k++) out->theta[3 * out->n + k] = wrap_angle(th[k]);
    out->err[out->n++] = err;
}

/* C/rho of leg 2 (leg = 0) or 3 (leg = 1) at theta_1 = x: `branches`' ratio alone */
static double leg_ratio(const geometry *g, const double *L, int leg, double x) {
    double s = sin(x), c = cos(x), w[3];
    int j = leg + 1;
    for (int k = 0; k < 3; k++)
        w[k] = g->a[j][k] - (g->a[0][k] + L[0] * (s * g->e[0][k] + c * (k == 2 ? 1.0 : 0.0)));
    double P = 2 * L[j] * (w[0] * g->e[j][0] + w[1] * g->e[j][1] + w[2] * g->e[j][2]);
    double Q = 2 * L[j] * w[2];
    double C = g->d2[j - 1] - (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) - L[j] * L[j];
    return C / hypot(P, Q);
}

/* the reference's _turning_points: secant steps from the bracket to C/rho = +-1 */
static double turning_point(const geometry *g, const double *L, int leg, double inside, double outside,
                            double ratio_inside) {
    double r_out = leg_ratio(g, L, leg, outside), target = sign_of(r_out);
    double x0 = inside, f0 = ratio_inside - target, x1 = outside, f1 = r_out - target;
    for (int step = 0; step < 6; step++) {
        double x2 = (f1 != f0) ? x1 - f1 * (x1 - x0) / (f1 - f0) : x1;
        x0 = x1;
        f0 = f1;
        x1 = x2;
        f1 = leg_ratio(g, L, leg, x2) - target;
    }
    return isfinite(x1) ? x1 : inside;
}

/* The scan's values at theta_1: legs 2 and 3's ratios and the legs 2-3 distance on the four
 * branch pairs, with the branches' sines and cosines from sin(phi +- acos r) = sin(phi) r +-
 * cos(phi) sqrt(1 - r^2), sin(phi) = P/rho, cos(phi) = Q/rho (no atan2 or acos: the branch
 * angles are needed only where a candidate starts, and `branches` gives them there). */
static void scan_point(const geometry *g, const double *L, double th1, double ratio[2], double dist[4]) {
    double s = sin(th1), c = cos(th1), B1[3], sn[2][2], cs[2][2];
    for (int k = 0; k < 3; k++) B1[k] = g->a[0][k] + L[0] * (s * g->e[0][k] + c * (k == 2 ? 1.0 : 0.0));
    for (int j = 1; j <= 2; j++) {
        double w[3];
        for (int k = 0; k < 3; k++) w[k] = g->a[j][k] - B1[k];
        double P = 2 * L[j] * (w[0] * g->e[j][0] + w[1] * g->e[j][1] + w[2] * g->e[j][2]);
        double Q = 2 * L[j] * w[2];
        double C = g->d2[j - 1] - (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) - L[j] * L[j];
        double rho = sqrt(P * P + Q * Q), r = C / rho, ca = clip_unit(r), sa = sqrt(1 - ca * ca);
        double sp = P / rho, cp = Q / rho;
        ratio[j - 1] = r;
        sn[j - 1][0] = sp * ca + cp * sa;
        cs[j - 1][0] = cp * ca - sp * sa;
        sn[j - 1][1] = sp * ca - cp * sa;
        cs[j - 1][1] = cp * ca + sp * sa;
    }
    for (int k = 0; k < 4; k++) {
        int b2 = k >> 1, b3 = k & 1; /* the reference's order: (+,+), (+,-), (-,+), (-,-) */
        dist[k] = third_distance_sc(g, L, sn[0][b2], cs[0][b2], sn[1][b3], cs[1][b3]);
    }
}

int32_t rs3_scratch_doubles(int32_t grid) { return SCAN_FIELDS * grid; }

/* (theta_1, theta_2, theta_3) of grid point i on a branch pair */
static void point(const geometry *g, const double *L, const double *th1, const int *pair, int i, double out[3]) {
    double r[2], p[2], m[2];
    branches(g, L, th1[i], r, p, m);
    out[0] = th1[i];
    out[1] = pair[0] ? m[0] : p[0];
    out[2] = pair[1] ? m[1] : p[1];
}

static int lex_less(const double *u, const double *v) {
    for (int k = 0; k < 3; k++) {
        if (u[k] < v[k]) return 1;
        if (u[k] > v[k]) return 0;
    }
    return 0;
}

/* The reference's _pose_of_joints: R = F_B F_p^T with F the frame of a triangle (x along joint 1
 * -> 2, z its normal, y = z x x), t = centroid(B) - R centroid(p); roll, pitch, yaw of R as
 * the interface's rpy_of_rotation. */
static void pose_of_angles(const geometry *g, const double *L, const double th[3], double pose[6]) {
    double B[3][3], x[3], z[3], y[3], F[3][3], R[3][3];
    for (int k = 0; k < N_LEGS; k++) {
        double s = sin(th[k]), c = cos(th[k]);
        for (int j = 0; j < 3; j++) B[k][j] = g->a[k][j] + L[k] * (s * g->e[k][j] + c * (j == 2 ? 1.0 : 0.0));
    }
    double u[3] = {B[1][0] - B[0][0], B[1][1] - B[0][1], B[1][2] - B[0][2]};
    double v[3] = {B[2][0] - B[0][0], B[2][1] - B[0][1], B[2][2] - B[0][2]};
    double nu = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (int j = 0; j < 3; j++) x[j] = u[j] / nu;
    z[0] = u[1] * v[2] - u[2] * v[1];
    z[1] = u[2] * v[0] - u[0] * v[2];
    z[2] = u[0] * v[1] - u[1] * v[0];
    double nz = sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2]);
    for (int j = 0; j < 3; j++) z[j] /= nz;
    y[0] = z[1] * x[2] - z[2] * x[1];
    y[1] = z[2] * x[0] - z[0] * x[2];
    y[2] = z[0] * x[1] - z[1] * x[0];
    for (int r = 0; r < 3; r++) {
        F[r][0] = x[r];
        F[r][1] = y[r];
        F[r][2] = z[r];
    }
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            R[r][c] = F[r][0] * g->platform_frame[c][0] + F[r][1] * g->platform_frame[c][1] +
                      F[r][2] * g->platform_frame[c][2];
    for (int r = 0; r < 3; r++) {
        double centre = (B[0][r] + B[1][r] + B[2][r]) / 3;
        pose[r] = centre - (R[r][0] * g->platform_centre[0] + R[r][1] * g->platform_centre[1] +
                            R[r][2] * g->platform_centre[2]);
    }
    pose[3] = atan2(R[2][1], R[2][2]);
    pose[4] = asin(clip_unit(-R[2][0]));
    pose[5] = atan2(R[1][0], R[0][0]);
}

int32_t rs3_forward_all(const double *geom, const double *L, int32_t grid, double *scratch, double *theta_out,
                        double *err_out, double *pose_out, int32_t max_out) {
    geometry g;
    unpack(geom, &g);
    double *th1 = scratch, *r2 = th1 + grid, *r3 = r2 + grid, *gd[4];
    for (int c = 0; c < 4; c++) gd[c] = r3 + (1 + c) * grid;
    static const int combo[4][2] = {{0, 0}, {0, 1}, {1, 0}, {1, 1}};
    for (int i = 0; i < grid; i++) {
        double r[2], d[4];
        th1[i] = -PI + i * (2 * PI / grid);
        scan_point(&g, L, th1[i], r, d);
        r2[i] = r[0];
        r3[i] = r[1];
        for (int c = 0; c < 4; c++) gd[c][i] = d[c];
    }
#define BOTH(i) (valid_ratio(r2[i]) && valid_ratio(r3[i]))
#define POINT(c, i, out) point(&g, L, th1, combo[c], i, out)
    solutions sol = {theta_out, err_out, 0, max_out, 0};
    for (int c = 0; c < 4; c++) {
        double *gc = gd[c];
        for (int i = 0; i < grid; i++) {
            int nx = (i + 1) % grid, pv = (i + grid - 1) % grid;
            if (!(BOTH(i) && BOTH(nx))) continue;
            double here[3], next[3], cand[3];
            int change = sign_of(gc[i]) != sign_of(gc[nx]);
            int minimum = BOTH(pv) && fabs(gc[i]) < fabs(gc[nx]) && fabs(gc[i]) < fabs(gc[pv]);
            if (!change && !minimum) continue;
            POINT(c, i, here);
            POINT(c, nx, next);
            if (change) {
                double w = gc[i] / (gc[i] - gc[nx]);
                for (int k = 0; k < 3; k++) cand[k] = here[k] + w * wrap_angle(next[k] - here[k]);
                polish(&g, L, cand, &sol);
            }
            /* two roots inside one cell: the parabola through a local minimum of |g| */
            if (!minimum) continue;
            double gm = gc[pv], g0 = gc[i], gp = gc[nx];
            double qa = (gp + gm - 2 * g0) / 2, qb = (gp - gm) / 2, disc = qb * qb - 4 * qa * g0;
            if (!(disc >= 0) || qa == 0) continue;
            double prev[3], half[3];
            POINT(c, pv, prev);
            for (int k = 0; k < 3; k++) half[k] = wrap_angle(next[k] - prev[k]) / 2;
            for (int sgn = 1; sgn >= -1; sgn -= 2) {
                double x = (-qb + sgn * sqrt(disc)) / (2 * qa);
                for (int k = 0; k < 3; k++) cand[k] = here[k] + x * half[k];
                polish(&g, L, cand, &sol);
            }
        }
    }
    /* the branches' turning points, where leg j's circle stops meeting the sphere about B_1 */
    for (int j = 0; j < 2; j++) {
        const double *rj = j == 0 ? r2 : r3;
        for (int step = 1; step >= -1; step -= 2) {
            for (int i = 0; i < grid; i++) {
                int nb = (i + step + grid) % grid;
                if (!BOTH(i) || valid_ratio(rj[nb])) continue;
                double turn = turning_point(&g, L, j, th1[i], th1[i] + step * 2 * PI / grid, rj[i]);
                double r[2], p[2], m[2];
                branches(&g, L, turn, r, p, m);
                if (!valid_ratio(r[1 - j])) continue;
                double tb2[2] = {p[0], m[0]}, tb3[2] = {p[1], m[1]};
                for (int c = 0; c < 4; c++) {
                    double at[3] = {turn, tb2[combo[c][0]], tb3[combo[c][1]]}, here[3], cand[3];
                    if (sign_of(third_distance(&g, L, at[1], at[2])) == sign_of(gd[c][i])) continue;
                    POINT(c, i, here);
                    for (int k = 0; k < 3; k++) cand[k] = (at[k] + here[k]) / 2;
                    polish(&g, L, cand, &sol);
                }
            }
        }
    }
#undef BOTH
#undef POINT
    if (sol.overflow) return -1;
    /* sort (theta_1, theta_2, theta_3) and keep one per solution, the first within SAME_RAD */
    for (int i = 1; i < sol.n; i++) {
        double t[3] = {theta_out[3 * i], theta_out[3 * i + 1], theta_out[3 * i + 2]}, e = err_out[i];
        int j = i;
        while (j > 0 && lex_less(t, theta_out + 3 * (j - 1))) {
            for (int k = 0; k < 3; k++) theta_out[3 * j + k] = theta_out[3 * (j - 1) + k];
            err_out[j] = err_out[j - 1];
            j--;
        }
        for (int k = 0; k < 3; k++) theta_out[3 * j + k] = t[k];
        err_out[j] = e;
    }
    int32_t kept = 0;
    for (int i = 0; i < sol.n; i++) {
        int same = 0;
        for (int u = 0; u < kept && !same; u++) {
            double d = 0;
            for (int k = 0; k < 3; k++) d = fmax(d, fabs(wrap_angle(theta_out[3 * u + k] - theta_out[3 * i + k])));
            same = !(d > SAME_RAD);
        }
        if (same) continue;
        for (int k = 0; k < 3; k++) theta_out[3 * kept + k] = theta_out[3 * i + k];
        err_out[kept] = err_out[i];
        pose_of_angles(&g, L, theta_out + 3 * kept, pose_out + 6 * kept);
        kept++;
    }
    return kept;
}

int32_t rs3_forward_nr(const double *geom, int32_t n, const double *lengths_mm, const double *guess,
                       int32_t iterations, double tol_mm, double *pose_out, double *err_out, int32_t *flags_out,
                       int32_t *steps_out) {
    geometry g;
    unpack(geom, &g);
    for (int32_t s = 0; s < n; s++) {
        const double *L = lengths_mm + 3 * s, *q = guess + 6 * s;
        double *pose = pose_out + 6 * s;
        int valid = 1;
        for (int k = 0; k < 3; k++) valid &= isfinite(L[k]) && L[k] > 0;
        for (int k = 0; k < 6; k++) valid &= isfinite(q[k]) != 0;
        if (!valid) {
            for (int k = 0; k < 6; k++) pose[k] = NAN;
            err_out[s] = NAN;
            flags_out[s] = RS3_NR_INVALID;
            steps_out[s] = 0;
            continue;
        }
        /* the guess's leg angles: theta = atan2(d.e, d_z), d = r0 + R p - a, R = Rz Ry Rx */
        double cr = cos(q[3]), sr = sin(q[3]), cp = cos(q[4]), sp = sin(q[4]), cy = cos(q[5]), sy = sin(q[5]);
        double R[3][3] = {{cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr},
                          {sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr},
                          {-sp, cp * sr, cp * cr}};
        double th[3];
        for (int i = 0; i < N_LEGS; i++) {
            double d[3];
            for (int r = 0; r < 3; r++)
                d[r] = q[r] + R[r][0] * g.p[i][0] + R[r][1] * g.p[i][1] + R[r][2] * g.p[i][2] - g.a[i][r];
            th[i] = atan2(d[0] * g.e[i][0] + d[1] * g.e[i][1] + d[2] * g.e[i][2], d[2]);
        }
        int steps, singular;
        double err = newton_steps(&g, L, th, iterations, tol_mm, &steps, &singular);
        int done = err < tol_mm;
        flags_out[s] = (done ? 0 : RS3_NR_NOT_CONVERGED) | (singular && !done ? RS3_NR_SINGULAR : 0);
        err_out[s] = err;
        steps_out[s] = steps;
        if (singular && !done)
            for (int k = 0; k < 6; k++) pose[k] = NAN;
        else
            pose_of_angles(&g, L, th, pose);
    }
    return 0;
}
