/* The generalised 3-RPS / 3-RRS scheme's motion on its constraint (dynamics-3rps-3rrs, Fig. 3):
 * the C99 fast forms of the emulated plant's per-block kinematics, each the same terms in the
 * same order as its numpy reference (tested equal, tests/emulator/test_rs3_motion_fast.py):
 * - rs3m_pose_derivatives: hil/devices/emulator/plant_dynamics.py's `coupled_pose_derivatives`
 *   for the kind's own lengths (`_rs3`'s complete_motion, tangent map, length Jacobian and the
 *   second difference of the lengths along the pose's Taylor path);
 * - rs3m_leg_motion: `_rs3.ThreeLegRS.leg_motion` and the platform's rotation and rates
 *   (`_rs3._platform_rates`), what `body_motion` builds the bodies from;
 * - rs3m_independent_lengths and rs3m_affine_forces: plant_dynamics' `affine_forces` with
 *   `_rs3_dynamics.FastDynamicsRS.actuator_forces_fast`, the legs' bodies given as the kind's
 *   `_leg_chain` evaluated at the legs' lengths (packed by the caller, format below).
 * Poses are (x, y, z mm, roll, pitch, yaw rad), R = Rz(yaw) Ry(pitch) Rx(roll). No malloc. */
#ifndef RS3_MOTION_H
#define RS3_MOTION_H

#include <stdint.h>

/* geometry, packed by the caller: base joints a_i (3x3, mm, row per leg), platform joints p_i
 * (3x3, mm, platform frame), revolute axes t_i (3x3), radial units e_i (3x3), the platform's
 * characteristic radius (mm) */
#define RS3M_GEOM_DOUBLES 37

/* status bits per sample */
#define RS3M_SINGULAR 1 /* a 3x3 system without a solution (NaN out) */
#define RS3M_UNASSEMBLED 2 /* rs3m_independent_lengths: the independent pose does not assemble */

/* Pose rates and accelerations (6 per sample) of n assembled poses from the equivalent leg
 * lengths' rates (mm/s) and accelerations (mm/s^2), 3 per sample; step_s the second
 * difference's time step. Returns how many samples had a singular system (NaN there). */
int32_t rs3m_pose_derivatives(const double *geom, int32_t n, const double *pose, const double *ldot,
                              const double *lddot, double step_s, double *pose_dot, double *pose_ddot);

/* Per sample (n poses with their first two derivatives, 6 each): the legs' angles theta,
 * theta', theta'' and equivalent lengths L, L', L'' (3 each, rad and mm), the platform's
 * rotation (9, row-major), angular velocity and acceleration (3 each, base frame). */
void rs3m_leg_motion(const double *geom, int32_t n, const double *pose, const double *pose_dot,
                     const double *pose_ddot, double *theta, double *theta_d, double *theta_dd, double *L,
                     double *L_d, double *L_dd, double *rot, double *omega, double *alpha);

/* The legs' angles theta (3 per pose, rad: atan2(e_i . d_i, d_i,z)) and equivalent lengths
 * (3 per pose, mm) of n poses (`ThreeLegRS.body_angles`' and `leg_lengths`' terms). */
void rs3m_leg_angles(const double *geom, int32_t n, const double *pose, double *theta, double *L);

/* Every body's rotation (9, row-major), angular velocity and acceleration (3 each, base frame)
 * per sample, n_bodies leg bodies then the platform (`ThreeLegRS.body_motion`): leg body b of
 * leg body_legs[b] turned by angle[b] about t_k, Rot(t_k, angle) [e_z, e_k, t_k], omega = rate t_k,
 * alpha = accel t_k (n_bodies values each per sample); the platform's from rs3m_leg_motion. */
void rs3m_bodies(const double *geom, int32_t n, int32_t n_bodies, const int32_t *body_legs, const double *angle,
                 const double *rate, const double *accel, const double *platform_rot, const double *platform_omega,
                 const double *platform_alpha, double *rot, double *omega, double *alpha);

/* Eq. (1)'s triangle of two fixed sides and the equivalent leg L: for each pair (a_j, b_j) of
 * n_pairs, the angle opposite b_j between a_j and L, acos((a^2 + L^2 - b^2) / (2 a L)), and its
 * first two time derivatives from L's (n values each). Out: angle, rate, accel, each
 * (n_pairs, n) row-major. */
void rs3m_triangle_angles(int32_t n_pairs, const double *a, const double *b, int32_t n, const double *L,
                          const double *L_d, const double *L_dd, double *angle, double *rate, double *accel);

/* The equivalent leg lengths (3, metres) of the pose completed from (z mm, roll, pitch rad)
 * (x, y, yaw from the constraints, the yaw nearest 0). Returns 0 or RS3M_UNASSEMBLED. */
int32_t rs3m_independent_lengths(const double *geom, const double *s, double *L_m);

/* The legs' bodies in the leg plane, packed from the kind's `_leg_chain` at the lengths
 * rs3m_independent_lengths gave (every per-leg value 3 doubles, legs in order):
 *   n_angles, then per angle term: beta[3], dbeta/dL[3], d2beta/dL2[3];
 *   n_bodies, then per body: mass, inertia, k_body, n_terms, then per term:
 *     k, r[3], dr/dL[3], d2r/dL2[3]
 * at most RS3M_CHAIN_MAX angle terms, bodies and terms per body. */
#define RS3M_CHAIN_MAX 4
#define RS3M_CHAIN_DOUBLES (2 + RS3M_CHAIN_MAX * 9 + RS3M_CHAIN_MAX * (4 + RS3M_CHAIN_MAX * 10))

/* F = A Ldd + b (A 3x3 row-major, b 3; N or N m per mm/s^2 of the equivalent lengths) at one
 * assembled pose and its rate (6 each): the forces of the independent coordinates' rows
 * (s, s', 0), (s, 0, 0), (s, 0, e_j) by virtual work (platform mass_kg as a plate, the legs'
 * chain, per_m (3): d(actuator value, SI)/d(L, m) at the chain's lengths, gravity (3) m/s^2),
 * the Jacobian of the lengths on the constraint and their acceleration at s'' = 0 (second
 * difference with step_s). Returns 0, RS3M_UNASSEMBLED or RS3M_SINGULAR (A, b NaN). */
int32_t rs3m_affine_forces(const double *geom, const double *chain, double mass_kg, const double *per_m,
                           const double *gravity, const double *pose, const double *pose_dot, double step_s,
                           double *A, double *b);

/* Forces / torques (3 per row) of n rows of (z mm, roll, pitch rad) and their rates and
 * accelerations (3 each) sharing the chain (`actuator_forces_fast` row by row; NaN where the
 * pose does not assemble). Returns how many rows did not. */
int32_t rs3m_actuator_forces(const double *geom, const double *chain, double mass_kg, const double *per_m,
                             const double *gravity, int32_t n, const double *s, const double *s_dot,
                             const double *s_ddot, double *forces);

#endif
