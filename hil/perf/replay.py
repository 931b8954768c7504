"""`hil bench replay`: replay + report time of a 14 s session with video, and `hil demo` wall time.

Setup (not timed): an emulated 14 s session at the paper's 57.85 Hz, and a 60 fps video of
its simulated motion rendered by the synthetic camera. Timed: `replay_session` with that
video (optical pipeline, clock alignment, every estimator) plus `write_report`, repeated;
then `hil demo` end to end in a subprocess, as `make demo` runs it once installed.
Medians of the repeats are reported.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hil.commands import _args
from hil.errors import HilError
from hil.perf import longreplay
from hil.devices.emulator.device import EmulatorConfig
from hil.core.kinematics.interface import pose_to_edge
from hil.host.recorded import read_recording
from hil.host.recorded_samples import decode_samples
from hil.host.replay import replay_session
from hil.host.truth import simulation_truth
from hil.report import write_report
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url
from vision.synthetic import SyntheticCamera
from vision.synthetic_video import render_video

SESSION_S = 14.0
RATE_HZ = 57.85
VIDEO_FPS = 60.0


def _prepare(work: Path, console) -> tuple[Path, Path]:
    import numpy as np

    rig = resolve_rig("planar_3rpr_paper")
    session = work / "bench_session.mcap"
    console.print(f"setup: recording a {SESSION_S:g} s emulated session at {RATE_HZ} Hz")
    SessionRunner(SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", SESSION_S, 7), out=session,
                                rate_hz=RATE_HZ,
                                port=local_device_url(rig, EmulatorConfig(seed=7), speed=4.0),
                                trajectory_spec="random"), progress=False).run()
    rec = read_recording(session, with_frames=False)
    samples = decode_samples(rec.rx_bytes)
    truth = simulation_truth(samples, rec, rig)
    t_truth = truth.t_us * 1e-6
    pose_edge = pose_to_edge(rig.mechanism, truth.pose)  # the camera takes mm and degrees

    def pose_at(t):
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, t_truth, pose_edge[:, k]) for k in range(3)], axis=-1)

    video = work / "bench_session.mp4"
    times = np.arange(t_truth[0], t_truth[-1], 1.0 / VIDEO_FPS)
    console.print(f"setup: rendering {times.size} frames of video with the synthetic camera")
    render_video(SyntheticCamera(rig, seed=7), video, times, pose_at)
    return session, video


def run(args) -> int:
    from rich.console import Console

    console = Console(stderr=True)
    results: dict = {"machine_note": "2 shared cores; other work may run concurrently", "session_s": SESSION_S,
                     "rate_hz": RATE_HZ, "video_fps": VIDEO_FPS}
    with tempfile.TemporaryDirectory(prefix="hil-bench-replay-") as tmp:
        work = Path(tmp)
        session, video = _prepare(work, console)
        replay_s, report_s, total_s = [], [], []
        for i in range(args.runs):
            t0 = time.perf_counter()
            result = replay_session(session, video=video, truth="video")
            t1 = time.perf_counter()
            write_report([result.session], work / f"report{i}")
            t2 = time.perf_counter()
            replay_s.append(t1 - t0)
            report_s.append(t2 - t1)
            total_s.append(t2 - t0)
            console.print(f"run {i + 1}/{args.runs}: replay {t1 - t0:.2f} s + report {t2 - t1:.2f} s")
        results["replay_report"] = {
            "runs": args.runs, "median_total_s": statistics.median(total_s),
            "median_replay_s": statistics.median(replay_s), "median_report_s": statistics.median(report_s),
            "all_total_s": total_s, "frames": int(result.truth.alignment["frames"]["ok"]),
            "samples": int(result.samples.t_us.size), "target_s": 15.0,
        }
        if args.demo_runs:
            demo_s = []
            for i in range(args.demo_runs):
                t0 = time.perf_counter()
                proc = subprocess.run([sys.executable, "-m", "hil", "demo", "--out", str(work / f"demo{i}"),
                                       "--no-progress"], capture_output=True, text=True)
                demo_s.append(time.perf_counter() - t0)
                if proc.returncode != 0:
                    console.print(f"hil demo failed (exit {proc.returncode}):\n{proc.stderr[-2000:]}")
                    return 1
                console.print(f"demo run {i + 1}/{args.demo_runs}: {demo_s[-1]:.1f} s")
            results["demo"] = {"runs": args.demo_runs, "median_wall_s": statistics.median(demo_s),
                               "all_wall_s": demo_s, "target_s": 60.0}
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        rr = results["replay_report"]
        print(f"replay + report, {SESSION_S:g} s session with {rr['frames']}-frame video: "
              f"median {rr['median_total_s']:.2f} s (replay {rr['median_replay_s']:.2f} s, report {rr['median_report_s']:.2f} s) "
              f"over {rr['runs']} runs; target ≤ 15 s")
        if "demo" in results:
            d = results["demo"]
            print(f"hil demo wall time: median {d['median_wall_s']:.1f} s over {d['runs']} run(s); target ≤ 60 s")
    return 0


class ReplayBenchError(HilError):
    """An option of hil perf replay that does not go with the others."""


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="replay+report time of a 14 s session with video; hil demo wall time")
    p.add_argument("--runs", type=_args.count, default=3, help="replay+report repeats (default 3)")
    p.add_argument("--demo-runs", type=_args.integer("", 0, 1000), default=1, help="hil demo repeats (default 1; 0 skips)")
    p.add_argument("--minutes", type=longreplay._minutes_list, default=None,
                   help="instead: long recordings of these lengths, minutes, beside 1 minute (hil perf longreplay: "
                        "time per sample and peak RSS of hil replay and hil report, and their growth)")
    p.add_argument("--rate", type=_args.rate_hz, default=None, help="with --minutes: sample rate, Hz (default 500)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=_run_or_long)


def _run_or_long(args) -> int:
    """`hil bench replay --minutes 60 --rate 500` is the long-recording benchmark (issue 19's
    form of the command); without --minutes, the 14 s session's."""
    if args.minutes is None:
        if args.rate is not None:
            raise ReplayBenchError("--rate: only with --minutes (the 14 s session runs at the paper's 57.85 Hz)")
        return run(args)
    args.minutes = sorted({1.0, *args.minutes})
    args.rate = 500.0 if args.rate is None else args.rate
    return longreplay.run(args)
