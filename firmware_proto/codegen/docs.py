"""messages.toml -> PROTOCOL.md's generated blocks: the message catalogue and the SAMPLE size
table per rig shape."""

from __future__ import annotations

from firmware_proto.schema import SCALAR_TYPES, Schema

from firmware_proto.codegen import CRC_SIZE, HEADER_SIZE, enum_value

CATALOGUE_BEGIN = "<!-- BEGIN GENERATED CATALOGUE: python -m firmware_proto.generate -->"
CATALOGUE_END = "<!-- END GENERATED CATALOGUE -->"
SIZES_BEGIN = "<!-- BEGIN GENERATED SIZES: python -m firmware_proto.generate -->"
SIZES_END = "<!-- END GENERATED SIZES -->"


def generate_catalogue(schema: Schema) -> str:
    """The message catalogue section of PROTOCOL.md: one table per message with each
    field's payload offset, type and size."""
    out: list[str] = []
    w = out.append
    w(CATALOGUE_BEGIN)
    w("")
    w(f"Protocol {schema.major}.{schema.minor}, schema hash `{schema.schema_hash:#010x}`, "
      f"maximum payload {schema.max_payload} bytes.")
    w("")
    w("| id | message | direction | payload bytes | wire bytes (max) | purpose |")
    w("|---|---|---|---|---|---|")
    for m in sorted(schema.messages, key=lambda m: m.id):
        size = str(m.min_payload) if m.min_payload == m.max_payload else f"{m.min_payload}..{m.max_payload}"
        direction = "host → device" if m.dir == "h2d" else "device → host"
        wire = HEADER_SIZE + m.max_payload + CRC_SIZE + 2
        w(f"| `{m.id:#04x}` | [{m.name}](#{m.name.lower()}) | {direction} | {size} | {wire} | {m.doc} |")
    for m in sorted(schema.messages, key=lambda m: m.id):
        w("")
        w(f"### {m.name}")
        w("")
        size = f"{m.min_payload}" if m.min_payload == m.max_payload else f"{m.min_payload} to {m.max_payload}"
        w(f"`{m.id:#04x}`, {'host → device' if m.dir == 'h2d' else 'device → host'}, payload {size} bytes. {m.doc}")
        w("")
        if not m.fields:
            w("Empty payload.")
            continue
        w("| offset | field | type | bytes | meaning |")
        w("|---|---|---|---|---|")
        offset, terms = 0, []
        for f in m.fields:
            unit = SCALAR_TYPES[f.base][1] * f.per if f.is_counted else 0
            size = f"0..{f.count}" if f.is_bytes else (f"{_term(unit, f.count_name)} (≤ {f.size})" if f.is_counted else str(f.size))
            doc = f.doc
            if f.is_carrier:
                doc = "; ".join(f"bits {c.lsb}-{c.lsb + c.bits - 1}: `{c.name}` ≤ {c.max}, {c.doc}" for c in f.counts)
            if f.enum:
                doc = (doc + "; " if doc else "") + f"values: [{f.enum}](#{f.enum.lower()})"
            where = " + ".join([str(offset)] + terms) if terms and offset else " + ".join(terms) if terms else str(offset)
            w(f"| {where} | `{f.name}` | `{f.type}` | {size} | {doc} |")
            if f.is_counted:
                terms.append(_term(unit, f.count_name))
            else:
                offset += f.size
        if m.is_counted:
            w("")
            w(f"Payload {' + '.join([str(m.fixed_size)] + [_term(SCALAR_TYPES[f.base][1] * f.per, f.count_name) for f in m.fields if f.is_counted])} bytes; "
              f"a frame whose counts exceed their maximum or disagree with its length counts as `length`.")
    w("")
    w("### Enums and bit-fields")
    for e in schema.enums:
        w("")
        w(f"#### {e.name}")
        w("")
        w(f"{'Bit masks' if e.kind == 'flags' else 'Values'}. {e.doc} "
          f"Python `firmware_proto.messages.{e.name}`, C `{e.c_prefix}_*`.")
        w("")
        w("| name | value | meaning |")
        w("|---|---|---|")
        for v in e.values:
            w(f"| `{v.name}` | `{enum_value(e, v)}` | {v.doc} |")
    w("")
    w(CATALOGUE_END)
    return "\n".join(out)


# The rigs whose SAMPLE sizes PROTOCOL.md and BENCHMARKS.md state: (name, n_imu, n_act).
SIZED_RIGS = (("planar 3-RPR (4 IMUs, 3 actuators)", 4, 3), ("6-UPS Stewart-Gough (7 IMUs, 6 actuators)", 7, 6))
BAUD_RATES = (1_000_000, 115_200)
FRAME_OVERHEAD = HEADER_SIZE + CRC_SIZE + 2  # COBS code byte and delimiter


def wire_size(schema: Schema, name: str, **counts: int) -> int:
    """Bytes on the wire of one frame of a message with the given counts."""
    m = schema.by_name(name)
    return m.payload_size(counts) + FRAME_OVERHEAD


def rate_per_s(wire_bytes: int, baud: int) -> int:
    """Frames per second a UART at `baud` (8N1: 10 bits a byte) carries."""
    return baud // 10 // wire_bytes


def generate_sizes(schema: Schema) -> str:
    out = [SIZES_BEGIN, ""]
    w = out.append
    w("| rig | message | payload bytes | wire bytes | frames/s at " + " | frames/s at ".join(f"{b} baud" for b in BAUD_RATES) + " |")
    w("|---|---|---|---|" + "---|" * len(BAUD_RATES))
    for rig, n_imu, n_act in SIZED_RIGS:
        for name, counts in (("SAMPLE", {"n_imu": n_imu, "n_act": n_act}), ("SAMPLE_POTS", {"n_act": n_act})):
            payload = schema.by_name(name).payload_size(counts)
            wire = payload + FRAME_OVERHEAD
            rates = " | ".join(str(rate_per_s(wire, b)) for b in BAUD_RATES)
            w(f"| {rig} | {name} | {payload} | {wire} | {rates} |")
    w("")
    w(SIZES_END)
    return "\n".join(out)


def _term(unit: int, count: str) -> str:
    return f"{unit}·{count}" if unit != 1 else count
