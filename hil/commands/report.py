"""`hil report SESSION.mcap [more ...]`: report.html, report.md and metrics.json."""

from __future__ import annotations

from pathlib import Path

from hil.commands.replay import add_replay_arguments
from hil.errors import HilError
from hil.host.outputs import check_output_dir, prepare_output_dir
from hil.host.replay import replay_session
from hil.host.stabilization_recording import StabilizationError, read_stabilized, stabilization_section
from hil.report import write_report
from hil.report.figures import coordinate_label
from hil.report.tables import fmt, headline_methods, pose_axes
from hil.sweep.report import load_sweep, write_sweep_report


def run(args) -> int:
    from rich.console import Console

    console = Console(stderr=True)
    if args.sweep is not None:
        return run_sweep(args)
    if not args.sessions:
        raise HilError("give one or more SESSION.mcap, or --sweep DIR")
    videos = list(args.video or [])
    if len(videos) > len(args.sessions):
        raise HilError(f"{len(videos)} --video given for {len(args.sessions)} session(s); give at most one per session, in order")
    videos += [None] * (len(args.sessions) - len(videos))
    check_output_dir(args.out, "report")  # before the inputs are read; created once they are good
    baseline = _read_baseline(args.baseline)
    # the moving-base data first (three topics): a baseline that does not fit is refused before replay
    stabilized = [_stabilized(path, baseline) for path in args.sessions]
    evaluated = []
    for path, video, section in zip(args.sessions, videos, stabilized):
        result = replay_session(path, video=video, config_path=args.config, truth=args.truth,
                                calibration_path=args.calibration, console=console,
                                trust_metadata=args.trust_metadata,
                                min_alignment_correlation=args.min_alignment_correlation, stream=None,
                                rig_path=args.rig)
        if section is not None:
            result.session.stabilization = section
            result.session.metrics["stabilization"] = section["metrics"]
        evaluated.append(result.session)
    prepare_output_dir(args.out, "report")
    paths = write_report(evaluated, args.out)
    print_headline(console, evaluated)
    print(f"report: {paths.html}")
    print(f"markdown: {paths.markdown}")
    print(f"metrics: {paths.metrics}")
    return 0


def _read_baseline(path):
    """The --baseline recording's stabilisation data, refused in one line if it has none."""
    if path is None:
        return None
    if not path.is_file():
        raise StabilizationError(f"--baseline {path}: no such file")
    rec = read_stabilized(path)
    if rec is None:
        raise StabilizationError(f"--baseline {path}: the recording has no /sim/base (a session without "
                                 "--disturbance): it is no open-loop baseline")
    if rec.mode != "none":
        # a stabilised session as the reference would report its own residual as "open loop"
        raise StabilizationError(f"--baseline {path}: a --stabilize {rec.mode} session; the open-loop baseline is "
                                 "a --stabilize none session of the same rig and seed")
    return rec


def _stabilized(path, baseline):
    """A session on a moving base's Stabilisation section (against --baseline, else against its
    own base's attitude); None for a session without /sim/base."""
    if not Path(path).is_file():
        return None  # replay names the missing recording
    rec = read_stabilized(path)
    if rec is None:
        if baseline is not None:
            raise StabilizationError(f"{path}: the recording has no /sim/base (a session without --disturbance): "
                                     "--baseline compares sessions on a moving base")
        return None
    return stabilization_section(rec, baseline)


def run_sweep(args) -> int:
    if args.sessions:
        raise HilError(f"--sweep reports a sweep's results folder; give it without SESSION.mcap ({args.sessions[0]})")
    check_output_dir(args.out, "report")
    loaded = load_sweep(args.sweep, args.metric or ())
    prepare_output_dir(args.out, "report")
    report = write_sweep_report(loaded, args.out)
    print(f"report: {report.html}")
    print(f"markdown: {report.markdown}")
    return 0


def print_headline(console, sessions) -> None:
    """Headline errors per session: RMSE and the 99.3 % range of x, y and γ per method."""
    from rich import box
    from rich.table import Table

    from rich.console import Console

    for s in sessions:
        # The planar table needs about 100 columns, a spatial one more; narrower terminals wrap
        # it rather than lose digits.
        columns = max(2 * len(pose_axes(s.metrics)), len(next(iter(s.metrics["orientation"].values()), {})))
        console = Console(file=console.file, width=max(console.width, 104, 28 + 13 * columns))
        table = Table(title=f"{s.label}: pose errors against {s.ground_truth_kind} ground truth",
                      title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False)
        table.add_column("method")
        axes = pose_axes(s.metrics)  # the session's pose coordinates, as metrics.json
        units = ["°" if a.endswith("_deg") else "mm" for a in axes]
        for head in ([f"{coordinate_label(a)} RMSE/{u}" for a, u in zip(axes, units)]
                     + [f"{coordinate_label(a)} 99.3 %" for a in axes]):
            table.add_column(head, justify="right")
        for method in headline_methods(s.metrics):
            stats = list(s.metrics["pose"][method].values())
            table.add_row(method, *(fmt(st["rmse"]) for st in stats),
                          *(f"{fmt(st['p0_35'], 1)}…{fmt(st['p99_65'], 1)}" for st in stats))
        orient = Table(title="orientation error variance / °²", title_justify="left", box=box.SIMPLE_HEAD,
                       pad_edge=False)
        orient.add_column("filter")
        for imu in next(iter(s.metrics["orientation"].values()), {}):  # the session's bodies, as metrics.json
            orient.add_column(imu, justify="right")
        for filt, per_imu in s.metrics["orientation"].items():
            orient.add_row(filt, *(fmt(v["variance"]) for v in per_imu.values()))
        console.print(table)
        console.print(orient)


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="accuracy report (HTML, Markdown, metrics.json) of one or more sessions")
    p.add_argument("sessions", type=Path, nargs="*", metavar="SESSION.mcap")
    p.add_argument("--sweep", type=Path, metavar="DIR", help="report a `hil sweep` results folder instead of sessions")
    p.add_argument("--metric", action="append", metavar="PATTERN",
                   help="with --sweep: metric column(s) to plot, e.g. 'pose.lls3_kalman.*.rmse' (repeatable)")
    p.add_argument("--video", type=Path, action="append", metavar="VIDEO",
                   help="camera video of a session (repeat, in the order of the sessions)")
    p.add_argument("--baseline", type=Path, metavar="OPEN.mcap",
                   help="the open-loop session (hil run ... --stabilize none, same rig and seed) that a "
                        "stabilised session's attenuation is measured against (default: the base's own attitude)")
    add_replay_arguments(p)
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output directory: new, empty, or an earlier hil report output (marked by its .hil-output file)")
    p.set_defaults(func=run)
