/* Every real solution of the generalised 3-RPS / 3-RRS scheme's eq. (4) (dynamics-3rps-3rrs):
 * the C99 fast form of hil/core/kinematics/_rs3_forward.py's `forward_all_reference`, the same
 * scan over the first leg's angle, the same candidates and the same Newton polish. No malloc:
 * the caller sizes the scratch and output buffers (rs3_scratch_doubles). */
#ifndef RS3_DK_H
#define RS3_DK_H

#include <stdint.h>

/* geometry, packed by the caller: base joints a_i (3x3, mm, row per leg), the legs' radial unit
 * vectors e_i (3x3), the squared platform-side distances |p_i - p_j|^2 of the pairs (1,2),
 * (1,3), (2,3), the platform joints' triangle frame F_p (3x3, row-major: columns x, y, z),
 * their centroid (3, mm) and the platform joints p_i (3x3, mm, platform frame, row per leg) */
#define RS3_GEOM_DOUBLES 42

/* doubles of scratch a scan of `grid` points needs */
int32_t rs3_scratch_doubles(int32_t grid);

/* Solutions (theta_1, theta_2, theta_3) rad into theta_out (3 per solution, sorted by theta_1,
 * then theta_2, theta_3), their largest distance error (mm) into err_out and their poses (x, y,
 * z mm, roll, pitch, yaw rad) into pose_out (6 per solution); returns how many, or -1 when more
 * than max_out candidates converged (the caller then uses the reference). */
int32_t rs3_forward_all(const double *geom, const double *lengths_mm, int32_t grid, double *scratch,
                        double *theta_out, double *err_out, double *pose_out, int32_t max_out);

/* flags of rs3_forward_nr (the caller maps them to its status bits) */
#define RS3_NR_NOT_CONVERGED 1
#define RS3_NR_SINGULAR 2
#define RS3_NR_INVALID 4

/* Newton-Raphson on eq. (4) for n samples (the reference's forward_nr): lengths (3 per sample,
 * mm), warm starts (6 per sample: x, y, z mm, roll, pitch, yaw rad) whose leg angles start it,
 * at most `iterations` steps, stopped when every distance is within tol_mm. Out: poses (6 per
 * sample; NaN where invalid or singular), residuals (mm; NaN where invalid), flags, steps.
 * Returns 0. */
int32_t rs3_forward_nr(const double *geom, int32_t n, const double *lengths_mm, const double *guess,
                       int32_t iterations, double tol_mm, double *pose_out, double *err_out, int32_t *flags_out,
                       int32_t *steps_out);

#endif
