"""The sweep spec (SPEC.toml, docs/sweeps.md): the rig, fixed settings, the parameters to vary and
how (grid, random or Latin hypercube), the repeats and the metrics, read and checked completely
before any work starts; `runs()` expands it into one `Run` per point and repeat, each identified
by the hash of everything that determines its result (what resuming skips on).

    rig = "planar_3rpr_paper"
    duration_s = 14
    repeats = 2
    [vary]
    rate_hz = [50, 100]
    "complementary.tau" = [0.9, 0.93]
"""

from __future__ import annotations

import fnmatch
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.core.estimation.config import EstimatorConfig, EstimatorConfigError
from hil.core.rig import resolve_rig
from hil.errors import HilError
from hil.host.textfile import TOML_MAX_BYTES, TextFileError, parse_toml, read_text
from hil.sweep import parameters as P
from hil.sweep.parameters import SweepSpecError

SAMPLINGS = ("grid", "random", "lhs")
TOP_KEYS = ("rig", "repeats", "sampling", "points", "sampling_seed", "metrics", "report_metrics", "estimator",
            "keep_recordings", "vary")
METRIC_SECTIONS = ("pose", "orientation", "delay", "lengths", "sampling", "invalid_samples")
MAX_RUNS = 1_000_000  # a typo'd grid (a thousand values per axis) should not queue a billion sessions
# what a result carries unless the spec names its metrics: every number but the provenance
DEFAULT_METRICS = tuple(f"{s}.*" for s in METRIC_SECTIONS)


@dataclass(frozen=True)
class Run:
    hash: str
    point: dict  # the varied parameters, under their spec names
    repeat: int
    settings: dict  # fixed ⊕ varied, as the run uses them (seed already offset by the repeat)


@dataclass
class SweepSpec:
    path: Path
    text: str
    rig_name: str
    rig_toml: str
    rig_source: str
    fixed: dict
    vary: dict  # name -> list of values (grid, or choices) or (lo, hi, log, integer) for random / lhs
    sampling: str = "grid"
    points: int = 0
    sampling_seed: int = 0
    repeats: int = 1
    metrics: tuple[str, ...] = DEFAULT_METRICS
    report_metrics: tuple[str, ...] = ()
    estimator_toml: str = ""
    keep_recordings: bool = True
    kind: str = ""
    _points: list = field(default_factory=list)

    @property
    def varied(self) -> tuple[str, ...]:
        return tuple(self.vary)

    def point_list(self) -> list[dict]:
        return self._points

    def runs(self) -> list[Run]:
        out = []
        for point in self._points:
            for r in range(self.repeats):
                settings = {**self.fixed, **point}
                settings["seed"] = int(settings.get("seed", P.SESSION["seed"].default)) + r
                out.append(Run(run_hash(self, settings, r), point, r, settings))
        return out

    def describe(self) -> dict:
        return {"mode": "spec", "spec": str(self.path), "rig": self.rig_name, "kind": self.kind,
                "varied": list(self.varied), "fixed": {k: P.column_value(v) for k, v in self.fixed.items()},
                "sampling": self.sampling, "repeats": self.repeats, "metrics": list(self.metrics),
                "report_metrics": list(self.report_metrics), "spec_sha256": hashlib.sha256(self.text.encode()).hexdigest()}


def run_hash(spec: SweepSpec, settings: dict, repeat: int) -> str:
    doc = {"rig": hashlib.sha256(spec.rig_toml.encode()).hexdigest(),
           "estimator": hashlib.sha256(spec.estimator_toml.encode()).hexdigest(),
           "settings": {k: P.column_value(v) for k, v in sorted(settings.items())}, "repeat": repeat,
           "metrics": sorted(spec.metrics)}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _range(path, key: str, name: str, table: dict, sampling: str):
    """A {min, max, steps?, log?} table: values for a grid, bounds for random / lhs."""
    unknown = sorted(set(table) - {"min", "max", "steps", "log"})
    if unknown:
        raise SweepSpecError(path, f"{key}.{unknown[0]}", "unknown key (a range has min, max, steps, log)")
    for end in ("min", "max"):
        if end not in table:
            raise SweepSpecError(path, key, f"a range needs min and max, e.g. {{min = 25, max = 400}}")
        if not _is_number(table[end]) or not math.isfinite(table[end]):
            raise SweepSpecError(path, f"{key}.{end}", f"{table[end]!r} is not a finite number")
    lo, hi, log = table["min"], table["max"], table.get("log", False)
    if not isinstance(log, bool):
        raise SweepSpecError(path, f"{key}.log", f"{log!r}: must be true or false")
    if not lo < hi:
        raise SweepSpecError(path, key, f"empty range: min {lo:g} is not below max {hi:g}")
    if log and lo <= 0:
        raise SweepSpecError(path, key, f"a log range needs min > 0, got {lo:g}")
    for end, v in (("min", lo), ("max", hi)):
        P.check_value(path, f"{key}.{end}", name, v)
    integer = name in P.SESSION and P.SESSION[name].kind is int
    if sampling == "grid":
        steps = table.get("steps")
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 2:
            raise SweepSpecError(path, f"{key}.steps", "a grid range needs steps, an integer ≥ 2"
                                 + (f", got {steps!r}" if steps is not None else ""))
        values = np.geomspace(lo, hi, steps) if log else np.linspace(lo, hi, steps)
        return [int(round(v)) if integer else float(v) for v in values]
    if "steps" in table:
        raise SweepSpecError(path, f"{key}.steps", f"steps is for a grid; {sampling} sampling draws `points` values")
    return (float(lo), float(hi), bool(log), integer)


def _draw(spec: SweepSpec) -> list[dict]:
    names = list(spec.vary)
    if spec.sampling == "grid":
        return [dict(zip(names, combo)) for combo in itertools.product(*(spec.vary[n] for n in names))]
    rng = np.random.default_rng(spec.sampling_seed)
    n = spec.points
    columns = {}
    for name in names:
        how = spec.vary[name]
        if spec.sampling == "lhs":
            u = (rng.permutation(n) + rng.random(n)) / n  # one draw in each of n equal strata
        else:
            u = rng.random(n)
        if isinstance(how, list):
            columns[name] = [how[min(len(how) - 1, int(x * len(how)))] for x in u]
        else:
            lo, hi, log, integer = how
            v = np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo))) if log else lo + u * (hi - lo)
            columns[name] = [int(round(x)) if integer else float(x) for x in v]
    return [{name: columns[name][i] for name in names} for i in range(n)]


def _metric_patterns(path, value, key: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise SweepSpecError(path, key, "expected a non-empty list of metric names or patterns, "
                                        "e.g. [\"pose.lls3_kalman.*.rmse\"]")
    for pattern in value:
        root = pattern.split(".")[0]
        if not any(fnmatch.fnmatchcase(s, root) for s in METRIC_SECTIONS):
            raise SweepSpecError(path, key, f"{pattern!r}: metrics.json has no section {root!r} "
                                            f"(its sections: {', '.join(METRIC_SECTIONS)})")
    return tuple(value)


def _read(path: Path) -> tuple[str, dict]:
    try:
        text = read_text(path, max_bytes=TOML_MAX_BYTES, what="sweep spec")
        return text, parse_toml(text, str(path))
    except TextFileError as exc:
        raise SweepSpecError(exc.file, exc.key, exc.problem) from None


def load_spec(path) -> SweepSpec:
    path = Path(path)
    text, doc = _read(path)
    for key in doc:
        if key not in TOP_KEYS and key not in P.ALL:
            raise SweepSpecError(path, key, f"unknown key (spec keys: {', '.join(TOP_KEYS)}; "
                                            f"parameters: {P.known_names()})")
    if "rig" not in doc:
        raise SweepSpecError(path, "rig", "missing: the rig file or name in rigs/ the sweep runs")
    if not isinstance(doc["rig"], str):
        raise SweepSpecError(path, "rig", f"{doc['rig']!r} is not a rig file or name")
    rig_path = Path(doc["rig"])
    if not rig_path.is_absolute() and (path.parent / rig_path).is_file():
        rig_path = path.parent / rig_path
    try:
        rig = resolve_rig(rig_path if rig_path.is_file() else doc["rig"])
    except HilError as exc:
        raise SweepSpecError(path, "rig", str(exc)) from None

    repeats = doc.get("repeats", 1)
    if isinstance(repeats, bool) or not isinstance(repeats, int) or not 1 <= repeats <= 100_000:
        raise SweepSpecError(path, "repeats", f"{repeats!r}: must be an integer in [1, 100000]")
    sampling = doc.get("sampling", "grid")
    if sampling not in SAMPLINGS:
        raise SweepSpecError(path, "sampling", f"{sampling!r}: must be one of {', '.join(SAMPLINGS)}")
    points = doc.get("points", 0)
    if sampling == "grid":
        if "points" in doc:
            raise SweepSpecError(path, "points", "a grid's points are its combinations; points is for random or lhs")
    elif isinstance(points, bool) or not isinstance(points, int) or not 1 <= points <= MAX_RUNS:
        raise SweepSpecError(path, "points", f"{points!r}: {sampling} sampling needs points, an integer in [1, {MAX_RUNS}]")
    seed = doc.get("sampling_seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepSpecError(path, "sampling_seed", f"{seed!r}: must be a non-negative integer")
    keep = doc.get("keep_recordings", True)
    if not isinstance(keep, bool):
        raise SweepSpecError(path, "keep_recordings", f"{keep!r}: must be true or false")

    base = EstimatorConfig.for_rig(rig)
    estimator_toml = ""
    if "estimator" in doc:
        if not isinstance(doc["estimator"], str):
            raise SweepSpecError(path, "estimator", f"{doc['estimator']!r} is not a file name")
        est_path = Path(doc["estimator"])
        est_path = est_path if est_path.is_absolute() else path.parent / est_path
        try:
            base = EstimatorConfig.load(est_path, rig)
        except EstimatorConfigError as exc:
            raise SweepSpecError(path, "estimator", str(exc)) from None
        estimator_toml = base.to_toml()

    fixed = {}
    for name in P.ALL:
        if name in doc:
            fixed[name] = P.check_value(path, name, name, doc[name])
    vary_doc = doc.get("vary", {})
    if not isinstance(vary_doc, dict):
        raise SweepSpecError(path, "vary", "expected a table [vary] of parameter = [values]")
    vary = {}
    for name, how in vary_doc.items():
        key = f"vary.{name}"
        if name not in P.ALL:
            raise SweepSpecError(path, key, f"unknown parameter {name!r} (known: {P.known_names()})")
        if name in fixed:
            raise SweepSpecError(path, key, f"{name} is also set at the top level; give it one place")
        if isinstance(how, dict):
            vary[name] = _range(path, key, name, how, sampling)
        elif isinstance(how, list):
            if not how:
                raise SweepSpecError(path, key, "empty list of values")
            vary[name] = [P.check_value(path, key, name, v) for v in how]
        else:
            raise SweepSpecError(path, key, f"{how!r}: expected a list of values or a range {{min, max, steps}}")
    if sampling != "grid" and not vary:
        raise SweepSpecError(path, "vary", f"{sampling} sampling needs at least one parameter to vary")

    metrics = _metric_patterns(path, doc["metrics"], "metrics") if "metrics" in doc else DEFAULT_METRICS
    report = _metric_patterns(path, doc["report_metrics"], "report_metrics") if "report_metrics" in doc else ()
    spec = SweepSpec(path=path, text=text, rig_name=doc["rig"], rig_toml=rig.source_text, rig_source=rig.source_path,
                     fixed=fixed, vary=vary, sampling=sampling, points=points, sampling_seed=seed, repeats=repeats,
                     metrics=metrics, report_metrics=report, estimator_toml=estimator_toml, keep_recordings=keep,
                     kind=rig.mechanism.kind)
    n_points = math.prod(len(v) for v in vary.values()) if sampling == "grid" else points
    if n_points * repeats > MAX_RUNS:
        raise SweepSpecError(path, "vary", f"{n_points} points × {repeats} repeats = {n_points * repeats} runs, "
                                           f"more than {MAX_RUNS}")
    spec._points = _draw(spec)
    _check_points(spec, base, rig)
    return spec


def _check_points(spec: SweepSpec, base: EstimatorConfig, rig) -> None:
    """Every distinct estimator setting builds a configuration for the rig's kind, before any run."""
    names = [n for n in P.ESTIMATOR if n in spec.vary or n in spec.fixed]
    if not names:
        return
    seen = set()
    for point in spec._points or [{}]:
        settings = {**spec.fixed, **point}
        key = json.dumps({n: P.column_value(settings[n]) for n in names}, sort_keys=True)
        if key in seen:
            continue
        seen.add(key)
        where = {n: settings[n] for n in names}
        P.estimator_config(base, where, str(spec.path))
    # the trajectory and the camera need the rig's workspace and camera sections
    if any(settings.get("camera") for settings in ({**spec.fixed, **p} for p in spec._points or [{}])):
        if getattr(rig, "camera", None) is None:
            raise SweepSpecError(spec.path, "camera", f"rig {spec.rig_name!r} has no [camera] section")
