/* The rig's MPU-9250s (RIG_IMU_COUNT, up to 8), all answering at 0x68 once selected. Selection is by AD0 lines
 * (default, as in the reference rig) or, built with IMU_SELECT_TCA9548A, by a
 * TCA9548A I2C multiplexer at 0x70 with IMU k on channel k-1. */
#ifndef IMU_H
#define IMU_H

#include <stdbool.h>
#include <stdint.h>

#include "rig_config.h"

#define IMU_COUNT RIG_IMU_COUNT /* the rig's, generated (gen_rig_config.py) */
#define IMU_AXES 6u /* accel x,y,z then gyro x,y,z */

/* Wakes and configures every IMU; returns the bit mask of those answering
 * WHO_AM_I with 0x71. */
uint8_t imu_init(void);
/* Reads accel and gyro of IMU index (0 to IMU_COUNT - 1) into out[6] (raw register values). */
bool imu_read(uint8_t index, int16_t out[IMU_AXES]);

#endif
