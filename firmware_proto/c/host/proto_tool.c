/* Host driver of the C codec for the test suite (tests/proto drives it via subprocess).
 *
 *   proto_tool decode [--block] < capture.bin
 *       feeds stdin to the parser byte by byte (or as one block) and prints one line
 *       per accepted frame, "F NAME flags seq n v1 .. vn", then the counters
 *       "C frames crc cobs length unknown_id oversize incompatible truncated bytes".
 *   proto_tool check < cases.txt
 *       each line "E wirehex NAME flags seq n v1 .. vn": the C encoder must produce
 *       wirehex from the values, and the C parser must decode wirehex back to them;
 *       each line "S streamhex frames crc cobs length unknown_id oversize incompatible
 *       truncated": the parser's counters after the stream (flushed) must match.
 *       Prints "ok N" and exits 0, or names each failing line and exits 1.
 *   proto_tool random N SEED
 *       prints N random messages as "E" lines, encoded by the C codec.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../proto_codec.h"
#include "proto_messages_flat.h"

#define MAX_LINE 65536

static void print_counters(const proto_counters_t *c)
{
    printf("C %lu %lu %lu %lu %lu %lu %lu %lu %lu\n", (unsigned long)c->frames, (unsigned long)c->crc,
           (unsigned long)c->cobs, (unsigned long)c->length, (unsigned long)c->unknown_id,
           (unsigned long)c->oversize, (unsigned long)c->incompatible, (unsigned long)c->truncated,
           (unsigned long)c->bytes);
}

static void print_frame(const proto_frame_t *f, void *ctx)
{
    double v[PROTO_FLAT_MAX];
    int n = proto_flat_decode(f->msg_id, f->payload, f->payload_len, v);
    (void)ctx;
    printf("F %s %u %u %d", proto_msg_name(f->msg_id), f->flags, f->seq, n);
    for (int i = 0; i < n; i++) {
        printf(" %.17g", v[i]);
    }
    printf("\n");
}

static int cmd_decode(int block)
{
    static proto_parser_t parser;
    static uint8_t chunk[1 << 16];
    size_t got;
    proto_parser_init(&parser);
    while ((got = fread(chunk, 1, sizeof chunk, stdin)) > 0) {
        if (block) {
            proto_parser_feed_block(&parser, chunk, got, print_frame, NULL);
        } else {
            for (size_t i = 0; i < got; i++) {
                proto_frame_t f;
                if (proto_parser_feed(&parser, chunk[i], &f)) {
                    print_frame(&f, NULL);
                }
            }
        }
    }
    proto_parser_flush(&parser);
    print_counters(&parser.counters);
    return 0;
}

static int hex_value(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Parses a hex token into out (capacity cap); returns the byte count or -1. */
static long parse_hex(const char *tok, uint8_t *out, size_t cap)
{
    size_t n = strlen(tok);
    if (n % 2 || n / 2 > cap) return -1;
    for (size_t i = 0; i < n / 2; i++) {
        int hi = hex_value(tok[2 * i]), lo = hex_value(tok[2 * i + 1]);
        if (hi < 0 || lo < 0) return -1;
        out[i] = (uint8_t)(hi << 4 | lo);
    }
    return (long)(n / 2);
}

static void to_hex(const uint8_t *p, size_t n, char *out)
{
    static const char digits[] = "0123456789abcdef";
    for (size_t i = 0; i < n; i++) {
        out[2 * i] = digits[p[i] >> 4];
        out[2 * i + 1] = digits[p[i] & 15];
    }
    out[2 * n] = 0;
}

/* Two flat values are the same wire value (NaN == NaN; compared as the C type would store them). */
static int same_value(double a, double b)
{
    if (isnan(a) && isnan(b)) return 1;
    return a == b;
}

static int check_encoded(int lineno, char *save)
{
    static uint8_t wire[MAX_LINE / 2];
    uint8_t frame_buf[PROTO_MAX_WIRE];
    uint8_t payload[PROTO_MAX_PAYLOAD];
    double v[PROTO_FLAT_MAX], got[PROTO_FLAT_MAX];
    char *tok_wire = strtok_r(NULL, " \n", &save);
    char *tok_name = strtok_r(NULL, " \n", &save);
    char *tok_flags = strtok_r(NULL, " \n", &save);
    char *tok_seq = strtok_r(NULL, " \n", &save);
    char *tok_n = strtok_r(NULL, " \n", &save);
    if (!tok_wire || !tok_name || !tok_flags || !tok_seq || !tok_n) {
        printf("line %d: malformed E line\n", lineno);
        return 0;
    }
    long wire_len = parse_hex(tok_wire, wire, sizeof wire);
    int id = proto_msg_id(tok_name);
    int n = atoi(tok_n);
    if (wire_len < 0 || id < 0 || n < 0 || n > PROTO_FLAT_MAX) {
        printf("line %d: bad wire hex, name or count\n", lineno);
        return 0;
    }
    for (int i = 0; i < n; i++) {
        char *t = strtok_r(NULL, " \n", &save);
        if (!t) {
            printf("line %d: %d values expected\n", lineno, n);
            return 0;
        }
        v[i] = strtod(t, NULL);
    }
    unsigned flags = (unsigned)strtoul(tok_flags, NULL, 10);
    unsigned seq = (unsigned)strtoul(tok_seq, NULL, 10);

    /* encode: values -> payload -> frame, must equal the given wire bytes */
    int plen = proto_flat_encode((uint8_t)id, v, n, payload);
    if (plen < 0) {
        printf("line %d: %s: values do not fit the layout\n", lineno, tok_name);
        return 0;
    }
    size_t wlen = proto_encode_frame((uint8_t)id, (uint8_t)flags, (uint16_t)seq, payload, (uint8_t)plen, frame_buf,
                                     sizeof frame_buf);
    if (wlen != (size_t)wire_len || memcmp(frame_buf, wire, wlen) != 0) {
        static char hex[2 * PROTO_MAX_WIRE + 1];
        to_hex(frame_buf, wlen, hex);
        printf("line %d: %s: C encodes %s\n", lineno, tok_name, hex);
        return 0;
    }

    /* decode: the wire bytes through the parser must give exactly one frame with the values */
    proto_parser_t parser;
    proto_frame_t f;
    int frames = 0;
    int ok = 1;
    proto_parser_init(&parser);
    for (long i = 0; i < wire_len; i++) {
        if (proto_parser_feed(&parser, wire[i], &f)) {
            frames++;
            int m = proto_flat_decode(f.msg_id, f.payload, f.payload_len, got);
            if (f.msg_id != id || f.flags != flags || f.seq != seq || m != n) {
                ok = 0;
            }
            for (int k = 0; ok && k < n; k++) {
                if (!same_value(got[k], v[k])) ok = 0;
            }
        }
    }
    if (frames != 1 || !ok) {
        printf("line %d: %s: C decodes %d frames, fields %s\n", lineno, tok_name, frames, ok ? "equal" : "differ");
        return 0;
    }
    return 1;
}

static int check_stream(int lineno, char *save)
{
    static uint8_t stream[MAX_LINE / 2];
    char *tok = strtok_r(NULL, " \n", &save);
    unsigned long want[8];
    long len = tok ? parse_hex(tok, stream, sizeof stream) : -1;
    if (len < 0) {
        printf("line %d: bad stream hex\n", lineno);
        return 0;
    }
    for (int i = 0; i < 8; i++) {
        char *t = strtok_r(NULL, " \n", &save);
        if (!t) {
            printf("line %d: 8 counters expected\n", lineno);
            return 0;
        }
        want[i] = strtoul(t, NULL, 10);
    }
    int ok = 1;
    for (int block = 0; block < 2; block++) {
        proto_parser_t parser;
        proto_frame_t f;
        proto_parser_init(&parser);
        if (block) {
            proto_parser_feed_block(&parser, stream, (size_t)len, NULL, NULL);
        } else {
            for (long i = 0; i < len; i++) proto_parser_feed(&parser, stream[i], &f);
        }
        proto_parser_flush(&parser);
        const proto_counters_t *c = &parser.counters;
        unsigned long have[8] = {c->frames, c->crc, c->cobs, c->length, c->unknown_id, c->oversize, c->incompatible,
                                 c->truncated};
        if (memcmp(have, want, sizeof have) != 0 || c->bytes != (uint32_t)len) {
            printf("line %d: %s feed gives counters", lineno, block ? "block" : "byte");
            for (int i = 0; i < 8; i++) printf(" %lu", have[i]);
            printf("\n");
            ok = 0;
        }
    }
    return ok;
}

static int cmd_check(void)
{
    static char line[MAX_LINE];
    int lineno = 0, passed = 0, failed = 0;
    while (fgets(line, sizeof line, stdin)) {
        char *save = NULL;
        char *kind;
        lineno++;
        if (strlen(line) == sizeof line - 1) {
            printf("line %d: too long\n", lineno);
            return 1;
        }
        kind = strtok_r(line, " \n", &save);
        if (!kind) continue;
        int ok = strcmp(kind, "E") == 0 ? check_encoded(lineno, save)
                 : strcmp(kind, "S") == 0 ? check_stream(lineno, save)
                                          : (printf("line %d: unknown kind %s\n", lineno, kind), 0);
        if (ok) passed++;
        else failed++;
    }
    printf("ok %d failed %d\n", passed, failed);
    return failed ? 1 : 0;
}

/* xorshift64*: a fixed, seedable generator so runs are reproducible across platforms */
static uint64_t rng_state;
static uint32_t rng_next(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (uint32_t)((rng_state * 2685821657736338717ULL) >> 32);
}

static double random_value(char type)
{
    switch (type) {
    case 'B': return (double)(rng_next() & 0xFFu);
    case 'b': return (double)((int)(rng_next() & 0xFFu) - 128);
    case 'H': return (double)(rng_next() & 0xFFFFu);
    case 'h': return (double)((long)(rng_next() & 0xFFFFu) - 32768);
    case 'I': return (double)rng_next();
    case 'i': return (double)((long long)rng_next() - 2147483648LL);
    case 'f': {
        /* finite values exactly representable in float: k / 2^e */
        int32_t k = (int32_t)(rng_next() & 0xFFFFFFu) - 0x800000;
        return ldexp((double)k, -(int)(rng_next() % 24u));
    }
    default: return 0;
    }
}

static int cmd_random(long count, unsigned long seed)
{
    rng_state = 0x9E3779B97F4A7C15ULL ^ (uint64_t)seed;
    if (rng_state == 0) rng_state = 1;
    for (long k = 0; k < count; k++) {
        int id;
        const char *layout;
        do {
            id = (int)(rng_next() & 0xFFu);
            layout = proto_flat_layout((uint8_t)id);
        } while (!layout);
        /* a message sized by counts gets random counts up to their maxima (zero and the
         * maximum included) and the concrete layout they give */
        char concrete[PROTO_FLAT_MAX + 1];
        int counts[8];
        int n_counts = proto_flat_n_counts((uint8_t)id);
        for (int c = 0; c < n_counts; c++) {
            int max = proto_flat_count_max((uint8_t)id, c);
            uint32_t r = rng_next() % 4u;
            counts[c] = r == 0 ? 0 : r == 1 ? max : (int)(rng_next() % (uint32_t)(max + 1));
        }
        if (n_counts) {
            proto_flat_layout_at((uint8_t)id, counts, concrete);
            layout = concrete;
        }
        double v[PROTO_FLAT_MAX];
        int n = 0, next_count = 0;
        for (const char *t = layout; *t; t++) {
            if (*t == 'N') {
                v[n++] = (double)counts[next_count++];
            } else if (*t == 'L') {
                size_t cap = strspn(t + 1, "B");
                size_t len = rng_next() % (cap + 1);
                v[n++] = (double)len;
                for (size_t i = 0; i < len; i++) v[n++] = random_value('B');
                t += cap;
            } else {
                v[n++] = random_value(*t);
            }
        }
        uint8_t payload[PROTO_MAX_PAYLOAD];
        uint8_t wire[PROTO_MAX_WIRE];
        char hex[2 * PROTO_MAX_WIRE + 1];
        uint8_t flags = (uint8_t)(rng_next() & 0x0Fu); /* compatible flags only */
        uint16_t seq = (uint16_t)rng_next();
        int plen = proto_flat_encode((uint8_t)id, v, n, payload);
        size_t wlen = proto_encode_frame((uint8_t)id, flags, seq, payload, (uint8_t)plen, wire, sizeof wire);
        to_hex(wire, wlen, hex);
        printf("E %s %s %u %u %d", hex, proto_msg_name((uint8_t)id), flags, seq, n);
        for (int i = 0; i < n; i++) printf(" %.17g", v[i]);
        printf("\n");
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc >= 2 && strcmp(argv[1], "decode") == 0) {
        return cmd_decode(argc >= 3 && strcmp(argv[2], "--block") == 0);
    }
    if (argc == 2 && strcmp(argv[1], "check") == 0) {
        return cmd_check();
    }
    if (argc == 4 && strcmp(argv[1], "random") == 0) {
        return cmd_random(atol(argv[2]), strtoul(argv[3], NULL, 10));
    }
    fprintf(stderr, "usage: proto_tool decode [--block] | check | random N SEED\n");
    return 2;
}
