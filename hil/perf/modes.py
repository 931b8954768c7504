"""`hil perf modes`: time `forward_all` (every real assembly mode; for the 6-UPS the parameter
homotopy of hil/core/kinematics/stewart_6ups_modes.py, in its fast C form when that library is
built: the report's "tracker" says which form ran) per pose on one core, on a rig's reference
case, and optionally a published solver beside it on the same case.

The comparison solver is Martyushev's fkSGP (`solver66`, elimination templates; MIT licence),
read from a local copy given by `--fksgp DIR` (its `python/` folder): the bench neither ships
nor downloads it. Both run alternately in one process, so the machine's load falls on both;
each figure is the median over `--repeat` runs, in wall-clock and in this process's CPU time.
"One core" holds for BLAS too: its thread pool is limited to one thread while the bench runs
(OpenBLAS's default, a thread per CPU, time-slices on the one pinned core, and its threads'
spinning counts in this process's CPU time: fkSGP's figure came out 7x too slow that way).
"""

from __future__ import annotations

import importlib
import json
import os
import statistics
import sys
import time
import types
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from hil.perf._timing import restores_affinity
from hil.commands import _args
from hil.errors import HilError
from hil.core.kinematics.interface import pose_from_edge, pose_names
from hil.core.rig import resolve_rig

LENGTH_MM = _args.number("mm", 0.0, 1e6, lo_open=True)


class ModesBenchError(HilError):
    """Bad input to `hil perf modes` (names the option)."""


def _load_fksgp(folder: str):
    """fkSGP's `solver66` from its python/ folder, imported as a package without its
    __init__ (which also imports its test script)."""
    path = Path(folder)
    if not (path / "solver66.py").is_file():
        raise ModesBenchError(f"--fksgp {folder}: no solver66.py there (give the fkSGP repository's python/ folder)")
    pkg = types.ModuleType("_fksgp")
    pkg.__path__ = [str(path)]
    sys.modules["_fksgp"] = pkg
    try:
        return importlib.import_module("_fksgp.solver66").solver66
    except Exception as exc:  # a foreign package: any import failure is the user's folder
        raise ModesBenchError(f"--fksgp {folder}: cannot import solver66 ({type(exc).__name__}: {exc})") from None


def _time_once(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return 1e3 * (time.perf_counter() - t0), 1e3 * (time.process_time() - c0)


@restores_affinity
def run(args) -> int:
    return _run(args)


def _run(args) -> int:
    rig = resolve_rig(args.rig)
    mech = rig.mechanism
    if "forward_all" not in mech.capabilities:
        raise ModesBenchError(f"--rig {args.rig}: the {mech.kind} kind cannot enumerate its assembly modes")
    if args.lengths is not None:
        if len(args.lengths) != len(mech.actuators):
            raise ModesBenchError(f"--lengths: rig {rig.rig_id!r} has {len(mech.actuators)} actuators, "
                                  f"got {len(args.lengths)} values")
        lengths = np.array(args.lengths, dtype=float)
    else:
        centre = pose_from_edge(mech, [sum(rig.workspace[k]) / 2 for k in pose_names(mech)])
        lengths = mech.inverse(centre).actuators
    joints = [getattr(mech, k, None) for k in ("base_joints_mm", "platform_joints_mm")]
    if args.fksgp and not all(j is not None and np.shape(j) == (6, 3) for j in joints):
        raise ModesBenchError(f"--fksgp: solver66 solves 6-6 platforms; rig {rig.rig_id!r} ({mech.kind}) is not one")
    solver66 = _load_fksgp(args.fksgp) if args.fksgp else None
    # after the import: fkSGP may bring a BLAS of its own (scipy's)
    with threadpool_limits(limits=1):
        return _measure(args, rig, mech, lengths, joints, solver66)


def _measure(args, rig, mech, lengths, joints, solver66) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    pinned = None
    if hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[-1]})
        pinned = cpus[-1]
    result = mech.forward_all(lengths)
    report = {"benchmark": "modes", "rig": rig.rig_id, "lengths_mm": lengths.tolist(), "pinned_cpu": pinned,
              "blas_threads": 1,
              "repeat": args.repeat, "load_average_1min": os.getloadavg()[0], "modes": int(len(result.pose)),
              "largest_residual_mm": float(result.residual.max()) if len(result.pose) else None,
              "paths": getattr(result, "paths", None), "tracker": getattr(result, "tracker", None), "results": {}}
    cases = [("forward_all_ms", lambda: mech.forward_all(lengths))]
    if solver66 is not None:
        b, p = (np.asarray(j, dtype=float) for j in joints)
        # fkSGP wants the first joints at the origins; moving the frames keeps the lengths
        X, x = b - b[0], p - p[0]
        rt, err = solver66(X, x, lengths ** 2, 1)
        report["fksgp_modes"] = int(len(rt))
        report["fksgp_largest_error"] = float(np.max(err)) if len(err) else None
        cases.append(("fksgp_solver66_ms", lambda: solver66(X, x, lengths ** 2, 1)))
    console = Console(stderr=True)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console, transient=args.json) as progress:
        tasks = {name: progress.add_task(name, total=args.repeat) for name, _ in cases}
        walls = {name: [] for name, _ in cases}
        cpus = {name: [] for name, _ in cases}
        for _, fn in cases:
            fn()  # warm-up
        for _ in range(args.repeat):
            # alternate the solvers so a change of load falls on both
            for name, fn in cases:
                w, c = _time_once(fn)
                walls[name].append(w)
                cpus[name].append(c)
                progress.advance(tasks[name])
        for name, _ in cases:
            report["results"][name] = statistics.median(walls[name])
            report["results"][name + "_process_cpu"] = statistics.median(cpus[name])
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    r = report["results"]
    print(f"hil perf modes ({rig.rig_id}, one core{'' if pinned is None else f' (cpu {pinned})'}, one BLAS thread, median of "
          f"{args.repeat}, load average {report['load_average_1min']:.1f}); wall clock [process CPU time]")
    residual = report["largest_residual_mm"]
    tracker = f" ({report['tracker']} tracker)" if report["tracker"] else ""
    print(f"  forward_all{tracker}: {report['modes']} real modes"
          + (f", largest residual {residual:.1e} mm" if residual is not None else "")
          + f", {r['forward_all_ms']:.1f} [{r['forward_all_ms_process_cpu']:.1f}] ms per pose (6-UPS target ≤ 8 ms)")
    if report["paths"]:
        print(f"  paths: {report['paths']}")
    if solver66 is not None:
        print(f"  fkSGP solver66: {report['fksgp_modes']} real modes, {r['fksgp_solver66_ms']:.1f} "
              f"[{r['fksgp_solver66_ms_process_cpu']:.1f}] ms per pose; ratio "
              f"{r['forward_all_ms_process_cpu'] / r['fksgp_solver66_ms_process_cpu']:.2f} (CPU time)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("modes", help="every real assembly mode per pose (forward_all), optionally beside fkSGP")
    p.add_argument("--rig", default="stewart_6ups_dietmaier40", help="rig file or name in rigs/")
    p.add_argument("--lengths", nargs="+", type=LENGTH_MM, metavar="L",
                   help="actuator lengths, mm (default: the workspace centre's)")
    p.add_argument("--fksgp", metavar="DIR", help="a local copy of fkSGP's python/ folder to time solver66 beside")
    p.add_argument("--repeat", type=_args.count, default=15)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)
