"""A sweep from start to table: the tasks of a spec or of a recordings corpus, the runs already
finished skipped, the rest run on the Dask client, each result journaled as it arrives, the
table written every few seconds and at the end (also after Ctrl-C), a rich bar meanwhile."""

from __future__ import annotations

import glob
import hashlib
import time
from dataclasses import dataclass
from pathlib import Path

from hil.core.estimation.config import EstimatorConfig, EstimatorConfigError
from hil.sweep import parameters as P
from hil.sweep.engine import dask_client, run_tasks, worker_count
from hil.sweep.point import run_point, run_recording
from hil.sweep.results import Journal, SweepError, check_folder, create_folder, read_journal, write_table
from hil.sweep.spec import DEFAULT_METRICS, SweepSpec

TABLE_EVERY_S = 5.0


@dataclass
class Plan:
    """What a sweep runs: its identity (sweep.json), its table's parameter columns, every task
    with the row fields it contributes, and the worker function."""

    describe: dict
    parameters: list[str]
    tasks: list[dict]
    rows: dict  # hash -> the row fields a task's result is joined with (point, repeat)
    fn: object
    spec_text: str | None = None


@dataclass
class Outcome:
    total: int
    skipped: int
    done: int
    failed: int
    wall_s: float
    workers: int
    table: Path | None
    first_error: str = ""


def spec_plan(spec: SweepSpec, out: Path) -> Plan:
    tasks, rows = [], {}
    for run in spec.runs():
        tasks.append({"hash": run.hash, "out_dir": str(out.resolve()), "rig_toml": spec.rig_toml,
                      "rig_source": spec.rig_source, "estimator_toml": spec.estimator_toml,
                      "settings": run.settings, "metrics": list(spec.metrics),
                      "keep_recording": spec.keep_recordings})
        rows[run.hash] = {"point": {k: P.column_value(v) for k, v in run.point.items()}, "repeat": run.repeat}
    return Plan(spec.describe(), list(spec.varied), tasks, rows, run_point, spec.text)


def recordings_of(where: str) -> list[Path]:
    """The .mcap files of a folder, or the files a glob matches, sorted."""
    path = Path(where)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix == ".mcap" and p.is_file())
    elif any(c in where for c in "*?["):
        files = sorted(Path(p) for p in glob.glob(where, recursive=True) if Path(p).is_file())
    elif path.is_file():
        files = [path]  # a glob that matches one file
    else:
        raise SweepError(f"--recordings {where}: no such folder")
    if not files:
        raise SweepError(f"--recordings {where}: no recording (*.mcap) found")
    return files


def recordings_plan(where: str, config_path: Path | None, metrics=DEFAULT_METRICS) -> Plan:
    files = recordings_of(where)
    config_text = ""
    if config_path is not None:
        try:
            # read once here for its syntax and ranges; each recording's kind is checked by its worker
            EstimatorConfig.load(config_path)
        except EstimatorConfigError as exc:
            if exc.key != "kind":
                raise SweepError(f"--config {exc}") from None
        config_text = config_path.read_text(encoding="utf-8")
    config_sha = hashlib.sha256(config_text.encode()).hexdigest()
    tasks, rows = [], {}
    for f in files:
        stat = f.stat()
        ident = f"{f.resolve()}|{stat.st_size}|{stat.st_mtime_ns}|{config_sha}"
        h = hashlib.sha256(ident.encode()).hexdigest()[:16]
        tasks.append({"hash": h, "path": str(f.resolve()), "metrics": list(metrics),
                      "config_path": str(config_path.resolve()) if config_path is not None else None})
        rows[h] = {"point": {"recording_file": f.name}, "repeat": 0}
    describe = {"mode": "recordings", "recordings": str(where), "config": str(config_path) if config_path else None,
                "config_sha256": config_sha, "varied": ["recording_file"], "metrics": list(metrics)}
    return Plan(describe, ["recording_file"], tasks, rows, run_recording)


def _progress_bar(total: int):
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("{task.fields[failed]} failed"), TextColumn("{task.fields[rate]}"),
                    TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True), transient=False)


def run_plan(plan: Plan, out: Path, *, scheduler: str | None = None, workers: int | None = None,
             progress: bool = True) -> Outcome:
    existing = check_folder(out, plan.describe)
    previous = read_journal(out) if existing else {}
    finished = {h for h, r in previous.items() if r.get("status") == "ok" and h in plan.rows}
    todo = [t for t in plan.tasks if t["hash"] not in finished]
    # the table holds this plan's runs: the finished ones and, as they arrive, the new ones
    rows: dict[str, dict] = {h: previous[h] for h in finished}
    counts = {"done": 0, "failed": 0}
    start = time.perf_counter()
    last_table = [start]
    n_workers = 0

    def table() -> Path | None:
        ordered = [rows[t["hash"]] for t in plan.tasks if t["hash"] in rows]
        return write_table(out, ordered, plan.parameters) if ordered else None

    if not todo:
        return Outcome(total=len(plan.tasks), skipped=len(finished), done=0, failed=0, wall_s=0.0, workers=0,
                       table=table())
    bar = _progress_bar(len(plan.tasks)) if progress else None
    task_id = None
    journal = None
    try:
        if todo:
            # connected (or refused) before the folder is made: a refusal leaves nothing behind
            with dask_client(scheduler, workers) as client:
                if not existing:
                    create_folder(out, plan.describe, plan.spec_text)
                journal = Journal(out)
                n_workers = worker_count(client)
                if bar is not None:
                    bar.start()
                    task_id = bar.add_task("sweep", total=len(plan.tasks), completed=len(finished), failed=0, rate="")

                def on_result(task: dict, result: dict) -> None:
                    row = {**plan.rows[task["hash"]], **result}
                    rows[task["hash"]] = row
                    journal.append(row)
                    counts["failed" if row["status"] != "ok" else "done"] += 1
                    if row["status"] != "ok" and not counts.get("first_error"):
                        where = ", ".join(f"{k} = {v}" for k, v in plan.rows[task["hash"]]["point"].items())
                        counts["first_error"] = f"{where or 'the run'}: {row['error']}"
                    now = time.perf_counter()
                    if now - last_table[0] >= TABLE_EVERY_S:
                        table()
                        last_table[0] = now

                def advance(result: dict) -> None:
                    if bar is not None:
                        n = counts["done"] + counts["failed"]
                        rate = n / max(time.perf_counter() - start, 1e-9)
                        bar.update(task_id, advance=1, failed=counts["failed"], rate=f"{rate:.2f} runs/s")

                run_tasks(client, plan.fn, todo, on_result, advance)
    finally:
        if task_id is not None:
            bar.stop()
        if journal is not None:
            journal.close()
        path = table() if journal is not None else None  # also after Ctrl-C: every finished run is in it
    return Outcome(total=len(plan.tasks), skipped=len(finished), done=counts["done"], failed=counts["failed"],
                   wall_s=time.perf_counter() - start, workers=n_workers, table=path,
                   first_error=counts.get("first_error", ""))
