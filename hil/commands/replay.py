"""`hil replay SESSION.mcap`: re-run every estimator on a recording and evaluate it."""

from __future__ import annotations

from pathlib import Path

from hil.commands import _args
from hil.commands.run import add_live_arguments, start_live
from hil.host.live_replay import stream_recordings
from hil.host.outputs import check_output_dir, prepare_output_dir
from hil.host.replay import replay_session
from hil.host.replay_outputs import write_replay_outputs


def add_replay_arguments(p) -> None:
    p.add_argument("--config", type=Path, metavar="EST.toml",
                   help="estimator configuration (`hil tune` writes one); default: the one the session "
                        "ran with live, else the paper's values")
    p.add_argument("--calibration", type=Path, metavar="CAL.json",
                   help="camera calibration (hil vision calibrate); default: the rig's nominal camera")
    p.add_argument("--truth", choices=("auto", "video", "frames", "simulation"), default="auto",
                   help="ground-truth source; auto = video if given, else recorded frames, else simulation truth")
    p.add_argument("--min-alignment-correlation", type=_args.number("", -1.0, 1.0), default=None, metavar="R",
                   help="refuse a --video whose camera-IMU clock alignment peaks below this correlation "
                        "(default 0.9: a video of another session scores lower)")
    p.add_argument("--rig", type=Path, metavar="RIG.toml",
                   help="evaluate with this rig file (e.g. `hil calibrate`'s) instead of the recorded one; "
                        "it must have the recorded rig's kind, bodies, actuators and IMUs")
    p.add_argument("--trust-metadata", action="store_true",
                   help="use the recorded rig, estimator and session metadata even if they do not match the "
                        "checksums recorded with them")


def run(args) -> int:
    from rich.console import Console

    console = Console(stderr=True)
    check_output_dir(args.out, "replay")  # before the inputs are read; created once they are good
    live = start_live(args)  # a port in use is refused first; a viewer can connect during the replay
    try:
        return _replay(args, console, live)
    finally:
        if live is not None:
            live.close()


def _replay(args, console, live) -> int:
    result = replay_session(args.session, video=args.video, config_path=args.config, truth=args.truth,
                            calibration_path=args.calibration, console=console, trust_metadata=args.trust_metadata,
                            min_alignment_correlation=args.min_alignment_correlation, out_dir=args.out,
                            prepare_out=lambda: prepare_output_dir(args.out, "replay"), stream=None,
                            rig_path=args.rig)
    if not result.written:
        prepare_output_dir(args.out, "replay")
    paths = write_replay_outputs(result, args.out)
    s = result.session
    origin = s.metrics["source"]["configuration"]["origin"]
    console.print(f"replayed {s.metrics['sampling']['samples']} samples of {args.session} (ground truth: {s.ground_truth_kind}; "
                  f"estimator configuration: {origin})")
    for line in result.notes:
        console.print(f"  {line}")
    for name, path in paths.items():
        print(f"{name}: {path}")
    if live is not None:
        _stream_live(args, live, [args.session, paths["overlay_mcap"]], console)
    return 0


def _stream_live(args, live, files, console) -> None:
    console.print(f"streaming {args.session} and its replayed estimates at {args.speed:g}x (Ctrl-C stops)")
    try:
        stream_recordings(live, files, speed=args.speed)
    except KeyboardInterrupt:
        pass
    live.drain()
    for name, value in live.stats.rows():
        console.print(f"{name}: {value}")


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="re-run the estimators on a recorded session and evaluate them")
    p.add_argument("session", type=Path, metavar="SESSION.mcap")
    p.add_argument("--video", type=Path, metavar="VIDEO", help="camera video of the session (optical ground truth)")
    add_replay_arguments(p)
    add_live_arguments(p, "after the replay, stream the recording and the replayed estimates")
    p.add_argument("--speed", type=_args.number("", 0.01, 1000.0), default=1.0, metavar="X",
                   help="--live pace, a multiple of the recorded rate (default 1)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output directory: new, empty, or an earlier hil replay output (marked by its .hil-output file)")
    p.set_defaults(func=run)
