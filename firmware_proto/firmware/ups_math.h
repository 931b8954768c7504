/* Float helpers of the 6-UPS's on-board estimators (estimators_6ups.c, estimators_6ups_pose.c):
 * NaN-aware min/max, angle wrapping, one-call sine and cosine, and the constant kinds that let
 * the generated tables' products with 0 and +-1 be skipped. Header only: everything is inline. */
#ifndef UPS_MATH_H
#define UPS_MATH_H

#include <float.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>

#define PI_F 3.14159265358979f
#define TWO_PI_F 6.28318530717959f
#define TINY FLT_MIN /* the host's 1e-300 floor, in float */

static inline float max_f(float a, float b) { return a > b ? a : b; } /* b when a is NaN */
static inline float min_f(float a, float b) { return a < b ? a : b; }

static inline float wrap_rad(float angle_rad)
{
    /* [-pi, pi), as hil.core.kinematics.interface.wrap_angle; the angles here lie within a turn or two */
    while (angle_rad >= PI_F) {
        angle_rad -= TWO_PI_F;
    }
    while (angle_rad < -PI_F) {
        angle_rad += TWO_PI_F;
    }
    return angle_rad;
}

/* sin and cos of an angle in [-pi, pi) with one library call: the one of the two that is the
 * smaller in magnitude (|.| <= 0.71) is computed, the other is sqrt(1 - it^2) with its sign,
 * which loses no precision there; a sinf costs about eight square roots on the AVR. */
static inline void sin_cos(float x, float *s, float *c)
{
    float ax = fabsf(x);
    if (ax <= 0.785398163f || ax >= 2.35619449f) {
        *s = sinf(x);
        float root = sqrtf(max_f(1.0f - *s * *s, 0.0f));
        *c = ax > 1.57079633f ? -root : root;
    } else {
        *c = cosf(x);
        float root = sqrtf(max_f(1.0f - *c * *c, 0.0f));
        *s = x < 0.0f ? -root : root;
    }
}

/* The generated constants by kind, classified once: on the AVR a product with 0 or +-1 is a float
 * call like any other, a two-bit test is nothing (a U joint's frames and its "up" have several) */
#define K_ZERO 0u
#define K_PLUS 1u
#define K_MINUS 2u
#define K_ANY 3u

static inline uint8_t kind_of(float v) { return v == 0.0f ? K_ZERO : v == 1.0f ? K_PLUS : v == -1.0f ? K_MINUS : K_ANY; }

/* k x for a constant k of kind `kind` (its low two bits) */
static inline __attribute__((always_inline)) float kterm(uint8_t kind, float k, float x)
{
    switch (kind & 3u) {
    case K_ZERO:
        return 0.0f;
    case K_PLUS:
        return x;
    case K_MINUS:
        return -x;
    default:
        return k * x;
    }
}

/* sum k_i v_i over the n constants of `kinds` (two bits each) that are not 0 */
static inline __attribute__((always_inline)) float kdot(uint8_t kinds, const float *k, const float *v, uint8_t n)
{
    float sum = 0.0f;
    bool any = false;
    for (uint8_t i = 0; i < n; i++, kinds = (uint8_t)(kinds >> 2)) {
        if (kinds & 3u) {
            float term = kterm(kinds, k[i], v[i]);
            sum = any ? sum + term : term;
            any = true;
        }
    }
    return sum;
}

#endif
