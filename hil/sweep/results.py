"""The results folder of a sweep: what it holds, how it is resumed, and its table.

    DIR/sweep.json      what the sweep is (mode, spec or corpus, varied parameters, metrics)
    DIR/sweep.toml      the spec as given (spec sweeps)
    DIR/rows.jsonl      one JSON line per finished run, appended and flushed as it arrives:
                        the journal a re-run resumes from and Ctrl-C cannot tear
    DIR/results.parquet the table (pyarrow): one row per run, parameters, metrics, wall time,
                        worker, status and error; rewritten from the journal
    DIR/runs/           the workers' recordings and metrics.json, named by the run's hash

A folder is reused only by the same sweep (same spec text, or the same corpus and
configuration): re-running skips the runs whose row is `ok`; a failed run is run again. Any
other existing folder that is not empty is refused: a sweep never writes into results it was
not asked to continue.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from hil.errors import HilError

META = "sweep.json"
SPEC_COPY = "sweep.toml"
JOURNAL = "rows.jsonl"
TABLE = "results.parquet"
FIXED_COLUMNS = ("hash", "repeat", "status", "error", "wall_s", "worker", "recording")


class SweepError(HilError):
    """A sweep that cannot start or continue; names the folder, file or option at fault."""


def need_pyarrow():
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise SweepError("results.parquet needs pyarrow: pip install 'parallel-hil[sweep]'") from None
    return pyarrow


def check_folder(out: Path, describe: dict) -> bool:
    """Whether `out` already holds this same sweep (False: it is new or empty); refuses any
    other existing path (see the module docstring). Writes nothing."""
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {out}: exists and is not a folder")
    meta_path = out / META
    if meta_path.is_file():
        try:
            old = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise SweepError(f"--out {out}: {META} cannot be read ({exc}); give another --out") from None
        identity = ("mode", "spec_sha256", "recordings", "config_sha256")
        changed = [k for k in identity if old.get(k) != describe.get(k)]
        if changed:
            what = "spec" if old.get("mode") == "spec" else "recordings and configuration"
            raise SweepError(f"--out {out}: holds the results of another sweep (its {what} differ: "
                             f"{', '.join(changed)}); give another --out, its results are not replaced")
        return True
    if out.is_dir() and any(out.iterdir()):
        raise SweepError(f"--out {out}: exists and is not a sweep's results folder (no {META}); "
                         "give a new or empty folder, nothing in it is replaced")
    return False


def create_folder(out: Path, describe: dict, spec_text: str | None) -> None:
    """A new results folder with the sweep's identity (after `check_folder`)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        if spec_text is not None:
            (out / SPEC_COPY).write_text(spec_text, encoding="utf-8")
        tmp = out / (META + ".tmp")
        tmp.write_text(json.dumps(describe, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, out / META)
    except OSError as exc:
        raise SweepError(f"--out {out}: cannot create the results folder: {exc.strerror}") from None


def read_journal(out: Path) -> dict[str, dict]:
    """The last row of every run in the journal, by hash. A torn last line (a kill mid-write) is
    ignored: that run is simply run again."""
    rows: dict[str, dict] = {}
    path = out / JOURNAL
    if not path.is_file():
        return rows
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "hash" in row:
            rows[row["hash"]] = row
    return rows


class Journal:
    def __init__(self, out: Path):
        self.path = out / JOURNAL
        try:
            self._file = open(self.path, "a", encoding="utf-8")
        except OSError as exc:
            raise SweepError(f"{self.path}: cannot append: {exc.strerror}") from None

    def append(self, row: dict) -> None:
        self._file.write(json.dumps(row, allow_nan=True) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def _cell(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


def table_rows(rows: list[dict], parameters: list[str]) -> tuple[list[str], list[dict]]:
    """Flat rows: the varied parameters under their spec names, the fixed columns, then every
    metric key any row has (NaN where a row lacks it)."""
    metric_names = sorted({k for r in rows for k in r.get("metrics", {})})
    columns = list(parameters) + [c for c in FIXED_COLUMNS if c not in parameters] + metric_names
    flat = []
    for r in rows:
        cells = {p: r.get("point", {}).get(p) for p in parameters}
        cells.update({c: r.get(c) for c in FIXED_COLUMNS})
        metrics = r.get("metrics", {})
        cells.update({k: metrics.get(k, math.nan) for k in metric_names})
        flat.append(cells)
    return columns, flat


def write_table(out: Path, rows: list[dict], parameters: list[str]) -> Path:
    """results.parquet from `rows`, written aside and renamed (a reader never sees half a table)."""
    pa = need_pyarrow()
    import pyarrow.parquet as pq

    columns, flat = table_rows(rows, parameters)
    arrays = {}
    for c in columns:
        values = [r.get(c) for r in flat]
        if c in parameters and any(isinstance(v, float) for v in values):
            values = [float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v for v in values]
        if c not in parameters and c not in FIXED_COLUMNS:
            arrays[c] = pa.array([math.nan if v is None else float(v) for v in values], type=pa.float64())
        else:
            try:
                arrays[c] = pa.array(values)
            except (pa.ArrowInvalid, pa.ArrowTypeError):
                arrays[c] = pa.array([None if v is None else str(v) for v in values], type=pa.string())
    path = out / TABLE
    tmp = out / (TABLE + ".tmp")
    pq.write_table(pa.table(arrays), tmp)
    os.replace(tmp, path)
    return path


def read_table(out: Path) -> dict[str, list]:
    """results.parquet as {column: list}."""
    need_pyarrow()
    import pyarrow.parquet as pq

    path = out / TABLE
    if not path.is_file():
        raise SweepError(f"{out}: no {TABLE} (not a sweep's results folder, or no run finished yet)")
    try:
        return pq.read_table(path).to_pydict()
    except Exception as exc:  # noqa: BLE001 - pyarrow's errors have no common base worth naming
        raise SweepError(f"{path}: cannot read the results table: {exc}") from None


def read_meta(out: Path) -> dict:
    path = out / META
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SweepError(f"{out}: no {META}: not a sweep's results folder") from None
    except (OSError, ValueError) as exc:
        raise SweepError(f"{path}: cannot read: {exc}") from None
