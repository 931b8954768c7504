/* Throughput of the C codec on SAMPLE frames (run by `hil bench proto`).
 *
 *   proto_bench FRAMES REPEATS
 *
 * Prints one JSON object: median frames/s (by process CPU time, and by wall time in the
 * *_wall_* keys) over REPEATS runs for encoding (struct -> wire), decoding byte by byte (proto_parser_feed, as the firmware does) and decoding
 * by block (proto_parser_feed_block, as a host does), each decode including the
 * payload -> struct step; plus wire bytes per SAMPLE. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../proto_codec.h"

/* CPU time of this process: on a shared machine it measures what one core achieves,
 * where wall time also counts the time other processes held the core. */
static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

typedef struct {
    double cpu;
    double wall;
} stamp_t;

static stamp_t now(void)
{
    stamp_t s = {cpu_s(), wall_s()};
    return s;
}

/* frames/s by CPU time into rate[r], by wall time into wall_rate[r] */
static void record(stamp_t t0, long frames, double *rate, double *wall_rate, int r)
{
    stamp_t t1 = now();
    rate[r] = (double)frames / (t1.cpu - t0.cpu);
    wall_rate[r] = (double)frames / (t1.wall - t0.wall);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static volatile uint32_t sink;
static uint32_t block_checksum;

static void on_sample(const proto_frame_t *f, void *ctx)
{
    proto_sample_t s;
    (void)ctx;
    if (proto_sample_decode(&s, f->payload, f->payload_len)) block_checksum += s.t_us + (uint16_t)s.imu[23];
}

int main(int argc, char **argv)
{
    long frames = argc > 1 ? atol(argv[1]) : 1000000;
    int repeats = argc > 2 ? atoi(argv[2]) : 5;
    if (frames < 1 || repeats < 1 || repeats > 99) {
        fprintf(stderr, "usage: proto_bench FRAMES REPEATS\n");
        return 2;
    }
    proto_sample_t *samples = malloc((size_t)frames * sizeof *samples); /* host bench only */
    uint8_t *wire = malloc((size_t)frames * PROTO_MAX_WIRE);
    if (!samples || !wire) return 1;
    uint64_t x = 88172645463325252ULL;
    for (long i = 0; i < frames; i++) {
        proto_sample_t *s = &samples[i];
        s->t_us = (uint32_t)(i * 2000);
        s->n_imu = 4; /* the planar 3-RPR's shape */
        s->n_act = 3;
        for (int k = 0; k < 24; k++) {
            x ^= x << 13; x ^= x >> 7; x ^= x << 17;
            s->imu[k] = (int16_t)(x >> 16);
        }
        for (int k = 0; k < 3; k++) {
            s->pot[k] = (uint16_t)((x >> (10 * k)) & 1023u);
            s->drive[k] = (int8_t)((int)(x >> (8 * k)) % 127);
        }
        s->state = 0x0F;
    }
    double enc[99], dec_byte[99], dec_block[99], enc_w[99], dec_byte_w[99], dec_block_w[99];
    size_t total = 0;
    for (int r = 0; r < repeats; r++) {
        stamp_t t0 = now();
        total = 0;
        for (long i = 0; i < frames; i++) {
            uint8_t *buf = wire + total;
            uint8_t n = proto_sample_encode(&samples[i], PROTO_FRAME_PAYLOAD(buf));
            total += proto_frame_finish(buf, PROTO_ID_SAMPLE, 0, (uint16_t)i, n);
        }
        record(t0, frames, enc, enc_w, r);

        static proto_parser_t parser;
        proto_parser_init(&parser);
        uint32_t checksum = 0;
        t0 = now();
        for (size_t i = 0; i < total; i++) {
            proto_frame_t f;
            if (proto_parser_feed(&parser, wire[i], &f)) {
                proto_sample_t s;
                if (proto_sample_decode(&s, f.payload, f.payload_len)) checksum += s.t_us + (uint16_t)s.imu[23];
            }
        }
        record(t0, frames, dec_byte, dec_byte_w, r);
        if (parser.counters.frames != (uint32_t)frames) {
            fprintf(stderr, "byte decode accepted %lu of %ld frames\n", (unsigned long)parser.counters.frames, frames);
            return 1;
        }
        sink = checksum;

        proto_parser_init(&parser);
        block_checksum = 0;
        t0 = now();
        proto_parser_feed_block(&parser, wire, total, on_sample, NULL);
        record(t0, frames, dec_block, dec_block_w, r);
        if (parser.counters.frames != (uint32_t)frames || block_checksum != checksum) {
            fprintf(stderr, "block decode disagrees with byte decode\n");
            return 1;
        }
    }
    printf("{\"frames\": %ld, \"repeats\": %d, \"wire_bytes_per_sample\": %.2f, \"encode_fps\": %.0f, "
           "\"decode_byte_fps\": %.0f, \"decode_block_fps\": %.0f, \"encode_wall_fps\": %.0f, "
           "\"decode_byte_wall_fps\": %.0f, \"decode_block_wall_fps\": %.0f}\n",
           frames, repeats, (double)total / (double)frames, median(enc, repeats), median(dec_byte, repeats),
           median(dec_block, repeats), median(enc_w, repeats), median(dec_byte_w, repeats),
           median(dec_block_w, repeats));
    free(samples);
    free(wire);
    return 0;
}
