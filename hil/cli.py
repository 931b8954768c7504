"""The `hil` command line.

Each module in hil/commands/ contributes one top-level subcommand through
``register(subparsers)``; each module in hil/perf/ contributes one
``hil perf NAME`` (the benchmarks; ``hil bench`` is its alias) through the same hook. Discovery keeps this file free of
per-feature edits, so features are added without touching a shared list.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import tempfile
import traceback
from pathlib import Path

from firmware_proto.errors import ProtocolError
from hil import __version__
from hil.errors import INPUT_ERRORS

EXIT_USER_ERROR = 2
EXIT_BUG = 70  # EX_SOFTWARE of sysexits.h
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a writer killed by the pipe


# Errors the user can act on; their message is the whole report.
USER_ERRORS: tuple[type[BaseException], ...] = (*INPUT_ERRORS, ProtocolError)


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

    # "perf", not "bench": the pytest fixture `bench` is the bench hardware; the old name stays an alias
    perf = sub.add_parser("perf", aliases=["bench"], help="performance benchmarks (medians over repeated runs)")
    bench_sub = perf.add_subparsers(dest="bench", metavar="BENCH")
    bench_sub.required = True
    for module in _discover("hil.perf"):
        module.register(bench_sub)

    for module in _discover("hil.commands"):
        module.register(sub)
    return parser


def _one_line(text: str) -> str:
    """A message on one line: a multi-line error text is joined with '; '."""
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip()) or "(no message)"


def _write_traceback(exc: BaseException) -> Path | None:
    """Keep the traceback of an unexpected error in a file the user can attach to a bug report."""
    try:
        fd, name = tempfile.mkstemp(prefix="hil-traceback-", suffix=".txt")
        with os.fdopen(fd, "w", encoding="utf-8") as out:
            out.write(f"hil {__version__}, python {sys.version.split()[0]}\n")
            out.write(f"argv: {sys.argv!r}\n\n")
            out.write("".join(traceback.format_exception(exc)))
        return Path(name)
    except OSError:
        return None


def _quiet_stdout() -> None:
    """After a broken pipe, point stdout at /dev/null so Python's exit flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def main(argv: list[str] | None = None) -> int:
    """Run one command. Every failure ends in one line on stderr and a distinct exit code:
    2 for an error the user can act on (bad input, a device or file problem), 130 for Ctrl-C,
    141 for a closed output pipe, and 70 for a bug, whose traceback goes to a file."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        result = args.func(args)
    except USER_ERRORS as exc:
        print(f"hil: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("hil: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as exc:
        # the environment, not the program: a full disk, a permission, a vanished file
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"hil: error: {where}{exc.strerror or _one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except (SystemExit, GeneratorExit):
        raise
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line and a file
        path = _write_traceback(exc)
        where = f"; the traceback is in {path}" if path else ""
        print(f"hil: internal error: {type(exc).__name__}: {_one_line(exc)} (this is a bug{where})",
              file=sys.stderr)
        return EXIT_BUG
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
