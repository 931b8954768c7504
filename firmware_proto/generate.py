"""Generator: messages.toml -> messages.py (Python), c/proto_messages.h (C), the C test
programs' c/host/proto_messages_flat.h, and the message catalogue in PROTOCOL.md.

All outputs are committed, so reading the codec needs no build step, and
tests/proto/test_generate.py regenerates them and fails on any difference.

    python -m firmware_proto.generate          # rewrite both files
    python -m firmware_proto.generate --check  # exit 1 if either is stale

Hand-written because the layouts are small fixed records: a general IDL compiler
(protobuf/nanopb) would add varints and tags, costing the bytes the SAMPLE budget lacks.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from firmware_proto.codegen.c import generate_c, generate_c_flat
from firmware_proto.codegen.docs import CATALOGUE_BEGIN, CATALOGUE_END, SIZES_BEGIN, SIZES_END, generate_catalogue, generate_sizes
from firmware_proto.codegen.python import generate_python
from firmware_proto.schema import MESSAGES_TOML, Schema, load_schema

PACKAGE_DIR = Path(__file__).resolve().parent
PY_OUT = PACKAGE_DIR / "messages.py"
C_OUT = PACKAGE_DIR / "c" / "proto_messages.h"
C_FLAT_OUT = PACKAGE_DIR / "c" / "host" / "proto_messages_flat.h"
PROTOCOL_MD = PACKAGE_DIR / "PROTOCOL.md"


def _replace_block(text: str, begin_marker: str, end_marker: str, block: str) -> str:
    begin, end = text.find(begin_marker), text.find(end_marker)
    if begin < 0 or end < begin:
        raise SystemExit(f"{PROTOCOL_MD}: markers {begin_marker!r} missing")
    return text[:begin] + block + text[end + len(end_marker) :]


def _protocol_md(schema: Schema) -> str:
    text = PROTOCOL_MD.read_text(encoding="utf-8")
    if SIZES_BEGIN in text:
        text = _replace_block(text, SIZES_BEGIN, SIZES_END, generate_sizes(schema))
    return _replace_block(text, CATALOGUE_BEGIN, CATALOGUE_END, generate_catalogue(schema))


def outputs(schema_path: Path | str = MESSAGES_TOML) -> dict[Path, str]:
    schema = load_schema(schema_path)
    return {
        PY_OUT: generate_python(schema),
        C_OUT: generate_c(schema),
        C_FLAT_OUT: generate_c_flat(schema),
        PROTOCOL_MD: _protocol_md(schema),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a committed output is stale")
    args = parser.parse_args(argv)
    stale = []
    for path, text in outputs().items():
        current = path.read_text(encoding="utf-8") if path.exists() else None
        if current != text:
            stale.append(path)
            if not args.check:
                path.write_text(text, encoding="utf-8")
    if args.check and stale:
        for path in stale:
            print(f"stale: {path} (run python -m firmware_proto.generate)", file=sys.stderr)
        return 1
    for path in stale:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
