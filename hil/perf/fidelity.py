"""`hil bench fidelity`: the emulated paper session against the paper's reported figures, over seeds.

For each seed: an emulated 14 s session of the reference bench at 57.85 Hz (the demo's
session: random trajectory of that seed, the emulator's default error model, simulation
truth), replayed; each quantitative claim of the paper (Fig. 6, 7, 9 and Section 3.3) is
checked against the session's value. The table gives, per claim, the median over seeds of the
measured range and how many seeds land inside the paper's range, then the estimators' delays
(hil.core.evaluation.delay) beside the paper's 1 and 2.5 samples. Sessions the machine's load
breaks (a command timeout) are counted and left out, never retried silently.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from hil.commands import _args
from hil.core.evaluation import paper_claims
from hil.core.evaluation.paper_claims import CLAIMS
from hil.core.rig import resolve_rig
from hil.core.trajectory import RANDOM_FILL, RANDOM_SPEED_MARGIN, trajectory_from_spec
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.urls.devices import local_device_url
from hil.errors import HilError
from hil.host.replay import replay_session
from hil.host.session import SessionConfig, SessionRunner

SESSION_S = 14.0
RATE_HZ = 57.85
# NR further off than this at either 99.3 % end has left the true assembly (issue 15, item 8)
LOST_MM = 30.0


# The claims are hil.core.evaluation.paper_claims' (the one table; the report's is the same).
PAPER_DELAY = {"complementary": 1.0, "kalman": 2.5, "accel": 0.0}


def _session_metrics(rig, seed: int, work: Path, speed_margin: float, fill: float) -> dict:
    path = work / f"seed{seed}.mcap"
    trajectory = trajectory_from_spec(rig, "random", SESSION_S, seed, speed_margin=speed_margin, fill=fill)
    SessionRunner(SessionConfig(rig=rig, trajectory=trajectory, out=path, rate_hz=RATE_HZ, trajectory_spec="random",
                                port=local_device_url(rig, EmulatorConfig.for_rig(rig, seed=seed), speed=3.0)),
                  progress=False).run()
    metrics = replay_session(path, truth="simulation", label=f"seed {seed}").session.metrics
    path.unlink()
    return metrics


def evaluate(metrics: list[dict]) -> dict:
    """Per claim: the paper's range, the measured ranges per seed and the seeds inside."""
    claims = []
    for claim in CLAIMS:
        ranges = [paper_claims.measure(claim, m) for m in metrics]
        inside = [paper_claims.verdict(claim, r) == paper_claims.INSIDE for r in ranges]
        claims.append({"claim": claim.name, "paper": claim.paper, "where": claim.where,
                       "paper_range": list(claim.paper_range), "unit": claim.unit, "scalar": claim.scalar,
                       "measured": [list(r) for r in ranges if r is not None], "inside": sum(inside),
                       "seeds": len(ranges)})
    delays = {}
    for filt in ("accel", "complementary", "kalman"):
        for body in metrics[0]["delay"][filt] if metrics else ():  # per body, beside the claims' medians
            vals = [m["delay"][filt][body] for m in metrics if m["delay"][filt][body]["samples"] is not None]
            delays[f"{filt}/{body}"] = {"paper_samples": PAPER_DELAY[filt],
                                        "samples": [v["samples"] for v in vals],
                                        "se_samples": [v.get("se_samples") for v in vals]}
    lost = [i for i, m in enumerate(metrics)
            if max(abs(m["pose"]["nr"][a][q]) for a in ("x_mm", "y_mm") for q in ("p0_35", "p99_65")) > LOST_MM]
    return {"claims": claims, "delays": delays, "nr_lost_sessions": lost}


def print_tables(result: dict) -> None:
    """The comparison as Markdown tables (what BENCHMARKS.md shows), from `evaluate`'s result."""
    used, failed = result["seeds"], result["failed"]
    print(f"| claim | paper | where | measured: median of the ends over {len(used)} seeds | across the seeds "
          "(min…max) | seeds inside |")
    print("|---|---|---|---|---|---|")
    for c in result["claims"]:
        ends = np.array(c["measured"], dtype=float).reshape(-1, 2) if c["measured"] else np.full((1, 2), np.nan)
        lo, hi = np.median(ends, axis=0)
        text = f"{lo:.1f} {c['unit']}" if c["scalar"] else f"{lo:.1f}…{hi:.1f}"
        # the distribution over seeds: each end's spread (a scalar claim has one value per seed)
        spread = (f"{ends[:, 0].min():.1f}…{ends[:, 0].max():.1f}" if c["scalar"] else
                  f"low {ends[:, 0].min():.1f}…{ends[:, 0].max():.1f}, high {ends[:, 1].min():.1f}…{ends[:, 1].max():.1f}")
        print(f"| {c['claim']} | {c['paper']} | {c['where']} | {text} | {spread} | {c['inside']}/{c['seeds']} |")
    share = np.mean([c["inside"] / c["seeds"] for c in result["claims"]]) if used else float("nan")
    print(f"\nclaims inside the paper's range, averaged over claims and seeds: {share:.0%}")
    print(f"sessions where NR lost the true assembly (|error| > {LOST_MM:g} mm): {result['nr_lost_sessions']}")
    print("\n| delay | paper | median over seeds | min…max | median standard error |")
    print("|---|---|---|---|---|")
    for key, d in result["delays"].items():
        if d["samples"]:
            s = np.array(d["samples"])
            print(f"| {key} | {d['paper_samples']:g} | {np.median(s):+.2f} | {s.min():+.2f}…{s.max():+.2f} | "
                  f"{np.median([v for v in d['se_samples'] if v is not None]):.2f} ({s.size} seeds) |")
    if failed:
        print(f"\n{len(failed)} session(s) failed and were left out: " + "; ".join(f"seed {f['seed']}: {f['error']}" for f in failed))


def run(args) -> int:
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=True)
    rig = resolve_rig(args.rig)
    if rig.mechanism.kind != paper_claims.PAPER_KIND:
        # the claims are the paper's measurements of its bench: another kind has none to meet
        raise HilError(f"--rig {args.rig}: a {rig.mechanism.kind} rig; the paper's claims are of its "
                       f"{paper_claims.PAPER_KIND} bench (give a rig file of that kind, e.g. planar_3rpr_paper "
                       "with an [emulator] table)")
    metrics, failed, seeds = [], [], list(range(1, args.seeds + 1))
    with tempfile.TemporaryDirectory(prefix="hil-bench-fidelity-") as tmp, Progress(console=console) as progress:
        task = progress.add_task(f"{len(seeds)} emulated paper sessions", total=len(seeds))
        for seed in seeds:
            try:
                metrics.append(_session_metrics(rig, seed, Path(tmp), args.speed_margin, args.fill))
            except HilError as exc:
                failed.append({"seed": seed, "error": str(exc)})
            progress.advance(task)
    used = [s for s in seeds if s not in {f["seed"] for f in failed}]
    result = evaluate(metrics)
    result.update({"seeds": used, "failed": failed, "speed_margin": args.speed_margin, "fill": args.fill,
                   "session_s": SESSION_S, "rate_hz": RATE_HZ})
    result["nr_lost_sessions"] = [used[i] for i in result["nr_lost_sessions"]]
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print_tables(result)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("fidelity", help="the emulated paper session against the paper's figures, over seeds")
    p.add_argument("--rig", default="planar_3rpr_paper",
                   help="the paper's bench (default), or a rig file of it whose [emulator] table sets the error model")
    p.add_argument("--seeds", type=_args.integer("", 1, 1000), default=20, help="sessions, seeds 1..N (default 20)")
    p.add_argument("--speed-margin", type=_args.number("", 0.05, 1.0), default=RANDOM_SPEED_MARGIN,
                   help=f"the random trajectory's leg speed, of the actuators' limit (default {RANDOM_SPEED_MARGIN:g})")
    p.add_argument("--fill", type=_args.number("", 0.05, 1.0), default=RANDOM_FILL,
                   help=f"the random trajectory's share of the workspace (default {RANDOM_FILL:g})")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=run)
