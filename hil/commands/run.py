"""`hil run`: one bench session: trajectory, streaming, crash-safe MCAP recording."""

from __future__ import annotations

from pathlib import Path

from hil.commands import _args
from hil.emulator.options import add_emulator_arguments, emulator_config_from_args
from hil.emulator.timing import WORK_MODES
from hil.recording import check_recording_path
from hil.rig import resolve_rig
from hil.trajectory import trajectory_from_spec


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "run", help="run a bench session and record it (MCAP)",
        description="Drive the platform along a trajectory, stream every sensor and record the session. "
                    "The recording is written to OUT.part and renamed to OUT when the session ends "
                    "(normally, on Ctrl-C or on SIGTERM); `hil recover OUT.part` salvages a killed one.",
    )
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--port", help="serial port or pyserial URL of the bench controller")
    where.add_argument("--emulate", action="store_true", help="start an in-process emulated bench behind a pty")
    parser.add_argument("--rig", required=True, help="rig file or name in rigs/")
    parser.add_argument("--trajectory", default="random", help="random, sine or file:PATH (CSV t_s,x_mm,y_mm,gamma_deg)")
    parser.add_argument("--duration", type=_args.trajectory_s, default=14.0, metavar="S", help="trajectory length (default 14 s)")
    parser.add_argument("--rate", type=_args.rate_hz, default=200.0, metavar="HZ", help="sample rate (default 200 Hz)")
    parser.add_argument("--out", required=True, type=Path, help="recording, e.g. session.mcap")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing --out file (it is kept as OUT.bak until the new recording "
                             "is complete, and put back if the session records no sample)")
    parser.add_argument("--camera", choices=["synthetic"], help="record a camera source")
    parser.add_argument("--trajectory-seed", type=_args.seed, default=0, help="seed of the random trajectory")
    parser.add_argument("--work-mode", type=_args.choice_int(WORK_MODES, what="a work mode of the paper's Table 2:"), default=4,
                        help="on-board work mode, a row of the paper's Table 2 (default 4)")
    parser.add_argument("--watchdog-ms", type=_args.integer("ms", 0, 65535), default=500,
                        help="device watchdog timeout, 0 disables (default 500 ms)")
    parser.add_argument("--no-progress", action="store_true", help="no live display")
    add_emulator_arguments(parser)
    parser.set_defaults(func=main)


def main(args) -> int:
    from rich.console import Console

    from hil.session import SessionConfig, SessionRunner, summary_table

    check_recording_path(args.out, force=args.force)  # before anything is opened or generated
    rig = resolve_rig(args.rig)
    trajectory = trajectory_from_spec(rig, args.trajectory, args.duration, args.trajectory_seed)
    config = SessionConfig(
        rig=rig, trajectory=trajectory, out=args.out, rate_hz=args.rate,
        port=None if args.emulate else args.port,
        emulator=emulator_config_from_args(args) if args.emulate else None,
        emulator_speed=args.speed, work_mode=args.work_mode, watchdog_ms=args.watchdog_ms,
        camera=args.camera, trajectory_spec=args.trajectory, force=args.force,
    )
    runner = SessionRunner(config, progress=not args.no_progress)
    try:
        stats = runner.run()
    finally:
        if runner.recorder is not None:  # a session refused before it recorded anything has no summary
            Console(stderr=True).print(summary_table(runner.stats))
    print(f"recorded {stats.out}")
    return 0
