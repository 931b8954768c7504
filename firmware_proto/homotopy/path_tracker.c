/* Path tracker of the 6-UPS parameter homotopy: see path_tracker.h. */
#include "path_tracker.h"

#include <math.h>
#include <string.h>

static double norm8(const double complex *v)
{
    double s = 0.0;
    for (int i = 0; i < HT_N; ++i)
        s += creal(v[i]) * creal(v[i]) + cimag(v[i]) * cimag(v[i]);
    return sqrt(s);
}

static int finite8(const double complex *v)
{
    for (int i = 0; i < HT_N; ++i)
        if (!isfinite(creal(v[i])) || !isfinite(cimag(v[i])))
            return 0;
    return 1;
}

/* The system at a parameter of type T: a real t (the straight segment, the polishes) costs two
 * real products where a complex one costs four, a sixth of the tracking time; the route's
 * detours take the complex form. */
#define DEFINE_SYSTEM(NAME, T) \
static void NAME(const ht_segment *seg, const double complex *x, T t, double complex *F, double complex *J, \
                 double complex *Ft) \
{                                                                                                                  \
    const double complex *e = x, *g = x + 4;                                                                       \
    double complex pe[HT_ROWS_E], pg[HT_ROWS_G];                                                                   \
    /* two matrix products give every A e, B e and A^T g term (the reference's `_system`) */                       \
    for (int r = 0; r < HT_ROWS_E; ++r)                                                                            \
        pe[r] = seg->on_e[0][r] * e[0] + seg->on_e[1][r] * e[1] + seg->on_e[2][r] * e[2] + seg->on_e[3][r] * e[3]; \
    if (J)                                                                                                         \
        for (int r = 0; r < HT_ROWS_G; ++r)                                                                        \
            pg[r] = seg->on_g[0][r] * g[0] + seg->on_g[1][r] * g[1] + seg->on_g[2][r] * g[2]                       \
                    + seg->on_g[3][r] * g[3];                                                                      \
    /* the rest over the 24 (leg, component) rows r = 4 k + i, as whole-row loops */                               \
    enum { R = 4 * HT_LEGS };                                                                                      \
    double complex er[R], gr[R], ae[R], be[R], term[R];                                                            \
    for (int r = 0; r < R; ++r) {                                                                                  \
        er[r] = e[r % 4];                                                                                          \
        gr[r] = g[r % 4];                                                                                          \
    }                                                                                                              \
    for (int r = 0; r < R; ++r) {                                                                                  \
        ae[r] = pe[r] + t * pe[R + r];                                                                             \
        be[r] = pe[2 * R + r] + t * (pe[3 * R + r] + t * pe[4 * R + r]);                                           \
        term[r] = 4.0 * gr[r] * ae[r] + er[r] * be[r];                                                             \
    }                                                                                                              \
    double complex gg = g[0] * g[0] + g[1] * g[1] + g[2] * g[2] + g[3] * g[3];                                     \
    for (int k = 0; k < HT_LEGS; ++k)                                                                              \
        F[k] = 4.0 * gg + term[4 * k] + term[4 * k + 1] + term[4 * k + 2] + term[4 * k + 3];                       \
    F[6] = e[0] * g[0] + e[1] * g[1] + e[2] * g[2] + e[3] * g[3];                                                  \
    F[7] = -1.0;                                                                                                   \
    for (int i = 0; i < HT_N; ++i)                                                                                 \
        F[7] += x[i] * seg->chart[i];                                                                              \
    if (!J)                                                                                                        \
        return;                                                                                                    \
    double complex je[R], jg[R];                                                                                   \
    for (int r = 0; r < R; ++r) {                                                                                  \
        je[r] = 4.0 * (pg[r] + t * pg[R + r]) + 2.0 * be[r];                                                       \
        jg[r] = 8.0 * gr[r] + 4.0 * ae[r];                                                                         \
        term[r] = 4.0 * gr[r] * pe[R + r] + er[r] * (pe[3 * R + r] + 2.0 * t * pe[4 * R + r]);                     \
    }                                                                                                              \
    for (int k = 0; k < HT_LEGS; ++k) {                                                                            \
        for (int i = 0; i < 4; ++i) {                                                                              \
            J[k * HT_N + i] = je[4 * k + i];                                                                       \
            J[k * HT_N + 4 + i] = jg[4 * k + i];                                                                   \
        }                                                                                                          \
        Ft[k] = term[4 * k] + term[4 * k + 1] + term[4 * k + 2] + term[4 * k + 3];                                 \
    }                                                                                                              \
    for (int i = 0; i < 4; ++i) {                                                                                  \
        J[6 * HT_N + i] = g[i];                                                                                    \
        J[6 * HT_N + 4 + i] = e[i];                                                                                \
    }                                                                                                              \
    for (int i = 0; i < HT_N; ++i)                                                                                 \
        J[7 * HT_N + i] = seg->chart[i];                                                                           \
    Ft[6] = Ft[7] = 0.0;                                                                                           \
}

DEFINE_SYSTEM(system_real_t, double)
DEFINE_SYSTEM(system_complex_t, double complex)

void ht_system(const ht_segment *seg, const double complex *x, double t_re, double t_im, double complex *F,
               double complex *J, double complex *Ft)
{
    if (t_im == 0.0)
        system_real_t(seg, x, t_re, F, J, Ft);
    else
        system_complex_t(seg, x, t_re + I * t_im, F, J, Ft);
}

static double cabs1(double complex z) { return fabs(creal(z)) + fabs(cimag(z)); }

/* Solves J X = B for nrhs (1 or 2) right-hand sides (B row-major 8 x nrhs, overwritten by X),
 * by Gaussian elimination with partial pivoting on |re| + |im| (LAPACK's izamax) of the
 * augmented rows [J | B], contiguous so each row update is one vectorisable loop. Returns 0 at an
 * exactly zero pivot. */
static int solve8(const double complex J[HT_N * HT_N], double complex *B, int nrhs)
{
    enum { W = HT_N + 2 };
    double complex a[HT_N][W];
    for (int r = 0; r < HT_N; ++r) {
        for (int j = 0; j < HT_N; ++j)
            a[r][j] = J[r * HT_N + j];
        a[r][HT_N] = B[r * nrhs];
        a[r][HT_N + 1] = nrhs > 1 ? B[r * nrhs + 1] : 0.0;
    }
    for (int c = 0; c < HT_N; ++c) {
        int p = c;
        double best = cabs1(a[c][c]);
        for (int r = c + 1; r < HT_N; ++r) {
            double v = cabs1(a[r][c]);
            if (v > best) {
                best = v;
                p = r;
            }
        }
        if (best == 0.0)
            return 0;
        if (p != c)
            for (int j = c; j < W; ++j) {
                double complex tmp = a[c][j];
                a[c][j] = a[p][j];
                a[p][j] = tmp;
            }
        double complex inv = 1.0 / a[c][c];
        for (int r = c + 1; r < HT_N; ++r) {
            double complex m = a[r][c] * inv;
            for (int j = c + 1; j < W; ++j)
                a[r][j] -= m * a[c][j];
        }
    }
    for (int c = HT_N - 1; c >= 0; --c) {
        double complex inv = 1.0 / a[c][c];
        for (int j = 0; j < nrhs; ++j) {
            double complex s = a[c][HT_N + j];
            for (int k = c + 1; k < HT_N; ++k)
                s -= a[c][k] * a[k][HT_N + j];
            a[c][HT_N + j] = s * inv;
            B[c * nrhs + j] = a[c][HT_N + j];
        }
    }
    return 1;
}

/* the end game: Newton at t = 1 from x; converged when the last update is below 1e-10 of |x| */
static int newton_at_end(const ht_segment *seg, double complex *x)
{
    double complex F[HT_N], J[HT_N * HT_N], Ft[HT_N];
    double nd = INFINITY;
    for (int it = 0; it < HT_END_NEWTON; ++it) {
        system_real_t(seg, x, 1.0, F, J, Ft);
        for (int i = 0; i < HT_N; ++i)
            F[i] = -F[i];
        if (solve8(J, F, 1) && finite8(F)) {
            for (int i = 0; i < HT_N; ++i)
                x[i] += F[i];
            nd = norm8(F);
        } else {
            nd = INFINITY;
        }
    }
    double nx = norm8(x);
    return nd <= 1e-10 * (nx > 1.0 ? nx : 1.0);
}

static void track_one(const ht_segment *seg, double complex *x, const ht_options *opt, uint8_t *done,
                      int32_t *steps, double *t_end)
{
    double complex F[HT_N], J[HT_N * HT_N], Ft[HT_N], v[HT_N], xo[HT_N], vo[HT_N], xp[HT_N];
    double complex sol[HT_N * 2];
    const double d = opt->detour;
    double t = 0.0, to = 0.0, h = opt->max_step / 2;
    *done = 0;
    *steps = 0;
    /* the tangent dx/ds = -J^-1 dF/dt dt/ds at the start */
    double complex dtds = 1.0 + I * d;
    system_real_t(seg, x, 0.0, F, J, Ft);
    for (int i = 0; i < HT_N; ++i)
        v[i] = -Ft[i] * dtds;
    int ok = solve8(J, v, 1) && finite8(v);
    memcpy(xo, x, sizeof xo);
    memcpy(vo, v, sizeof vo);
    for (int32_t it = 0; ok && it < opt->max_iterations; ++it) {
        double ha = h < 1.0 - t ? h : 1.0 - t;
        double t1 = t + ha, dt = t - to;
        if (dt <= 0) {
            for (int i = 0; i < HT_N; ++i)
                xp[i] = x[i] + ha * v[i];
        } else {
            /* cubic Hermite through the last two points and their tangents */
            double u = 1.0 + ha / dt, u2 = u * u, u3 = u2 * u;
            double h00 = 2 * u3 - 3 * u2 + 1, h10 = (u3 - 2 * u2 + u) * dt, h01 = -2 * u3 + 3 * u2,
                   h11 = (u3 - u2) * dt;
            for (int i = 0; i < HT_N; ++i)
                xp[i] = h00 * xo[i] + h10 * vo[i] + h01 * x[i] + h11 * v[i];
        }
        double complex tc = t1 + I * d * t1 * (1 - t1);
        dtds = 1.0 + I * d * (1 - 2 * t1);
        if (d == 0.0)
            system_real_t(seg, xp, t1, F, J, Ft);
        else
            system_complex_t(seg, xp, tc, F, J, Ft);
        for (int i = 0; i < HT_N; ++i) {
            sol[2 * i] = -F[i];
            sol[2 * i + 1] = -Ft[i] * dtds;
        }
        int solved = solve8(J, sol, 2);
        double complex dx[HT_N], vn[HT_N];
        for (int i = 0; i < HT_N; ++i) {
            dx[i] = solved ? sol[2 * i] : NAN;
            vn[i] = solved ? sol[2 * i + 1] : NAN;
        }
        double nx = norm8(x);
        double err = norm8(dx) / (nx > 1.0 ? nx : 1.0);
        int good = isfinite(err) && err <= opt->tol && finite8(vn);
        /* next step ~ (tol / error)^(1/4), the predictor's order, within [1/4, 2] */
        double ratio = 0.25;
        if (!isnan(err)) {
            ratio = 0.8 * sqrt(sqrt(opt->tol / (err > 1e-300 ? err : 1e-300)));
            ratio = isnan(ratio) ? 0.25 : ratio < 0.25 ? 0.25 : ratio > 2.0 ? 2.0 : ratio;
        }
        if (good) {
            memcpy(xo, x, sizeof xo);
            memcpy(vo, v, sizeof vo);
            to = t;
            for (int i = 0; i < HT_N; ++i) {
                x[i] = xp[i] + dx[i];
                v[i] = vn[i];
            }
            t = t1;
            ++*steps;
            double grown = ha * (ratio > 1.0 ? ratio : 1.0);
            h = grown < opt->max_step ? grown : opt->max_step;
            if (t >= 1.0) {
                *done = 1;
                break;
            }
        } else {
            h = ha * (ratio < 0.5 ? ratio : 0.5);
            if (h < HT_MIN_STEP) {
                /* stalled: within the end zone, Newton at t = 1 finishes the path if it converges */
                if (t >= 1.0 - HT_END_ZONE) {
                    double complex xn[HT_N];
                    memcpy(xn, x, sizeof xn);
                    if (newton_at_end(seg, xn)) {
                        memcpy(x, xn, sizeof xn);
                        *done = 1;
                    }
                }
                break;
            }
        }
    }
    *t_end = t;
}

void ht_track(const ht_segment *seg, int32_t n, double complex *x, const ht_options *opt, uint8_t *done,
              int32_t *steps, double *t_end)
{
    for (int32_t i = 0; i < n; ++i)
        track_one(seg, x + (size_t)i * HT_N, opt, done + i, steps + i, t_end + i);
}

void ht_newton(const ht_segment *seg, int32_t n, double complex *x, int32_t iterations, double t, int32_t unit_e,
               double complex *J_last)
{
    double complex F[HT_N], Ft[HT_N];
    for (int32_t i = 0; i < n; ++i) {
        double complex *xi = x + (size_t)i * HT_N, *J = J_last + (size_t)i * HT_N * HT_N;
        for (int32_t it = 0; it < iterations; ++it) {
            system_real_t(seg, xi, t, F, J, Ft);
            if (unit_e) {
                F[7] = xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2] + xi[3] * xi[3] - 1.0;
                for (int k = 0; k < 4; ++k) {
                    J[7 * HT_N + k] = 2.0 * xi[k];
                    J[7 * HT_N + 4 + k] = 0.0;
                }
            }
            for (int k = 0; k < HT_N; ++k)
                F[k] = -F[k];
            if (solve8(J, F, 1) && finite8(F))
                for (int k = 0; k < HT_N; ++k)
                    xi[k] += F[k];
        }
    }
}
