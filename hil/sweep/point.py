"""What a worker does for one task, and nothing else: a spec point (a free-running emulated
session, recorded to the shared results folder, then replay and metrics) or one recording of a
corpus (replay with the given configuration). A task carries its parameters (plain dicts and
text, a few kB) and returns a small dict: status, error text, wall time, worker, the selected
metrics flattened to dotted keys. It never raises for a bad point: the error is its result.
"""

from __future__ import annotations

import fnmatch
import json
import math
import os
import socket
import time
import traceback
from pathlib import Path

from hil.core.estimation.config import EstimatorConfig
from hil.core.rig import loads_rig
from hil.core.trajectory import trajectory_from_spec
from hil.errors import HilError
from hil.host.replay import replay_session
from hil.sweep import parameters as P
from hil.sweep.freerun import record_free_run

RUNS_DIR = "runs"
_PACKAGE_ROOT = Path(__file__).resolve().parents[1]  # hil/


def flatten(doc, prefix: str = "") -> dict[str, float]:
    """metrics.json's numbers under dotted keys (`pose.lls3_kalman.x_mm.rmse`); null is NaN."""
    out: dict[str, float] = {}
    if isinstance(doc, dict):
        for key, value in doc.items():
            out.update(flatten(value, f"{prefix}{key}."))
    elif isinstance(doc, bool):
        out[prefix[:-1]] = float(doc)
    elif isinstance(doc, (int, float)):
        out[prefix[:-1]] = float(doc)
    elif doc is None and prefix:
        out[prefix[:-1]] = math.nan
    return out


def select(flat: dict[str, float], patterns) -> dict[str, float]:
    return {k: v for k, v in flat.items() if any(fnmatch.fnmatchcase(k, p) for p in patterns)}


def worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def _failed(exc: BaseException) -> str:
    if isinstance(exc, HilError):
        return str(exc)
    # an unexpected exception is a bug: its place in the bench's code goes into the row, the sweep goes on
    frames = traceback.extract_tb(exc.__traceback__) if exc.__traceback__ else []
    ours = [f for f in frames if Path(f.filename).resolve().is_relative_to(_PACKAGE_ROOT)]
    where = (ours or frames or [None])[-1]
    at = f" (at {Path(where.filename).resolve().relative_to(_PACKAGE_ROOT.parent)}:{where.lineno})" if where and ours else (
        f" (at {Path(where.filename).name}:{where.lineno})" if where else "")
    return f"internal error {type(exc).__name__}: {exc}{at}"


def _metrics_of(result, patterns) -> dict[str, float]:
    return select(flatten({k: v for k, v in result.session.metrics.items() if k != "source"}), patterns)


def run_point(task: dict) -> dict:
    """One spec run: task = {hash, out_dir, rig_toml, rig_source, estimator_toml, settings,
    metrics, keep_recording}."""
    start = time.perf_counter()
    row = {"hash": task["hash"], "status": "ok", "error": "", "worker": worker_name(), "metrics": {},
           "recording": ""}
    try:
        rig = loads_rig(task["rig_toml"], task["rig_source"])
        base = (EstimatorConfig.from_toml(task["estimator_toml"], "sweep estimator", rig) if task["estimator_toml"]
                else EstimatorConfig.for_rig(rig))
        settings = task["settings"]
        session = P.session_settings(settings)
        estimator = P.estimator_config(base, settings, f"run {task['hash']}")
        trajectory = trajectory_from_spec(rig, session["trajectory"], session["duration_s"], session["trajectory_seed"])
        runs = Path(task["out_dir"]) / RUNS_DIR
        runs.mkdir(parents=True, exist_ok=True)
        out = runs / f"{task['hash']}.mcap"
        # a run without a result row (killed, interrupted) left these: they are this point's own
        for stale in (out, out.with_name(out.name + ".part")):
            stale.unlink(missing_ok=True)
        record_free_run(rig, trajectory, out, emulator=P.emulator_config(session), rate_hz=session["rate_hz"],
                        work_mode=session["work_mode"], estimator=estimator, camera=session["camera"],
                        describe={"sweep_point": task["hash"]})
        result = replay_session(out)
        metrics = result.session.metrics
        (runs / f"{task['hash']}.metrics.json").write_text(json.dumps(metrics, indent=1, allow_nan=False) + "\n",
                                                           encoding="utf-8")
        row["metrics"] = _metrics_of(result, task["metrics"])
        if task["keep_recording"]:
            row["recording"] = str(out)
        else:
            out.unlink()
    except Exception as exc:  # noqa: BLE001 - a failing point is a failed row, never a stopped sweep
        row["status"], row["error"] = "failed", _failed(exc)
    row["wall_s"] = time.perf_counter() - start
    return row


def run_recording(task: dict) -> dict:
    """One recording of a corpus: task = {hash, path, config_path, metrics}."""
    start = time.perf_counter()
    row = {"hash": task["hash"], "status": "ok", "error": "", "worker": worker_name(), "metrics": {},
           "recording": task["path"]}
    try:
        result = replay_session(task["path"], config_path=task["config_path"])
        row["metrics"] = _metrics_of(result, task["metrics"])
    except Exception as exc:  # noqa: BLE001 - an unreadable recording is a failed row with the reason
        row["status"], row["error"] = "failed", _failed(exc)
    row["wall_s"] = time.perf_counter() - start
    return row
