"""`hil perf orientation`: the orientation-based direct kinematics of a spatial rig (for the
6-UPS: every leg's U-joint angles and the platform's roll and pitch) on one core.

Batch: poses per second of the kind's `forward_orientation` over all legs, from the exact body
angles of reachable workspace poses. Streaming: µs per sample of the live chain for every IMU
of the rig (the 6-UPS bench: 7), from raw int16 registers to the poses of every configured leg
set (`StreamingEstimator.update`, for U-joint legs and a tilt platform its plain-float spatial step
hil.core.estimation.streaming_spatial: the per-IMU angles and filter, every leg set's pose from the
kind's `forward_orientation_sets_float` (the 6-UPS's in C where firmware_proto/orientation6 is
built: the report's `dk_form`, the kind's `orientation_sets_form`), the lengths), with the complementary and the Kalman filter, and the Kalman legs with the platform's Mahony
3-D attitude filter. The registers are the ideal
readings of each body at rest at a slowly moving pose, plus noise. Medians of `--repeat` runs,
wall clock and this process's CPU time.
"""

from __future__ import annotations

import json
import os

import numpy as np

from hil.commands import _args
from hil.errors import HilError
from hil.perf._timing import median_times, restores_affinity
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import StreamingEstimator
from hil.core.rig import resolve_rig


def _raw_samples(rig, poses, rng):
    """int16 registers (n, n_imus, 6) of every IMU at rest at each pose: f = R_sᵀ R_bᵀ (−g)."""
    rot = rig.mechanism.inverse(poses).rotations
    raw = np.zeros((len(poses), len(rig.imus), 6))
    for i, imu in enumerate(rig.imus):
        R = rot[:, imu.body_index] @ imu.R_body_sensor  # sensor axes in the base frame
        f = np.einsum("nji,j->ni", R, -rig.gravity_base) + rng.normal(0, 0.05, (len(poses), 3))
        raw[:, i, :3] = f / imu.accel_lsb_mps2
        raw[:, i, 3:] = rng.normal(0, 0.3, (len(poses), 3)) / imu.gyro_lsb_dps
    return np.clip(np.rint(raw), -32768, 32767).astype(np.int16)


@restores_affinity
def run(args) -> int:
    return _run(args)


def _run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    if mech.planar or "forward_orientation" not in mech.capabilities:
        raise HilError(f"--rig {args.rig}: a {mech.kind} rig; `hil perf orientation` times a spatial kind's "
                       f"orientation-based direct kinematics (the planar one is in `hil perf kin`)")
    pinned = None
    if hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[-1]})
        pinned = cpus[-1]
    rng = np.random.default_rng(0)
    lim = rig.length_limits_mm()
    poses = mech.sample_workspace(rng, args.n, rig.workspace, length_limits_mm=lim)
    angles = mech.body_angles(poses)
    # a slow sweep through the workspace samples, so the yaw warm start is a neighbour's
    stream = poses[np.argsort(poses[:, 5])[: args.stream_samples]]
    raw = _raw_samples(rig, stream, rng)
    rows = [r.tolist() for r in raw]
    t_us = (np.arange(len(rows)) * 5000).tolist()  # 200 Hz

    def stream_fn(filt, attitude="angles"):
        config = EstimatorConfig.for_rig(rig, filter=filt, attitude=attitude)

        def go():
            est = StreamingEstimator(rig, config)
            for t, row in zip(t_us, rows):
                est.update(t, row)
        return go

    cases = [("orientation_dk_batch_poses_per_s", lambda: mech.forward_orientation(angles), len(poses)),
             ("stream_chain_complementary_us", stream_fn("complementary"), len(rows)),
             ("stream_chain_kalman_us", stream_fn("kalman"), len(rows)),
             ("stream_chain_kalman_mahony_us", stream_fn("kalman", "mahony"), len(rows))]
    results, cpu_results = {}, {}
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=Console(stderr=True), transient=args.json) as progress:
        for name, fn, count in cases:
            task = progress.add_task(name, total=args.repeat)
            wall, cpu = median_times(fn, args.repeat, progress, task)
            if name.endswith("_us"):
                results[name], cpu_results[name] = 1e6 * wall / count, 1e6 * cpu / count
            else:
                results[name], cpu_results[name] = count / wall, count / cpu
    report = {"benchmark": "orientation", "rig": rig.rig_id, "imus": len(rig.imus), "pinned_cpu": pinned,
              "dk_form": getattr(mech, "orientation_sets_form", None),
              "repeat": args.repeat, "batch_n": len(poses), "stream_samples": len(rows),
              "load_average_1min": os.getloadavg()[0], "results": results, "results_process_cpu_time": cpu_results,
              "targets": {"orientation_dk_batch_poses_per_s": 500_000, "stream_chain_us_per_sample": 100}}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    r, c = results, cpu_results
    print(f"hil perf orientation ({rig.rig_id}, {len(rig.imus)} IMUs, one core{'' if pinned is None else f' (cpu {pinned})'}, "
          f"median of {args.repeat}, load average {report['load_average_1min']:.1f}, DK form {report['dk_form']}); "
          f"wall clock [process CPU time]")
    print(f"  batch, all legs        {r['orientation_dk_batch_poses_per_s']:>12,.0f} "
          f"[{c['orientation_dk_batch_poses_per_s']:,.0f}] poses/s (target ≥ 500,000)")
    for label, key in (("complementary", "stream_chain_complementary_us"), ("kalman", "stream_chain_kalman_us"),
                       ("kalman+mahony", "stream_chain_kalman_mahony_us")):
        print(f"  streaming, {label:<13}{r[key]:>12.1f} [{c[key]:.1f}] µs/sample (target ≤ 100)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("orientation", help="orientation-based direct kinematics of a spatial rig: batch, streaming")
    p.add_argument("--rig", default="stewart_6ups_bench", help="rig file or name in rigs/")
    p.add_argument("--n", type=_args.count, default=200_000, help="poses per batch run")
    p.add_argument("--stream-samples", type=_args.count, default=2000, help="samples per streaming run")
    p.add_argument("--repeat", type=_args.count, default=7)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)
