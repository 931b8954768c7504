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

/* --- the tracker: several paths side by side ----------------------------------------------------
 * HT_LANES paths advance together, one step attempt each per round, every one with its own t,
 * step, history and iteration count (the reference's rules, per lane: ht_track below); only
 * the system's evaluation and the linear solves run across the lanes, as loops over the lane
 * index that the compiler vectorises. A lane whose path ends takes the next path at once, so
 * no path waits for a slower one (the reference's batch makes every path wait for the
 * slowest). */
#define L HT_LANES

/* Real and imaginary parts apart, the lane index last: every product below is a plain
 * multiply-add over L contiguous doubles. */
typedef struct {
    double xr[HT_N][L], xi[HT_N][L];
    double Fr[HT_N][L], Fi[HT_N][L], Ftr[HT_N][L], Fti[HT_N][L];
    double Jr[HT_N][HT_N][L], Ji[HT_N][HT_N][L];
} lane_block;

/* out[r] = sum_j col[j][r] x[j] over the lanes: the coefficient rows (A e, B e, A^T g terms)
 * times e (or g), col the transposed coefficients (4 columns of `rows`) */
static void lane_products(const double complex *col, int rows, double (*xr)[L], double (*xi)[L], double (*outr)[L],
                          double (*outi)[L])
{
    for (int r = 0; r < rows; ++r) {
        double cr[4], ci[4];
        for (int j = 0; j < 4; ++j) {
            cr[j] = creal(col[j * rows + r]);
            ci[j] = cimag(col[j * rows + r]);
        }
        for (int l = 0; l < L; ++l) {
            outr[r][l] = cr[0] * xr[0][l] - ci[0] * xi[0][l] + cr[1] * xr[1][l] - ci[1] * xi[1][l]
                         + cr[2] * xr[2][l] - ci[2] * xi[2][l] + cr[3] * xr[3][l] - ci[3] * xi[3][l];
            outi[r][l] = cr[0] * xi[0][l] + ci[0] * xr[0][l] + cr[1] * xi[1][l] + ci[1] * xr[1][l]
                         + cr[2] * xi[2][l] + ci[2] * xr[2][l] + cr[3] * xi[3][l] + ci[3] * xr[3][l];
        }
    }
}

/* t times a complex (xr, xi): real_t (a constant at each call, so the compiler drops the other
 * form) for the straight segment, whose t is real */
#define T_RE(xr, xi) (real_t ? t_r * (xr) : t_r * (xr) - t_i * (xi))
#define T_IM(xr, xi) (real_t ? t_r * (xi) : t_r * (xi) + t_i * (xr))

static void system_lanes(const ht_segment *seg, const double tr[L], const double ti[L], const int real_t,
                         lane_block *b)
{
    enum { R = 4 * HT_LEGS };
    double per[HT_ROWS_E][L], pei[HT_ROWS_E][L], pgr[HT_ROWS_G][L], pgi[HT_ROWS_G][L];
    lane_products(seg->on_e[0], HT_ROWS_E, b->xr, b->xi, per, pei);
    lane_products(seg->on_g[0], HT_ROWS_G, b->xr + 4, b->xi + 4, pgr, pgi);
    for (int l = 0; l < L; ++l) {
        double ggr = 0.0, ggi = 0.0, eg_r = 0.0, eg_i = 0.0;
        for (int i = 0; i < 4; ++i) {
            const double er = b->xr[i][l], ei = b->xi[i][l], gr = b->xr[4 + i][l], gi = b->xi[4 + i][l];
            ggr += gr * gr - gi * gi;
            ggi += 2.0 * gr * gi;
            eg_r += er * gr - ei * gi;
            eg_i += er * gi + ei * gr;
        }
        for (int k = 0; k < HT_LEGS; ++k) {
            b->Fr[k][l] = 4.0 * ggr;
            b->Fi[k][l] = 4.0 * ggi;
            b->Ftr[k][l] = b->Fti[k][l] = 0.0;
        }
        b->Fr[6][l] = eg_r;
        b->Fi[6][l] = eg_i;
        b->Fr[7][l] = -1.0;
        b->Fi[7][l] = 0.0;
        b->Ftr[6][l] = b->Fti[6][l] = b->Ftr[7][l] = b->Fti[7][l] = 0.0;
    }
    for (int r = 0; r < R; ++r) {
        const int k = r / 4, i = r % 4;
        for (int l = 0; l < L; ++l) {
            const double er = b->xr[i][l], ei = b->xi[i][l], gr = b->xr[4 + i][l], gi = b->xi[4 + i][l];
            const double t_r = tr[l], t_i = ti[l];
            const double dAr = per[R + r][l], dAi = pei[R + r][l], B2r = per[4 * R + r][l], B2i = pei[4 * R + r][l];
            const double aer = per[r][l] + T_RE(dAr, dAi), aei = pei[r][l] + T_IM(dAr, dAi);
            const double qr = per[3 * R + r][l] + T_RE(B2r, B2i), qi = pei[3 * R + r][l] + T_IM(B2r, B2i);
            const double ber = per[2 * R + r][l] + T_RE(qr, qi), bei = pei[2 * R + r][l] + T_IM(qr, qi);
            const double Pr = pgr[r][l] + T_RE(pgr[R + r][l], pgi[R + r][l]);
            const double Pi = pgi[r][l] + T_IM(pgr[R + r][l], pgi[R + r][l]);
            const double wr = per[3 * R + r][l] + 2.0 * T_RE(B2r, B2i);
            const double wi = pei[3 * R + r][l] + 2.0 * T_IM(B2r, B2i);
            b->Fr[k][l] += 4.0 * (gr * aer - gi * aei) + er * ber - ei * bei;
            b->Fi[k][l] += 4.0 * (gr * aei + gi * aer) + er * bei + ei * ber;
            b->Jr[k][i][l] = 4.0 * Pr + 2.0 * ber;
            b->Ji[k][i][l] = 4.0 * Pi + 2.0 * bei;
            b->Jr[k][4 + i][l] = 8.0 * gr + 4.0 * aer;
            b->Ji[k][4 + i][l] = 8.0 * gi + 4.0 * aei;
            b->Ftr[k][l] += 4.0 * (gr * dAr - gi * dAi) + er * wr - ei * wi;
            b->Fti[k][l] += 4.0 * (gr * dAi + gi * dAr) + er * wi + ei * wr;
        }
    }
    for (int i = 0; i < HT_N; ++i) {
        const double cr = creal(seg->chart[i]), ci = cimag(seg->chart[i]);
        for (int l = 0; l < L; ++l) {
            b->Fr[7][l] += b->xr[i][l] * cr - b->xi[i][l] * ci;
            b->Fi[7][l] += b->xr[i][l] * ci + b->xi[i][l] * cr;
            b->Jr[6][i][l] = b->xr[(i + 4) % HT_N][l];
            b->Ji[6][i][l] = b->xi[(i + 4) % HT_N][l];
            b->Jr[7][i][l] = cr;
            b->Ji[7][i][l] = ci;
        }
    }
}

/* Solves the block's J (kept) against two right-hand sides (rr, ri)[8][2][L], overwritten by
 * the solutions, across the lanes: Gaussian elimination with partial pivoting, each lane on its
 * own column maximum of |re| + |im| (the first one on ties: LAPACK's izamax, as zgesv pivots);
 * ok[l] = 0 where lane l met an exactly zero pivot (numpy's LinAlgError in the reference). */
static void solve_lanes(const lane_block *b, double rr[HT_N][2][L], double ri[HT_N][2][L], int ok[L])
{
    enum { W = HT_N + 2 };
    double ar[HT_N][W][L], ai[HT_N][W][L], invr[HT_N][L], invi[HT_N][L];
    for (int r = 0; r < HT_N; ++r) {
        for (int j = 0; j < HT_N; ++j)
            for (int l = 0; l < L; ++l) {
                ar[r][j][l] = b->Jr[r][j][l];
                ai[r][j][l] = b->Ji[r][j][l];
            }
        for (int j = 0; j < 2; ++j)
            for (int l = 0; l < L; ++l) {
                ar[r][HT_N + j][l] = rr[r][j][l];
                ai[r][HT_N + j][l] = ri[r][j][l];
            }
    }
    for (int l = 0; l < L; ++l)
        ok[l] = 1;
    for (int c = 0; c < HT_N; ++c) {
        int p[L];
        double best[L];
        for (int l = 0; l < L; ++l) {
            best[l] = fabs(ar[c][c][l]) + fabs(ai[c][c][l]);
            p[l] = c;
        }
        for (int r = c + 1; r < HT_N; ++r)
            for (int l = 0; l < L; ++l) {
                const double v = fabs(ar[r][c][l]) + fabs(ai[r][c][l]);
                p[l] = v > best[l] ? r : p[l];
                best[l] = v > best[l] ? v : best[l];
            }
        for (int l = 0; l < L; ++l)
            if (best[l] == 0.0)
                ok[l] = 0;
        for (int l = 0; l < L; ++l)
            if (p[l] != c)
                for (int j = c; j < W; ++j) {
                    const double cr = ar[c][j][l], ci = ai[c][j][l];
                    ar[c][j][l] = ar[p[l]][j][l];
                    ai[c][j][l] = ai[p[l]][j][l];
                    ar[p[l]][j][l] = cr;
                    ai[p[l]][j][l] = ci;
                }
        for (int l = 0; l < L; ++l) {
            const double d = ok[l] ? 1.0 / (ar[c][c][l] * ar[c][c][l] + ai[c][c][l] * ai[c][c][l]) : 0.0;
            invr[c][l] = ar[c][c][l] * d;
            invi[c][l] = -ai[c][c][l] * d;
        }
        for (int r = c + 1; r < HT_N; ++r) {
            double mr[L], mi[L];
            for (int l = 0; l < L; ++l) {
                mr[l] = ar[r][c][l] * invr[c][l] - ai[r][c][l] * invi[c][l];
                mi[l] = ar[r][c][l] * invi[c][l] + ai[r][c][l] * invr[c][l];
            }
            for (int j = c + 1; j < W; ++j)
                for (int l = 0; l < L; ++l) {
                    const double cr = ar[c][j][l], ci = ai[c][j][l];
                    ar[r][j][l] -= mr[l] * cr - mi[l] * ci;
                    ai[r][j][l] -= mr[l] * ci + mi[l] * cr;
                }
        }
    }
    for (int c = HT_N - 1; c >= 0; --c)
        for (int j = HT_N; j < W; ++j) {
            double sr[L], si[L];
            for (int l = 0; l < L; ++l) {
                sr[l] = ar[c][j][l];
                si[l] = ai[c][j][l];
            }
            for (int k = c + 1; k < HT_N; ++k)
                for (int l = 0; l < L; ++l) {
                    sr[l] -= ar[c][k][l] * ar[k][j][l] - ai[c][k][l] * ai[k][j][l];
                    si[l] -= ar[c][k][l] * ai[k][j][l] + ai[c][k][l] * ar[k][j][l];
                }
            for (int l = 0; l < L; ++l) {
                ar[c][j][l] = rr[c][j - HT_N][l] = sr[l] * invr[c][l] - si[l] * invi[c][l];
                ai[c][j][l] = ri[c][j - HT_N][l] = sr[l] * invi[c][l] + si[l] * invr[c][l];
            }
        }
}

/* --- one point at a time, through the lane forms (lane 0; the other lanes repeat it) ------ */

static void load_point(lane_block *b, const double complex *x, int l)
{
    for (int k = 0; k < HT_N; ++k) {
        b->xr[k][l] = creal(x[k]);
        b->xi[k][l] = cimag(x[k]);
    }
}

void ht_system(const ht_segment *seg, const double complex *x, double t_re, double t_im, double complex *F,
               double complex *J, double complex *Ft)
{
    lane_block b;
    double tr[L], ti[L];
    for (int l = 0; l < L; ++l) {
        load_point(&b, x, l);
        tr[l] = t_re;
        ti[l] = t_im;
    }
    if (t_im == 0.0)
        system_lanes(seg, tr, ti, 1, &b);
    else
        system_lanes(seg, tr, ti, 0, &b);
    for (int k = 0; k < HT_N; ++k) {
        F[k] = b.Fr[k][0] + I * b.Fi[k][0];
        Ft[k] = b.Ftr[k][0] + I * b.Fti[k][0];
        for (int j = 0; j < HT_N; ++j)
            J[k * HT_N + j] = b.Jr[k][j][0] + I * b.Ji[k][j][0];
    }
}

/* `iterations` Newton steps at a real t on m <= L points x (m x 8, in place), side by side: a
 * step that fails or is not finite leaves its point. unit_e replaces the chart's row by
 * e.e - 1. J_last (m x 8 x 8, or NULL) gets each point's last Jacobian, last_step (m, or NULL)
 * the size of its last step (infinity where it failed). */
static void newton_lanes(const ht_segment *seg, int m, double complex *x, int32_t iterations, double t, int unit_e,
                         double complex *J_last, double *last_step)
{
    lane_block b;
    double tr[L], ti[L], rr[HT_N][2][L], ri[HT_N][2][L];
    int ok[L];
    for (int l = 0; l < L; ++l) {
        load_point(&b, x + (size_t)(l < m ? l : 0) * HT_N, l);
        tr[l] = t;
        ti[l] = 0.0;
    }
    for (int l = 0; l < m && last_step; ++l)
        last_step[l] = INFINITY;
    for (int32_t it = 0; it < iterations; ++it) {
        system_lanes(seg, tr, ti, 1, &b);
        for (int l = 0; l < L; ++l) {
            if (unit_e) {
                double er = 0.0, ei = 0.0;
                for (int k = 0; k < 4; ++k) {
                    er += b.xr[k][l] * b.xr[k][l] - b.xi[k][l] * b.xi[k][l];
                    ei += 2.0 * b.xr[k][l] * b.xi[k][l];
                    b.Jr[7][k][l] = 2.0 * b.xr[k][l];
                    b.Ji[7][k][l] = 2.0 * b.xi[k][l];
                    b.Jr[7][4 + k][l] = b.Ji[7][4 + k][l] = 0.0;
                }
                b.Fr[7][l] = er - 1.0;
                b.Fi[7][l] = ei;
            }
            for (int k = 0; k < HT_N; ++k) {
                rr[k][0][l] = -b.Fr[k][l];
                ri[k][0][l] = -b.Fi[k][l];
                rr[k][1][l] = ri[k][1][l] = 0.0;
            }
        }
        solve_lanes(&b, rr, ri, ok);
        for (int l = 0; l < m; ++l) {
            double complex d[HT_N];
            for (int k = 0; k < HT_N; ++k)
                d[k] = rr[k][0][l] + I * ri[k][0][l];
            int good = ok[l] && finite8(d);
            if (good)
                for (int k = 0; k < HT_N; ++k) {
                    b.xr[k][l] += creal(d[k]);
                    b.xi[k][l] += cimag(d[k]);
                }
            if (last_step)
                last_step[l] = good ? norm8(d) : INFINITY;
        }
    }
    for (int l = 0; l < m; ++l) {
        for (int k = 0; k < HT_N; ++k) {
            x[(size_t)l * HT_N + k] = b.xr[k][l] + I * b.xi[k][l];
            for (int j = 0; j < HT_N && J_last; ++j)
                J_last[((size_t)l * HT_N + k) * HT_N + j] = b.Jr[k][j][l] + I * b.Ji[k][j][l];
        }
    }
}

/* the end game: Newton at t = 1 from x; converged when the last update is below 1e-10 of |x| */
static int newton_at_end(const ht_segment *seg, double complex *x)
{
    double nd;
    newton_lanes(seg, 1, x, HT_END_NEWTON, 1.0, 0, NULL, &nd);
    double nx = norm8(x);
    return nd <= 1e-10 * (nx > 1.0 ? nx : 1.0);
}

/* The tangents dx/ds = -J^-1 dF/dt dt/ds at t = 0 of the paths first .. first + count - 1
 * (count <= L), computed side by side as the lanes ask for them; ok[k] = 0 where the solve
 * failed or is not finite. */
typedef struct {
    int32_t first, count;
    double complex v[L][HT_N];
    int ok[L];
} start_tangents;

static void compute_start_tangents(const ht_segment *seg, const double complex *x, int32_t n, int32_t first,
                                   double complex dtds, start_tangents *st)
{
    lane_block b;
    double tr[L] = {0}, ti[L] = {0}, rr[HT_N][2][L], ri[HT_N][2][L];
    int ok[L];
    st->first = first;
    st->count = n - first < L ? n - first : L;
    for (int l = 0; l < L; ++l)
        load_point(&b, x + (size_t)(first + (l < st->count ? l : 0)) * HT_N, l);
    system_lanes(seg, tr, ti, 1, &b);
    for (int k = 0; k < HT_N; ++k)
        for (int l = 0; l < L; ++l) {
            rr[k][0][l] = -(b.Ftr[k][l] * creal(dtds) - b.Fti[k][l] * cimag(dtds));
            ri[k][0][l] = -(b.Ftr[k][l] * cimag(dtds) + b.Fti[k][l] * creal(dtds));
            rr[k][1][l] = ri[k][1][l] = 0.0;
        }
    solve_lanes(&b, rr, ri, ok);
    for (int l = 0; l < st->count; ++l) {
        for (int k = 0; k < HT_N; ++k)
            st->v[l][k] = rr[k][0][l] + I * ri[k][0][l];
        st->ok[l] = ok[l] && finite8(st->v[l]);
    }
}

typedef struct {
    int32_t path, iterations, steps;
    double t, to, h;
    double complex x[HT_N], v[HT_N], xo[HT_N], vo[HT_N];
} lane_state;

/* Starts path i in lane s: its tangent at t = 0 (a path whose tangent fails ends there, not
 * done, as in the reference). Returns 0 when the path ended at once. */
static int lane_start(const ht_segment *seg, const ht_options *opt, double complex *x, int32_t n, int32_t i,
                      start_tangents *st, lane_state *s, uint8_t *done, int32_t *steps, double *t_end)
{
    if (i < st->first || i >= st->first + st->count)
        compute_start_tangents(seg, x, n, i, 1.0 + I * opt->detour, st);
    memcpy(s->x, x + (size_t)i * HT_N, sizeof s->x);
    memcpy(s->v, st->v[i - st->first], sizeof s->v);
    done[i] = 0;
    steps[i] = 0;
    t_end[i] = 0.0;
    if (!st->ok[i - st->first] || opt->max_iterations <= 0)
        return 0;
    memcpy(s->xo, s->x, sizeof s->xo);
    memcpy(s->vo, s->v, sizeof s->vo);
    s->path = i;
    s->iterations = s->steps = 0;
    s->t = s->to = 0.0;
    s->h = opt->max_step / 2;
    return 1;
}

void ht_track(const ht_segment *seg, int32_t n, double complex *x, const ht_options *opt, uint8_t *done,
              int32_t *steps, double *t_end)
{
    static const lane_state idle = {.path = -1};
    lane_state lane[L];
    lane_block blk;
    double rr[HT_N][2][L], ri[HT_N][2][L], tr[L], ti[L];
    double complex dtds[L];
    double ha[L], t1[L];
    int ok[L];
    const double d = opt->detour;
    int32_t next = 0;
    start_tangents tangents = {.first = 0, .count = 0};
    for (int l = 0; l < L; ++l) {
        lane[l] = idle;
        while (next < n && !lane_start(seg, opt, x, n, next, &tangents, &lane[l], done, steps, t_end))
            ++next;
        if (next < n)
            ++next;
    }
    for (;;) {
        int active = 0;
        for (int l = 0; l < L; ++l) {
            lane_state *s = &lane[l];
            if (s->path < 0) {
                /* an idle lane computes on a harmless point; its results are not read */
                for (int k = 0; k < HT_N; ++k) {
                    blk.xr[k][l] = 1.0;
                    blk.xi[k][l] = 0.0;
                }
                tr[l] = ti[l] = 0.0;
                dtds[l] = 1.0;
                continue;
            }
            ++active;
            ha[l] = s->h < 1.0 - s->t ? s->h : 1.0 - s->t;
            t1[l] = s->t + ha[l];
            double dt = s->t - s->to;
            if (dt <= 0) {
                for (int k = 0; k < HT_N; ++k) {
                    const double complex xp = s->x[k] + ha[l] * s->v[k];
                    blk.xr[k][l] = creal(xp);
                    blk.xi[k][l] = cimag(xp);
                }
            } else {
                /* cubic Hermite through the last two points and their tangents */
                double u = 1.0 + ha[l] / dt, u2 = u * u, u3 = u2 * u;
                double h00 = 2 * u3 - 3 * u2 + 1, h10 = (u3 - 2 * u2 + u) * dt, h01 = -2 * u3 + 3 * u2,
                       h11 = (u3 - u2) * dt;
                for (int k = 0; k < HT_N; ++k) {
                    const double complex xp = h00 * s->xo[k] + h10 * s->vo[k] + h01 * s->x[k] + h11 * s->v[k];
                    blk.xr[k][l] = creal(xp);
                    blk.xi[k][l] = cimag(xp);
                }
            }
            tr[l] = t1[l];
            ti[l] = d * t1[l] * (1 - t1[l]);
            dtds[l] = 1.0 + I * d * (1 - 2 * t1[l]);
        }
        if (!active)
            break;
        if (d == 0.0)
            system_lanes(seg, tr, ti, 1, &blk);
        else
            system_lanes(seg, tr, ti, 0, &blk);
        for (int k = 0; k < HT_N; ++k)
            for (int l = 0; l < L; ++l) {
                const double dr = creal(dtds[l]), di = cimag(dtds[l]);
                rr[k][0][l] = -blk.Fr[k][l];
                ri[k][0][l] = -blk.Fi[k][l];
                rr[k][1][l] = -(blk.Ftr[k][l] * dr - blk.Fti[k][l] * di);
                ri[k][1][l] = -(blk.Ftr[k][l] * di + blk.Fti[k][l] * dr);
            }
        solve_lanes(&blk, rr, ri, ok);
        for (int l = 0; l < L; ++l) {
            lane_state *s = &lane[l];
            if (s->path < 0)
                continue;
            double complex dx[HT_N], vn[HT_N];
            for (int k = 0; k < HT_N; ++k) {
                dx[k] = ok[l] ? rr[k][0][l] + I * ri[k][0][l] : NAN;
                vn[k] = ok[l] ? rr[k][1][l] + I * ri[k][1][l] : NAN;
            }
            double nx = norm8(s->x);
            double err = norm8(dx) / (nx > 1.0 ? nx : 1.0);
            int good = isfinite(err) && err <= opt->tol && finite8(vn);
            double ratio = 0.25;
            if (!isnan(err)) {
                ratio = 0.8 * sqrt(sqrt(opt->tol / (err > 1e-300 ? err : 1e-300)));
                ratio = isnan(ratio) ? 0.25 : ratio < 0.25 ? 0.25 : ratio > 2.0 ? 2.0 : ratio;
            }
            int finished = 0, reached = 0;
            if (good) {
                memcpy(s->xo, s->x, sizeof s->xo);
                memcpy(s->vo, s->v, sizeof s->vo);
                s->to = s->t;
                for (int k = 0; k < HT_N; ++k) {
                    s->x[k] = blk.xr[k][l] + I * blk.xi[k][l] + dx[k];
                    s->v[k] = vn[k];
                }
                s->t = t1[l];
                ++s->steps;
                double grown = ha[l] * (ratio > 1.0 ? ratio : 1.0);
                s->h = grown < opt->max_step ? grown : opt->max_step;
                finished = reached = s->t >= 1.0;
            } else {
                s->h = ha[l] * (ratio < 0.5 ? ratio : 0.5);
                if (s->h < HT_MIN_STEP) {
                    finished = 1;
                    if (s->t >= 1.0 - HT_END_ZONE) {
                        double complex xn[HT_N];
                        memcpy(xn, s->x, sizeof xn);
                        if (newton_at_end(seg, xn)) {
                            memcpy(s->x, xn, sizeof xn);
                            reached = 1;
                        }
                    }
                }
            }
            if (++s->iterations >= opt->max_iterations)
                finished = 1;
            if (!finished)
                continue;
            memcpy(x + (size_t)s->path * HT_N, s->x, sizeof s->x);
            done[s->path] = (uint8_t)reached;
            steps[s->path] = s->steps;
            t_end[s->path] = s->t;
            *s = idle;
            while (next < n && !lane_start(seg, opt, x, n, next, &tangents, s, done, steps, t_end))
                ++next;
            if (next < n)
                ++next;
        }
    }
}

void ht_newton(const ht_segment *seg, int32_t n, double complex *x, int32_t iterations, double t, int32_t unit_e,
               double complex *J_last)
{
    for (int32_t i = 0; i < n; i += L) {
        const int m = n - i < L ? (int)(n - i) : L;
        newton_lanes(seg, m, x + (size_t)i * HT_N, iterations, t, unit_e, J_last + (size_t)i * HT_N * HT_N, NULL);
    }
}
