"""`hil bench vision`: frames/s of the optical pipeline (decode + detect + label + pose).

One core (CPU affinity pinned, ``cv2.setNumThreads(1)``). For each resolution a
synthetic video of the paper rig is rendered once (realistic effects: exposure
blur, lens blur, noise, lighting gradient, white balance, red distractors, a red
label on a link), written as MJPG (AVI) and mp4v (MP4), and tracked end to end
with ``vision.pipeline.track`` several times; the figure is the median frames/s.
Decode-only rates are measured the same way to show where the time goes.
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from hil.commands import _args
from hil.core.rig import resolve_rig
from hil.perf import _vision3d as vision3d
from hil.perf import vision_calibration
from vision.camera import CameraModel
from vision.pipeline import track
from vision.synthetic import Effects, SyntheticCamera, workspace_trajectory
from vision.synthetic_video import render_video
from vision.video import VideoReader

RESOLUTIONS = ((1280, 720), (1920, 1080))
TARGET_FPS = {(1280, 720): 300.0, (1920, 1080): 120.0}


def register(subparsers) -> None:
    p = subparsers.add_parser("vision", help="optical pipeline frames/s at 720p and 1080p on one core")
    p.add_argument("--frames", type=_args.count, default=120, help="frames per synthetic video (default 120)")
    p.add_argument("--repeats", type=_args.count, default=5, help="timed passes per video (median reported)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)
    p = subparsers.add_parser("vision3d", help="3-D optical truth on the 6-UPS bench: PnP accuracy, speed at 720p, calibration")
    p.add_argument("--frames", type=_args.count, default=240, help="frames of the accuracy video (default 240)")
    p.add_argument("--speed-frames", type=_args.count, default=120, help="frames of the 720p speed video (default 120)")
    p.add_argument("--repeats", type=_args.count, default=5, help="timed passes over the speed video (median reported)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=vision3d.run)
    p = subparsers.add_parser("calib3d", help="camera calibration from 15 synthetic views: each coefficient's error "
                                             "and standard deviation, narrow and wide field, checkerboard and ChArUco")
    p.add_argument("--seed", type=_args.seed, default=3, help="view placement seed (default 3)")
    p.add_argument("--plot", metavar="PNG", help="also draw each coefficient's error and standard deviation per case")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=vision_calibration.run)


def _pin_one_core():
    import cv2

    cv2.setNumThreads(1)
    if hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[-1]})


def _make_videos(rig, size, n_frames, folder: Path):
    w, h = size
    camera = CameraModel.from_rig(rig, width_px=w, height_px=h, look_at_base_mm=(221.0, 182.0))
    effects = Effects.realistic(n_distractors=8, link_label_distractor=True, jpeg_quality=None)
    cam = SyntheticCamera(rig, camera=camera, effects=effects, seed=7)
    times = np.arange(n_frames) / rig.camera.fps
    paths = {}
    for fourcc, ext in (("MJPG", "avi"), ("mp4v", "mp4")):
        path = folder / f"bench_{w}x{h}.{ext}"
        render_video(cam, path, times, workspace_trajectory(rig, seed=7), fourcc=fourcc)
        paths[fourcc] = path
    return cam, paths


def _decode_fps(path):
    start, cpu = time.perf_counter(), time.process_time()
    n = sum(1 for _ in VideoReader(path))
    return n / (time.perf_counter() - start), n / (time.process_time() - cpu)


def _track_fps(path, rig, calibration):
    start, cpu = time.perf_counter(), time.process_time()
    poses = track(path, rig, calibration)
    wall, used = time.perf_counter() - start, time.process_time() - cpu
    return len(poses) / wall, len(poses) / used, poses


def run(args) -> int:
    _pin_one_core()
    rig = resolve_rig("planar_3rpr_paper")
    results = []
    with tempfile.TemporaryDirectory(prefix="hil-bench-vision-") as tmp:
        for size in RESOLUTIONS:
            cam, paths = _make_videos(rig, size, args.frames, Path(tmp))
            calibration = cam.exact_calibration()
            for fourcc, path in paths.items():
                decode = [_decode_fps(path) for _ in range(args.repeats)]
                runs = [_track_fps(path, rig, calibration) for _ in range(args.repeats)]
                poses = runs[-1][2]
                results.append(
                    {
                        "resolution": f"{size[0]}x{size[1]}",
                        "codec": fourcc,
                        "frames": args.frames,
                        "pipeline_fps": statistics.median(r[0] for r in runs),
                        "pipeline_cpu_fps": statistics.median(r[1] for r in runs),
                        "decode_only_fps": statistics.median(d[0] for d in decode),
                        "decode_only_cpu_fps": statistics.median(d[1] for d in decode),
                        "target_fps": TARGET_FPS[size],
                        "ok_frames": poses.counts()["ok"],
                        "repeats": args.repeats,
                    }
                )
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    if args.json:
        print(json.dumps({"load_average_1min": load, "results": results}, indent=2))
        return 0
    print(f"vision pipeline on one core, median of {args.repeats} passes over {args.frames} frames (load average {load:.1f})")
    print("fps per wall-clock second and per CPU second of the one pinned core (the machine is shared)")
    print(f"{'resolution':>11} {'codec':>5} {'pipeline wall':>14} {'pipeline CPU':>13} {'decode wall':>12} {'decode CPU':>11} {'target':>7} {'ok frames':>10}")
    for r in results:
        mark = "meets" if r["pipeline_cpu_fps"] >= r["target_fps"] else "BELOW"
        mark += " (CPU), " + ("meets" if r["pipeline_fps"] >= r["target_fps"] else "below") + " (wall)"
        print(
            f"{r['resolution']:>11} {r['codec']:>5} {r['pipeline_fps']:>14.1f} {r['pipeline_cpu_fps']:>13.1f} "
            f"{r['decode_only_fps']:>12.1f} {r['decode_only_cpu_fps']:>11.1f} {r['target_fps']:>7.0f} "
            f"{r['ok_frames']:>6}/{r['frames']}  {mark}"
        )
    return 0
