#include "newton6.h"

#include <math.h>

/* `_nr_system_float`: the rows of J (angular columns scaled by 1/char_mm), f = (|d|^2 - rho^2)/2,
 * and the largest | |d| - rho | (NaN kept as Python's comparisons keep it). */
static double n6_system(const double geom[N6_GEOM_DOUBLES], const double q[6], const double rho[N6_LEGS],
                        double char_mm, double a[N6_LEGS][N6_LEGS + 1])
{
    const double cr = cos(q[3]), sr = sin(q[3]), cp = cos(q[4]), sp = sin(q[4]), cy = cos(q[5]), sy = sin(q[5]);
    const double R0 = cy * cp, R1 = cy * sp * sr - sy * cr, R2 = cy * sp * cr + sy * sr;
    const double R3 = sy * cp, R4 = sy * sp * sr + cy * cr, R5 = sy * sp * cr - cy * sr;
    const double R6 = -sp, R7 = cp * sr, R8 = cp * cr;
    const double uy0 = -sin(q[5]), uy1 = cos(q[5]);
    const double s = 1.0 / char_mm;
    double err = 0.0;
    for (int k = 0; k < N6_LEGS; k++) {
        const double *b = geom + 3 * k, *p = geom + 18 + 3 * k;
        const double r0 = R0 * p[0] + R1 * p[1] + R2 * p[2];
        const double r1 = R3 * p[0] + R4 * p[1] + R5 * p[2];
        const double r2 = R6 * p[0] + R7 * p[1] + R8 * p[2];
        const double d0 = q[0] + r0 - b[0], d1 = q[1] + r1 - b[1], d2 = q[2] + r2 - b[2];
        const double m0 = r1 * d2 - r2 * d1, m1 = r2 * d0 - r0 * d2, m2 = r0 * d1 - r1 * d0;
        a[k][0] = d0;
        a[k][1] = d1;
        a[k][2] = d2;
        a[k][3] = (m0 * R0 + m1 * R3 + m2 * R6) * s;
        a[k][4] = (m0 * uy0 + m1 * uy1) * s;
        a[k][5] = m2 * s;
        const double dd = d0 * d0 + d1 * d1 + d2 * d2;
        a[k][6] = 0.5 * (dd - rho[k] * rho[k]);
        const double e = fabs(sqrt(dd) - rho[k]);
        err = k == 0 ? e : (err > e ? err : e);
    }
    return err;
}

/* `_solve6_float`: partial pivoting by row swaps, the tail of the pivot row copied before the
 * eliminations; returns smallest/largest |pivot|, 0 where Python divides by zero. */
static double n6_solve(double a[N6_LEGS][N6_LEGS + 1], double x[N6_LEGS])
{
    double pmin = 0.0, pmax = 0.0;
    for (int k = 0; k < N6_LEGS; k++) {
        double piv = fabs(a[k][k]);
        for (int i = k + 1; i < N6_LEGS; i++) {
            const double v = fabs(a[i][k]);
            if (v > piv) {
                for (int j = 0; j <= N6_LEGS; j++) {
                    const double t = a[k][j];
                    a[k][j] = a[i][j];
                    a[i][j] = t;
                }
                piv = v;
            }
        }
        if (k == 0) {
            pmin = pmax = piv;
        } else {
            pmin = pmin < piv ? pmin : piv;
            pmax = pmax > piv ? pmax : piv;
        }
        if (a[k][k] == 0.0) return 0.0;
        const double inv = 1.0 / a[k][k];
        double tail[N6_LEGS + 1];
        for (int j = k + 1; j <= N6_LEGS; j++) tail[j] = a[k][j];
        for (int i = k + 1; i < N6_LEGS; i++) {
            const double m = a[i][k] * inv;
            for (int j = k + 1; j <= N6_LEGS; j++) a[i][j] = a[i][j] - m * tail[j];
        }
    }
    for (int k = N6_LEGS - 1; k >= 0; k--) {
        double s = a[k][N6_LEGS];
        for (int j = k + 1; j < N6_LEGS; j++) s = s - a[k][j] * x[j];
        x[k] = s / a[k][k];
    }
    if (pmax == 0.0) return 0.0;
    return pmin / pmax;
}

int32_t n6_forward_nr(const double geom[N6_GEOM_DOUBLES], const double rho[N6_LEGS], double q[6],
                      int32_t iterations, double tol_mm, double char_mm, double pivot_limit, double *err_mm,
                      int32_t *steps)
{
    double a[N6_LEGS][N6_LEGS + 1], delta[N6_LEGS];
    int32_t n = 0;
    for (;;) {
        const double err = n6_system(geom, q, rho, char_mm, a);
        *err_mm = err;
        *steps = n;
        if (err < tol_mm) return 0;
        if (n >= iterations || !(err == err)) return N6_NOT_CONVERGED;
        const double rc = n6_solve(a, delta);
        if (!(rc > pivot_limit)) return N6_SINGULAR;
        q[0] = q[0] - delta[0];
        q[1] = q[1] - delta[1];
        q[2] = q[2] - delta[2];
        q[3] = q[3] - delta[3] / char_mm;
        q[4] = q[4] - delta[4] / char_mm;
        q[5] = q[5] - delta[5] / char_mm;
        n++;
    }
}

int32_t n6_status_bits(void)
{
    return N6_NOT_CONVERGED | N6_SINGULAR << 8;
}
