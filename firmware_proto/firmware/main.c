/* Bench firmware for the Arduino Mega 2560: samples the actuator potentiometers and the
 * rig's MPU-9250s (RIG_IMU_COUNT, RIG_ACTUATOR_COUNT from the generated rig_config.h) at
 * the configured period, runs the length controller and the work of the configured
 * Table 2 row, and streams SAMPLE or SAMPLE_POTS (+ ONBOARD) frames over UART0, their
 * arrays sized by the rig (protocol 2.0). The on-board estimators (rows 5-7) are the rig
 * kind's, behind onboard.h (RIG_ONBOARD_ESTIMATORS); a rig without them refuses those rows. */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "clock.h"
#include "imu.h"
#include "link.h"
#include "motors.h"
#include "onboard.h"
#include "pots.h"
#include "proto_messages.h"
#include "rig_config.h"
#include "twi.h"
#include "uart0.h"
#include "work_modes.h"
#ifdef PROFILE_PAPER
#include "link_text.h"
#endif

#define FW_VERSION_MAJOR 0u
#define FW_VERSION_MINOR 1u
#define FW_VERSION_PATCH 0u
#define MIN_PERIOD_US 100u
/* the enums and bit-fields of messages.toml, as proto_messages.h generates them */
#define SENSOR_MASK_IMUS ((uint16_t)((1u << IMU_COUNT) - 1u))
#define SENSOR_MASK_POTS PROTO_SENSOR_MASK_POTS
#define SENSOR_MASK_ALL ((uint16_t)(SENSOR_MASK_IMUS | SENSOR_MASK_POTS))
#define STATE_WATCHDOG_STOPPED PROTO_SAMPLE_STATE_WATCHDOG
#define STATE_OVERRAN PROTO_SAMPLE_STATE_OVERRUN
#define NACK_UNKNOWN_ID PROTO_NACK_REASON_UNKNOWN_ID
#define NACK_BAD_LENGTH PROTO_NACK_REASON_BAD_LENGTH
#define NACK_BAD_VALUE PROTO_NACK_REASON_BAD_VALUE
#define NACK_BUSY PROTO_NACK_REASON_BUSY
#define DEVICE_KIND_HARDWARE PROTO_DEVICE_KIND_HARDWARE
#define DEVICE_KIND_VIRTUAL_BOARD PROTO_DEVICE_KIND_VBOARD
/* payload bytes of this rig's frames (PROTOCOL.md section 1): what a sample waits TX room for */
#define SAMPLE_PAYLOAD_LEN (7u + 12u * IMU_COUNT + 3u * POT_COUNT)
#define SAMPLE_POTS_PAYLOAD_LEN (7u + 3u * POT_COUNT)
#if RIG_ONBOARD_ESTIMATORS
#define ONBOARD_PAYLOAD_LEN (8u + 4u * (ONBOARD_ANGLE_COUNT + ONBOARD_POSE_COUNT))
#else
#define ONBOARD_PAYLOAD_LEN 0u
#endif
/* When a sample's SAMPLE and ONBOARD frames fill more than half the TX ring, a sample that
 * waited for room for them before its work (schedule) would wait for the previous sample's
 * frames to drain: the estimator's time and the frames' wire time would add up. Such a rig
 * (the 6-UPS's 7 IMUs) waits after the work instead, when the previous frames have drained
 * behind its bus reads and estimator. The planar rig's frames never fill half the ring (its
 * loop is as before), nor do the frames of rows without ONBOARD. */
#if RIG_ONBOARD_ESTIMATORS && !defined(PROFILE_PAPER) && \
    LINK_WIRE_SIZE(SAMPLE_PAYLOAD_LEN) + LINK_WIRE_SIZE(ONBOARD_PAYLOAD_LEN) > (UART0_TX_BUFFER_SIZE - 1u) / 2u
#define ONBOARD_WAITS_AFTER_WORK 1
#else
#define ONBOARD_WAITS_AFTER_WORK 0
#endif

#if RIG_ONBOARD_ESTIMATORS && (ONBOARD_ANGLE_COUNT > PROTO_ONBOARD_MAX_N_ANGLE || ONBOARD_POSE_COUNT > PROTO_ONBOARD_MAX_N_POSE)
#error "the kind's on-board angles and pose do not fit ONBOARD (messages.toml)"
#endif
#if IMU_COUNT > PROTO_SAMPLE_MAX_N_IMU || POT_COUNT > PROTO_SAMPLE_MAX_N_ACT || MOTOR_COUNT != POT_COUNT
#error "the rig's IMU and actuator counts do not fit SAMPLE (messages.toml)"
#endif

/* The virtual board ties A15 (PK7) to ground; on a real bench it is left open and
 * the pull-up reads 1. INFO.device_kind reports which board runs this image. */
#define BOARD_STRAP_PIN PINK
#define BOARD_STRAP_PORT PORTK
#define BOARD_STRAP_BIT PK7

static uint32_t eeprom_boot_count EEMEM;

static struct {
    uint32_t period_us;
    uint16_t sensor_mask;
    uint8_t work_mode;
    uint16_t watchdog_ms;
} config = {10000u, SENSOR_MASK_ALL, WORK_MODE_LENGTHS_IMUS_CONTROL, 0u};

static struct {
    bool streaming;
    uint32_t next_due_us;
    uint32_t work_end_us;
    uint32_t previous_t_us;
    bool have_previous;
    int32_t target_um[MOTOR_COUNT];
    bool targets_set;
    uint32_t last_rx_us;
    bool watchdog_stopped;
} run;

static struct {
    uint32_t loop_overruns;
    uint32_t watchdog_trips;
    uint32_t samples_sent;
} counters;

static uint16_t imu_present_mask;
static uint8_t device_kind;
static uint32_t boot_id;

static void nack(const proto_frame_t *frame, uint8_t reason)
{
    proto_nack_t m = {.acked_id = frame->msg_id, .acked_seq = frame->seq, .reason = reason};
    uint8_t payload[PROTO_NACK_PAYLOAD_MAX];
    link_send(PROTO_ID_NACK, payload, proto_nack_encode(&m, payload));
}

static void ack_if_requested(const proto_frame_t *frame)
{
    if (!(frame->flags & PROTO_FLAG_ACK_REQUESTED)) {
        return;
    }
    proto_ack_t m = {.acked_id = frame->msg_id, .acked_seq = frame->seq};
    uint8_t payload[PROTO_ACK_PAYLOAD_MAX];
    link_send(PROTO_ID_ACK, payload, proto_ack_encode(&m, payload));
}

static void send_info(void)
{
    proto_info_t m;
    memset(&m, 0, sizeof m);
    m.proto_major = PROTO_MAJOR;
    m.proto_minor = PROTO_MINOR;
    m.schema_hash = PROTO_SCHEMA_HASH;
    m.fw_version[0] = FW_VERSION_MAJOR;
    m.fw_version[1] = FW_VERSION_MINOR;
    m.fw_version[2] = FW_VERSION_PATCH;
    m.boot_id = boot_id;
    static const char rig_id[] = RIG_ID;
    memcpy(m.rig_id, rig_id, sizeof rig_id - 1u < sizeof m.rig_id ? sizeof rig_id - 1u : sizeof m.rig_id);
    m.imu_count = IMU_COUNT;
    m.act_count = POT_COUNT;
    m.sensor_mask = (uint16_t)(imu_present_mask | SENSOR_MASK_POTS);
    m.device_kind = device_kind;
    m.min_period_us = MIN_PERIOD_US;
    uint8_t payload[PROTO_INFO_PAYLOAD_MAX];
    link_send(PROTO_ID_INFO, payload, proto_info_encode(&m, payload));
}

static void send_status(void)
{
    link_counters_t link = link_counters();
    proto_status_t m = {
        .uptime_us = clock_now_us(),
        .rx_crc_errors = link.rx_crc_errors,
        .rx_framing_errors = link.rx_framing_errors + uart0_rx_errors(),
        .tx_frames_skipped = link.tx_frames_skipped,
        .loop_overruns = counters.loop_overruns,
        .i2c_errors = twi_errors(),
        .watchdog_trips = counters.watchdog_trips,
        .samples_sent = counters.samples_sent,
    };
    uint8_t payload[PROTO_STATUS_PAYLOAD_MAX];
    link_send(PROTO_ID_STATUS, payload, proto_status_encode(&m, payload));
}

static void send_log(uint8_t level, const char *text)
{
    proto_log_t m = {.level = level, .text_len = (uint8_t)strlen(text)};
    memcpy(m.text, text, m.text_len);
    uint8_t payload[PROTO_LOG_PAYLOAD_MAX];
    link_send(PROTO_ID_LOG, payload, proto_log_encode(&m, payload));
}

static void start_streaming(void)
{
#if RIG_ONBOARD_ESTIMATORS
    onboard_reset();
#endif
    run.have_previous = false;
    uint32_t now = clock_now_us();
    run.next_due_us = now + config.period_us;
    run.work_end_us = now;
    run.streaming = true;
#ifdef PROFILE_PAPER
    pots_set_continuous(false); /* analogRead: one conversion after the other, when asked */
#else
    /* rows without IMU reads have no bus time to hide the conversions behind */
    pots_set_continuous(!work_mode_reads_imus(config.work_mode));
#endif
}

static void handle_frame(const proto_frame_t *frame)
{
    run.last_rx_us = clock_now_us();
    run.watchdog_stopped = false;
    switch (frame->msg_id) {
    case PROTO_ID_PING: {
        proto_ping_t ping;
        if (!proto_ping_decode(&ping, frame->payload, frame->payload_len)) {
            nack(frame, NACK_BAD_LENGTH);
            return;
        }
        ack_if_requested(frame);
        proto_pong_t pong = {.host_time_us = ping.host_time_us, .device_time_us = clock_now_us()};
        uint8_t payload[PROTO_PONG_PAYLOAD_MAX];
        link_send(PROTO_ID_PONG, payload, proto_pong_encode(&pong, payload));
        return;
    }
    case PROTO_ID_GET_INFO:
        ack_if_requested(frame);
        send_info();
        return;
    case PROTO_ID_GET_STATUS:
        ack_if_requested(frame);
        send_status();
        return;
    case PROTO_ID_CONFIGURE: {
        proto_configure_t m;
        if (!proto_configure_decode(&m, frame->payload, frame->payload_len)) {
            nack(frame, NACK_BAD_LENGTH);
        } else if (run.streaming) {
            nack(frame, NACK_BUSY);
        } else if (m.period_us < MIN_PERIOD_US || !work_mode_valid(m.work_mode) || m.sensor_mask == 0 ||
                   (m.sensor_mask & (uint16_t)~SENSOR_MASK_ALL)) {
            nack(frame, NACK_BAD_VALUE);
        } else {
            config.period_us = m.period_us;
            config.sensor_mask = m.sensor_mask;
            config.work_mode = m.work_mode;
            config.watchdog_ms = m.watchdog_ms;
            ack_if_requested(frame);
        }
        return;
    }
    case PROTO_ID_START:
        if (!run.streaming) {
            start_streaming();
        }
        ack_if_requested(frame);
        return;
    case PROTO_ID_STOP:
        run.streaming = false;
        motors_stop();
        ack_if_requested(frame);
        return;
    case PROTO_ID_SET_TARGETS: {
        proto_set_targets_t m;
        if (!proto_set_targets_decode(&m, frame->payload, frame->payload_len) || m.n_act != MOTOR_COUNT) {
            nack(frame, NACK_BAD_LENGTH); /* a SET_TARGETS for another rig (PROTOCOL.md section 6) */
            return;
        }
        for (uint8_t i = 0; i < MOTOR_COUNT; i++) {
            int32_t t = (int32_t)m.length_um[i];
            if (m.length_um[i] > 0x7FFFFFFFul || control_clamp_target_um(i, t) != t) {
                nack(frame, NACK_BAD_VALUE);
                return;
            }
        }
        for (uint8_t i = 0; i < MOTOR_COUNT; i++) {
            run.target_um[i] = (int32_t)m.length_um[i];
        }
        run.targets_set = true;
        ack_if_requested(frame);
        return;
    }
    default:
        /* a valid frame of a device-to-host message is not a command */
        nack(frame, NACK_UNKNOWN_ID);
        return;
    }
}

static void check_watchdog(void)
{
    if (config.watchdog_ms == 0 || run.watchdog_stopped) {
        return;
    }
    if (clock_now_us() - run.last_rx_us > (uint32_t)config.watchdog_ms * 1000ul) {
        run.watchdog_stopped = true;
        counters.watchdog_trips++;
        motors_stop();
    }
}

#if RIG_ONBOARD_ESTIMATORS
static float nan_f(void) { return NAN; }
#endif

/* Avalanche mixer (the 32-bit finaliser of MurmurHash3): nearby inputs give
 * unrelated boot ids. */
static uint32_t mix32(uint32_t h)
{
    h ^= h >> 16;
    h *= 0x85EBCA6Bul;
    h ^= h >> 13;
    h *= 0xC2B2AE35ul;
    h ^= h >> 16;
    return h;
}

/* A stream whose samples read no IMU sends SAMPLE_POTS: 12 bytes per IMU shorter, so rows 1, 3
 * and 7 are not bound by the 1 Mbaud link (PROTOCOL.md section 7). Fixed per CONFIGURE. */
static bool sends_sample_pots(void)
{
    return !work_mode_reads_imus(config.work_mode) || (config.sensor_mask & SENSOR_MASK_IMUS) == 0u;
}

#ifdef PROFILE_PAPER
/* The paper profile's line per sample: Table 2's displayed data (link_text.h). */
#if RIG_ONBOARD_ESTIMATORS
static void print_sample(uint8_t mode, const proto_sample_t *s, const float *length_mm, const proto_onboard_t *onboard,
                         uint32_t dt_us)
#else
static void print_sample(uint8_t mode, const proto_sample_t *s, const float *length_mm, uint32_t dt_us)
#endif
{
    if (work_mode_reads_imus(mode) && !work_mode_sends_onboard(mode)) {
        /* rows 2 and 4: per IMU accelerometer x, y, z (g) and gyroscope z (deg/s), in float as an
         * Arduino MPU-9250 library hands them to the sketch (16384 LSB/g, 131 LSB/(deg/s) at FS_SEL 0) */
        static const uint8_t accel_fs[IMU_COUNT] = RIG_IMU_ACCEL_FS_SEL;
        static const uint8_t gyro_fs[IMU_COUNT] = RIG_IMU_GYRO_FS_SEL;
        for (uint8_t i = 0; i < IMU_COUNT; i++) {
            for (uint8_t a = 0; a < 4u; a++) {
                if (i || a) {
                    text_separator();
                }
                float raw = (float)s->imu[IMU_AXES * i + (a < 3u ? a : 5u)];
                text_float(a < 3u ? raw * (float)(1u << accel_fs[i]) / 16384.0f : raw * (float)(1u << gyro_fs[i]) / 131.0f);
            }
        }
        text_end_line();
        return;
    }
#if RIG_ONBOARD_ESTIMATORS
    if (onboard) {
        bool pose = work_mode_lls(mode) || work_mode_nr(mode);
        const float *values = pose ? onboard->pose : onboard->angle_deg;
        uint8_t n = pose ? ONBOARD_POSE_COUNT : ONBOARD_ANGLE_COUNT;
        for (uint8_t j = 0; j < n; j++) {
            text_float(values[j]);
            text_separator();
        }
        text_int((int32_t)dt_us);
        text_end_line();
        return;
    }
#endif
    /* rows 1 and 3: the lengths */
    for (uint8_t i = 0; i < POT_COUNT; i++) {
        text_float(length_mm[i]);
        text_separator();
    }
    text_int((int32_t)dt_us);
    text_end_line();
}
#endif

static void sample(uint32_t t_us, bool overran)
{
    proto_sample_t s;
    /* Only the rig's part of the arrays is sent, and only what is not measured is cleared:
     * clearing the struct (sized for the protocol's maxima) costs cycles the loop needs. */
    memset(s.drive, 0, sizeof s.drive[0] * MOTOR_COUNT);
    s.t_us = t_us;
    s.n_imu = IMU_COUNT;
    s.n_act = POT_COUNT;
    uint8_t mode = config.work_mode;
    uint16_t mask = config.sensor_mask;
    bool read_pots = work_mode_reads_pots(mode) && (mask & SENSOR_MASK_POTS);
    bool read_imus = work_mode_reads_imus(mode);

#ifndef PROFILE_PAPER
    if (read_pots) {
        pots_start(); /* converts while the IMUs are read (no effect when continuous) */
    }
#endif
    uint16_t valid = 0;
    if (read_imus) {
        for (uint8_t i = 0; i < IMU_COUNT; i++) {
            /* imu_read writes its registers only when the read succeeds */
            if ((mask & (1u << i)) && imu_read(i, &s.imu[IMU_AXES * i])) {
                valid |= (uint16_t)(1u << i);
            } else {
                memset(&s.imu[IMU_AXES * i], 0, sizeof s.imu[0] * IMU_AXES);
            }
        }
    } else if (!sends_sample_pots()) {
        memset(s.imu, 0, sizeof s.imu[0] * IMU_AXES * IMU_COUNT);
    } /* else a SAMPLE_POTS is sent: the IMU registers are not */
    if (read_pots) {
#ifdef PROFILE_PAPER
        pots_start(); /* the sketch's analogRead calls came after its IMU reads */
#endif
        pots_read(s.pot);
    } else {
        memset(s.pot, 0, sizeof s.pot[0] * POT_COUNT);
    }

    /* Row 1's "length measurement": raw counts scaled to lengths (architecture:
     * length_mm = min_length_mm + raw / 1023 * stroke_mm), here in micrometres. */
    static const int32_t min_um[MOTOR_COUNT] = RIG_ACTUATOR_MIN_LENGTH_UM;
    static const int32_t um_per_count_q8[MOTOR_COUNT] = RIG_ACTUATOR_UM_PER_COUNT_Q8;
    int32_t length_um[MOTOR_COUNT];
#ifdef PROFILE_PAPER
    /* float math, as the sketch scaled analogRead: length = min + raw * (stroke / 1023) */
    static const float min_mm[MOTOR_COUNT] = RIG_ACTUATOR_MIN_LENGTH_MM;
    static const float mm_per_count[MOTOR_COUNT] = RIG_ACTUATOR_MM_PER_COUNT;
    float length_mm[MOTOR_COUNT];
    for (uint8_t i = 0; i < MOTOR_COUNT; i++) {
        length_mm[i] = min_mm[i] + (float)s.pot[i] * mm_per_count[i];
        length_um[i] = (int32_t)(length_mm[i] * 1000.0f + 0.5f);
    }
    (void)min_um;
    (void)um_per_count_q8;
#else
    for (uint8_t i = 0; i < MOTOR_COUNT; i++) {
        /* integer micrometres for the controller (Q8 scale: < 2 um error over the stroke) */
        length_um[i] = min_um[i] + (int32_t)(((uint32_t)s.pot[i] * (uint32_t)um_per_count_q8[i] + 128u) >> 8);
    }
#endif

    if (work_mode_controls(mode) && read_pots && run.targets_set && !run.watchdog_stopped) {
        for (uint8_t i = 0; i < MOTOR_COUNT; i++) {
            s.drive[i] = control_drive(i, run.target_um[i], length_um[i]);
        }
        motors_apply(s.drive);
    } else {
        motors_stop();
    }

    uint16_t state = valid;
    if (run.watchdog_stopped) {
        state |= STATE_WATCHDOG_STOPPED;
    }
    if (overran) {
        state |= STATE_OVERRAN;
    }
    s.state = state;

#if RIG_ONBOARD_ESTIMATORS
    proto_onboard_t onboard;
    bool send_onboard = work_mode_sends_onboard(mode);
    if (send_onboard) {
        uint32_t work_start_us = clock_now_us();
        onboard.t_us = t_us;
        onboard.work_mode = mode;
        onboard.n_angle = ONBOARD_ANGLE_COUNT;
        onboard.n_pose = ONBOARD_POSE_COUNT;
        for (uint8_t j = 0; j < ONBOARD_ANGLE_COUNT; j++) {
            onboard.angle_deg[j] = nan_f();
        }
        for (uint8_t j = 0; j < ONBOARD_POSE_COUNT; j++) {
            onboard.pose[j] = nan_f();
        }
        work_filter_t filter = work_mode_filter(mode);
        if (filter != WORK_FILTER_NONE && (valid & SENSOR_MASK_IMUS) == SENSOR_MASK_IMUS) {
            /* dt as the host computes it: sample spacing, clamped to [0, max_dt] */
            float dt_s = 0.0f;
            if (run.have_previous) {
                dt_s = (float)(t_us - run.previous_t_us) * 1e-6f;
                if (dt_s > RIG_MAX_DT_S) {
                    dt_s = RIG_MAX_DT_S;
                }
            }
            onboard_orientation(filter, work_mode_lls(mode), s.imu, dt_s, onboard.angle_deg, onboard.pose);
        }
        if (work_mode_nr(mode) && read_pots) {
            onboard_nr(s.pot, onboard.pose);
        }
        uint32_t spent = clock_now_us() - work_start_us;
        onboard.compute_us = spent > 0xFFFFu ? 0xFFFFu : (uint16_t)spent;
    }
#else
    const bool send_onboard = false; /* rows 5-7 are refused by CONFIGURE */
#endif
#ifdef PROFILE_PAPER
    uint32_t dt_us = run.have_previous ? t_us - run.previous_t_us : 0u;
#endif
    run.previous_t_us = t_us;
    run.have_previous = true;

#ifdef PROFILE_PAPER
    counters.samples_sent++;
#if RIG_ONBOARD_ESTIMATORS
    print_sample(mode, &s, length_mm, send_onboard ? &onboard : NULL, dt_us);
#else
    print_sample(mode, &s, length_mm, dt_us);
#endif
    return;
#endif
#if ONBOARD_WAITS_AFTER_WORK
    if (send_onboard) {
        uint16_t needed = (uint16_t)(LINK_WIRE_SIZE(ONBOARD_PAYLOAD_LEN) +
                                     (sends_sample_pots() ? LINK_WIRE_SIZE(SAMPLE_POTS_PAYLOAD_LEN)
                                                          : LINK_WIRE_SIZE(SAMPLE_PAYLOAD_LEN)));
        while (uart0_tx_free() < needed) {
        }
    }
#endif
    uint8_t *payload = link_payload();
    bool sent;
    if (sends_sample_pots()) {
        proto_sample_pots_t p;
        p.t_us = s.t_us;
        p.n_act = s.n_act;
        memcpy(p.pot, s.pot, sizeof p.pot);
        memcpy(p.drive, s.drive, sizeof p.drive);
        p.state = s.state;
        sent = link_finish(PROTO_ID_SAMPLE_POTS, proto_sample_pots_encode(&p, payload));
    } else {
        sent = link_finish(PROTO_ID_SAMPLE, proto_sample_encode(&s, payload));
    }
    if (sent) {
        counters.samples_sent++;
    }
#if RIG_ONBOARD_ESTIMATORS
    if (send_onboard) {
        payload = link_payload();
        link_finish(PROTO_ID_ONBOARD, proto_onboard_encode(&onboard, payload));
    }
#else
    (void)send_onboard;
#endif
}

static void schedule(void)
{
    if (!run.streaming) {
        return;
    }
    uint32_t now = clock_now_us();
    if ((int32_t)(now - run.next_due_us) < 0) {
        return;
    }
    /* A sample waits for room for its frames instead of being dropped: a loop
     * bound by the 1 Mbaud link then slows down and reports overruns. */
#ifndef PROFILE_PAPER
    uint16_t needed = sends_sample_pots() ? (uint16_t)LINK_WIRE_SIZE(SAMPLE_POTS_PAYLOAD_LEN)
                                          : (uint16_t)LINK_WIRE_SIZE(SAMPLE_PAYLOAD_LEN);
    if (work_mode_sends_onboard(config.work_mode)) {
        /* with ONBOARD_WAITS_AFTER_WORK, sample() waits for the room before it sends */
        needed = ONBOARD_WAITS_AFTER_WORK ? 0u : (uint16_t)(needed + LINK_WIRE_SIZE(ONBOARD_PAYLOAD_LEN));
    }
    if (uart0_tx_free() < needed) {
        return;
    }
#endif /* the paper profile's printing waits byte by byte instead (link_text.c) */
    /* The previous period overran if its work ended after this sample was due. */
    bool overran = (int32_t)(run.work_end_us - run.next_due_us) > 0 || (int32_t)(now - run.next_due_us) > (int32_t)config.period_us;
    if (overran) {
        counters.loop_overruns++;
    }
    sample(now, overran);
    run.next_due_us = (overran ? now : run.next_due_us) + config.period_us;
    run.work_end_us = clock_now_us();
}

static uint8_t read_board_strap(void)
{
    BOARD_STRAP_PORT |= (uint8_t)(1u << BOARD_STRAP_BIT); /* pull-up */
    for (volatile uint8_t i = 0; i < 50u; i++) {
    }
    return (BOARD_STRAP_PIN & (1u << BOARD_STRAP_BIT)) ? DEVICE_KIND_HARDWARE : DEVICE_KIND_VIRTUAL_BOARD;
}

int main(void)
{
    /* A watchdog reset leaves WDRF set and the watchdog running at its shortest timeout;
     * clear both before the (slow) initialisation. */
    MCUSR = 0;
    wdt_disable();
    device_kind = read_board_strap();
    uint32_t boots = eeprom_read_dword(&eeprom_boot_count) + 1u;
    eeprom_write_dword(&eeprom_boot_count, boots);
    clock_init();
    uart0_init();
    twi_init();
    pots_init();
    motors_init();
    link_init();
    sei();
    imu_present_mask = imu_init();
    /* boot_id: the EEPROM boot counter mixed with the time imu_init took (I2C
     * timing and ADC noise differ between boots on hardware). */
    boot_id = mix32(boots ^ (clock_now_us() << 8) ^ ((uint32_t)ADCW << 20));
    run.last_rx_us = clock_now_us();
    send_log(1u, "boot");
    /* Hardware watchdog: if the main loop ever stops (a firmware fault), the MCU resets and
     * its pins float, which stops the motors; the link watchdog cannot act then. The longest
     * loop iteration (row 7's first, 20-iteration Newton-Raphson) is ~40 ms. */
    wdt_enable(WDTO_250MS);

    for (;;) {
        wdt_reset();
        proto_frame_t frame;
        while (link_poll(&frame)) {
            handle_frame(&frame);
        }
        check_watchdog();
        schedule();
    }
}
