/* Rig constants compiled into the firmware. Generated from the rig file; see gen_rig_config.py. */
#ifndef RIG_CONFIG_H
#define RIG_CONFIG_H

#define RIG_ID "paper-3rpr"
#define RIG_BASE_JOINTS_MM { {40.0f, 20.0f}, {340.0f, 0.0f}, {0.0f, 300.0f} }
#define RIG_PLATFORM_JOINTS_MM { {0.0f, 0.0f}, {60.0f, 0.0f}, {0.0f, 60.0f} }
#define RIG_IMU_R_BODY_SENSOR { \
  { {1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f} }, \
  { {1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f} }, \
  { {1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f} }, \
  { {1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f} } }
#define RIG_UP_ANGLE_RAD 1.5707963705062866f
#define RIG_IMU_GYRO_LSB_RAD_S { 1.3323124e-4f, 1.3323124e-4f, 1.3323124e-4f, 1.3323124e-4f }
#define RIG_IMU_ACCEL_FS_SEL 0
#define RIG_IMU_GYRO_FS_SEL 0
#define RIG_IMU_DLPF_CFG 0
#define RIG_COMPLEMENTARY_TAU { 0.93f, 0.93f, 0.93f, 0.93f }
#define RIG_KALMAN_Q_ANGLE { 0.001f, 0.001f, 0.001f, 0.001f }
#define RIG_KALMAN_Q_RATE { 0.005f, 0.005f, 0.005f, 0.005f }
#define RIG_KALMAN_R { 3.75f, 0.5f, 3.75f, 1.5f }
#define RIG_LLS_LEG_MASK 0x05u
#define RIG_NR_GUESS { 230.0f, 150.0f, 0.7853981633974483f }
#define RIG_NR_ITERATIONS 3u
#define RIG_NR_TOL_MM 1e-6f
#define RIG_NR_SINGULAR_LIMIT 1e-9f
#define RIG_POT_FULL_SCALE 1023.0f
#define RIG_ACTUATOR_MIN_LENGTH_UM { 168000L, 168000L, 168000L }
#define RIG_ACTUATOR_STROKE_UM { 100000L, 100000L, 100000L }
#define RIG_ACTUATOR_MIN_LENGTH_MM { 168.0f, 168.0f, 168.0f }
#define RIG_ACTUATOR_MM_PER_COUNT { 0.097751711f, 0.097751711f, 0.097751711f }
#define RIG_ACTUATOR_DRIVE_CAP { 127u, 127u, 127u }
#define RIG_CONTROL_DEADBAND_UM 50L
#define RIG_CONTROL_FULL_DRIVE_ERROR_UM 2000L
#define RIG_CONTROL_GAIN_Q16 4162L

#endif
