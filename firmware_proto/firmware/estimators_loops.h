/* A loop file's on-board work (Table 2 row 7 for the loop-closure kind, the tripod gimbal): the
 * direct kinematics by the tripod paper's iteration (tripod-manipulator-kinematics, eqs. 3-12) in
 * single-precision float, warm-started sample to sample: the actuated pair variables from the
 * potentiometers (mm, as hil.core.rig.pot_to_length_mm), every passive pair variable solved by
 * least-squares steps B dr = C over the circuits' closure entries, the platform's pose read from
 * the base-to-platform chain. The host's forms: hil/core/loops/closure.py (the reference) and
 * firmware_proto/loops/loop_solver.c (its C99 form, whose normal equations and Cholesky this keeps).
 * The chains' constant link and pair matrices are generated from the rig (gen_onboard_loops.py).
 * It implements onboard.h's row 7; rows 5-6 are refused for the kind (RIG_ONBOARD_ORIENTATION 0).
 * Compiles to nothing for a rig of another kind. */
#ifndef ESTIMATORS_LOOPS_H
#define ESTIMATORS_LOOPS_H

#include <stdint.h>

/* What the last solve did (the bench and tests read it through ONBOARD.compute_us and the pose). */
typedef struct {
    float residual_mm;  /* largest closure entry after the last step (rotations times the length scale) */
    uint8_t iterations; /* steps taken */
    uint8_t status;     /* LOOPS_STATUS_* bits */
} loops_result_t;

#define LOOPS_STATUS_CONVERGED 1u
#define LOOPS_STATUS_SINGULAR 2u
#define LOOPS_STATUS_MAX_ITER 4u
#define LOOPS_STATUS_NOT_FINITE 8u

/* At most `max_iterations` steps on the passive variables of q (in place) with the actuated ones
 * held; stops once every closure entry is below RIG_LOOPS_TOL_MM. */
void loops_solve(float *q, uint8_t max_iterations, loops_result_t *out);

#endif
