"""`hil demo`: the paper's experiment on the emulated bench, end to end (what `make demo` runs).

Emulates the reference bench (the paper's rig file, a randomised 14 s trajectory at the
paper's 57.85 Hz, the synthetic camera at 60 fps), records the session, runs the optical
pipeline on the recorded frames, evaluates every estimator against that optical ground
truth and writes the report.
"""

from __future__ import annotations

import time
from pathlib import Path

from hil.commands import _args
from hil.core.table2 import DEFAULT_WORK_MODE, PAPER_RATE_HZ as PAPER_RATE_HZ_BY_MODE
from hil.commands.report import print_headline
from hil.devices.emulator.options import SPEED
from hil.host.outputs import prepare_output_dir
from hil.host.replay import replay_session
from hil.host.replay_outputs import write_replay_outputs
from hil.report import write_report
from hil.core.kinematics.interface import check_session_kind
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.host.truth import optical_truth_measures
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls import device_url

# What `hil demo` wrote before output folders were marked: such a folder is still its own.
_DEMO_NAMES = frozenset({"session.mcap", "replay", "report"})
_REPLAY_NAMES = frozenset({"estimates.csv", "estimates.mcap", "metrics.json"})
_REPORT_NAMES = frozenset({"report.html", "report.md", "metrics.json", "figures"})
PAPER_RATE_HZ = PAPER_RATE_HZ_BY_MODE[DEFAULT_WORK_MODE]  # Table 2, row 4: what the paper streamed during its experiment
PAPER_DURATION_S = 14.0


def run(args) -> int:
    from rich.console import Console

    console = Console(stderr=True)
    start = time.perf_counter()
    out = args.out
    # demo-out/ is the demo's own and is replaced on every run; each subfolder is marked with the
    # command whose output it holds, so `hil replay|report --out demo-out/...` may reuse it too
    rig = resolve_rig(args.rig)
    check_session_kind(rig.mechanism, args.rig)  # before any output folder is made
    prepare_output_dir(out, "demo", legacy_names=_DEMO_NAMES)
    prepare_output_dir(out / "replay", "replay", legacy_names=_REPLAY_NAMES)
    prepare_output_dir(out / "report", "report", legacy_names=_REPORT_NAMES)
    session_path = out / "session.mcap"
    # a rig without [camera] (the tripod gimbal) is evaluated against simulation truth
    camera = None if args.no_camera or rig.camera is None else "synthetic"
    console.print(f"[bold]1/3[/] emulating {rig.name}: {args.duration:g} s random trajectory at {args.rate:g} Hz"
                  + (", synthetic camera" if camera else ""))
    config = SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", args.duration, args.seed),
                           out=session_path, port=device_url("emu", args.rig, seed=args.seed, speed=args.speed),
                           rate_hz=args.rate, camera=camera, trajectory_spec="random", force=True)
    runner = SessionRunner(config, progress=not args.no_progress)
    runner.run()
    recorded_s = time.perf_counter() - start
    # a rig whose poses the camera cannot measure (no [[markers]] for a coupled spatial kind) is
    # evaluated against simulation truth, the camera's frames still recorded
    optical = camera is not None and optical_truth_measures(rig)
    truth = "frames" if optical else "simulation"
    console.print(f"[bold]2/3[/] replaying {session_path.name}: estimators and "
                  + ("optical pipeline on the recorded frames" if optical else "simulation truth"))
    result = replay_session(session_path, truth=truth, label="demo", console=console)
    write_replay_outputs(result, out / "replay")
    console.print("[bold]3/3[/] writing the report")
    paths = write_report([result.session], out / "report")
    print_headline(Console(), [result.session])
    elapsed = time.perf_counter() - start
    console.print(f"session recorded in {recorded_s:.1f} s; total {elapsed:.1f} s")
    print(f"report: {paths.html}")
    print(f"markdown: {paths.markdown}")
    print(f"metrics: {paths.metrics}")
    print(f"session: {session_path}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="the paper's experiment on the emulated bench, with report (make demo)")
    p.add_argument("--out", type=Path, default=Path("demo-out"), help="output directory (default demo-out/)")
    p.add_argument("--rig", default="planar_3rpr_paper", help="rig file or name in rigs/")
    p.add_argument("--duration", type=_args.trajectory_s, default=PAPER_DURATION_S, metavar="S",
                   help=f"trajectory length (default {PAPER_DURATION_S:g} s, as in the paper)")
    p.add_argument("--rate", type=_args.rate_hz, default=PAPER_RATE_HZ, metavar="HZ",
                   help=f"sample rate (default {PAPER_RATE_HZ} Hz, as in the paper)")
    p.add_argument("--seed", type=_args.seed, default=1, help="seed of the trajectory and the emulator (default 1)")
    p.add_argument("--speed", type=SPEED, default=1.0,
                   help="emulated device clock relative to wall-clock time (default 1: real time)")
    p.add_argument("--no-camera", action="store_true",
                   help="no synthetic camera: evaluate against simulation truth instead of the optical pipeline")
    p.add_argument("--no-progress", action="store_true", help="no live display while recording")
    p.set_defaults(func=run)
