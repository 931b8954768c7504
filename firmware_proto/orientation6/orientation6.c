/* See orientation6.h. Each step is the Python form's, in its order of operations: a comment
 * names the Python line where C could read differently. */
#include <math.h>

#include "orientation6.h"

#define RANK_LIMIT 1e-10
#define SECULAR_STEPS 12
#define PI 3.141592653589793
#define TWO_PI 6.283185307179586

typedef struct {
    double r[3], a[3], b[3], P[6], PA[3], PB[3], Ph[3], h[3];
    int bad;
} leg_terms;

/* Python's float % for a positive divisor */
static double py_mod(double x, double w)
{
    double m = fmod(x, w);
    if (m != 0.0) {
        if ((w < 0) != (m < 0))
            m += w;
    } else {
        m = copysign(0.0, w);
    }
    return m;
}

static double wrap(double a) { return py_mod(a + PI, TWO_PI) - PI; }

static void leg_terms_of(const double *geom, const double *cols, const double *Q, int k, leg_terms *t)
{
    const double *b = geom + 3 * k, *p = geom + 18 + 3 * k, *f = geom + 36 + 9 * k;
    double u1 = cols[2 * k], u2 = cols[2 * k + 1];
    double c2 = cos(u2);
    double l0 = cos(u1) * c2, l1 = sin(u1) * c2, l2 = -sin(u2);
    double r0 = f[0] * l0 + f[1] * l1 + f[2] * l2;
    double r1 = f[3] * l0 + f[4] * l1 + f[5] * l2;
    double r2 = f[6] * l0 + f[7] * l1 + f[8] * l2;
    double *P = t->P;
    P[0] = 1 - r0 * r0, P[1] = -r0 * r1, P[2] = -r0 * r2, P[3] = 1 - r1 * r1, P[4] = -r1 * r2, P[5] = 1 - r2 * r2;
    double a0 = Q[0] * p[0] + Q[1] * p[1] + Q[2] * p[2];
    double a1 = Q[3] * p[0] + Q[4] * p[1] + Q[5] * p[2];
    double a2 = Q[6] * p[0] + Q[7] * p[1] + Q[8] * p[2];
    double h0 = b[0], h1 = b[1], h2 = b[2] - a2;
    t->r[0] = r0, t->r[1] = r1, t->r[2] = r2;
    t->a[0] = a0, t->a[1] = a1, t->a[2] = a2;
    t->b[0] = b[0], t->b[1] = b[1], t->b[2] = b[2];
    t->h[0] = h0, t->h[1] = h1, t->h[2] = h2;
    t->PA[0] = P[0] * a0 + P[1] * a1, t->PA[1] = P[1] * a0 + P[3] * a1, t->PA[2] = P[2] * a0 + P[4] * a1;
    t->PB[0] = P[0] * -a1 + P[1] * a0, t->PB[1] = P[1] * -a1 + P[3] * a0, t->PB[2] = P[2] * -a1 + P[4] * a0;
    t->Ph[0] = P[0] * h0 + P[1] * h1 + P[2] * h2;
    t->Ph[1] = P[1] * h0 + P[3] * h1 + P[4] * h2;
    t->Ph[2] = P[2] * h0 + P[4] * h1 + P[5] * h2;
    t->bad = u1 != u1 || u2 != u2;
}

static int reachable(const leg_terms *T, const double *lim, double t0, double t1, double t2, double c, double s)
{
    for (int k = 0; k < O6_LEGS; k++) {
        const double *a = T[k].a, *b = T[k].b;
        double d0 = t0 + c * a[0] - s * a[1] - b[0];
        double d1 = t1 + s * a[0] + c * a[1] - b[1];
        double d2 = t2 + a[2] - b[2];
        double dd = d0 * d0 + d1 * d1 + d2 * d2;
        double lo = lim[2 * k], hi = lim[2 * k + 1];
        if (!(lo * lo <= dd && dd <= hi * hi))
            return 0;
    }
    return 1;
}

/* `_second_minimum_float` */
static int second_minimum(double ga, double gb, double delta, double *w1, double *w2)
{
    double pa = pow(fabs(ga), 2.0 / 3.0), pb = pow(fabs(gb), 2.0 / 3.0);
    if (!(pa + pb < pow(delta > 0.0 ? delta : 0.0, 2.0 / 3.0)))
        return 0;
    double ab = pa + pb;
    double nu_m = delta * pa / (ab > 1e-300 ? ab : 1e-300);
    double aga = fabs(ga);
    double nu0 = aga < nu_m ? aga : nu_m, nu = nu0;
    for (int i = 0; i < SECULAR_STEPS; i++) {
        double a = nu > 1e-300 ? nu : 1e-300, b = delta - nu > 1e-300 ? delta - nu : 1e-300;
        double t1 = ga / a, t2 = gb / b;
        double qn = t1 * t1 + t2 * t2;
        double dq = 2 * (t1 * t1 / a - t2 * t2 / b);
        double nxt = nu + 2 * qn * (sqrt(qn) - 1) / (dq > 1e-300 ? dq : 1e-300);
        nxt = nxt < nu_m ? nxt : nu_m;
        nxt = nxt > nu0 ? nxt : nu0;
        if (nxt == nu)
            break;
        nu = nxt;
    }
    double dn = delta - nu;
    double v2 = gb / (dn > 1e-300 ? dn : 1e-300);
    v2 = v2 < 1.0 ? v2 : 1.0;
    v2 = v2 > -1.0 ? v2 : -1.0;
    double v = 1 - v2 * v2;
    *w1 = -copysign(sqrt(v > 0.0 ? v : 0.0), ga);
    *w2 = v2;
    return 1;
}

/* `_solve_set_float` */
static void solve_set(const leg_terms *T, const int32_t *legs, int n, double yaw_guess, double inconsistent_mm,
                      double ambiguity_mm, const double *lim, double roll_w, double pitch_w, double *pose,
                      double *residual, int32_t *status)
{
    double S0 = 0.0, S1 = 0.0, S2 = 0.0, S3 = 0.0, S4 = 0.0, S5 = 0.0;
    double K0 = 0.0, K1 = 0.0, K2 = 0.0, K3 = 0.0, K4 = 0.0, K5 = 0.0;
    double H0 = 0.0, H1 = 0.0, H2 = 0.0, y0 = 0.0, y1 = 0.0, y2 = 0.0, w0 = 0.0, w1 = 0.0, kk = 0.0;
    for (int i = 0; i < n; i++) {
        const leg_terms *t = &T[legs[i]];
        const double *P = t->P, *PA = t->PA, *PB = t->PB, *Ph = t->Ph, *h = t->h;
        double a0 = t->a[0], a1 = t->a[1];
        S0 += P[0], S1 += P[1], S2 += P[2], S3 += P[3], S4 += P[4], S5 += P[5];
        K0 += PA[0], K1 += PB[0], K2 += PA[1], K3 += PB[1], K4 += PA[2], K5 += PB[2];
        H0 = H0 + a0 * PA[0] + a1 * PA[1];
        H1 = H1 - a1 * PA[0] + a0 * PA[1];
        H2 = H2 - a1 * PB[0] + a0 * PB[1];
        y0 += Ph[0], y1 += Ph[1], y2 += Ph[2];
        w0 = w0 + a0 * Ph[0] + a1 * Ph[1];
        w1 = w1 - a1 * Ph[0] + a0 * Ph[1];
        kk = kk + h[0] * Ph[0] + h[1] * Ph[1] + h[2] * Ph[2];
    }
    double c00 = S3 * S5 - S4 * S4, c01 = S2 * S4 - S1 * S5, c02 = S1 * S4 - S2 * S3;
    double c11 = S0 * S5 - S2 * S2, c12 = S1 * S2 - S0 * S4, c22 = S0 * S3 - S1 * S1;
    double det = S0 * c00 + S1 * c01 + S2 * c02;
    double tr3 = (S0 + S3 + S5) / 3;
    int singular = !(det > RANK_LIMIT * pow(tr3, 3.0)); /* tr3 ** 3 */
    if (singular)
        det = 1.0;
    double X00 = c00 * K0 + c01 * K2 + c02 * K4, X01 = c01 * K0 + c11 * K2 + c12 * K4,
           X02 = c02 * K0 + c12 * K2 + c22 * K4;
    double X10 = c00 * K1 + c01 * K3 + c02 * K5, X11 = c01 * K1 + c11 * K3 + c12 * K5,
           X12 = c02 * K1 + c12 * K3 + c22 * K5;
    double z0 = c00 * y0 + c01 * y1 + c02 * y2, z1 = c01 * y0 + c11 * y1 + c12 * y2,
           z2 = c02 * y0 + c12 * y1 + c22 * y2;
    double h00 = H0 - (K0 * X00 + K2 * X01 + K4 * X02) / det;
    double h01 = H1 - (K0 * X10 + K2 * X11 + K4 * X12) / det;
    double h11 = H2 - (K1 * X10 + K3 * X11 + K5 * X12) / det;
    double g0 = w0 - (K0 * z0 + K2 * z1 + K4 * z2) / det;
    double g1 = w1 - (K1 * z0 + K3 * z1 + K5 * z2) / det;
    double cst = kk - (y0 * z0 + y1 * z1 + y2 * z2) / det;
    double mean = (h00 + h11) / 2, half = (h00 - h11) / 2;
    double rad = sqrt(half * half + h01 * h01);
    double hscale = H0 + H2;
    double m_r = mean - rad;
    int no_yaw = !(2 * rad + (0.0 > m_r ? 0.0 : m_r) > 1e-9 * hscale);
    double beta = 0.5 * atan2(2 * h01, 2 * half);
    double cb = cos(beta), sb = sin(beta);
    double ga = -sb * g0 + cb * g1, gb = cb * g0 + sb * g1;
    double delta = 2 * rad;
    double mu_lo = fabs(gb) - delta;
    mu_lo = fabs(ga) > mu_lo ? fabs(ga) : mu_lo;
    mu_lo = mu_lo > 1e-300 ? mu_lo : 1e-300;
    double mu = mu_lo;
    for (int i = 0; i < SECULAR_STEPS; i++) {
        double t1 = ga / mu, t2 = gb / (mu + delta);
        double qn = t1 * t1 + t2 * t2;
        double dq = 2 * (t1 * t1 / mu + t2 * t2 / (mu + delta));
        double nxt = mu + 2 * qn * (sqrt(qn) - 1) / (dq > 1e-300 ? dq : 1e-300);
        nxt = nxt > mu_lo ? nxt : mu_lo;
        if (nxt == mu)
            break;
        mu = nxt;
    }
    double w2 = gb / (mu + delta);
    w2 = w2 < 1.0 ? w2 : 1.0;
    w2 = w2 > -1.0 ? w2 : -1.0;
    double v = 1 - w2 * w2;
    double wa = copysign(sqrt(v > 0.0 ? v : 0.0), ga);
    double c = -sb * wa + cb * w2, s = cb * wa + sb * w2;
    int ambiguous = 0;
    double v1, v2;
    if (second_minimum(ga, gb, delta, &v1, &v2)) {
        double f1 = h00 * c * c + 2 * h01 * c * s + h11 * s * s - 2 * (g0 * c + g1 * s) + cst;
        double cm = -sb * v1 + cb * v2, sm = cb * v1 + sb * v2;
        double f2 = h00 * cm * cm + 2 * h01 * cm * sm + h11 * sm * sm - 2 * (g0 * cm + g1 * sm) + cst;
        int considered = 1, only2 = 0;
        if (lim) {
            int ok1 = reachable(T, lim, (z0 - X00 * c - X10 * s) / det, (z1 - X01 * c - X11 * s) / det,
                                (z2 - X02 * c - X12 * s) / det, c, s);
            int ok2 = reachable(T, lim, (z0 - X00 * cm - X10 * sm) / det, (z1 - X01 * cm - X11 * sm) / det,
                                (z2 - X02 * cm - X12 * sm) / det, cm, sm);
            only2 = ok2 && !ok1;
            considered = ok1 == ok2;
        }
        double cg = cos(yaw_guess), sg = sin(yaw_guess);
        ambiguous = considered && f2 - f1 <= (double)n * ambiguity_mm * ambiguity_mm;
        if (only2 || (ambiguous && cm * cg + sm * sg > c * cg + s * sg))
            c = cm, s = sm;
    }
    double t0 = (z0 - X00 * c - X10 * s) / det, t1 = (z1 - X01 * c - X11 * s) / det,
           t2 = (z2 - X02 * c - X12 * s) / det;
    double resid = 0.0;
    int behind = 0;
    for (int i = 0; i < n; i++) {
        const leg_terms *t = &T[legs[i]];
        const double *r = t->r, *a = t->a, *b = t->b;
        double e0 = t0 + c * a[0] - s * a[1] - b[0];
        double e1 = t1 + s * a[0] + c * a[1] - b[1];
        double e2 = t2 + a[2] - b[2];
        double along = r[0] * e0 + r[1] * e1 + r[2] * e2;
        double o0 = e0 - along * r[0], o1 = e1 - along * r[1], o2 = e2 - along * r[2];
        double dist = sqrt(o0 * o0 + o1 * o1 + o2 * o2);
        resid = resid > dist ? resid : dist;
        behind = behind || !(along > 0);
    }
    *residual = resid;
    if (singular || no_yaw) {
        for (int i = 0; i < 6; i++)
            pose[i] = NAN;
        *status = O6_SINGULAR;
        return;
    }
    *status = (behind || !(resid <= inconsistent_mm) ? O6_INCONSISTENT : 0) | (ambiguous ? O6_AMBIGUOUS : 0);
    pose[0] = t0, pose[1] = t1, pose[2] = t2, pose[3] = roll_w, pose[4] = pitch_w, pose[5] = atan2(s, c);
}

int32_t o6_sets(const double *geom, const double *cols, int32_t n_sets, const int32_t *set_size,
                const int32_t *set_legs, const double *yaw_guess, double inconsistent_mm, double ambiguity_mm,
                const double *limits, double *pose, double *residual, int32_t *status)
{
    if (n_sets < 0 || n_sets > O6_MAX_SETS)
        return -1;
    double roll = cols[12], pitch = cols[13];
    double cr = cos(roll), sr = sin(roll), cp = cos(pitch), sp = sin(pitch);
    /* `_rpy_terms(roll, pitch, 0)` */
    double Q[9] = {1.0 * cp, 1.0 * sp * sr - 0.0 * cr, 1.0 * sp * cr + 0.0 * sr,
                   0.0 * cp, 0.0 * sp * sr + 1.0 * cr, 0.0 * sp * cr - 1.0 * sr,
                   -sp, cp * sr, cp * cr};
    leg_terms T[O6_LEGS];
    int needed[O6_LEGS] = {0};
    const int32_t *legs = set_legs;
    for (int s = 0; s < n_sets; s++) {
        if (set_size[s] < 2 || set_size[s] > O6_LEGS)
            return -1;
        for (int i = 0; i < set_size[s]; i++) {
            if (legs[i] < 0 || legs[i] >= O6_LEGS)
                return -1;
            needed[legs[i]] = 1;
        }
        legs += set_size[s];
    }
    for (int k = 0; k < O6_LEGS; k++)
        if (needed[k] || limits)
            leg_terms_of(geom, cols, Q, k, &T[k]);
    int angles_bad = roll != roll || pitch != pitch;
    double roll_w = wrap(roll), pitch_w = wrap(pitch);
    legs = set_legs;
    for (int s = 0; s < n_sets; s++) {
        int n = set_size[s], bad = angles_bad;
        for (int i = 0; i < n; i++)
            bad = bad || T[legs[i]].bad;
        if (bad) {
            for (int i = 0; i < 6; i++)
                pose[6 * s + i] = NAN;
            residual[s] = NAN;
            status[s] = O6_INVALID_INPUT;
        } else {
            solve_set(T, legs, n, yaw_guess[s], inconsistent_mm, ambiguity_mm, limits, roll_w, pitch_w,
                      pose + 6 * s, residual + s, status + s);
        }
        legs += n;
    }
    return 0;
}

int32_t o6_status_bits(void)
{
    return O6_SINGULAR | O6_INVALID_INPUT << 8 | O6_INCONSISTENT << 16 | O6_AMBIGUOUS << 24;
}
