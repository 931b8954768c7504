"""`hil perf all` (alias `hil bench all`): run every registered benchmark in turn (what `make bench` calls)."""

from __future__ import annotations

import sys
import time

from hil.cli import build_parser


def _bench_names(parser) -> list[str]:
    import argparse

    bench = next(a for a in parser._subparsers._group_actions if isinstance(a, argparse._SubParsersAction))
    bench_parser = bench.choices["perf"]
    sub = next(a for a in bench_parser._subparsers._group_actions if isinstance(a, argparse._SubParsersAction))
    return [name for name in sub.choices if name != "all"]


def run_all(args) -> int:
    parser = build_parser()
    names = _bench_names(parser)
    if args.only:
        unknown = sorted(set(args.only) - set(names))
        if unknown:
            print(f"hil bench all: unknown benchmark(s) {', '.join(unknown)}; known: {', '.join(names)}", file=sys.stderr)
            return 2
        names = [n for n in names if n in args.only]
    failed = []
    for name in names:
        argv = ["perf", name] + (["--json"] if args.json else [])
        print(f"== hil bench {name}", file=sys.stderr, flush=True)
        start = time.perf_counter()
        try:
            bench_args = parser.parse_args(argv)
            rc = int(bench_args.func(bench_args) or 0)
        except SystemExit as exc:  # a benchmark's own argument error
            rc = int(exc.code or 0)
        except Exception as exc:  # noqa: BLE001 - one broken benchmark must not hide the others
            print(f"hil bench {name}: {type(exc).__name__}: {exc}", file=sys.stderr)
            rc = 1
        print(f"== hil bench {name}: exit {rc} after {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
        if rc:
            failed.append(name)
    if failed:
        print(f"hil bench all: failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


def register(subparsers) -> None:
    p = subparsers.add_parser("all", help="run every registered benchmark (make bench)")
    p.add_argument("--json", action="store_true", help="pass --json to every benchmark")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these benchmarks")
    p.set_defaults(func=run_all)
