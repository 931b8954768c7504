/* The 6-UPS orientation-based direct kinematics for several leg sets of one sample, in C99: the
 * fast form of hil/core/kinematics/_stewart_6ups_orientation.py's `orientation_sets_float`
 * (tested equal to it, float for float), driven from Python through ctypes
 * (hil/core/kinematics/_stewart_6ups_orientation_c.py). No malloc; every buffer sized here. */
#ifndef ORIENTATION6_H
#define ORIENTATION6_H

#include <stdint.h>

#define O6_LEGS 6
#define O6_MAX_SETS 16

/* status bits: hil.core.kinematics.interface's DK_* (the wrapper checks them at load) */
#define O6_SINGULAR 2
#define O6_INVALID_INPUT 4
#define O6_INCONSISTENT 16
#define O6_AMBIGUOUS 32

/* geom: base joints (6x3), platform joints (6x3), leg zero frames R0_k row-major (6x9), mm.
 * cols: (u1, u2) per leg, then roll, pitch (rad). set_size[s] legs of set s, 0-based, one after
 * the other in set_legs. limits: 6 (low, high) length pairs, mm, or NULL. Outputs per set: pose
 * (x, y, z mm, roll, pitch, yaw rad), the largest joint-to-line distance (mm), the status. */
int32_t o6_sets(const double *geom, const double *cols, int32_t n_sets, const int32_t *set_size,
                const int32_t *set_legs, const double *yaw_guess, double inconsistent_mm, double ambiguity_mm,
                const double *limits, double *pose, double *residual, int32_t *status);

/* the status bits above as one word (SINGULAR | INVALID << 8 | INCONSISTENT << 16 | AMBIGUOUS << 24) */
int32_t o6_status_bits(void);

#endif
