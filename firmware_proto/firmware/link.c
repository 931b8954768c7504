#include "link.h"

#include "uart0.h"

static proto_parser_t parser;
static uint16_t tx_seq;
static uint32_t tx_frames_skipped;
static uint8_t tx_wire[PROTO_MAX_WIRE];

void link_init(void)
{
    proto_parser_init(&parser);
    tx_seq = 0;
}

bool link_poll(proto_frame_t *frame)
{
    uint8_t byte;
    while (uart0_read(&byte)) {
        if (proto_parser_feed(&parser, byte, frame)) {
            return true;
        }
    }
    return false;
}

bool link_send(uint8_t msg_id, const uint8_t *payload, uint8_t len)
{
    uint8_t wire[PROTO_MAX_WIRE];
    size_t n = proto_encode_frame(msg_id, 0, tx_seq, payload, len, wire, sizeof wire);
    tx_seq++;
    if (n == 0 || !uart0_write(wire, (uint16_t)n)) {
        tx_frames_skipped++;
        return false;
    }
    return true;
}

uint8_t *link_payload(void) { return PROTO_FRAME_PAYLOAD(tx_wire); }

bool link_finish(uint8_t msg_id, uint8_t len)
{
    size_t n = proto_frame_finish(tx_wire, msg_id, 0, tx_seq, len);
    tx_seq++;
    if (n == 0 || !uart0_write(tx_wire, (uint16_t)n)) {
        tx_frames_skipped++;
        return false;
    }
    return true;
}

link_counters_t link_counters(void)
{
    const proto_counters_t *c = &parser.counters;
    link_counters_t out = {
        .rx_crc_errors = c->crc,
        .rx_framing_errors = c->cobs + c->length + c->oversize + c->unknown_id + c->incompatible + c->truncated,
        .tx_frames_skipped = tx_frames_skipped,
    };
    return out;
}
