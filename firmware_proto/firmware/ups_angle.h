/* The angle of a unit vector on the AVR without a division, for the 6-UPS's on-board
 * estimators (estimators_6ups.c, estimators_6ups_pose.c): ups_angle(s, c) = atan2(s, c) for
 * s^2 + c^2 = 1, with atan2f's range and signed zeros. Within 2.5 ulp of the exact angle of its
 * float inputs when they are a float-rounded unit vector (numpy's float atan2 is within 3.3), plus
 * |s^2 + c^2 - 1| / 2 relative for a small angle (no division normalises the vector): 4.1e-7 rad
 * at most for |s^2 + c^2 - 1| <= 1e-6. tests/firmware/test_ups_angle.py checks both against
 * atan2 in double on the host over a dense grid, compiled from this header. Every angle the
 * estimators give has its sine and cosine already (the pose needs them), so acosf (154 us on the
 * AVR) and atan2f (187 us) are replaced by a table step and a short series (68 us).
 *
 * Method: fold (s, c) into the first octant, a = min(|s|, |c|) <= 1/sqrt 2, b = max; take the
 * table angle t_i = asin(i/32) nearest a (i = a rounded to 1/32, by one float addition); then
 * r = a cos t_i - b sin t_i = sin(theta - t_i), |r| <= 1/64 / cos(pi/4) < 0.023, and
 * theta - t_i = asin r = r + r^3/6 + 3 r^5/40 + ..., whose third term is below 2e-8 of r:
 * dropped. Unfolding adds the octant's multiple of pi/2. Header only: everything is inline. */
#ifndef UPS_ANGLE_H
#define UPS_ANGLE_H

#include <math.h>
#include <stdbool.h>
#include <stdint.h>

#if defined(__AVR__)
#include <avr/pgmspace.h>
#define UPS_ANGLE_READ(p) pgm_read_float(p)
#else
#define PROGMEM
#define UPS_ANGLE_READ(p) (*(p))
#endif

#define UPS_ANGLE_TABLE_LAST 23u /* round(32 / sqrt 2) = 23 */
/* a + 1.5 * 2^18 has a float ulp of 1/32: the sum is a rounded to 1/32, its low mantissa bits
 * the index (a < 2^17) */
#define UPS_ANGLE_GRID_ROUND 393216.0f

/* per i: sin t_i = i / 32, cos t_i, t_i = asin(i / 32), rounded to float (9 digits) */
static const float ups_angle_table[UPS_ANGLE_TABLE_LAST + 1u][3] PROGMEM = {
    {0.0f, 1.0f, 0.0f}, /* 0 */
    {0.03125f, 0.9995116f, 0.0312550887f}, /* 1 */
    {0.0625f, 0.998044968f, 0.0625407621f}, /* 2 */
    {0.09375f, 0.995595753f, 0.093887873f}, /* 3 */
    {0.125f, 0.992156744f, 0.125327826f}, /* 4 */
    {0.15625f, 0.987717569f, 0.156892866f}, /* 5 */
    {0.1875f, 0.982264578f, 0.18861638f}, /* 6 */
    {0.21875f, 0.975780964f, 0.220533267f}, /* 7 */
    {0.25f, 0.968245864f, 0.252680242f}, /* 8 */
    {0.28125f, 0.959634542f, 0.285096437f}, /* 9 */
    {0.3125f, 0.949917734f, 0.317823708f}, /* 10 */
    {0.34375f, 0.939061224f, 0.350907356f}, /* 11 */
    {0.375f, 0.927024782f, 0.384396762f}, /* 12 */
    {0.40625f, 0.913761973f, 0.418346375f}, /* 13 */
    {0.4375f, 0.89921844f, 0.452816606f}, /* 14 */
    {0.46875f, 0.883330882f, 0.487875134f}, /* 15 */
    {0.5f, 0.866025388f, 0.52359879f}, /* 16 */
    {0.53125f, 0.847215116f, 0.560075283f}, /* 17 */
    {0.5625f, 0.826797307f, 0.597406387f}, /* 18 */
    {0.59375f, 0.804649591f, 0.635711312f}, /* 19 */
    {0.625f, 0.780624747f, 0.675131559f}, /* 20 */
    {0.65625f, 0.754543543f, 0.715838075f}, /* 21 */
    {0.6875f, 0.726184368f, 0.758040786f}, /* 22 */
    {0.71875f, 0.695268631f, 0.802002788f}, /* 23 */
};

typedef union {
    float f;
    uint32_t u;
} ups_float_bits_t;

static inline float ups_angle(float s, float c)
{
    /* the sign bits, and non-negative floats ordered as their bit patterns: no float call
     * (avr-libc's signbit is a function) */
    ups_float_bits_t as = {s}, ac = {c};
    bool s_neg = as.u >> 31, c_neg = ac.u >> 31;
    as.u &= 0x7FFFFFFFul;
    ac.u &= 0x7FFFFFFFul;
    bool swap = as.u > ac.u;
    float a = swap ? ac.f : as.f, b = swap ? as.f : ac.f;
    ups_float_bits_t grid = {a + UPS_ANGLE_GRID_ROUND};
    uint8_t i = (uint8_t)grid.u;
    if (i > UPS_ANGLE_TABLE_LAST) {
        i = UPS_ANGLE_TABLE_LAST; /* a NaN (the result stays NaN) */
    }
    const float *row = ups_angle_table[i];
    float r = a * UPS_ANGLE_READ(&row[1]) - b * UPS_ANGLE_READ(&row[0]);
    float d = r + r * r * r * (1.0f / 6.0f);
    float t = UPS_ANGLE_READ(&row[2]);
    float theta;
    if (c_neg) {
        theta = swap ? (1.57079633f + t) + d : (3.14159265f - t) - d;
    } else {
        theta = swap ? (1.57079633f - t) - d : t + d;
    }
    return s_neg ? -theta : theta;
}

#endif
