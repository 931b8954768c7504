"""`hil tune SESSION.mcap --out EST.toml`: fit the orientation filters to ground truth."""

from __future__ import annotations

from pathlib import Path

from hil.commands.replay import add_replay_arguments
from hil.core.estimation.config import KALMAN_VARIANTS, body_names
from hil.host.outputs import check_output_file
from hil.host.replay import replay_session
from hil.host.replay_stream import StreamSettings
from hil.host.tuning import check_tunable, tune_config
from hil.host.tuning_series import SeriesCollector, tune_series

TUNE_HEADER = "# Fitted by `hil tune"


def _written_by_tune(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read(len(TUNE_HEADER)) == TUNE_HEADER
    except (OSError, UnicodeDecodeError):
        return False


def run(args) -> int:
    from rich import box
    from rich.console import Console
    from rich.table import Table

    console = Console(stderr=True)
    # an earlier `hil tune` output may be refitted; any other file is the user's
    check_output_file(args.out, replace=_written_by_tune(args.out),
                      hint="hil tune replaces only a configuration it wrote itself; give a new name for --out")
    # a long recording is read in blocks, keeping only the fit's inputs (hil.host.tuning_series)
    collector = SeriesCollector()
    result = replay_session(args.session, video=args.video, config_path=args.config, truth=args.truth,
                            calibration_path=args.calibration, console=console, trust_metadata=args.trust_metadata,
                            min_alignment_correlation=args.min_alignment_correlation, rig_path=args.rig,
                            stream=None, stream_settings=StreamSettings(collect=collector))
    series = tune_series(result, collector)
    check_tunable(args.session, series.t_s, series.truth_angles_deg, series.samples, series.lost)
    console.print(f"fitting τ and Kalman Q, R per IMU to {series.ground_truth} ground truth "
                  f"({series.t_s.size} samples, Levenberg-Marquardt)")
    base = result.config if args.variant is None else result.config.with_(kalman_variant=args.variant)
    console.print(f"Kalman variant {base.kalman_variant}: {KALMAN_VARIANTS[base.kalman_variant]}")
    tuned = tune_config(base, series.angle_acc_deg, series.rate_dps, series.dt_s, series.truth_angles_deg,
                        series.angle_names)
    table = Table(box=box.SIMPLE_HEAD, pad_edge=False,
                  title="fitted parameters (RMSE of the filtered angle against ground truth, before → after)",
                  title_justify="left")
    for head in ("IMU", "τ", "complementary RMSE/°", "Q angle", "Q bias", "R", "Kalman RMSE/°"):
        table.add_column(head, justify="left" if head == "IMU" else "right")
    for name, c, k in zip(body_names(tuned.config.kind), tuned.complementary, tuned.kalman):
        table.add_row(name, f"{c.tau:.4f}", f"{c.rmse_before_deg:.3f} → {c.rmse_deg:.3f}", f"{k.q_angle:.3g}",
                      f"{k.q_bias:.3g}", f"{k.r:.3g}", f"{k.rmse_before_deg:.3f} → {k.rmse_deg:.3f}")
    Console(file=console.file, width=max(console.width, 100)).print(table)
    header = (f"{TUNE_HEADER} {args.session}` to {result.session.ground_truth_kind} ground truth\n"
              f"# (Levenberg-Marquardt; R = variance of the accelerometer angle error; Kalman variant "
              f"{tuned.config.kalman_variant}).\n")
    args.out.write_text(header + tuned.config.to_toml(), encoding="utf-8")
    print(f"estimator configuration: {args.out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("tune", help="fit complementary τ and Kalman Q/R per IMU to ground truth (LM)")
    p.add_argument("session", type=Path, metavar="SESSION.mcap")
    p.add_argument("--video", type=Path, metavar="VIDEO", help="camera video of the session (optical ground truth)")
    add_replay_arguments(p)
    p.add_argument("--variant", choices=tuple(KALMAN_VARIANTS), default=None,
                   help="Kalman variant to fit (default: the configuration's, kalman.variant): "
                        + "; ".join(f"{k}: {v}" for k, v in KALMAN_VARIANTS.items()))
    p.add_argument("--out", type=Path, required=True, metavar="EST.toml", help="estimator configuration to write")
    p.set_defaults(func=run)
