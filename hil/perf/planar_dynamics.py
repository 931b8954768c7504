"""`hil perf planar-dyn`: the inverse dynamics of a kind whose rig file switches its dynamic model
on (the planar 3-RPR's `rigs/planar_3rpr_paper_dynamics.toml` by default), in trajectory samples
per second, batch, on one core: the kind's fast form (the default of `actuator_forces`) beside
the generic virtual work over its bodies and the Lagrangian reference, timed in the same run so
the ratios are from one run. Every figure is the median of `--repeat` runs, in wall-clock time
and in this process's CPU time. Random states inside the rig's [workspace] (uniform poses,
normal rates and accelerations of a brisk bench: 40 mm/s, 0.8 rad/s; 600 mm/s², 12 rad/s²).
The emulator's speed with and without the switch is `hil perf emulator` on the two rigs."""

from __future__ import annotations

import json
import os

import numpy as np

from hil.commands import _args
from hil.core.dynamics.inverse import actuator_forces, actuator_forces_lagrange, dynamic_model
from hil.core.kinematics.interface import pose_from_edge, pose_names
from hil.core.rig import resolve_rig
from hil.errors import HilError
from hil.perf._timing import median_rate, restores_affinity

# Samples per batch: each holds a few dozen float64 temporaries of its size (2M: about 2 GB).
SAMPLES = _args.integer("samples", 1, 2_000_000)


def _states(rig, n, rng):
    mech = rig.mechanism
    names = pose_names(mech)
    lo = pose_from_edge(mech, [rig.workspace[k][0] for k in names])
    hi = pose_from_edge(mech, [rig.workspace[k][1] for k in names])
    idx = list(mech.independent)
    s = rng.uniform(lo[idx], hi[idx], (n, len(idx)))
    angular = np.array([mech.pose_coordinates[i].angular for i in idx])
    sd = rng.normal(0, 1, s.shape) * np.where(angular, 0.8, 40.0)
    sdd = rng.normal(0, 1, s.shape) * np.where(angular, 12.0, 600.0)
    return s, sd, sdd


@restores_affinity
def run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    model = dynamic_model(mech)
    if model is None:
        raise HilError(f"--rig {args.rig}: its {mech.kind} has no dynamic model with an actuator limit "
                       "(the rig file's dynamics keys switch it on)")
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
    masses, g = model[0], rig.gravity_base
    s, sd, sdd = _states(rig, args.n, np.random.default_rng(0))
    n_ref = min(args.n, args.n_reference)
    cases = [
        ("inverse_dynamics_samples_per_s", lambda: actuator_forces(mech, masses, s, sd, sdd, g), args.n),
        ("virtual_work_samples_per_s",
         lambda: actuator_forces(mech, masses, s, sd, sdd, g, form="virtual_work"), args.n),
        ("lagrange_samples_per_s",
         lambda: actuator_forces_lagrange(mech, masses, s[:n_ref], sd[:n_ref], sdd[:n_ref], g), n_ref),
    ]
    row = {"rig": rig.rig_id, "kind": mech.kind, "n": args.n, "n_reference": n_ref, "repeat": args.repeat}
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=Console(stderr=True), transient=args.json) as progress:
        for case, fn, count in cases:
            task = progress.add_task(case, total=args.repeat)
            row[case], row[case + "_cpu"] = median_rate(fn, count, args.repeat, progress, task)
    row["fast_over_virtual_work_cpu"] = row["inverse_dynamics_samples_per_s_cpu"] / row["virtual_work_samples_per_s_cpu"]
    row["fast_over_lagrange_cpu"] = row["inverse_dynamics_samples_per_s_cpu"] / row["lagrange_samples_per_s_cpu"]
    if args.json:
        print(json.dumps(row, indent=2))
        return 0
    print(f"{args.rig} ({mech.kind}), {args.n} samples, median of {args.repeat}:")
    for case, label in (("inverse_dynamics_samples_per_s", "inverse dynamics (fast form)"),
                        ("virtual_work_samples_per_s", "  virtual work (generic)"),
                        ("lagrange_samples_per_s", "  Lagrangian reference")):
        print(f"  {label:30s} {row[case]:12,.0f} /s ({row[case + '_cpu']:,.0f} CPU)")
    print(f"  fast form / virtual work {row['fast_over_virtual_work_cpu']:.1f}x, "
          f"/ Lagrange {row['fast_over_lagrange_cpu']:.1f}x (CPU)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("planar-dyn", help="inverse dynamics of a rig-switched model (planar 3-RPR): samples/s")
    p.add_argument("--rig", default="planar_3rpr_paper_dynamics", help="rig file or name with the dynamics keys")
    p.add_argument("--n", type=SAMPLES, default=20_000, help="trajectory samples per batch run")
    p.add_argument("--n-reference", type=SAMPLES, default=2_000, help="samples per Lagrangian run (slower)")
    p.add_argument("--repeat", type=_args.count, default=5)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)
