/* Path tracker of the 6-UPS parameter homotopy, the fast form of `_track` and `_newton_at_end`
 * in hil/core/kinematics/stewart_6ups_modes.py (tested equal to it; the module's docstring
 * states the system, the route and the failure handling).
 *
 * The system H(x, t) = 0, x = (e, g) in C^8 (Study's kinematic image, one affine chart):
 *   F_k = 4 g.g + 4 g.(A_k(t) e) + e.(B_k(t) e),  k = 0..5,  A(t) = A0 + t dA,
 *         B(t) = B0 + t B1 + t^2 B2;
 *   F_6 = e.g (Study's quadric);  F_7 = chart.x - 1.
 * The coefficients come stacked as in the reference's `_Segment` and transposed: on_e[j][r] is
 * row r's coefficient of e_j, the rows r (120) those of A0, dA, B0, B1, B2 (each 6 x 4 x 4);
 * on_g[j][r] the same for g_j and the rows (48) of A0^T, dA^T. Column-major, each product
 * A e etc. is four contiguous multiply-adds over the rows, which the compiler vectorises.
 *
 * Unlike the reference, which steps all paths together so that each pays the slowest one's
 * iterations, each path is tracked with its own adaptive step and leaves when it ends: HT_LANES
 * paths side by side, a lane taking the next path as soon as its own ends. The step rule, the
 * predictor (cubic Hermite, Euler on the first step), the one-Newton corrector whose size is
 * the error estimate, the stall rule and the end game (Newton at t = 1 within HT_END_ZONE) are
 * the reference's. The linear algebra is Gaussian elimination with partial pivoting (LAPACK's
 * zgesv pivots the same way); an exactly zero pivot is a failed step, as numpy's LinAlgError is
 * there.
 *
 * C99, no malloc: every buffer is a fixed 8 x 8 or 8-vector on the stack.
 */
#ifndef PATH_TRACKER_H
#define PATH_TRACKER_H

#include <complex.h>
#include <stdint.h>

#define HT_N 8                 /* unknowns: e (4), g (4) */
#define HT_LEGS 6
#define HT_ROWS_E (5 * HT_LEGS * 4)  /* 120 */
#define HT_ROWS_G (2 * HT_LEGS * 4)  /* 48 */
#define HT_MIN_STEP 1e-12      /* the reference's MIN_STEP */
#define HT_END_ZONE 1e-4       /* the reference's _END_ZONE */
#define HT_END_NEWTON 6        /* Newton iterations of the end game */
#ifndef HT_LANES
#define HT_LANES 4             /* paths stepped side by side by ht_track (4 or 8: the same speed here) */
#endif

typedef struct {
    double complex on_e[4][HT_ROWS_E];
    double complex on_g[4][HT_ROWS_G];
    double complex chart[HT_N];
} ht_segment;

typedef struct {
    double max_step;          /* largest step in t */
    double tol;               /* largest relative correction of an accepted step */
    double detour;            /* route t(s) = s + i detour s (1 - s) */
    int32_t max_iterations;   /* step attempts per path */
} ht_options;

/* F (8), and when J and Ft are not NULL, J = dF/dx (8 x 8, row-major) and dF/dt (8) at x and
 * t = t_re + i t_im (two doubles: a complex by value is not portable through every FFI). */
void ht_system(const ht_segment *seg, const double complex *x, double t_re, double t_im, double complex *F,
               double complex *J, double complex *Ft);

/* Tracks n paths from x (n x 8, in place: the endpoint or the last point reached). done[i] = 1
 * when path i reached t = 1 (or the end game converged there), steps[i] its accepted steps,
 * t_end[i] the last t reached. */
void ht_track(const ht_segment *seg, int32_t n, double complex *x, const ht_options *opt, uint8_t *done,
              int32_t *steps, double *t_end);

/* `iterations` Newton steps at parameter t on each of n points x (n x 8, in place; a step that
 * fails or is not finite leaves its point), and J_last (n x 8 x 8) the Jacobian of the last
 * step, whose conditioning the caller judges. unit_e = 0: the system as it is (the
 * reference's `_polish`, t = 1); unit_e = 1: the chart's row replaced by e.e - 1 (the
 * reference's `_real_newton` on the target's real system). */
void ht_newton(const ht_segment *seg, int32_t n, double complex *x, int32_t iterations, double t, int32_t unit_e,
               double complex *J_last);

#endif
