#include "proto_codec.h"

#include <string.h>

#include "proto_cobs.h"
#include "proto_crc.h"

size_t proto_frame_finish(uint8_t *buf, uint8_t msg_id, uint8_t flags, uint16_t seq, uint8_t payload_len)
{
    size_t raw_len;
    uint16_t crc;
    if (payload_len > PROTO_MAX_PAYLOAD) {
        return 0;
    }
    buf[1] = msg_id;
    buf[2] = flags;
    buf[3] = (uint8_t)seq;
    buf[4] = (uint8_t)(seq >> 8);
    raw_len = PROTO_HEADER_SIZE + payload_len;
    crc = proto_crc16(PROTO_CRC_INIT, buf + 1, raw_len);
    buf[1 + raw_len] = (uint8_t)(crc >> 8);
    buf[2 + raw_len] = (uint8_t)crc;
    raw_len += PROTO_CRC_SIZE;
    proto_cobs_encode_in_place(buf, raw_len);
    buf[raw_len + 1] = 0x00;
    return raw_len + 2;
}

size_t proto_encode_frame(uint8_t msg_id, uint8_t flags, uint16_t seq, const uint8_t *payload, uint8_t payload_len,
                          uint8_t *out, size_t out_cap)
{
    if (payload_len > PROTO_MAX_PAYLOAD || out_cap < (size_t)payload_len + PROTO_MIN_RAW + 2u) {
        return 0;
    }
    memmove(PROTO_FRAME_PAYLOAD(out), payload, payload_len);
    return proto_frame_finish(out, msg_id, flags, seq, payload_len);
}

proto_result_t proto_decode_frame(const uint8_t *src, size_t len, uint8_t *seg, proto_frame_t *frame)
{
    int raw_len;
    int check;
    if (len > PROTO_MAX_ENCODED) {
        return PROTO_ERR_OVERSIZE;
    }
    raw_len = proto_cobs_decode(src, len, seg);
    if (raw_len < 0) {
        return PROTO_ERR_COBS;
    }
    if ((size_t)raw_len < PROTO_MIN_RAW) {
        return PROTO_ERR_LENGTH;
    }
    if (proto_crc16(PROTO_CRC_INIT, seg, (size_t)raw_len) != 0) {
        return PROTO_ERR_CRC;
    }
    if (seg[1] & PROTO_FLAGS_INCOMPATIBLE) {
        return PROTO_ERR_INCOMPATIBLE;
    }
    check = proto_payload_check(seg[0], seg + PROTO_HEADER_SIZE, (uint8_t)(raw_len - (int)PROTO_MIN_RAW));
    if (check < 0) {
        return PROTO_ERR_UNKNOWN_ID;
    }
    if (check == 0) {
        return PROTO_ERR_LENGTH;
    }
    frame->msg_id = seg[0];
    frame->flags = seg[1];
    frame->seq = (uint16_t)(seg[2] | ((uint16_t)seg[3] << 8));
    frame->payload_len = (uint8_t)(raw_len - (int)PROTO_MIN_RAW);
    frame->payload = seg + PROTO_HEADER_SIZE;
    return PROTO_OK;
}

void proto_parser_init(proto_parser_t *p)
{
    memset(p, 0, sizeof *p);
}

static void count_result(proto_counters_t *c, proto_result_t r)
{
    switch (r) {
    case PROTO_OK: c->frames++; break;
    case PROTO_ERR_OVERSIZE: c->oversize++; break;
    case PROTO_ERR_COBS: c->cobs++; break;
    case PROTO_ERR_LENGTH: c->length++; break;
    case PROTO_ERR_CRC: c->crc++; break;
    case PROTO_ERR_INCOMPATIBLE: c->incompatible++; break;
    case PROTO_ERR_UNKNOWN_ID: c->unknown_id++; break;
    }
}

static int end_of_frame(proto_parser_t *p, proto_frame_t *frame)
{
    proto_result_t r;
    uint8_t n = p->len;
    if (p->discarding) {
        p->discarding = 0;
        return 0;
    }
    if (n == 0) {
        return 0; /* back-to-back delimiters: idle fill, not an error */
    }
    p->len = 0;
    r = proto_decode_frame(p->buf, n, p->buf, frame);
    count_result(&p->counters, r);
    return r == PROTO_OK;
}

int proto_parser_feed(proto_parser_t *p, uint8_t byte, proto_frame_t *frame)
{
    p->counters.bytes++;
    if (byte == 0x00) {
        return end_of_frame(p, frame);
    }
    if (p->discarding) {
        return 0;
    }
    if (p->len >= PROTO_MAX_ENCODED) {
        p->counters.oversize++;
        p->discarding = 1;
        p->len = 0;
        return 0;
    }
    p->buf[p->len++] = byte;
    return 0;
}

size_t proto_parser_feed_block(proto_parser_t *p, const uint8_t *data, size_t len, proto_frame_handler_t on_frame,
                               void *ctx)
{
    size_t accepted = 0;
    proto_frame_t frame;
    p->counters.bytes += (uint32_t)len;
    while (len > 0) {
        const uint8_t *zero = (const uint8_t *)memchr(data, 0, len);
        size_t run = zero ? (size_t)(zero - data) : len;
        if (zero && p->len == 0 && !p->discarding && run > 0) {
            /* a whole frame inside the block: decode it straight from the input */
            proto_result_t r = proto_decode_frame(data, run, p->buf, &frame);
            count_result(&p->counters, r);
            if (r == PROTO_OK) {
                accepted++;
                if (on_frame) {
                    on_frame(&frame, ctx);
                }
            }
            data += run + 1;
            len -= run + 1;
            continue;
        }
        if (!p->discarding) {
            if ((size_t)p->len + run > PROTO_MAX_ENCODED) {
                p->counters.oversize++;
                p->discarding = 1;
                p->len = 0;
            } else {
                memcpy(p->buf + p->len, data, run);
                p->len = (uint8_t)(p->len + run);
            }
        }
        if (!zero) {
            break;
        }
        if (end_of_frame(p, &frame)) {
            accepted++;
            if (on_frame) {
                on_frame(&frame, ctx);
            }
        }
        data += run + 1;
        len -= run + 1;
    }
    return accepted;
}

void proto_parser_flush(proto_parser_t *p)
{
    if (p->len > 0 && !p->discarding) {
        p->counters.truncated++;
    }
    p->len = 0;
    p->discarding = 0;
}
