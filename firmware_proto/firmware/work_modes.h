/* Work modes: the rows of the paper's Table 2, as CONFIGURE.work_mode codes. The codes are
 * declared once, in messages.toml's WorkMode enum (PROTO_WORK_MODE_* in proto_messages.h);
 * this header only says what each row does. */
#ifndef WORK_MODES_H
#define WORK_MODES_H

#include <stdbool.h>
#include <stdint.h>

#include "proto_messages.h"
#include "rig_config.h"

#define WORK_MODE_LENGTHS PROTO_WORK_MODE_LENGTHS
#define WORK_MODE_IMUS PROTO_WORK_MODE_IMUS
#define WORK_MODE_LENGTHS_CONTROL PROTO_WORK_MODE_LENGTHS_CONTROL
#define WORK_MODE_LENGTHS_IMUS_CONTROL PROTO_WORK_MODE_LENGTHS_IMUS_CONTROL
#define WORK_MODE_NR PROTO_WORK_MODE_NR

typedef enum { WORK_FILTER_NONE, WORK_FILTER_RAW, WORK_FILTER_COMPLEMENTARY, WORK_FILTER_KALMAN } work_filter_t;

static inline bool work_mode_lls(uint8_t mode)
{
    return mode >= PROTO_WORK_MODE_LLS_RAW && mode <= PROTO_WORK_MODE_LLS_KALMAN;
}

static inline bool work_mode_is_row56(uint8_t mode)
{
    return (mode >= PROTO_WORK_MODE_RAW_ANGLES && mode <= PROTO_WORK_MODE_KALMAN) || work_mode_lls(mode);
}

/* Rows 5-6 (the IMU angles) exist wherever the kind's on-board estimators do, unless the rig's
 * header says otherwise: a loop file's firmware has row 7 alone (RIG_ONBOARD_ORIENTATION 0). */
#ifndef RIG_ONBOARD_ORIENTATION
#define RIG_ONBOARD_ORIENTATION RIG_ONBOARD_ESTIMATORS
#endif

/* Rows 5-7 need the kind's on-board estimators (onboard.h); a rig without them refuses those rows. */
static inline bool work_mode_valid(uint8_t mode)
{
    return (mode >= WORK_MODE_LENGTHS && mode <= WORK_MODE_LENGTHS_IMUS_CONTROL) ||
           (RIG_ONBOARD_ESTIMATORS && (mode == WORK_MODE_NR || (RIG_ONBOARD_ORIENTATION && work_mode_is_row56(mode))));
}

static inline bool work_mode_reads_pots(uint8_t mode) { return mode != WORK_MODE_IMUS; }

static inline bool work_mode_reads_imus(uint8_t mode)
{
    return mode == WORK_MODE_IMUS || mode == WORK_MODE_LENGTHS_IMUS_CONTROL || work_mode_is_row56(mode);
}

static inline bool work_mode_controls(uint8_t mode) { return mode >= WORK_MODE_LENGTHS_CONTROL; }

static inline work_filter_t work_mode_filter(uint8_t mode)
{
    if (!work_mode_is_row56(mode)) {
        return WORK_FILTER_NONE;
    }
    /* 5a/6a raw, 5b/6b complementary, 5c/6c Kalman: the low hex digit, as the paper's row letters */
    return (work_filter_t)(WORK_FILTER_RAW + (mode & 0x0Fu) - (PROTO_WORK_MODE_RAW_ANGLES & 0x0Fu));
}

static inline bool work_mode_nr(uint8_t mode) { return mode == WORK_MODE_NR; }

static inline bool work_mode_sends_onboard(uint8_t mode) { return work_mode_is_row56(mode) || mode == WORK_MODE_NR; }

#endif
