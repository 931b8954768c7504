/* Loop-closure solver, the fast form of hil/core/loops/closure.py (tested equal to it).
 *
 * The tripod paper's scheme (tripod-manipulator-kinematics.txt, eqs. 3-12): each constraint is
 * a chain of factors whose product must equal its target (E for a circuit); a factor is a
 * constant 3x4 affine matrix or one elementary motion (a translation along or rotation about
 * x, y or z) of one variable, with a sign (-1 when walked backwards). One step solves
 * B dr = C (eq. 11) in the least-squares sense by the normal equations (eq. 12) with a
 * Cholesky factorisation; a pivot below max(rank_tol^2, 1e-12) times the largest diagonal entry
 * marks the system singular (B's condition beyond about 1e6 at the floor). The Python reference
 * uses an SVD: the same step at full rank.
 *
 * C99, no malloc: every buffer is fixed by the LS_MAX_* sizes below.
 */
#ifndef LOOP_SOLVER_H
#define LOOP_SOLVER_H

#include <stdint.h>

/* Sizes: the host defaults; a firmware build defines smaller ones for its rig (-DLS_MAX_...). */
#ifndef LS_MAX_FACTORS
#define LS_MAX_FACTORS 192     /* over all constraints */
#endif
#ifndef LS_MAX_CONSTRAINTS
#define LS_MAX_CONSTRAINTS 8
#endif
#ifndef LS_MAX_VARS
#define LS_MAX_VARS 32
#endif
#ifndef LS_MAX_UNKNOWNS
#define LS_MAX_UNKNOWNS 24
#endif

#define LS_STATUS_CONVERGED 1u
#define LS_STATUS_SINGULAR 2u
#define LS_STATUS_MAX_ITER 4u
#define LS_STATUS_NOT_FINITE 8u
#define LS_STATUS_BAD_SYSTEM 16u

typedef struct {
    uint8_t variable;   /* 1: an elementary motion of q[var]; 0: the constant matrix m */
    uint8_t slot;       /* 0..5: tx, rx, ty, ry, tz, rz (a, alpha, b, beta, c, gamma) */
    int16_t var;
    double sign;
    double m[12];       /* row-major top three rows of a 4x4 affine matrix */
} ls_factor;

typedef struct {
    uint16_t n_factors;
    uint8_t n_constraints;
    uint8_t n_vars;
    uint16_t first[LS_MAX_CONSTRAINTS + 1];    /* factor range of each constraint */
    double target[LS_MAX_CONSTRAINTS][12];
    ls_factor factors[LS_MAX_FACTORS];
} ls_system;

typedef struct {
    double residual;    /* largest closure entry, mm (rotation entries times the length scale) */
    int32_t iterations;
    uint32_t status;
    int32_t rank;       /* number of pivots above the tolerance */
    /* the smallest Cholesky pivot over the largest diagonal entry of B^T B at the last
     * iterate: about (sigma_min / sigma_max)^2 of B, the condition the caller judges a
     * near-singular configuration by (0 when singular or not evaluated) */
    double pivot_ratio;
} ls_result;

/* Solve the unknown variables (unknown[i] != 0) of q in place, starting from q. */
void ls_solve(const ls_system *s, double *q, const uint8_t *unknown, double length_scale, double tol,
              int32_t max_iterations, double rank_tol, ls_result *out);

/* The product of one constraint's chain at q (3x4, row-major). */
void ls_chain_product(const ls_system *s, uint8_t constraint, const double *q, double *out);

#endif
