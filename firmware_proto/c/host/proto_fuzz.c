/* Mutation fuzz harness of the C parser.
 *
 *   proto_fuzz ITERATIONS SEED GARBAGE_BYTES
 *
 * Each iteration builds a stream of 1-16 random valid frames, mutates it (truncation,
 * dropped prefix, bit flips, garbage runs with and without 0x00 inserted, bytes
 * replaced, ranges deleted or duplicated, stray delimiters), and feeds it to one parser
 * byte by byte and to another in random-sized blocks. It then checks:
 *   - the receive buffer never holds more than PROTO_MAX_ENCODED bytes;
 *   - both feeds give the same counters and the same frames;
 *   - the counters add up: frames + every error counter == the number of non-empty
 *     delimited runs in the stream (counted here independently), bytes == stream length;
 *   - every accepted frame re-encodes to one of the original frames, except for CRC-16
 *     coincidences, whose number must stay within the odds (2^-16 per corrupted run).
 * Finally GARBAGE_BYTES of endless non-zero garbage must give one oversize and nothing
 * else, and as many uniformly random bytes must again add up.
 * Prints one summary line; exits 1 naming the first broken check. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../proto_codec.h"
#include "proto_messages_flat.h"

#define MAX_FRAMES 16
#define STREAM_CAP (4 * MAX_FRAMES * PROTO_MAX_WIRE + 4096)

static uint64_t rng_state;
static uint32_t rng_next(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (uint32_t)((rng_state * 2685821657736338717ULL) >> 32);
}
static uint32_t rng_below(uint32_t n) { return n ? rng_next() % n : 0; }

static uint8_t originals[MAX_FRAMES][PROTO_MAX_WIRE];
static size_t original_len[MAX_FRAMES];
static int original_count;

static uint8_t stream[STREAM_CAP];
static size_t stream_len;

static unsigned long long accepted_total, accepted_corrupted, corrupted_runs, runs_total;

static int fail(const char *what, long iteration)
{
    printf("FAIL iteration %ld: %s\n", iteration, what);
    return 1;
}

static size_t random_frame(uint8_t *out)
{
    int id;
    const char *layout;
    uint8_t payload[PROTO_MAX_PAYLOAD];
    size_t n = 0;
    do {
        id = (int)(rng_next() & 0xFFu);
        layout = proto_flat_layout((uint8_t)id);
    } while (!layout);
    /* random payload bytes of a valid length: every byte pattern is a valid value, except
     * a counted message's count bytes, which are kept at random counts of their maxima
     * (the concrete layout those counts give fixes the length) */
    const char *var = strchr(layout, 'L');
    int plen;
    uint8_t probe[PROTO_MAX_PAYLOAD], count_byte[PROTO_MAX_PAYLOAD];
    memset(count_byte, 0, sizeof count_byte);
    {
        double v[PROTO_FLAT_MAX];
        memset(v, 0, sizeof v);
        int n_counts = proto_flat_n_counts((uint8_t)id);
        if (n_counts) {
            char concrete[PROTO_FLAT_MAX + 1];
            int counts[8];
            uint8_t at_max[PROTO_MAX_PAYLOAD];
            /* the count bytes are the ones that are non-zero when every count is at its maximum
             * and every value is zero */
            for (int c = 0; c < n_counts; c++) {
                counts[c] = proto_flat_count_max((uint8_t)id, c);
                v[c] = 0;
            }
            proto_flat_layout_at((uint8_t)id, counts, concrete);
            for (int k = 0, c = 0; concrete[k]; k++) v[k] = concrete[k] == 'N' ? (double)counts[c++] : 0.0;
            int max_len = proto_flat_encode((uint8_t)id, v, (int)strlen(concrete), at_max);
            for (int i = 0; i < max_len; i++) count_byte[i] = at_max[i] != 0;
            for (int c = 0; c < n_counts; c++) counts[c] = (int)rng_below((uint32_t)proto_flat_count_max((uint8_t)id, c) + 1);
            proto_flat_layout_at((uint8_t)id, counts, concrete);
            for (int k = 0, c = 0; concrete[k]; k++) v[k] = concrete[k] == 'N' ? (double)counts[c++] : 0.0;
            plen = proto_flat_encode((uint8_t)id, v, (int)strlen(concrete), probe);
        } else {
            /* the fixed part's length: encode zeros with an empty variable part */
            int count = var ? (int)(var - layout) + 1 : (int)strlen(layout);
            plen = proto_flat_encode((uint8_t)id, v, count, probe);
        }
    }
    if (plen < 0) plen = 0; /* cannot happen: every layout above encodes */
    if (var) plen += (int)rng_below((uint32_t)strspn(var + 1, "B") + 1);
    for (int i = 0; i < plen; i++) payload[i] = (uint8_t)rng_next();
    /* a zero-heavy payload now and then, the common case in real samples */
    if (rng_below(4) == 0) {
        for (int i = 0; i < plen; i++)
            if (rng_below(2)) payload[i] = 0;
    }
    if (rng_below(8) == 0) memset(payload, 0xFF, (size_t)plen);
    for (int i = 0; i < plen; i++)
        if (count_byte[i]) payload[i] = probe[i];
    uint8_t flags = (uint8_t)rng_below(16);
    if (rng_below(16) == 0) {
        /* intact CRC around a wrong id, flags or length: must be counted, never accepted */
        id = (int)(rng_next() & 0xFFu);
        flags = (uint8_t)rng_next();
        plen = (int)rng_below(PROTO_MAX_PAYLOAD + 1);
        for (int i = 0; i < plen; i++) payload[i] = (uint8_t)rng_next();
    }
    n = proto_encode_frame((uint8_t)id, flags, (uint16_t)rng_next(), payload, (uint8_t)plen, out, PROTO_MAX_WIRE);
    return n;
}

static void insert(size_t at, const uint8_t *bytes, size_t n)
{
    if (stream_len + n > STREAM_CAP) return;
    memmove(stream + at + n, stream + at, stream_len - at);
    memcpy(stream + at, bytes, n);
    stream_len += n;
}

static void mutate(void)
{
    uint8_t garbage[300];
    int kinds = 1 + (int)rng_below(3);
    for (int k = 0; k < kinds && stream_len > 0; k++) {
        size_t at = rng_below((uint32_t)stream_len);
        switch (rng_below(9)) {
        case 0: stream_len = at; break; /* truncated */
        case 1: /* dropped prefix: the receiver joins mid-frame */
            memmove(stream, stream + at, stream_len - at);
            stream_len -= at;
            break;
        case 2: { /* bit flips */
            int flips = 1 + (int)rng_below(4);
            for (int i = 0; i < flips; i++) stream[rng_below((uint32_t)stream_len)] ^= (uint8_t)(1u << rng_below(8));
            break;
        }
        case 3: { /* garbage run without delimiters */
            size_t n = rng_below(sizeof garbage);
            for (size_t i = 0; i < n; i++) garbage[i] = (uint8_t)(1 + rng_below(255));
            insert(at, garbage, n);
            break;
        }
        case 4: { /* garbage run with delimiters */
            size_t n = rng_below(sizeof garbage);
            for (size_t i = 0; i < n; i++) garbage[i] = rng_below(8) ? (uint8_t)rng_next() : 0;
            insert(at, garbage, n);
            break;
        }
        case 5: stream[at] = (uint8_t)rng_next(); break;
        case 6: { /* range deleted */
            size_t n = rng_below((uint32_t)(stream_len - at) + 1);
            memmove(stream + at, stream + at + n, stream_len - at - n);
            stream_len -= n;
            break;
        }
        case 7: { /* range duplicated (concatenation) */
            size_t n = rng_below((uint32_t)(stream_len - at) + 1);
            if (n > sizeof garbage) n = sizeof garbage;
            memcpy(garbage, stream + at, n);
            insert(at, garbage, n);
            break;
        }
        default: { /* stray delimiter */
            uint8_t zero = 0;
            insert(at, &zero, 1);
            break;
        }
        }
    }
}

static int is_original(const uint8_t *wire, size_t n)
{
    for (int i = 0; i < original_count; i++)
        if (original_len[i] == n && memcmp(originals[i], wire, n) == 0) return 1;
    return 0;
}

/* Counts non-empty delimited runs (a final unterminated run included) and, of them,
 * those that are not exactly an original frame. */
static void count_runs(const uint8_t *s, size_t n, unsigned long *runs, unsigned long *corrupted)
{
    size_t start = 0;
    *runs = 0;
    *corrupted = 0;
    for (size_t i = 0; i <= n; i++) {
        if (i == n || s[i] == 0) {
            if (i > start) {
                (*runs)++;
                if (i == n || !is_original(s + start, i - start + 1)) (*corrupted)++;
            }
            start = i + 1;
        }
    }
}

static unsigned long counter_sum(const proto_counters_t *c)
{
    return c->frames + c->crc + c->cobs + c->length + c->unknown_id + c->oversize + c->incompatible + c->truncated;
}

typedef struct {
    unsigned long frames;
    uint32_t hash;
    unsigned long corrupted;
} collected_t;

static void collect(const proto_frame_t *f, void *ctx)
{
    collected_t *c = (collected_t *)ctx;
    uint8_t wire[PROTO_MAX_WIRE];
    size_t n = proto_encode_frame(f->msg_id, f->flags, f->seq, f->payload, f->payload_len, wire, sizeof wire);
    c->frames++;
    for (size_t i = 0; i < n; i++) c->hash = (c->hash ^ wire[i]) * 16777619u;
    if (!is_original(wire, n)) c->corrupted++;
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: proto_fuzz ITERATIONS SEED GARBAGE_BYTES\n");
        return 2;
    }
    long iterations = atol(argv[1]);
    rng_state = 0x2545F4914F6CDD1DULL ^ strtoull(argv[2], NULL, 10);
    long garbage_bytes = atol(argv[3]);
    static proto_parser_t by_byte, by_block;

    for (long it = 0; it < iterations; it++) {
        original_count = 1 + (int)rng_below(MAX_FRAMES);
        stream_len = 0;
        for (int i = 0; i < original_count; i++) {
            original_len[i] = random_frame(originals[i]);
            memcpy(stream + stream_len, originals[i], original_len[i]);
            stream_len += original_len[i];
        }
        if (rng_below(8)) mutate();

        collected_t a = {0, 2166136261u, 0}, b = {0, 2166136261u, 0};
        proto_parser_init(&by_byte);
        for (size_t i = 0; i < stream_len; i++) {
            proto_frame_t f;
            if (proto_parser_feed(&by_byte, stream[i], &f)) collect(&f, &a);
            if (by_byte.len > PROTO_MAX_ENCODED) return fail("receive buffer over capacity", it);
        }
        proto_parser_flush(&by_byte);
        proto_parser_init(&by_block);
        for (size_t i = 0; i < stream_len;) {
            size_t n = 1 + rng_below(300);
            if (n > stream_len - i) n = stream_len - i;
            proto_parser_feed_block(&by_block, stream + i, n, collect, &b);
            i += n;
        }
        proto_parser_flush(&by_block);

        unsigned long runs, corrupted;
        count_runs(stream, stream_len, &runs, &corrupted);
        if (memcmp(&by_byte.counters, &by_block.counters, sizeof by_byte.counters) != 0)
            return fail("byte and block feeds count differently", it);
        if (a.frames != b.frames || a.hash != b.hash) return fail("byte and block feeds accept different frames", it);
        if (counter_sum(&by_byte.counters) != runs) return fail("counters do not add up to the delimited runs", it);
        if (by_byte.counters.bytes != stream_len) return fail("byte counter differs from the stream length", it);
        if (a.frames != by_byte.counters.frames) return fail("frames counter differs from frames delivered", it);
        accepted_total += a.frames;
        accepted_corrupted += a.corrupted;
        corrupted_runs += corrupted;
        runs_total += runs;
    }

    /* endless garbage without delimiters: one oversize, bounded buffer, nothing else */
    proto_parser_init(&by_byte);
    for (long i = 0; i < garbage_bytes; i++) {
        proto_frame_t f;
        if (proto_parser_feed(&by_byte, (uint8_t)(1 + rng_below(255)), &f)) return fail("frame out of garbage", -1);
        if (by_byte.len > PROTO_MAX_ENCODED) return fail("receive buffer over capacity in garbage", -1);
    }
    if (garbage_bytes > PROTO_MAX_ENCODED &&
        (by_byte.counters.oversize != 1 || counter_sum(&by_byte.counters) != 1))
        return fail("endless garbage not counted as one oversize frame", -1);

    /* uniformly random bytes: counters add up; accepted frames are CRC coincidences */
    proto_parser_init(&by_byte);
    unsigned long runs = 0;
    int in_run = 0;
    collected_t g = {0, 0, 0};
    original_count = 0;
    for (long i = 0; i < garbage_bytes; i++) {
        proto_frame_t f;
        uint8_t byte = (uint8_t)rng_next();
        if (byte) in_run = 1;
        else if (in_run) runs++, in_run = 0;
        if (proto_parser_feed(&by_byte, byte, &f)) collect(&f, &g);
    }
    runs += (unsigned long)in_run;
    proto_parser_flush(&by_byte);
    if (counter_sum(&by_byte.counters) != runs) return fail("random bytes: counters do not add up", -1);
    accepted_corrupted += g.corrupted;
    corrupted_runs += runs;

    /* A corrupted run passes only if its CRC matches by chance: at most 2^-16 each
     * (less after the COBS, length and id checks). Allow four times the odds plus 4. */
    double expected = (double)corrupted_runs / 65536.0;
    printf("iterations %ld runs %llu accepted %llu corrupted_runs %llu accepted_corrupted %llu expected_at_most %.2f\n",
           iterations, runs_total, accepted_total, corrupted_runs, accepted_corrupted, expected);
    if ((double)accepted_corrupted > 4.0 * expected + 4.0) return fail("more corrupted frames accepted than CRC-16 allows", -1);
    return 0;
}
