/* The on-board work of Table 2 rows 5-7, the interface main.c calls for any rig. Each kind with
 * on-board estimators implements it in its own module, selected by the generated rig_config.h:
 * estimators.c for the planar 3-RPR (RIG_ONBOARD_KIND_3RPR), estimators_6ups.c for the 6-UPS
 * (RIG_ONBOARD_KIND_6UPS), estimators_loops.c for a loop file (RIG_ONBOARD_KIND_LOOPS: row 7, the
 * loop-closure direct kinematics; its rows 5-6 are refused, RIG_ONBOARD_ORIENTATION 0). A rig
 * without one has RIG_ONBOARD_ESTIMATORS 0 and CONFIGURE refuses those rows (work_modes.h).
 * Outputs are NaN where not computed. */
#ifndef ONBOARD_H
#define ONBOARD_H

#include <stdbool.h>
#include <stdint.h>

#include "rig_config.h"
#include "work_modes.h"

#if RIG_ONBOARD_ESTIMATORS
#define ONBOARD_ANGLE_COUNT RIG_ONBOARD_ANGLE_COUNT /* ONBOARD.angle_deg: the kind's body angles */
#define ONBOARD_POSE_COUNT RIG_ONBOARD_POSE_COUNT   /* ONBOARD.pose: the kind's pose coordinates */

/* Forgets every filter state and warm start (START). */
void onboard_reset(void);
/* Rows 5-6: the body angles (deg) from the rig's IMU registers (imu: RIG_IMU_COUNT x 6, accel
 * x, y, z then gyro x, y, z), filtered by `filter` with time step dt_s; with `with_pose` also
 * the orientation-based pose (mm and deg, the kind's pose coordinates). */
void onboard_orientation(work_filter_t filter, bool with_pose, const int16_t *imu, float dt_s,
                         float angle_deg[ONBOARD_ANGLE_COUNT], float pose[ONBOARD_POSE_COUNT]);
/* Row 7: the warm-started Newton-Raphson pose from the potentiometer counts. */
void onboard_nr(const uint16_t *pot, float pose[ONBOARD_POSE_COUNT]);
#endif

#endif
