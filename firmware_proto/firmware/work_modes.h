/* Work modes: the rows of the paper's Table 2, as CONFIGURE.work_mode codes.
 *   1 lengths | 2 IMUs | 3 = 1 + control | 4 = 1 + 2 + control
 *   0x5A/5B/5C = 4 + raw angles / complementary / Kalman
 *   0x6A/6B/6C = 5x + LLS pose | 7 = 3 + Newton-Raphson pose */
#ifndef WORK_MODES_H
#define WORK_MODES_H

#include <stdbool.h>
#include <stdint.h>

#include "rig_config.h"

#define WORK_MODE_LENGTHS 1u
#define WORK_MODE_IMUS 2u
#define WORK_MODE_LENGTHS_CONTROL 3u
#define WORK_MODE_LENGTHS_IMUS_CONTROL 4u
#define WORK_MODE_NR 7u

typedef enum { WORK_FILTER_NONE, WORK_FILTER_RAW, WORK_FILTER_COMPLEMENTARY, WORK_FILTER_KALMAN } work_filter_t;

/* Rows 5-7 need the on-board estimators, which only the planar 3-RPR's firmware has. */
static inline bool work_mode_valid(uint8_t mode)
{
    return (mode >= 1u && mode <= 4u) ||
           (RIG_ONBOARD_ESTIMATORS && (mode == 7u || (mode >= 0x5Au && mode <= 0x5Cu) || (mode >= 0x6Au && mode <= 0x6Cu)));
}

static inline bool work_mode_is_row56(uint8_t mode) { return (mode >= 0x5Au && mode <= 0x5Cu) || (mode >= 0x6Au && mode <= 0x6Cu); }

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
    return (work_filter_t)(WORK_FILTER_RAW + (mode & 0x0Fu) - 0x0Au);
}

static inline bool work_mode_lls(uint8_t mode) { return mode >= 0x6Au && mode <= 0x6Cu; }

static inline bool work_mode_nr(uint8_t mode) { return mode == WORK_MODE_NR; }

static inline bool work_mode_sends_onboard(uint8_t mode) { return work_mode_is_row56(mode) || mode == WORK_MODE_NR; }

#endif
