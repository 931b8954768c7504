"""`hil perf longreplay` (alias `hil bench longreplay`): replay and report of long recordings,
wall time per sample and peak RSS, and how both grow with the session's length.

Setup (not timed): for each `--minutes`, an emulated recording at `--rate` made free-running
(the emulator with no transport and no clock, `hil.devices.emulator.device.free_run`, a sine
trajectory, SIM_TRUTH on the wire), written by the session's Recorder with the metadata a
session writes (rig, session configuration, device protocol) and one /device/sample per
sample. Timed: `hil replay REC --out DIR` and `hil report REC --out DIR` as whole processes,
`--runs` times each, as a user runs them; wall time and the process's peak RSS (its
rusage ru_maxrss). Medians over the runs; the growth is the longest session's median over the
shortest one's.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from firmware_proto import PROTO_MAJOR, PROTO_MINOR, decode_capture_arrays
from firmware_proto.samples import sample_columns
from hil import __version__
from hil.commands import _args
from hil.core.rig import resolve_rig
from hil.core.trajectory import sine_trajectory
from hil.devices.emulator import device as emulator
from hil.host.device_time import U32Unwrap
from hil.host.recording import Recorder

SETPOINT_MS = 100.0
RSS_GROWTH_TARGET = 1.3
US_PER_SAMPLE_TARGET = 100.0


def _minutes_list(text: str) -> list[float]:
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:
        raise argparse.ArgumentTypeError(f"must be a comma-separated list of minutes, got {text!r}")
    parse = _args.number("minutes", 0.0, 24 * 60.0, lo_open=True)
    return [parse(p) for p in parts]


_minutes_list.__name__ = "list of minutes"


def make_recording(rig, minutes: float, rate_hz: float, path: Path, progress=None) -> int:
    """An emulated free-running recording of `minutes` at `rate_hz`; returns its samples."""
    seconds = minutes * 60.0
    dev = emulator.EmulatedDevice(rig)
    traj = sine_trajectory(rig, seconds)
    unwrap = U32Unwrap()
    n = 0
    with Recorder(path) as rec:
        rec.metadata("rig", {"toml": rig.source_text, "path": str(rig.source_path)})
        rec.metadata("session", {"software": f"parallel-hil {__version__}",
                                 "configuration": {"period_us": int(round(1e6 / rate_hz)), "rate_hz": rate_hz,
                                                   "work_mode": 4, "free_running": True},
                                 "trajectory": "sine", "started_unix_s": 0.0})
        rec.metadata("device", {"proto_major": str(PROTO_MAJOR), "proto_minor": str(PROTO_MINOR)})
        for frames in emulator.free_run(dev, traj, rate_hz, seconds, SETPOINT_MS):
            data = b"".join(frames)
            if not data:
                continue
            table = sample_columns(decode_capture_arrays(data).tables, len(rig.imus))
            times = [] if table is None else [unwrap(int(t)) for t in table["t_us"]]
            log_ns = 1_000_000_000 + (times[-1] if times else n) * 1000
            rec.write_wire("/wire/rx", data, log_ns)
            for t in times:
                rec.write("/device/sample", {"t_us": t}, 1_000_000_000 + t * 1000)
            n += len(times)
            if progress is not None:
                progress(n)
    return n


def _record_in_child(minutes: float, rate_hz: float, path: str, done) -> None:
    done.value = make_recording(resolve_rig("planar_3rpr_paper"), minutes, rate_hz, Path(path),
                                lambda n: setattr(done, "value", n))


def _make_recording_apart(minutes: float, rate_hz: float, path: Path, progress) -> int:
    """`make_recording` in a process of its own. A child's ru_maxrss starts from its parent's
    resident size at the fork, so recording an hour in this process (some 500 MiB) would
    put a floor under every peak measured after it."""
    ctx = multiprocessing.get_context("spawn")
    done = ctx.Value("q", 0)
    child = ctx.Process(target=_record_in_child, args=(minutes, rate_hz, str(path), done))
    child.start()
    while child.is_alive():
        child.join(0.5)
        progress(done.value)
    if child.exitcode != 0:
        raise RuntimeError(f"making the {minutes:g} min recording failed (exit {child.exitcode})")
    return int(done.value)


def _timed(argv: list[str]) -> dict:
    """Wall time and peak RSS of one process (its own rusage, not this one's)."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _pid, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{' '.join(argv)} failed: {err.strip()[-400:]}")
    return {"wall_s": wall, "peak_rss_mib": usage.ru_maxrss / 1024.0}


def run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    console = Console(stderr=True)
    results: dict = {"benchmark": "longreplay", "rate_hz": args.rate, "runs": args.runs,
                     "machine_note": "2 shared cores; other work may run concurrently", "sessions": []}
    hil = [sys.executable, "-m", "hil"]
    with tempfile.TemporaryDirectory(prefix="hil-bench-longreplay-") as tmp:
        work = Path(tmp)
        for minutes in args.minutes:
            rec = work / f"session_{minutes:g}min.mcap"
            total = int(minutes * 60 * args.rate)
            with Progress(TextColumn(f"setup: {minutes:g} min at {args.rate:g} Hz"), BarColumn(), MofNCompleteColumn(),
                          TimeRemainingColumn(), console=console, transient=True) as progress:
                task = progress.add_task("samples", total=total)
                n = _make_recording_apart(minutes, args.rate, rec, lambda done: progress.update(task, completed=done))
            row = {"minutes": minutes, "samples": n, "recording_mib": rec.stat().st_size / 2**20}
            for command in ("replay", "report"):
                runs = []
                for i in range(args.runs):
                    out = work / f"{command}_{minutes:g}_{i}"
                    runs.append(_timed(hil + [command, str(rec), "--out", str(out)]))
                    console.print(f"{minutes:g} min ({n} samples): hil {command} run {i + 1}/{args.runs}: "
                                  f"{runs[-1]['wall_s']:.1f} s, peak RSS {runs[-1]['peak_rss_mib']:.0f} MiB")
                    subprocess.run(["rm", "-rf", str(out)], check=False)
                wall = statistics.median(r["wall_s"] for r in runs)
                row[command] = {"median_wall_s": wall, "us_per_sample": wall / max(n, 1) * 1e6,
                                "median_peak_rss_mib": statistics.median(r["peak_rss_mib"] for r in runs),
                                "all": runs}
            results["sessions"].append(row)
            rec.unlink()
    first, last = results["sessions"][0], results["sessions"][-1]
    results["growth"] = {command: {
        "rss_ratio": last[command]["median_peak_rss_mib"] / first[command]["median_peak_rss_mib"],
        "us_per_sample_ratio": last[command]["us_per_sample"] / first[command]["us_per_sample"],
        "rss_target": RSS_GROWTH_TARGET} for command in ("replay", "report")}
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(f"hil replay / hil report of emulated sessions at {args.rate:g} Hz, median of {args.runs} runs each")
        print(f"{'minutes':>8} {'samples':>9} {'replay µs/sample':>17} {'replay MiB':>11} "
              f"{'report µs/sample':>17} {'report MiB':>11}")
        for row in results["sessions"]:
            print(f"{row['minutes']:>8g} {row['samples']:>9d} {row['replay']['us_per_sample']:>17.1f} "
                  f"{row['replay']['median_peak_rss_mib']:>11.0f} {row['report']['us_per_sample']:>17.1f} "
                  f"{row['report']['median_peak_rss_mib']:>11.0f}")
        for command, g in results["growth"].items():
            print(f"{command}: peak RSS ×{g['rss_ratio']:.2f} from {first['minutes']:g} to {last['minutes']:g} min "
                  f"(target ≤ ×{RSS_GROWTH_TARGET}); time per sample ×{g['us_per_sample_ratio']:.2f}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("longreplay", help="hil replay / hil report of long recordings: time per sample, "
                                                 "peak RSS, growth with length")
    p.add_argument("--minutes", type=_minutes_list, default=[1.0, 60.0],
                   help="session lengths, minutes (comma-separated; default 1,60)")
    p.add_argument("--rate", type=_args.rate_hz, default=500.0, help="sample rate, Hz (default 500)")
    p.add_argument("--runs", type=_args.count, default=3, help="runs of each command per length (default 3)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=run)
