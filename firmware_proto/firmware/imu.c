#include "imu.h"

#include "board_pins.h"
#include "rig_config.h"
#include "twi.h"

#define MPU9250_ADDRESS 0x68u
#define MPU9250_REG_CONFIG 0x1Au
#define MPU9250_REG_GYRO_CONFIG 0x1Bu
#define MPU9250_REG_ACCEL_CONFIG 0x1Cu
#define MPU9250_REG_ACCEL_XOUT_H 0x3Bu
#define MPU9250_REG_PWR_MGMT_1 0x6Bu
#define MPU9250_REG_WHO_AM_I 0x75u
#define MPU9250_WHO_AM_I_VALUE 0x71u
/* ACCEL_XOUT_H (0x3B) .. GYRO_ZOUT_L (0x48): accel, temperature, gyro. */
#define MPU9250_BURST_LENGTH 14u
/* CONFIG.DLPF_CFG = 2: 92 Hz gyro bandwidth, 1 kHz register updates; above the
 * fastest sampling the bench uses, so samples are not aliased by the sensor. */
#define MPU9250_DLPF_CFG 2u

static const uint8_t accel_fs_sel[IMU_COUNT] = RIG_IMU_ACCEL_FS_SEL;
static const uint8_t gyro_fs_sel[IMU_COUNT] = RIG_IMU_GYRO_FS_SEL;

#ifdef IMU_SELECT_TCA9548A
#define TCA9548A_ADDRESS 0x70u
static bool select_imu(uint8_t index) { return twi_write_byte(TCA9548A_ADDRESS, (uint8_t)(1u << index)); }
static void select_init(void) {}
#else
static bool select_imu(uint8_t index)
{
    /* Selected AD0 low (0x68), all others high (0x69). */
    IMU_AD0_PORT = (uint8_t)((IMU_AD0_PORT & (uint8_t)~IMU_AD0_MASK) |
                             (IMU_AD0_MASK & (uint8_t)~(1u << index)));
    return true;
}
static void select_init(void)
{
    IMU_AD0_PORT |= IMU_AD0_MASK;
    IMU_AD0_DDR |= IMU_AD0_MASK;
}
#endif

uint8_t imu_init(void)
{
    select_init();
    uint8_t present = 0;
    for (uint8_t i = 0; i < IMU_COUNT; i++) {
        uint8_t who = 0;
        if (!select_imu(i) || !twi_write_register(MPU9250_ADDRESS, MPU9250_REG_PWR_MGMT_1, 0x01u) ||
            !twi_read_registers(MPU9250_ADDRESS, MPU9250_REG_WHO_AM_I, &who, 1) ||
            who != MPU9250_WHO_AM_I_VALUE) {
            continue;
        }
        bool configured =
            twi_write_register(MPU9250_ADDRESS, MPU9250_REG_CONFIG, MPU9250_DLPF_CFG) &&
            twi_write_register(MPU9250_ADDRESS, MPU9250_REG_GYRO_CONFIG, (uint8_t)(gyro_fs_sel[i] << 3)) &&
            twi_write_register(MPU9250_ADDRESS, MPU9250_REG_ACCEL_CONFIG, (uint8_t)(accel_fs_sel[i] << 3));
        if (configured) {
            present |= (uint8_t)(1u << i);
        }
    }
    return present;
}

bool imu_read(uint8_t index, int16_t out[IMU_AXES])
{
    uint8_t raw[MPU9250_BURST_LENGTH];
    if (!select_imu(index) || !twi_read_registers(MPU9250_ADDRESS, MPU9250_REG_ACCEL_XOUT_H, raw, sizeof raw)) {
        return false;
    }
    for (uint8_t axis = 0; axis < 3u; axis++) {
        /* Big-endian registers; bytes 6-7 are the temperature, skipped. */
        out[axis] = (int16_t)(((uint16_t)raw[2u * axis] << 8) | raw[2u * axis + 1u]);
        out[3u + axis] = (int16_t)(((uint16_t)raw[8u + 2u * axis] << 8) | raw[8u + 2u * axis + 1u]);
    }
    return true;
}
