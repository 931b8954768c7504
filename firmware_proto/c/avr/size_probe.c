/* Size probe for the ATmega2560 build: a firmware-shaped program that uses the codec as
 * the firmware does (parse every host-to-device message, encode every device-to-host
 * message into one transmit buffer). Built twice, with and without the codec
 * (-DPROBE_BASELINE), so the Makefile can report what the codec itself costs in flash
 * and static RAM. Volatile I/O keeps the compiler from discarding the work. */
#include <stdint.h>

#ifndef PROBE_BASELINE
#include "../proto_codec.h"

static proto_parser_t parser;
static uint8_t tx[PROTO_MAX_WIRE];
#endif

volatile uint8_t probe_rx;
volatile uint8_t probe_tx;
volatile uint32_t probe_sink;

#ifndef PROBE_BASELINE
static void send(size_t n)
{
    for (size_t i = 0; i < n; i++) probe_tx = tx[i];
}

static void handle(const proto_frame_t *f)
{
    static uint16_t seq;
    union {
        proto_ping_t ping;
        proto_configure_t configure;
        proto_set_targets_t targets;
        proto_get_info_t get_info;
        proto_start_t start;
        proto_stop_t stop;
        proto_get_status_t get_status;
    } in;
    union {
        proto_pong_t pong;
        proto_info_t info;
        proto_sample_t sample;
        proto_status_t status;
        proto_ack_t ack;
        proto_nack_t nack;
        proto_log_t log;
        proto_onboard_t onboard;
        proto_sim_truth_t truth;
    } out;
    uint8_t n = 0;
    uint8_t id = 0;
    for (uint8_t i = 0; i < sizeof out; i++) ((volatile uint8_t *)&out)[i] = probe_rx;
    switch (f->msg_id) {
    case PROTO_ID_PING:
        if (proto_ping_decode(&in.ping, f->payload, f->payload_len)) {
            n = proto_pong_encode(&out.pong, PROTO_FRAME_PAYLOAD(tx));
            id = PROTO_ID_PONG;
        }
        break;
    case PROTO_ID_CONFIGURE:
        if (proto_configure_decode(&in.configure, f->payload, f->payload_len)) probe_sink = in.configure.period_us;
        n = proto_ack_encode(&out.ack, PROTO_FRAME_PAYLOAD(tx));
        id = PROTO_ID_ACK;
        break;
    case PROTO_ID_SET_TARGETS:
        if (proto_set_targets_decode(&in.targets, f->payload, f->payload_len)) probe_sink = in.targets.length_um[2];
        n = proto_nack_encode(&out.nack, PROTO_FRAME_PAYLOAD(tx));
        id = PROTO_ID_NACK;
        break;
    case PROTO_ID_GET_INFO:
        if (proto_get_info_decode(&in.get_info, f->payload, f->payload_len)) {
            n = proto_info_encode(&out.info, PROTO_FRAME_PAYLOAD(tx));
            id = PROTO_ID_INFO;
        }
        break;
    case PROTO_ID_GET_STATUS:
        if (proto_get_status_decode(&in.get_status, f->payload, f->payload_len)) {
            n = proto_status_encode(&out.status, PROTO_FRAME_PAYLOAD(tx));
            id = PROTO_ID_STATUS;
        }
        break;
    case PROTO_ID_START:
        if (proto_start_decode(&in.start, f->payload, f->payload_len)) {
            n = proto_sample_encode(&out.sample, PROTO_FRAME_PAYLOAD(tx));
            id = PROTO_ID_SAMPLE;
        }
        break;
    case PROTO_ID_STOP:
        if (proto_stop_decode(&in.stop, f->payload, f->payload_len)) {
            n = proto_onboard_encode(&out.onboard, PROTO_FRAME_PAYLOAD(tx));
            id = PROTO_ID_ONBOARD;
        }
        break;
    default:
        n = proto_log_encode(&out.log, PROTO_FRAME_PAYLOAD(tx));
        id = PROTO_ID_LOG;
        if (probe_rx) {
            n = proto_sim_truth_encode(&out.truth, PROTO_FRAME_PAYLOAD(tx));
            id = PROTO_ID_SIM_TRUTH;
        }
        break;
    }
    if (id) send(proto_frame_finish(tx, id, 0, seq++, n));
}
#endif

int main(void)
{
    for (;;) {
        uint8_t byte = probe_rx;
#ifndef PROBE_BASELINE
        proto_frame_t frame;
        if (proto_parser_feed(&parser, byte, &frame)) handle(&frame);
        if (probe_rx == 0xFE) {
            probe_sink = parser.counters.crc + parser.counters.frames;
        }
#else
        probe_tx = byte;
        if (probe_rx == 0xFE) probe_sink = byte;
#endif
    }
}
