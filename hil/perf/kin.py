"""`hil bench kin`: throughput of the kinematics and estimation core on one core.

Batch: poses per second for LLS with 2 legs (the paper's legs 1 and 3), LLS with
3 legs (fusion, eqs. 21-22), Newton-Raphson with 3 iterations from a warm start, and
all assembly modes (sextic + companion eigenvalues + polishing). Streaming: µs per
sample for the full live chain (eq. 3 on four IMUs, three leg filters and the
platform filter, LLS with fusion, eq. 20 lengths) with the complementary and the
Kalman filter. Every figure is the median of ``--repeat`` runs.
"""

from __future__ import annotations

import json
import os

import numpy as np

from hil.commands import _args
from hil.errors import HilError
from hil.perf._timing import median_rate, restores_affinity
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.kalman import kalman_batch, kalman_batch_vectorised
from hil.core.estimation.lls import lls_batch
from hil.core.estimation.pipeline import StreamingEstimator
from hil.core.kinematics.interface import SPATIAL_POSE, pose_names
from hil.core.rig import gyro_sensor, resolve_rig, specific_force_sensor


def _workspace_poses(rig, n, rng):
    ws = rig.workspace
    out = []
    while sum(len(o) for o in out) < n:
        p = np.column_stack(
            [rng.uniform(*ws["x_mm"], n), rng.uniform(*ws["y_mm"], n), np.radians(rng.uniform(*ws["gamma_deg"], n))]
        )
        L = rig.mechanism.inverse(p).actuators
        lim = rig.length_limits_mm()
        out.append(p[np.all((L >= lim[:, 0]) & (L <= lim[:, 1]), axis=1)])
    return np.concatenate(out)[:n]


def _raw_recording(rig, n, rng):
    """Raw int16 IMU counts along a smooth path (static sensor model plus noise)."""
    t = np.arange(n) / 57.85
    pose = np.column_stack([212 + 22 * np.sin(0.9 * t), 152 + 6 * np.sin(1.7 * t), np.radians(28 + 16 * np.sin(1.3 * t))])
    pd = np.column_stack([19.8 * np.cos(0.9 * t), 10.2 * np.cos(1.7 * t), np.radians(20.8) * np.cos(1.3 * t)])
    angle, rate, _ = rig.mechanism.planar_body_motion(pose, pd, np.zeros_like(pd))
    raw = np.zeros((n, len(rig.imus), 6))
    for i, imu in enumerate(rig.imus):
        f = specific_force_sensor(rig, i, np.zeros(3), angle[:, imu.body_index]) + rng.normal(0, 0.3, (n, 3))
        w = gyro_sensor(rig, i, np.degrees(rate[:, imu.body_index])) + rng.normal(0, 0.5, (n, 3))
        raw[:, i, :3] = f / imu.accel_lsb_mps2
        raw[:, i, 3:] = w / imu.gyro_lsb_dps
    t_us = np.rint(t * 1e6).astype(np.int64)
    return t_us, np.clip(np.rint(raw), -32768, 32767).astype(np.int16)


@restores_affinity
def run(args) -> int:
    return _run(args)


def _run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    pinned = None
    if hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[-1]})
        pinned = cpus[-1]
    rng = np.random.default_rng(0)
    rig = resolve_rig(args.rig)
    geom = rig.mechanism
    poses = _workspace_poses(rig, args.n, rng)
    lengths = geom.inverse(poses).actuators
    phi = geom.body_angles(poses)[:, :3]  # the legs' angles
    guess = poses + np.array([0.7, -0.5, np.radians(0.3)])  # one sample at ±40 mm/s and 57 Hz
    n_all = max(args.n // 10, 1000)
    # 6-UPS rows: reachable workspace poses of its rig, reached only through the interface.
    rig6 = resolve_rig(args.rig_6ups)
    ups = rig6.mechanism
    if tuple(ups.pose_coordinates) != SPATIAL_POSE:
        raise HilError(f"--rig-6ups {args.rig_6ups}: a {ups.kind!r} rig with pose {' '.join(pose_names(ups))}; the "
                       "6-UPS rows need a spatial kind (pose x_mm y_mm z_mm roll_deg pitch_deg yaw_deg)")
    poses6 = ups.sample_workspace(rng, args.n, rig6.workspace, length_limits_mm=rig6.length_limits_mm())
    lengths6 = ups.lengths(poses6)
    # One 200 Hz sample at 20 mm/s and 10 deg/s: the warm start a replay gives NR.
    guess6 = poses6 + np.array([0.1, -0.1, 0.1, np.radians(0.05), -np.radians(0.05), np.radians(0.05)])
    angles6 = ups.body_angles(poses6)
    t_us, raw = _raw_recording(rig, args.stream_samples, rng)
    imu_rows = [r.tolist() for r in raw]
    results, cpu_results = {}, {}
    console = Console(stderr=True)

    def stream_fn(filt):
        cfg = EstimatorConfig(filter=filt, lls_leg_sets=((1, 2, 3),))

        def go():
            est = StreamingEstimator(rig, cfg)
            for t, row in zip(t_us.tolist(), imu_rows):
                est.update(t, row)

        return go

    kal_dt = np.full(args.stream_samples, 1 / 57.85)
    kal_acc = rng.normal(30, 2, args.stream_samples)

    def filterpy_fn():
        kalman_batch(kal_acc, np.zeros_like(kal_acc), kal_dt, (0.001, 0.005), 3.75, (0.0, 0.0))

    def kalman_vec_fn():
        kalman_batch_vectorised(kal_acc, np.zeros_like(kal_acc), kal_dt, (0.001, 0.005), 3.75, (0.0, 0.0))

    cases = [
        ("lls_2_legs_poses_per_s", lambda: lls_batch(geom, poses[:, 2], phi, (0, 2), 1e4), len(poses)),
        ("lls_3_legs_poses_per_s", lambda: lls_batch(geom, poses[:, 2], phi, (0, 1, 2), 1e4), len(poses)),
        ("nr_3_iterations_poses_per_s", lambda: geom.forward_nr(lengths, guess, 3), len(poses)),
        ("all_modes_poses_per_s", lambda: geom.forward_all_batch(lengths[:n_all]), n_all),
        ("planar_ik_poses_per_s", lambda: geom.inverse(poses), len(poses)),  # the 6-UPS rows' ratio reference
        ("ups6_ik_lengths_poses_per_s", lambda: ups.lengths(poses6), len(poses6)),
        ("ups6_ik_full_poses_per_s", lambda: ups.inverse(poses6), len(poses6)),
        ("ups6_nr_3_iterations_poses_per_s", lambda: ups.forward_nr(lengths6, guess6, 3), len(poses6)),
        ("ups6_orientation_dk_poses_per_s", lambda: ups.forward_orientation(angles6), len(poses6)),
        ("stream_chain_complementary_us", stream_fn("complementary"), args.stream_samples),
        ("stream_chain_kalman_us", stream_fn("kalman"), args.stream_samples),
        ("filterpy_kalman_step_us", filterpy_fn, args.stream_samples),
        ("kalman_batch_vectorised_step_us", kalman_vec_fn, args.stream_samples),
    ]
    with Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console,
        transient=args.json,
    ) as progress:
        for name, fn, count in cases:
            task = progress.add_task(name, total=args.repeat)
            rate, cpu_rate = median_rate(fn, count, args.repeat, progress, task)
            if name.endswith("_us"):
                results[name] = 1e6 / rate  # µs per sample (or per filter step)
                cpu_results[name] = 1e6 / cpu_rate
                progress.update(task, description=f"{name}: {1e6 / rate:.1f} µs")
            else:
                results[name] = rate
                cpu_results[name] = cpu_rate
                progress.update(task, description=f"{name}: {rate:,.0f}/s")
    report = {
        "benchmark": "kin",
        "rig": rig.rig_id,
        "pinned_cpu": pinned,
        "repeat": args.repeat,
        "batch_n": len(poses),
        "all_modes_n": n_all,
        "rig_6ups": rig6.rig_id,
        "stream_samples": args.stream_samples,
        "load_average_1min": os.getloadavg()[0],
        "results": results,
        "results_process_cpu_time": cpu_results,
        "targets": {
            "lls_batch_poses_per_s": 2_000_000,
            "nr_3_batch_poses_per_s": 500_000,
            "stream_chain_us_per_sample": 50,
            "ups6_ik_batch_poses_per_s": 1_000_000,
            "ups6_nr_3_batch_poses_per_s": 200_000,
            "ups6_orientation_dk_batch_poses_per_s": 500_000,
        },
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        r, c = results, cpu_results
        print(
            f"hil bench kin ({rig.rig_id}, one core{'' if pinned is None else f' (cpu {pinned})'}, "
            f"median of {args.repeat}, load average {os.getloadavg()[0]:.1f}); wall clock [process CPU time]"
        )
        rows = [
            ("LLS, 2 legs (1, 3)", "lls_2_legs_poses_per_s", "poses/s", "≥ 2,000,000"),
            ("LLS, 3 legs (fusion)", "lls_3_legs_poses_per_s", "poses/s", "≥ 2,000,000"),
            ("NR, 3 iterations", "nr_3_iterations_poses_per_s", "poses/s", "≥ 500,000"),
            ("all assembly modes", "all_modes_poses_per_s", "poses/s", ""),
            ("planar IK (ratio reference)", "planar_ik_poses_per_s", "poses/s", ""),
            ("6-UPS IK, lengths", "ups6_ik_lengths_poses_per_s", "poses/s", "≥ 1,000,000"),
            ("6-UPS IK, full (rotations)", "ups6_ik_full_poses_per_s", "poses/s", "≥ 1,000,000"),
            ("6-UPS NR, 3 iterations", "ups6_nr_3_iterations_poses_per_s", "poses/s", "≥ 200,000"),
            ("6-UPS orientation DK, 6 legs", "ups6_orientation_dk_poses_per_s", "poses/s", "≥ 500,000 (issue 11)"),
            ("streaming chain, complementary", "stream_chain_complementary_us", "µs/sample", "≤ 50"),
            ("streaming chain, Kalman", "stream_chain_kalman_us", "µs/sample", "≤ 50"),
            ("filterpy Kalman, one filter", "filterpy_kalman_step_us", "µs/step", "reference form"),
            ("vectorised batch Kalman", "kalman_batch_vectorised_step_us", "µs/step", "batch pipeline"),
        ]
        for label, key, unit, target in rows:
            fmt = "{:>12,.0f}" if unit == "poses/s" else "{:>12.1f}"
            note = f"(target {target})" if target.startswith(("≥", "≤")) else (f"({target})" if target else "")
            print(f"  {label:<32}{fmt.format(r[key])} [{fmt.format(c[key]).strip()}] {unit} {note}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("kin", help="kinematics and estimation throughput (LLS, NR, all modes, streaming chain)")
    p.add_argument("--rig", default="planar_3rpr_paper")
    p.add_argument("--rig-6ups", default="stewart_6ups_bench", help="the 6-UPS rig of the 6-UPS rows")
    p.add_argument("--n", type=_args.count, default=200_000, help="poses per batch run")
    p.add_argument("--stream-samples", type=_args.count, default=2000, help="samples per streaming run")
    p.add_argument("--repeat", type=_args.count, default=7)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)
