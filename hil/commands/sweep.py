"""`hil sweep`: many emulated sessions from a spec, or a folder of recordings re-evaluated, on Dask."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hil.commands import _args
from hil.sweep.results import SweepError
from hil.sweep.runner import recordings_plan, run_plan, spec_plan
from hil.sweep.spec import load_spec


def _scheduler(text: str) -> str:
    if "://" not in text or not text.split("://", 1)[1]:
        raise argparse.ArgumentTypeError(f"must be a Dask scheduler address such as tcp://HOST:8786, got {text!r}")
    return text


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="run a parameter sweep of emulated sessions, or re-evaluate a folder of recordings (Dask)",
        description="SPEC.toml names the rig, the parameters to vary (grid, random or Latin hypercube), the "
                    "repeats and the metrics (docs/sweeps.md); each point is a free-running emulated session, "
                    "replayed and evaluated. With --recordings, every recording of a folder (or glob) is replayed "
                    "with --config. Runs go to a Dask cluster: a local one with a worker per core unless "
                    "--scheduler names one. Results: OUT/results.parquet (one row per run); re-running the same "
                    "command skips the finished runs. `hil report --sweep OUT` plots them.")
    p.add_argument("spec", nargs="?", type=Path, help="the sweep spec (TOML)")
    p.add_argument("--recordings", metavar="DIR|GLOB", help="re-evaluate these recordings instead of running a spec")
    p.add_argument("--config", type=Path, help="estimator configuration for --recordings (default: each one's recorded)")
    p.add_argument("--out", type=Path, help="results folder, shared by every worker (default for --recordings: "
                                            "sweep-CONFIG in the current folder)")
    p.add_argument("--scheduler", type=_scheduler, metavar="tcp://HOST:8786",
                   help="an existing Dask scheduler (default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=_args.integer("", 1, 1024), help="local workers (default: one per core)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def main(args) -> int:
    if args.recordings is not None:
        if args.spec is not None:
            raise SweepError(f"give SPEC.toml or --recordings, not both ({args.spec} and --recordings {args.recordings})")
        plan = recordings_plan(args.recordings, args.config)
        out = args.out or Path(f"sweep-{args.config.stem if args.config else 'recorded'}")
    else:
        if args.spec is None:
            raise SweepError("give a sweep spec (SPEC.toml) or --recordings DIR")
        if args.config is not None:
            raise SweepError("--config is for --recordings; a spec names its estimator settings itself "
                             "(estimator = \"FILE\" and estimator keys such as \"complementary.tau\")")
        if args.out is None:
            raise SweepError("--out DIR is required: the results folder every worker writes to")
        spec = load_spec(args.spec)
        plan = spec_plan(spec, args.out)
        out = args.out
    if args.scheduler is not None and args.workers is not None:
        raise SweepError("--workers sizes the local cluster; a --scheduler's cluster has its own workers")
    outcome = run_plan(plan, out, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress)
    ran = outcome.done + outcome.failed
    rate = f", {ran / outcome.wall_s:.2f} runs/s on {outcome.workers} workers" if ran else ""
    print(f"{outcome.total} runs: {outcome.skipped} already finished, {outcome.done} done, {outcome.failed} failed{rate}")
    if outcome.table is not None:
        print(f"results: {outcome.table}")
    if outcome.failed:
        print(f"hil: warning: {outcome.failed} run(s) failed (their rows hold the error); the first, "
              f"{outcome.first_error}", file=sys.stderr)
    return 0
