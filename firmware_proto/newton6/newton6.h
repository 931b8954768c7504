/* The 6-UPS Newton-Raphson on the six leg lengths for one sample, the fast form of
 * hil/core/kinematics/stewart_6ups.py's `forward_nr_float` (the emulator's plant calls it per
 * sample). The same terms, pivots and operations in the same order as the Python float form
 * (`_nr_system_float`, `_solve6_float`), so its doubles are that form's (tested equal). */
#ifndef NEWTON6_H
#define NEWTON6_H

#include <stdint.h>

#define N6_LEGS 6
#define N6_GEOM_DOUBLES 36 /* base joints b_k (6 x 3), then platform joints p_k (6 x 3), mm */

/* status bits: the interface's DK_NOT_CONVERGED and DK_SINGULAR (checked at load) */
#define N6_NOT_CONVERGED 1
#define N6_SINGULAR 2

/* q (6): the guess in, the last iterate out (x, y, z mm, roll, pitch, yaw rad, unwrapped).
 * rho (6) finite and positive (the caller checks). Returns 0 (converged: the largest length
 * error below tol_mm), N6_NOT_CONVERGED or N6_SINGULAR (smallest/largest pivot not above
 * pivot_limit, q then unchanged from that step); *err_mm the largest length error of the last
 * system evaluated, *steps the updates made. */
int32_t n6_forward_nr(const double geom[N6_GEOM_DOUBLES], const double rho[N6_LEGS], double q[6],
                      int32_t iterations, double tol_mm, double char_mm, double pivot_limit, double *err_mm,
                      int32_t *steps);

int32_t n6_status_bits(void); /* N6_NOT_CONVERGED | N6_SINGULAR << 8 */

#endif
