"""`hil run`: one bench session: trajectory, streaming, crash-safe MCAP recording."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hil.host import live as live_view
from hil.commands import _args
from hil.devices.emulator.options import add_emulator_arguments, disturbance_from_args, emulator_config_from_args
from hil.core.table2 import DEFAULT_WORK_MODE, WORK_MODES
from hil.host.recording import check_recording_path
from hil.core.estimation.chain import skipped_estimators
from hil.core.kinematics.interface import check_session_kind
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.host.session_display import summary_table
from hil.host.stabilizer import STABILIZE_MODES, check_stabilizable, session_setpoints
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import url_from_args


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "run", help="run a bench session and record it (MCAP)",
        description="Drive the platform along a trajectory, stream every sensor and record the session. "
                    "The recording is written to OUT.part and renamed to OUT when the session ends "
                    "(normally, on Ctrl-C or on SIGTERM); `hil recover OUT.part` salvages a killed one.",
    )
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--port", help="serial port or pyserial URL of the bench controller: /dev/ttyACM0, a pty, "
                                      "socket://HOST:PORT, emu://RIG?seed=1&speed=2 (the emulator), "
                                      "vboard://RIG?elf=FW.elf (the firmware on simavr)")
    where.add_argument("--emulate", action="store_true",
                       help="short for --port emu://RIG?... built from --rig and the emulated bench options below")
    parser.add_argument("--rig", required=True, help="rig file or name in rigs/")
    parser.add_argument("--trajectory", default="random", help="random, sine, calibration (moves over the strokes' whole reach, for hil calibrate) or file:PATH (CSV t_s,x_mm,y_mm,gamma_deg)")
    parser.add_argument("--duration", type=_args.trajectory_s, default=14.0, metavar="S", help="trajectory length (default 14 s)")
    parser.add_argument("--rate", type=_args.rate_hz, default=200.0, metavar="HZ", help="sample rate (default 200 Hz)")
    parser.add_argument("--out", required=True, type=Path, help="recording, e.g. session.mcap")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing --out file (it is kept as OUT.bak until the new recording "
                             "is complete, and put back if the session records no sample)")
    parser.add_argument("--camera", choices=["synthetic"], help="record a camera source")
    parser.add_argument("--trajectory-seed", type=_args.seed, default=0, help="seed of the random trajectory")
    parser.add_argument("--work-mode", type=_args.choice_int(WORK_MODES, what="a work mode of the paper's Table 2:"), default=DEFAULT_WORK_MODE,
                        help="on-board work mode, a row of the paper's Table 2 (default 4)")
    parser.add_argument("--watchdog-ms", type=_args.integer("ms", 0, 65535), default=500,
                        help="device watchdog timeout, 0 disables (default 500 ms)")
    parser.add_argument("--stabilize", choices=STABILIZE_MODES, default=None,
                        help="keep the camera platform level on the moving base instead of following the "
                             "trajectory: harmonic (base-IMU feedforward of the rotor harmonics, trimmed by the "
                             "platform IMU), feedforward (base IMU only) or none (held at home: the open-loop "
                             "baseline); needs --disturbance uav and a base IMU")
    parser.add_argument("--stabilize-clock", choices=("stamped", "sample"), default="stamped",
                        help="the device instant each stabilising setpoint is predicted for: stamped (default: the "
                             "latest sample instant the device has reached when it is sent, from the samples' arrival "
                             "times) or sample (the instant of the sample it answers; BENCHMARKS.md compares them)")
    parser.add_argument("--no-progress", action="store_true", help="no live display")
    add_live_arguments(parser, "serve the session live to Foxglove")
    add_emulator_arguments(parser)
    parser.set_defaults(func=main)


def live_address(text: str) -> tuple[str, int]:
    try:
        return live_view.parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_live_arguments(parser, what: str) -> None:
    parser.add_argument("--live", nargs="?", const=live_view.parse_address(live_view.DEFAULT_ADDRESS),
                        type=live_address, metavar="HOST:PORT",
                        help=f"{what} over the Foxglove WebSocket protocol (default {live_view.DEFAULT_ADDRESS}; "
                             "an address other than localhost is reachable by other machines)")
    parser.add_argument("--live-image-rate", type=_args.number("Hz", 0.0, 1000.0), default=live_view.DEFAULT_IMAGE_RATE_HZ,
                        metavar="HZ", help=f"camera frames sent live per second, 0 = all "
                                           f"(default {live_view.DEFAULT_IMAGE_RATE_HZ:g} Hz)")


def start_live(args) -> live_view.LiveServer | None:
    """The live server, started before the session so that a port in use refuses it."""
    if args.live is None:
        return None
    host, port = args.live
    server = live_view.LiveServer(host, port, image_rate_hz=args.live_image_rate).start()
    live_view.print_warning(server)
    print(f"live view: {server.url} (open it in Foxglove: Open connection > Foxglove WebSocket)", file=sys.stderr)
    return server


def main(args) -> int:
    check_recording_path(args.out, force=args.force)  # before anything is opened or generated
    rig = resolve_rig(args.rig)
    check_session_kind(rig.mechanism, args.rig)
    if args.camera is not None:
        rig.require("camera", for_command=f"--camera {args.camera}")
    if args.stabilize is not None:
        check_stabilizable(rig, args.rig, args.stabilize, args.disturbance)
    trajectory = trajectory_from_spec(rig, args.trajectory, args.duration, args.trajectory_seed)
    if args.emulate:
        emulator_config_from_args(args, rig)  # the flags' own words for a combination they refuse
    live = start_live(args)
    if live is not None:
        live.advertise([f"/imu/{imu.name}" for imu in rig.imus] + [f"/actuator/{a.name}" for a in rig.actuators])
    try:
        return _run(args, rig, trajectory, live)
    finally:
        if live is not None:
            live.close()


def _run(args, rig, trajectory, live) -> int:
    from rich.console import Console

    config = SessionConfig(
        rig=rig, trajectory=trajectory, out=args.out, rate_hz=args.rate,
        port=url_from_args("emu", args.rig, args) if args.emulate else args.port,
        work_mode=args.work_mode, watchdog_ms=args.watchdog_ms,
        camera=args.camera, trajectory_spec=args.trajectory, force=args.force, live=live,
        setpoints=None if args.stabilize is None else session_setpoints(
            rig, args.rig, args.stabilize, args.rate, disturbance_from_args(args, rig) if args.emulate else None,
            speed=args.speed if args.emulate else 1.0, stamped=args.stabilize_clock == "stamped"),
    )
    runner = SessionRunner(config, progress=not args.no_progress)
    try:
        stats = runner.run()
    finally:
        if runner.recorder is not None:  # a session refused before it recorded anything has no summary
            Console(stderr=True).print(summary_table(runner.stats))
            if live is not None:
                live.drain()
                for name, value in live.stats.rows():
                    print(f"{name}: {value}", file=sys.stderr)
    for text in skipped_estimators(rig.mechanism):
        print(f"note: live estimates without {text}", file=sys.stderr)
    print(f"recorded {stats.out}")
    return 0
