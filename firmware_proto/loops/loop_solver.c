/* Loop-closure solver: see loop_solver.h. */
#include "loop_solver.h"

#include <math.h>
#include <string.h>

#define LS_ROWS (12 * LS_MAX_CONSTRAINTS)
#define LS_PIVOT_FLOOR 1e-12

static void identity(double *m)
{
    memset(m, 0, 12 * sizeof(double));
    m[0] = m[5] = m[10] = 1.0;
}

/* out = a * b for affine 3x4 matrices (out may not alias a or b) */
static void affine_mul(const double *a, const double *b, double *out)
{
    for (int r = 0; r < 3; ++r) {
        const double *ar = a + 4 * r;
        for (int c = 0; c < 4; ++c) {
            out[4 * r + c] = ar[0] * b[c] + ar[1] * b[4 + c] + ar[2] * b[8 + c];
        }
        out[4 * r + 3] += ar[3];
    }
}

/* out = a * b where b has a zero bottom row (a derivative): no translation of a carried */
static void linear_mul(const double *a, const double *b, double *out)
{
    for (int r = 0; r < 3; ++r) {
        const double *ar = a + 4 * r;
        for (int c = 0; c < 4; ++c) {
            out[4 * r + c] = ar[0] * b[c] + ar[1] * b[4 + c] + ar[2] * b[8 + c];
        }
    }
}

static void elementary(uint8_t slot, double value, double *m)
{
    int axis = slot / 2;
    identity(m);
    if (slot % 2 == 0) {
        m[4 * axis + 3] = value;
    } else {
        int i = (axis + 1) % 3, j = (axis + 2) % 3;
        double c = cos(value), s = sin(value);
        m[4 * i + i] = c;
        m[4 * i + j] = -s;
        m[4 * j + i] = s;
        m[4 * j + j] = c;
    }
}

/* out = Q_slot * s: the generator of eq. (6) applied to an affine matrix (bottom row of out 0) */
static void generator_mul(uint8_t slot, const double *s, double *out)
{
    int axis = slot / 2;
    memset(out, 0, 12 * sizeof(double));
    if (slot % 2 == 0) {
        out[4 * axis + 3] = 1.0;
        return;
    }
    int i = (axis + 1) % 3, j = (axis + 2) % 3;
    for (int c = 0; c < 4; ++c) {
        out[4 * i + c] = -s[4 * j + c];
        out[4 * j + c] = s[4 * i + c];
    }
}

static void factor_matrix(const ls_factor *f, const double *q, double *m)
{
    if (f->variable) {
        elementary(f->slot, f->sign * q[f->var], m);
    } else {
        memcpy(m, f->m, 12 * sizeof(double));
    }
}

void ls_chain_product(const ls_system *s, uint8_t constraint, const double *q, double *out)
{
    double m[12], tmp[12];
    identity(out);
    for (uint16_t i = s->first[constraint]; i < s->first[constraint + 1]; ++i) {
        factor_matrix(&s->factors[i], q, m);
        affine_mul(out, m, tmp);
        memcpy(out, tmp, sizeof(tmp));
    }
}

/* B (rows x n_unknown, row-major with stride LS_MAX_UNKNOWNS) and C of eq. (11) */
static int closure_system(const ls_system *s, const double *q, const int16_t *column, int n_unknown,
                          double length_scale, double b[][LS_MAX_UNKNOWNS], double *c)
{
    static double mats[LS_MAX_FACTORS][12];
    static double suffix[LS_MAX_FACTORS + 1][12];
    const double w_t = 1.0 / length_scale;
    int rows = 0;
    for (uint8_t k = 0; k < s->n_constraints; ++k) {
        uint16_t lo = s->first[k], hi = s->first[k + 1];
        for (uint16_t i = lo; i < hi; ++i) {
            factor_matrix(&s->factors[i], q, mats[i]);
        }
        identity(suffix[hi]);
        for (int i = (int)hi - 1; i >= (int)lo; --i) {
            affine_mul(mats[i], suffix[i + 1], suffix[i]);
        }
        for (int e = 0; e < 12; ++e) {
            double w = (e % 4 == 3) ? w_t : 1.0;
            c[rows + e] = (s->target[k][e] - suffix[lo][e]) * w;
            for (int j = 0; j < n_unknown; ++j) {
                b[rows + e][j] = 0.0;
            }
        }
        double prefix[12], tmp[12], qs[12], d[12];
        identity(prefix);
        for (uint16_t i = lo; i < hi; ++i) {
            const ls_factor *f = &s->factors[i];
            if (f->variable && column[f->var] >= 0) {
                generator_mul(f->slot, suffix[i], qs);
                linear_mul(prefix, qs, d);
                int j = column[f->var];
                for (int e = 0; e < 12; ++e) {
                    double w = (e % 4 == 3) ? w_t : 1.0;
                    b[rows + e][j] += f->sign * d[e] * w;
                }
            }
            affine_mul(prefix, mats[i], tmp);
            memcpy(prefix, tmp, sizeof(tmp));
        }
        rows += 12;
    }
    return rows;
}

void ls_solve(const ls_system *s, double *q, const uint8_t *unknown, double length_scale, double tol,
              int32_t max_iterations, double rank_tol, ls_result *out)
{
    static double b[LS_ROWS][LS_MAX_UNKNOWNS];
    double c[LS_ROWS], n[LS_MAX_UNKNOWNS][LS_MAX_UNKNOWNS], g[LS_MAX_UNKNOWNS], dr[LS_MAX_UNKNOWNS];
    int16_t column[LS_MAX_VARS];
    int n_unknown = 0;
    out->residual = NAN;
    out->iterations = 0;
    out->rank = 0;
    out->status = 0;
    out->pivot_ratio = 0.0;
    if (s->n_vars > LS_MAX_VARS || s->n_constraints > LS_MAX_CONSTRAINTS || s->n_factors > LS_MAX_FACTORS) {
        out->status = LS_STATUS_BAD_SYSTEM;
        return;
    }
    for (int i = 0; i < s->n_vars; ++i) {
        column[i] = unknown[i] ? (int16_t)n_unknown++ : -1;
        if (!isfinite(q[i])) {
            out->status = LS_STATUS_NOT_FINITE;
            return;
        }
    }
    if (n_unknown > LS_MAX_UNKNOWNS) {
        out->status = LS_STATUS_BAD_SYSTEM;
        return;
    }
    double residual = 0.0;
    int rank = n_unknown;
    int32_t it;
    for (it = 0; it <= max_iterations; ++it) {
        int rows = closure_system(s, q, column, n_unknown, length_scale, b, c);
        residual = 0.0;
        for (int r = 0; r < rows; ++r) {
            double a = fabs(c[r]);
            if (!(a <= residual)) {
                residual = a;  /* NaN propagates */
            }
        }
        residual *= length_scale;
        if (!isfinite(residual)) {
            out->residual = residual;
            out->iterations = it;
            out->rank = rank;
            out->status = LS_STATUS_NOT_FINITE;
            return;
        }
        /* eq. (12): (B^T B) dr = B^T C by Cholesky */
        double max_diag = 0.0;
        for (int i = 0; i < n_unknown; ++i) {
            g[i] = 0.0;
            for (int j = 0; j <= i; ++j) {
                double sum = 0.0;
                for (int r = 0; r < rows; ++r) {
                    sum += b[r][i] * b[r][j];
                }
                n[i][j] = sum;
            }
            for (int r = 0; r < rows; ++r) {
                g[i] += b[r][i] * c[r];
            }
            if (n[i][i] > max_diag) {
                max_diag = n[i][i];
            }
        }
        rank = 0;
        int singular = 0;
        double min_pivot = INFINITY;
        /* the normal equations square B's condition number: below a pivot ratio of 1e-12
         * (B's condition about 1e6) rounding decides, so that is the least floor */
        const double ratio = rank_tol * rank_tol > LS_PIVOT_FLOOR ? rank_tol * rank_tol : LS_PIVOT_FLOOR;
        const double floor = ratio * (max_diag > 1e-300 ? max_diag : 1e-300);
        for (int i = 0; i < n_unknown && !singular; ++i) {
            for (int j = 0; j <= i; ++j) {
                double sum = n[i][j];
                for (int k = 0; k < j; ++k) {
                    sum -= n[i][k] * n[j][k];
                }
                if (i == j) {
                    if (sum <= floor) {
                        singular = 1;
                        break;
                    }
                    if (sum < min_pivot) {
                        min_pivot = sum;
                    }
                    n[i][i] = sqrt(sum);
                    ++rank;
                } else {
                    n[i][j] = sum / n[j][j];
                }
            }
        }
        out->pivot_ratio = singular || n_unknown == 0 || !(max_diag > 0.0) ? 0.0 : min_pivot / max_diag;
        if (singular || residual <= tol || it == max_iterations || n_unknown == 0) {
            if (singular) {
                out->status |= LS_STATUS_SINGULAR;
            }
            break;
        }
        for (int i = 0; i < n_unknown; ++i) {
            double sum = g[i];
            for (int k = 0; k < i; ++k) {
                sum -= n[i][k] * dr[k];
            }
            dr[i] = sum / n[i][i];
        }
        for (int i = n_unknown - 1; i >= 0; --i) {
            double sum = dr[i];
            for (int k = i + 1; k < n_unknown; ++k) {
                sum -= n[k][i] * dr[k];
            }
            dr[i] = sum / n[i][i];
        }
        for (int i = 0; i < s->n_vars; ++i) {
            if (column[i] >= 0) {
                q[i] += dr[column[i]];
            }
        }
    }
    out->residual = residual;
    out->iterations = it > max_iterations ? max_iterations : it;
    out->rank = rank;
    out->status |= residual <= tol ? LS_STATUS_CONVERGED : LS_STATUS_MAX_ITER;
}
