/* Virtual Arduino Mega 2560 for the bench on libsimavr (Debian simavr 1.6).
 *
 * Loads the unmodified firmware .elf, emulates up to eight MPU-9250s on the TWI bus
 * (selected by their AD0 lines, or behind a TCA9548A), feeds the potentiometer
 * ADC inputs, exposes UART0 as byte queues and reports the motor outputs.
 * The caller steps it in slices of CPU cycles and runs the plant and sensor
 * models between slices (lockstep), so there is one plant model, in Python.
 * No allocation after vboard_open; every buffer has a fixed size. */
#ifndef VBOARD_H
#define VBOARD_H

#include <stddef.h>
#include <stdint.h>

/* What the board can wire (board_pins.h): IMUs on PA0-PA7 (or TCA9548A channels 0-7),
 * potentiometers on ADC0-ADC7, motors on OC4A-C then OC3A-C. A rig uses the first
 * n_imu / n_act of them; the caller marks the IMUs it does not have absent. */
#define VBOARD_IMU_COUNT 8
#define VBOARD_POT_COUNT 8
#define VBOARD_MOTOR_COUNT 6
#define VBOARD_UART_QUEUE_SIZE 65536

enum vboard_imu_select {
    VBOARD_SELECT_AD0 = 0,      /* IMU k answers 0x68 when PA(k-1) is low, 0x69 when high */
    VBOARD_SELECT_TCA9548A = 1, /* all at 0x68, IMU k on channel k-1 of a TCA9548A at 0x70 */
};

/* CPU states, as simavr's cpu_* values. */
enum vboard_cpu_state {
    VBOARD_CPU_LIMBO = 0,
    VBOARD_CPU_STOPPED,
    VBOARD_CPU_RUNNING,
    VBOARD_CPU_SLEEPING,
    VBOARD_CPU_STEP,
    VBOARD_CPU_STEP_DONE,
    VBOARD_CPU_DONE,
    VBOARD_CPU_CRASHED,
};

typedef struct {
    uint64_t starts;          /* START and repeated START conditions */
    uint64_t stops;
    uint64_t address_bytes;   /* SLA+R/W, acknowledged or not */
    uint64_t address_nacks;   /* no slave answered */
    uint64_t written_bytes;   /* data bytes master -> slave */
    uint64_t read_bytes;      /* data bytes slave -> master */
    uint64_t collisions;      /* more than one slave answered the same address */
    uint64_t simulated_wait_cycles; /* CPU cycles simavr spent per TWI operation */
    uint64_t imu_reads[VBOARD_IMU_COUNT]; /* burst reads starting at ACCEL_XOUT_H */
} vboard_i2c_stats_t;

typedef struct vboard vboard_t;

/* Called when the firmware starts a burst read at ACCEL_XOUT_H of IMU `imu`, before
 * the first byte is served: the caller can load fresh measurement registers then
 * (the sensor model runs once per read instead of once per slice). */
typedef void (*vboard_imu_read_callback_t)(void *context, int imu);

/* Returns NULL and fills error on failure (missing file, not an AVR ELF, ...). */
vboard_t *vboard_open(const char *elf_path, int imu_select, char *error, size_t error_len);
void vboard_close(vboard_t *board);

/* Runs until `cycles` more CPU cycles have elapsed (16 per microsecond) or the
 * CPU stops; returns the CPU state. */
int vboard_run_cycles(vboard_t *board, uint64_t cycles);
uint64_t vboard_cycle(const vboard_t *board);
/* Off (the default): simavr 1.6's own bus timing: every TWI operation completes after a fixed
 * 1 us bit (the caller corrects the rate from the I2C statistics), and a UART byte takes 11 bit
 * times (8N1 counted with a parity bit). On: as on silicon: the TWI at the bit rate TWBR and TWPS
 * set (clock stretching by the slaves is not modelled), a UART byte the bits UCSR0B/C frame it
 * with (10 for 8N1). */
void vboard_set_real_bus_timing(vboard_t *board, int on);
uint32_t vboard_frequency_hz(const vboard_t *board);

/* Bytes the firmware transmitted on UART0 since the last call. */
size_t vboard_uart_read(vboard_t *board, uint8_t *out, size_t capacity);
/* Queues bytes for the firmware's UART0 receiver; they arrive at the
 * configured baud rate. Returns how many were accepted. */
size_t vboard_uart_write(vboard_t *board, const uint8_t *data, size_t len);
/* Bytes the firmware transmitted that did not fit the queue (host too slow). */
uint64_t vboard_uart_dropped(const vboard_t *board);

/* Potentiometer input: the raw 10-bit value the ADC will convert. */
void vboard_set_pot_raw(vboard_t *board, int channel, uint16_t raw);
/* Potentiometer input as an analog level in 10-bit LSBs (fractions kept), for rigs whose
 * firmware oversamples: each conversion then sees the level plus the converter's noise
 * (vboard_set_adc_noise: rms in LSBs, seeded; 0 by default). vboard_set_pot_raw undoes it. */
void vboard_set_pot_analog(vboard_t *board, int channel, double level_lsb);
void vboard_set_adc_noise(vboard_t *board, double rms_lsb, uint64_t seed);
/* MPU-9250 measurement registers 0x3B-0x48 from accel xyz, temperature, gyro xyz. */
void vboard_set_imu(vboard_t *board, int imu, const int16_t accel_gyro[6], int16_t temperature_raw);
/* Marks an IMU absent (it never acknowledges) or present. */
void vboard_set_imu_read_callback(vboard_t *board, vboard_imu_read_callback_t callback, void *context);
void vboard_set_imu_present(vboard_t *board, int imu, int present);
uint8_t vboard_imu_register(const vboard_t *board, int imu, uint8_t reg);

/* Motor outputs: OCR4A/B/C then OCR3A/B/C duty (phase-correct PWM makes no pin edges in
 * simavr 1.6, so the compare registers are read) and PORTC direction bits. */
void vboard_get_motors(const vboard_t *board, uint16_t duty[VBOARD_MOTOR_COUNT], uint8_t *direction_bits);
void vboard_get_i2c_stats(const vboard_t *board, vboard_i2c_stats_t *out);
/* One byte of the CPU's data space (registers, I/O, SRAM), for tests. */
uint8_t vboard_read_data(const vboard_t *board, uint16_t address);
/* Program counter (byte address), for statistical profiling of the firmware. */
uint32_t vboard_pc(const vboard_t *board);

#endif
