"""`hil perf rs3`: the 3-RPS and 3-RRS figures of issue 12 on one core, per rig: every real
solution of eq. (4) (ms per pose), Newton-Raphson with 3 iterations from a warm start and the
orientation-based direct kinematics (poses per second, batch), and the inverse dynamics
(trajectory samples per second, batch); plus the accuracy of the orientation-based DK from
noisy IMU angles beside NR on quantised potentiometer lengths. Every figure is the median of
`--repeat` runs, in wall-clock time and in this process's CPU time (which leaves out the time
other processes hold the core on a shared machine). The fast forms (the defaults: the C scan
for all solutions and the C loop for NR, the component-arithmetic inverse dynamics) are timed
beside their references (the numpy forms, the generic virtual work over the bodies) in the
same run."""

from __future__ import annotations

import json
import math
import os

import numpy as np

from hil.commands import _args
from hil.core.dynamics.inverse import actuator_forces, check_masses
from hil.core.rig import resolve_rig
from hil.errors import HilError
from hil.perf._timing import median_rate, restores_affinity

# IMU angle noise of the accuracy rows (deg, 1σ): an MPU-9250's accelerometer tilt at rest.
ANGLE_NOISE_DEG = 0.1


def _accuracy(rig, poses, rng):
    """Median |error| of z (mm), roll, pitch (deg): orientation DK from angles with
    ANGLE_NOISE_DEG noise, and NR (3 iterations, warm start at the truth) on lengths quantised
    to the potentiometer's counts (a 3-RRS's knee angles from its pot, the same way)."""
    mech = rig.mechanism
    angles = mech.body_angles(poses)
    noisy = angles + math.radians(ANGLE_NOISE_DEG) * rng.normal(size=angles.shape)
    ori = mech.forward_orientation(noisy)
    values = mech.inverse(poses).actuators
    lim = mech.actuator_limits(rig) if hasattr(mech, "actuator_limits") else rig.length_limits_mm()
    counts = np.array([2 ** a.adc_bits - 1 for a in rig.actuators])
    q = lim[:, 0] + np.round((values - lim[:, 0]) / (lim[:, 1] - lim[:, 0]) * counts) / counts * (lim[:, 1] - lim[:, 0])
    nr = mech.forward_nr(q, poses, 3)
    out = {}
    for name, fr in (("orientation_dk", ori), ("nr_on_pots", nr)):
        err = np.abs(fr.pose - poses)[:, [2, 3, 4]]
        ok = np.all(np.isfinite(err), axis=1)
        med = np.median(err[ok], axis=0)
        out[name] = {"z_mm": float(med[0]), "roll_deg": math.degrees(med[1]), "pitch_deg": math.degrees(med[2]),
                     "solved": int(ok.sum()), "of": len(poses)}
    return out


@restores_affinity
def run(args) -> int:
    return _run(args)


def _run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
    rng = np.random.default_rng(0)
    rows, console = {}, Console(stderr=True)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console, transient=args.json) as progress:
        for name in args.rigs:
            rig = resolve_rig(name)
            mech = rig.mechanism
            if "dynamics" not in getattr(mech, "capabilities", ()) or "forward_all" not in mech.capabilities:
                raise HilError(f"--rigs {name}: a {mech.kind} rig; this benchmark needs a kind with all-solutions "
                               "direct kinematics and dynamics")
            poses = mech.sample_workspace(rng, args.n, rig.workspace)
            values = mech.inverse(poses).actuators
            # one 200 Hz sample at 20 mm/s and 10 °/s: the warm start a replay gives NR
            guess = poses + np.array([0.1, -0.1, 0.1, math.radians(0.05), -math.radians(0.05), math.radians(0.05)])
            angles = mech.body_angles(poses)
            n_all = min(args.n_all, len(poses))
            s = poses[:, list(mech.independent)]
            sd = rng.normal(0, 1, s.shape) * [20.0, 0.5, 0.5]
            sdd = rng.normal(0, 1, s.shape) * [200.0, 5.0, 5.0]
            n_dyn = min(args.n_dyn, len(poses))
            masses = check_masses(mech.masses_kg or (0.8, 0.3, 0.1))
            g = rig.gravity_base

            def all_modes(form):
                def run_all():
                    for v in values[:n_all]:
                        mech.forward_all(v, form=form)
                return run_all

            def dynamics(form):
                return lambda: actuator_forces(mech, masses, s[:n_dyn], sd[:n_dyn], sdd[:n_dyn], g, form=form)
            # the fast forms (the defaults) and, for the ratio in the same run, their references
            cases = [
                ("all_solutions_ms_per_pose", all_modes("auto"), n_all),
                ("all_solutions_reference_ms_per_pose", all_modes("reference"), n_all),
                ("nr_3_iterations_poses_per_s", lambda: mech.forward_nr(values, guess, 3), len(poses)),
                ("nr_3_iterations_reference_poses_per_s",
                 lambda: mech.forward_nr(values, guess, 3, form="reference"), len(poses)),
                ("orientation_dk_poses_per_s", lambda: mech.forward_orientation(angles), len(poses)),
                ("inverse_dynamics_samples_per_s", dynamics("auto"), n_dyn),
                ("inverse_dynamics_virtual_work_samples_per_s", dynamics("virtual_work"), n_dyn),
            ]
            row = {"kind": mech.kind}
            for case, fn, count in cases:
                task = progress.add_task(f"{name} {case}", total=args.repeat)
                rate, cpu_rate = median_rate(fn, count, args.repeat, progress, task)
                if case.endswith("_ms_per_pose"):
                    row[case], row[case + "_cpu"] = 1e3 / rate, 1e3 / cpu_rate
                else:
                    row[case], row[case + "_cpu"] = rate, cpu_rate
            row["all_solutions_form"] = mech.forward_all_form()
            row["modes_per_pose"] = sorted({len(mech.forward_all(v).pose) for v in values[:n_all]})
            row["accuracy"] = _accuracy(rig, poses[: min(len(poses), 20000)], rng)
            rows[name] = row
    result = {"repeat": args.repeat, "n": args.n, "n_all": args.n_all, "n_dyn": args.n_dyn,
              "angle_noise_deg": ANGLE_NOISE_DEG, "rigs": rows}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    for name, row in rows.items():
        print(f"{name} ({row['kind']}):")
        print(f"  all solutions of eq. (4)   {row['all_solutions_ms_per_pose']:8.3f} ms/pose "
              f"({row['all_solutions_ms_per_pose_cpu']:.3f} CPU; {row['all_solutions_form']} form; "
              f"modes {row['modes_per_pose']})")
        print(f"    reference (numpy)        {row['all_solutions_reference_ms_per_pose']:8.3f} ms/pose "
              f"({row['all_solutions_reference_ms_per_pose_cpu']:.3f} CPU)")
        for case, label in (("nr_3_iterations_poses_per_s", "NR, 3 iterations"),
                            ("nr_3_iterations_reference_poses_per_s", "  reference (numpy)"),
                            ("orientation_dk_poses_per_s", "orientation DK"),
                            ("inverse_dynamics_samples_per_s", "inverse dynamics"),
                            ("inverse_dynamics_virtual_work_samples_per_s", "  virtual work (generic)")):
            print(f"  {label:26s} {row[case]:10,.0f} /s ({row[case + '_cpu']:,.0f} CPU)")
        for method, acc in row["accuracy"].items():
            print(f"  accuracy {method:16s} z {acc['z_mm']:.3f} mm, roll {acc['roll_deg']:.3f}°, "
                  f"pitch {acc['pitch_deg']:.3f}° (median |error|, {acc['solved']}/{acc['of']} solved)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("rs3", help="3-RPS / 3-RRS: all-solutions DK, NR, orientation DK, inverse dynamics")
    p.add_argument("--rigs", nargs="+", default=["rps3_bench", "rrs3_bench"], help="rigs to measure")
    p.add_argument("--n", type=_args.count, default=100_000, help="poses per batch run")
    p.add_argument("--n-all", type=_args.count, default=50, help="poses per all-solutions run")
    p.add_argument("--n-dyn", type=_args.count, default=20_000, help="trajectory samples per inverse-dynamics run")
    p.add_argument("--repeat", type=_args.count, default=5)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)
