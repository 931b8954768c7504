"""The `hil` command line.

Each module in hil/commands/ contributes one top-level subcommand through
``register(subparsers)``; each module in hil/bench/ contributes one
``hil bench NAME`` through the same hook. Discovery keeps this file free of
per-feature edits, so features are added without touching a shared list.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from hil import __version__


def _user_errors() -> tuple[type[BaseException], ...]:
    from firmware_proto.errors import ProtocolError
    from hil.errors import HilError

    return (HilError, ProtocolError)


def _discover(package_name: str):
    package = importlib.import_module(package_name)
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{package_name}.{info.name}")
        if hasattr(module, "register"):
            yield module


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"hil {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    bench = sub.add_parser("bench", help="performance benchmarks (medians over repeated runs)")
    bench_sub = bench.add_subparsers(dest="bench", metavar="BENCH")
    bench_sub.required = True
    for module in _discover("hil.bench"):
        module.register(bench_sub)

    for module in _discover("hil.commands"):
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except _user_errors() as exc:
        print(f"hil: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hil: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
