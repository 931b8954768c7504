#include "proto_cobs.h"

#include <string.h>

size_t proto_cobs_encode_in_place(uint8_t *buf, size_t len)
{
    size_t code_pos = 0;
    uint8_t code = 1;
    if (len > PROTO_COBS_MAX_IN) {
        return 0;
    }
    for (size_t i = 1; i <= len; i++) {
        if (buf[i] == 0) {
            buf[code_pos] = code;
            code_pos = i;
            code = 1;
        } else {
            code++;
        }
    }
    buf[code_pos] = code;
    return len + 1;
}

int proto_cobs_decode(const uint8_t *src, size_t len, uint8_t *dst)
{
    size_t r = 0;
    size_t w = 0;
    while (r < len) {
        uint8_t code = src[r++];
        size_t run;
        if (code == 0) {
            return -1;
        }
        run = (size_t)code - 1u;
        if (run > len - r) {
            return -1;
        }
#if defined(__AVR__)
        /* runs are short in sensor data (many zero bytes): a plain loop beats the call */
        while (run--) {
            dst[w++] = src[r++];
        }
#else
        memmove(dst + w, src + r, run);
        w += run;
        r += run;
#endif
        if (code != 0xFFu && r < len) {
            dst[w++] = 0;
        }
    }
    return (int)w;
}
