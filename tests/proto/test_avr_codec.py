"""The C codec compiled for the ATmega2560 (16-bit int, avr-gcc -Os, table-free CRC) runs
the golden vectors under simavr: encode, parse byte by byte, message decode/encode, and
the stream vectors' counters."""

import json
import re
import shutil
import subprocess

import pytest

from firmware_proto import messages
from firmware_proto.framing import cobs_decode
from firmware_proto.vectors import VECTORS_JSON

from .conftest import C_DIR

COUNTERS = ("frames", "crc", "cobs", "length", "unknown_id", "oversize", "incompatible", "truncated", "bytes")


def _c_bytes(data: bytes) -> str:
    return "{" + ", ".join(f"0x{b:02x}" for b in data) + ("" if data else "0") + "}"


def _program(vectors: dict) -> str:
    lines = [
        "#include <avr/io.h>",
        "#include <avr/interrupt.h>",
        "#include <avr/sleep.h>",
        "#include <string.h>",
        '#include "proto_codec.h"',
        "static void put(char c) { while (!(UCSR0A & (1 << UDRE0))) {} UDR0 = (uint8_t)c; }",
        "static void say(const char *s) { while (*s) put(*s++); }",
        "static void say_num(unsigned n) { char b[6]; int i = 0; do { b[i++] = (char)('0' + n % 10); n /= 10; } while (n); while (i) put(b[--i]); }",
        "/* decode the payload into the message struct and encode it again */",
        "static int reencode(uint8_t id, const uint8_t *p, uint8_t n, uint8_t *out) {",
        "    switch (id) {",
    ]
    for cls in messages.MESSAGES:
        c = cls.NAME.lower()
        lines.append(f"    case PROTO_ID_{cls.NAME}: {{ proto_{c}_t m; if (!proto_{c}_decode(&m, p, n)) return -1; return proto_{c}_encode(&m, out); }}")
    lines += ["    default: return -1;", "    }", "}"]
    for i, v in enumerate(vectors["frames"]):
        wire = bytes.fromhex(v["wire"])
        payload = cobs_decode(wire[:-1])[4:-2]
        lines.append(f"static const uint8_t wire{i}[] = {_c_bytes(wire)};")
        lines.append(f"static const uint8_t payload{i}[] = {_c_bytes(payload)};")
    for i, s in enumerate(vectors["streams"]):
        lines.append(f"static const uint8_t stream{i}[] = {_c_bytes(bytes.fromhex(s['wire']))};")
    lines += [
        "static proto_parser_t parser;",
        "static uint8_t tx[PROTO_MAX_WIRE];",
        "static uint8_t again[PROTO_MAX_PAYLOAD];",
        "static unsigned failures;",
        "static void check_frame(unsigned k, const uint8_t *wire, uint8_t wire_len, uint8_t id, uint8_t flags, uint16_t seq, const uint8_t *payload, uint8_t plen) {",
        "    proto_frame_t f; unsigned got = 0;",
        "    if (proto_encode_frame(id, flags, seq, payload, plen, tx, sizeof tx) != wire_len || memcmp(tx, wire, wire_len)) { say(\"FAIL encode \"); say_num(k); put('\\n'); failures++; }",
        "    proto_parser_init(&parser);",
        "    for (uint8_t i = 0; i < wire_len; i++) {",
        "        if (proto_parser_feed(&parser, wire[i], &f)) {",
        "            got++;",
        "            int n = reencode(f.msg_id, f.payload, f.payload_len, again);",
        "            if (f.msg_id != id || f.flags != flags || f.seq != seq || f.payload_len != plen || n != plen || memcmp(again, payload, plen)) { say(\"FAIL decode \"); say_num(k); put('\\n'); failures++; }",
        "        }",
        "    }",
        "    if (got != 1) { say(\"FAIL count \"); say_num(k); put('\\n'); failures++; }",
        "}",
        "static void check_stream(unsigned k, const uint8_t *s, unsigned n, const uint32_t *want) {",
        "    proto_frame_t f;",
        "    proto_parser_init(&parser);",
        "    for (unsigned i = 0; i < n; i++) proto_parser_feed(&parser, s[i], &f);",
        "    proto_parser_flush(&parser);",
        "    const proto_counters_t *c = &parser.counters;",
        "    uint32_t have[9] = {c->frames, c->crc, c->cobs, c->length, c->unknown_id, c->oversize, c->incompatible, c->truncated, c->bytes};",
        "    if (memcmp(have, want, sizeof have)) { say(\"FAIL stream \"); say_num(k); put('\\n'); failures++; }",
        "}",
        "int main(void) {",
        "    UCSR0B = (1 << TXEN0);",
    ]
    for i, v in enumerate(vectors["frames"]):
        msg_id = messages.BY_NAME[v["message"]].MSG_ID
        lines.append(f"    check_frame({i}, wire{i}, sizeof wire{i}, {msg_id}, {v['flags']}, {v['seq']}, payload{i}, "
                     f"{len(cobs_decode(bytes.fromhex(v['wire'])[:-1])) - 6});")
    for i, s in enumerate(vectors["streams"]):
        want = ", ".join(f"{s['counters'][k]}UL" for k in COUNTERS)
        lines.append(f"    {{ static const uint32_t want[9] = {{{want}}}; check_stream({i}, stream{i}, sizeof stream{i}, want); }}")
    total = len(vectors["frames"]) + len(vectors["streams"])
    lines += [
        f'    say("vectors "); say_num({total}); say(" failures "); say_num(failures); put(\'\\n\');',
        "    cli();",
        "    sleep_cpu();",
        "    return 0;",
        "}",
    ]
    return "\n".join(lines) + "\n"


@pytest.mark.firmware
@pytest.mark.parametrize("crc_tables", ["1", "0"], ids=["flash_table_crc", "avr_libc_crc"])
def test_golden_vectors_pass_on_the_avr_under_simavr(tmp_path, crc_tables):
    assert shutil.which("avr-gcc") and shutil.which("simavr"), "avr-gcc and simavr needed (make test installs them as root)"
    vectors = json.loads(VECTORS_JSON.read_text())
    source = tmp_path / "vectors_avr.c"
    source.write_text(_program(vectors))
    elf = tmp_path / "vectors_avr.elf"
    sources = [str(C_DIR / n) for n in ("proto_crc.c", "proto_cobs.c", "proto_codec.c")]
    subprocess.run(["avr-gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-Os", "-mmcu=atmega2560", f"-I{C_DIR}",
                    f"-DPROTO_CRC_TABLES={crc_tables}",
                    "-o", str(elf), str(source), *sources], check=True, capture_output=True)
    result = subprocess.run(["simavr", "-m", "atmega2560", "-f", "16000000", str(elf)], capture_output=True,
                            text=True, timeout=120)
    output = re.sub(r"\x1b\[[0-9;]*m", "", result.stdout + result.stderr)
    total = len(vectors["frames"]) + len(vectors["streams"])
    assert f"vectors {total} failures 0" in output, output
