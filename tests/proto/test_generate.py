"""The committed generated files are exactly what the generator makes from messages.toml."""

import struct
import zlib

import pytest

from firmware_proto import generate, messages
from firmware_proto.errors import SchemaError
from firmware_proto.schema import load_schema


@pytest.mark.parametrize("path", [generate.PY_OUT, generate.C_OUT, generate.C_FLAT_OUT, generate.PROTOCOL_MD], ids=lambda p: p.name)
def test_committed_output_matches_fresh_regeneration(path):
    fresh = generate.outputs()[path]
    assert path.read_text(encoding="utf-8") == fresh, f"{path} is stale: run python -m firmware_proto.generate"


def test_schema_hash_is_crc32_of_canonical_definitions():
    schema = load_schema()
    canonical = schema.canonical()
    assert messages.SCHEMA_HASH == zlib.crc32(canonical.encode()) & 0xFFFFFFFF
    # the canonical form carries every wire-relevant item: one line per message, one per enum
    assert len(canonical.splitlines()) == 1 + len(schema.messages) + len(schema.enums)
    assert ("0x10 SAMPLE d2h t_us:u32,shape:u8{n_imu:4<=8,n_act:4<=8},imu:i16[6*n_imu],pot:u16[n_act],"
            "drive:i8[n_act],state:u16=SampleState") in canonical
    assert "flags SampleState IMU1:0x1," in canonical and ",WATCHDOG:0x100,OVERRUN:0x200\n" in canonical


def test_schema_hash_changes_with_an_enum_value_or_a_count_maximum(tmp_path):
    text = generate.MESSAGES_TOML.read_text()
    base = load_schema().schema_hash
    for old, new in (('name = "WATCHDOG", value = 0x0100', 'name = "WATCHDOG", value = 0x0400'),
                     ('{ name = "n_act", bits = 4, max = 8, doc = "actuators; must', '{ name = "n_act", bits = 4, max = 7, doc = "actuators; must')):
        assert old in text
        edited = tmp_path / "edited.toml"
        edited.write_text(text.replace(old, new))
        assert load_schema(edited).schema_hash != base, new


def test_schema_hash_changes_with_a_layout_change_but_not_with_docs(tmp_path):
    text = generate.MESSAGES_TOML.read_text()
    docs_changed = tmp_path / "docs.toml"
    docs_changed.write_text(text.replace('doc = "Answer to PING."', 'doc = "Reply."'))
    layout_changed = tmp_path / "layout.toml"
    layout_changed.write_text(text.replace('{ name = "acked_seq", type = "u16" }', '{ name = "acked_seq", type = "u32" }', 1))
    base = load_schema().schema_hash
    assert load_schema(docs_changed).schema_hash == base
    assert load_schema(layout_changed).schema_hash != base


def test_payload_sizes_follow_from_field_types():
    sizes = {"u8": 1, "i8": 1, "u16": 2, "i16": 2, "u32": 4, "i32": 4, "f32": 4}
    for m in load_schema().messages:
        expected = 0
        for f in m.fields:
            if f.is_bytes or f.is_counted:  # a counted array is empty at zero counts
                continue
            expected += sizes[f.base] * f.count
        cls = messages.BY_NAME[m.name]
        assert cls.PAYLOAD_MIN == expected
        if "PAYLOAD_STRUCT" in dir(cls):
            assert cls.PAYLOAD_STRUCT.size == expected
    assert struct.calcsize("<IBH") == messages.Sample.PAYLOAD_MIN == 7
    assert struct.calcsize("<IB48h8H8bH") == messages.Sample.PAYLOAD_MAX == 127


@pytest.mark.parametrize(
    "edit, needle",
    [
        (lambda t: t.replace("id = 0x02", "id = 0x01"), "already used by PING"),
        (lambda t: t.replace('type = "u32", doc = "host clock', 'type = "u33", doc = "host clock'), "unknown type 'u33'"),
        (lambda t: t.replace('dir = "d2h"\ndoc = "Answer', 'dir = "up"\ndoc = "Answer'), "'dir' must be"),
        (lambda t: t.replace('type = "bytes<=64"', 'type = "bytes<=200"'), "exceeds max_payload"),
    ],
)
def test_malformed_definitions_are_reported_with_message_and_key(tmp_path, edit, needle):
    bad = tmp_path / "messages.toml"
    bad.write_text(edit(generate.MESSAGES_TOML.read_text()))
    with pytest.raises(SchemaError, match=needle) as info:
        load_schema(bad)
    assert str(bad) in str(info.value)


def test_protocol_md_example_frame_is_what_the_codec_sends():
    import re

    from firmware_proto import encode_frame
    from firmware_proto.framing import MAX_ENCODED, MAX_PAYLOAD, MAX_WIRE

    text = generate.PROTOCOL_MD.read_text()
    m = re.search(r"Example: raw `([0-9a-f ]+)` \(PING, seq 1, host_time_us 7, CRC 0x([0-9a-f]{4})\)\nis sent as `([0-9a-f ]+)`", text)
    assert m, "example missing from PROTOCOL.md"
    wire = encode_frame(messages.Ping(7), 1)
    assert bytes.fromhex(m.group(3)) == wire
    assert bytes.fromhex(m.group(1))[-2:] == bytes.fromhex(m.group(2))
    assert f"at most **{MAX_WIRE} bytes**" in text and f"at most {MAX_ENCODED} bytes (`MAX_ENCODED`)" in text
    assert f"0 to {MAX_PAYLOAD} bytes (`MAX_PAYLOAD`)" in text
