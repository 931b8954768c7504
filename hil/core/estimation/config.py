"""Estimator configuration: the one source of filter, LLS and Newton-Raphson settings.

Used by the batch and streaming pipelines, replay and filter tuning. The settings that depend
on the mechanism (tau, Kalman Q and R per body, the leg sets, the NR start) are the kind's
own, declared and documented by its ``estimator_defaults(workspace)`` (the interface,
hil.core.kinematics.interface); this module only reads them. A configuration built without a
rig (``EstimatorConfig()``) is for the registry's default kind (``hil.core.kinematics.DEFAULT_KIND``,
the paper's planar bench: tau = 0.93, Q and R of eq. 23, NR from eq. 24). Newton-Raphson takes
3 iterations per sample.

A configuration is for one mechanism kind (``kind``, default the registry's): its per-body
lists have one entry per body of the kind (``rig.mechanism.bodies``: leg1, leg2, leg3, platform
for the 3-RPR; leg1..leg6, platform for the 6-UPS), whatever order the rig lists its IMUs in; a
scalar sets every body (in code and in the file; for ``q`` one pair). Every angle a body's IMU
observes (``Body.angles``: a U joint's u1 and u2) is filtered with that body's values. ``leg_sets``
name legs of the kind (1-based) and ``nr.initial_guess`` has the kind's pose coordinates in edge
units (mm, degrees). ``for_rig(rig)`` gives the kind's defaults, ``from_toml(text, source, rig)``
and ``load(path, rig)`` read a file for that rig's kind, and ``bound(rig)`` (what the pipelines
call) checks a configuration against the rig: a list of the wrong length is a one-line error
naming the key, the expected and the found counts. Spatial platforms may use Mahony's attitude
filter instead of the per-angle filter (``[orientation] attitude``).

TOML layout of the default kind, the 3-RPR (``save`` writes it, ``load`` reads it); other kinds
add a top-level ``kind = "<kind>"`` (first line) and, for a spatial platform, ``attitude`` and
``[mahony]``:

    [orientation]
    filter = "kalman"              # "accel" (eq. 3), "complementary" (eq. 4), "kalman" (eqs. 5-6)
    accel_min_g = 0.2              # in-plane specific force below this: angle flagged invalid
    max_dt_s = 0.5                 # larger sample gaps are flagged
    dead_imu_hold_s = 0.3          # an IMU whose six registers stay bit-identical this long is dead
                                   # (angles NaN, flagged); a real MPU-9250 always has noise. 0: off
    [complementary]
    tau = [0.93, 0.93, 0.93, 0.93]
    [kalman]
    q = [[0.001, 0.005], [0.001, 0.005], [0.001, 0.005], [0.001, 0.005]]   # diag(Q) per body
    r = [3.75, 0.5, 3.75, 1.5]
    p0 = [0.0, 0.0]                # diag of the initial covariance
    variant = "project"            # the a-priori covariance: "project", "literal", "arduino" (KALMAN_VARIANTS)
    [lls]
    leg_sets = [[1, 3], [1, 2, 3]] # 1-based legs; [1, 3] is the paper's base case, [1, 2, 3] the fusion
    cond_limit = 1e4
    [nr]
    iterations = 3
    initial_iterations = 20        # until the first converged sample (cold start from initial_guess)
    initial_guess = [230.0, 150.0, 45.0]   # x_mm, y_mm, gamma_deg (eq. 24)
    tol_mm = 1e-6
    reuse_limit_mm = 1.0           # a pose warm-starts the next sample only if its length error is below

    (spatial platforms only)
    [orientation]
    attitude = "angles"            # "angles": roll and pitch through `filter`; "mahony": attitude.py
    [mahony]
    k_p = 1.0                      # proportional gain, 1/s
    k_i = 0.3                      # integral gain (gyro bias), 1/s²
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from hil.errors import HilError
from hil.core.kinematics import DEFAULT_KIND, mechanism_kind
from hil.core.kinematics.interface import pose_from_edge
from hil.core.rig_table import TableReader
from hil.host.textfile import TOML_MAX_BYTES, TextFileError, parse_toml, read_text

FILTERS = ("accel", "complementary", "kalman")
ATTITUDES = ("angles", "mahony")
PER_BODY = ("tau", "kalman_q", "kalman_r")  # fields with one entry per body

# The Kalman filter's a-priori covariance, eqs. (5)-(6) (hil.core.estimation.kalman implements
# each in its batch, vectorised and streaming forms). The paper's printed eq. (6) lost its
# matrix layout, so which one its bench ran cannot be read from it; each reading is a variant:
KALMAN_VARIANTS: dict[str, str] = {
    # the project's reading of eqs. (5)-(6): the standard discrete filter (filterpy's
    # KalmanFilter.predict), Q per sample
    "project": "P⁻ = F P⁺ Fᵀ + Q, F = [[1, −Δt], [0, 1]] (the project's reading of eqs. 5-6; filterpy's predict)",
    # eq. (6) as printed: the covariance is not propagated through F, so P's off-diagonal
    # never leaves P0's zero, the bias gain stays 0 and the gyro bias is never estimated
    # (q_bias acts on nothing)
    "literal": "P⁻ = P⁺ + Q (eq. 6 as printed)",
    # the common Arduino Kalman filter, TKJ Electronics' KalmanFilter library (Kalman.cpp,
    # getAngle): P[0][0] += Δt·(Δt·P[1][1] − P[0][1] − P[1][0] + Q_angle), P[1][1] += Q_bias·Δt,
    # i.e. Q is a rate (deg²/s) scaled by the step
    "arduino": "P⁻ = F P⁺ Fᵀ + Q·Δt (TKJ Electronics' Arduino KalmanFilter library, Q per second)",
}
DEFAULT_KALMAN_VARIANT = "project"


class EstimatorConfigError(HilError):
    """An unusable estimator configuration; names the file, the key and the problem."""

    def __init__(self, file: str, key: str, problem: str):
        self.file, self.key, self.problem = str(file), key, problem
        super().__init__(f"{self.file}: {key}: {problem}")


# Sane ranges, the one source for the TOML loader and for configurations built in code (the
# tuner's): (low, high, low open, high open, unit, what goes wrong outside). Legal-looking values
# outside them give NaN (overflow) or flag nearly every sample, i.e. "metrics over 2 samples".
LIMITS: dict[str, tuple[float, float, bool, bool, str, str]] = {
    "orientation.accel_min_g": (0.0, 0.9, False, False, "g",
                                "in-plane gravity is at most 1 g, so above 0.9 g nearly every angle is flagged"),
    "orientation.max_dt_s": (1e-3, 60.0, False, False, "s", "a limit below the sample period flags every sample"),
    "complementary.tau": (0.0, 1.0, True, True, "", "eq. (4) needs 0 < tau < 1"),
    "kalman.q": (0.0, 1e6, False, False, "deg² per sample", "larger variances overflow the covariance"),
    "kalman.r": (1e-9, 1e6, False, False, "deg²", "the measurement variance must be positive and finite"),
    "kalman.p0": (0.0, 1e6, False, False, "deg²", "larger variances overflow the covariance"),
    "lls.cond_limit": (10.0, 1e16, False, False, "", "below 10 (two legs 35° apart) most poses are flagged "
                                                      "ill-conditioned, above 1e16 a singular solve is not"),
    "nr.tol_mm": (1e-9, 10.0, False, False, "mm", "below 1e-9 mm no sample converges in double precision"),
    "nr.reuse_limit_mm": (1e-9, 1000.0, False, True, "mm", ""),
    "nr.initial_guess": (-1e5, 1e5, False, False, "mm", ""),
    "nr.gamma": (-360.0, 360.0, False, False, "degrees", ""),
    "mahony.k_p": (0.0, 1e3, False, False, "1/s", ""),
    "mahony.k_i": (0.0, 1e3, False, False, "1/s²", ""),
}


# The TOML key path of each field (what `with_keys` sets), in the file's order.
KEY_PATHS: dict[str, str] = {
    "orientation.filter": "filter", "orientation.attitude": "attitude", "orientation.accel_min_g": "accel_min_g",
    "orientation.max_dt_s": "max_dt_s", "orientation.dead_imu_hold_s": "dead_imu_hold_s",
    "complementary.tau": "tau", "kalman.q": "kalman_q", "kalman.r": "kalman_r", "kalman.p0": "kalman_p0",
    "kalman.variant": "kalman_variant",
    "mahony.k_p": "mahony_k_p", "mahony.k_i": "mahony_k_i", "lls.leg_sets": "lls_leg_sets",
    "lls.cond_limit": "lls_cond_limit", "nr.iterations": "nr_iterations",
    "nr.initial_iterations": "nr_initial_iterations", "nr.initial_guess": "nr_initial_guess",
    "nr.tol_mm": "nr_tol_mm", "nr.reuse_limit_mm": "nr_reuse_limit_mm",
}


def _kind_class(kind):
    """What declares the bodies, actuators and pose coordinates: a kind name gives its registered
    class (kinds that declare them at class level), a mechanism object (`rig.mechanism`) is its
    own declaration (a loop file's bodies are the rig's, not the kind's)."""
    if not isinstance(kind, str):
        return kind
    cls = mechanism_kind(kind)
    if cls is None:
        raise EstimatorConfigError("<EstimatorConfig>", "kind", f"{kind!r} is not a registered mechanism kind")
    return cls


def body_names(kind=DEFAULT_KIND) -> tuple[str, ...]:
    """The bodies of a kind (its name) or of a rig's mechanism object, in the order of its per-body lists."""
    return tuple(b.name for b in _kind_class(kind).bodies)


def actuator_names(kind=DEFAULT_KIND) -> tuple[str, ...]:
    """The actuators of a kind (its name) or of a rig's mechanism object, in the order of its values."""
    return tuple(a.name for a in _kind_class(kind).actuators)


# The default kind's (the planar 3-RPR's leg1..leg3, platform), from its declaration: the one list
# of body names; a rig's own are `body_names(rig.mechanism.kind)`.
BODIES = body_names(DEFAULT_KIND)


def _n_legs(kind) -> int:
    return sum(1 for b in _kind_class(kind).bodies if b.role == "leg")


def kind_defaults(kind, workspace: dict | None = None) -> dict:
    """The EstimatorConfig fields of a kind's defaults: its `estimator_defaults(workspace)`
    (`workspace` in edge units, e.g. a spatial kind's NR start at its centre). `kind` is a kind
    name or a rig's mechanism object (then `mechanism` is set too)."""
    declared = _kind_class(kind)
    fields = dict(kind=kind, **declared.estimator_defaults(workspace))
    if not isinstance(kind, str):
        fields.update(kind=declared.kind, mechanism=declared)
    return fields


def defaults_origin(kind) -> str:
    """Where a kind's default settings come from, in a few words (its declaration's)."""
    return _kind_class(kind).estimator_defaults_origin


# A configuration built without a rig: the default kind's values, read from its declaration.
_DEFAULTS = kind_defaults(DEFAULT_KIND)


def _show(value) -> str:
    text = repr(list(value) if isinstance(value, tuple) else value)
    return text if len(text) <= 80 else text[:79] + "…"


def _check_range(fail, key: str, values, count: int | None = None, *, what: str = "", limits: str = "",
                 order: tuple[str, ...] = BODIES) -> None:
    lo, hi, lo_open, hi_open, unit, why = LIMITS[limits or key]
    values = tuple(values)
    bounds = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{' ' + unit if unit else ''}"
    if count is not None and len(values) != count:
        fail(key, f"need {count} values in {bounds}, one per body ({', '.join(order)}); "
                  f"got {len(values)}: {_show(values)}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            fail(key, f"{_show(v)} is not a number")
        if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi):
            target = f"{what} " if what else ""
            fail(key, f"{target}{v:g} is outside {bounds}{': ' + why if why else ''}")


def _per_body(value, n: int, pair: bool = False):
    """A scalar (a pair for Q) set for every body, else the tuple as given."""
    if pair:
        if isinstance(value, (tuple, list)) and len(value) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return (tuple(value),) * n
        return tuple(tuple(q) if isinstance(q, (tuple, list)) else q for q in value)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (value,) * n
    return tuple(value)


@dataclass(frozen=True)
class EstimatorConfig:
    filter: str = "kalman"
    accel_min_g: float = 0.2
    max_dt_s: float = 0.5
    dead_imu_hold_s: float = 0.3  # frozen registers for this long: the IMU is dead (0 disables)
    tau: tuple[float, ...] = _DEFAULTS["tau"]
    kalman_q: tuple[tuple[float, float], ...] = _DEFAULTS["kalman_q"]
    kalman_r: tuple[float, ...] = _DEFAULTS["kalman_r"]
    kalman_p0: tuple[float, float] = (0.0, 0.0)
    kalman_variant: str = DEFAULT_KALMAN_VARIANT  # KALMAN_VARIANTS
    lls_leg_sets: tuple[tuple[int, ...], ...] = _DEFAULTS["lls_leg_sets"]
    lls_cond_limit: float = 1e4
    nr_iterations: int = 3
    nr_initial_iterations: int = 20  # until the first converged sample, started from eq. (24)
    nr_initial_guess: tuple[float, ...] = _DEFAULTS["nr_initial_guess"]  # edge units: mm, degrees
    nr_tol_mm: float = 1e-6
    nr_reuse_limit_mm: float = 1.0  # a result with a larger length error is not the next guess
    attitude: str = "angles"  # spatial platform: "angles" (per-angle filter) or "mahony"
    mahony_k_p: float = 1.0
    mahony_k_i: float = 0.3
    kind: str = DEFAULT_KIND  # the mechanism kind whose bodies, legs and pose the lists follow
    # The rig's mechanism object, when the configuration is for a rig (`for_rig`, `from_toml(...,
    # rig)`): its bodies, legs and pose coordinates are read from it, since a kind may declare
    # them per rig (a loop file's). None: the registered class of `kind`. Not compared or saved.
    mechanism: object = field(default=None, compare=False, repr=False)

    @property
    def declaration(self):
        """What declares the bodies, legs and pose coordinates: `mechanism`, else `kind`'s class."""
        return self.mechanism if self.mechanism is not None else _kind_class(self.kind)

    def __post_init__(self):
        n = len(body_names(self.declaration))
        object.__setattr__(self, "tau", _per_body(self.tau, n))
        object.__setattr__(self, "kalman_r", _per_body(self.kalman_r, n))
        object.__setattr__(self, "kalman_q", _per_body(self.kalman_q, n, pair=True))
        self.validate("<EstimatorConfig>")

    @classmethod
    def for_rig(cls, rig, **changes) -> "EstimatorConfig":
        """The defaults of the rig's kind (module docstring), with `changes`."""
        return cls(**{**kind_defaults(rig.mechanism, getattr(rig, "workspace", None)), **changes})

    def with_(self, **changes) -> "EstimatorConfig":
        return replace(self, **changes)

    def with_keys(self, values: dict, source: str = "<EstimatorConfig>") -> "EstimatorConfig":
        """This configuration with TOML key paths set (`{"complementary.tau": 0.9}`: a scalar sets
        every body, as in the file); an unknown key or a bad value is an EstimatorConfigError
        naming `source` and the key."""
        changes = {}
        for key, value in values.items():
            name = KEY_PATHS.get(key)
            if name is None:
                raise EstimatorConfigError(source, key, f"not an estimator configuration key (known: {', '.join(KEY_PATHS)})")
            if isinstance(value, list):
                value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
            changes[name] = value
        try:
            return replace(self, **changes)
        except EstimatorConfigError as exc:
            raise EstimatorConfigError(source, exc.key, exc.problem) from None

    def bound(self, rig, source: str = "<EstimatorConfig>") -> "EstimatorConfig":
        """This configuration checked against `rig`: the same kind, a list entry per body of the
        rig's kind, leg sets of its legs. Returns self; raises EstimatorConfigError."""
        kind = rig.mechanism.kind
        if self.kind != kind:
            counts = [f"{k} has {len(getattr(self, f))}" for k, f in
                      (("complementary.tau", "tau"), ("kalman.r", "kalman_r"))]
            raise EstimatorConfigError(
                source, "kind", f"the configuration is for {self.kind} ({', '.join(counts)} values, one per body), "
                f"rig {rig.rig_id!r} is {kind} with {len(rig.mechanism.bodies)} bodies "
                f"({', '.join(b.name for b in rig.mechanism.bodies)}): write kind = \"{kind}\" and per-body lists "
                f"of {len(rig.mechanism.bodies)}, or start from `EstimatorConfig.for_rig`")
        return self

    def validate(self, source: str):
        def fail(key, problem):
            raise EstimatorConfigError(source, key, problem)

        declared = self.declaration
        bodies = body_names(declared)
        n, legs = len(bodies), _n_legs(declared)
        coords = declared.pose_coordinates
        if self.filter not in FILTERS:
            fail("orientation.filter", f"{self.filter!r} is not one of {', '.join(FILTERS)}")
        if self.attitude not in ATTITUDES:
            fail("orientation.attitude", f"{self.attitude!r} is not one of {', '.join(ATTITUDES)}")
        if self.attitude == "mahony" and declared.planar:
            fail("orientation.attitude", "the Mahony attitude filter is for a spatial platform; a planar "
                 f"kind's ({self.kind}) platform angle goes through `filter`")
        _check_range(fail, "orientation.accel_min_g", [self.accel_min_g])
        _check_range(fail, "orientation.max_dt_s", [self.max_dt_s])
        _check_range(fail, "complementary.tau", self.tau, n, order=bodies)
        if len(self.kalman_q) != n or any(not isinstance(q, (tuple, list)) or len(q) != 2 for q in self.kalman_q):
            fail("kalman.q", f"need {n} pairs [q_angle, q_bias] ({', '.join(bodies)}), or one pair for every body; "
                 f"got {len(self.kalman_q)}: {_show(self.kalman_q)}")
        _check_range(fail, "kalman.q", [v for q in self.kalman_q for v in q])
        _check_range(fail, "kalman.r", self.kalman_r, n, order=bodies)
        _check_range(fail, "kalman.p0", self.kalman_p0, 2)
        if self.kalman_variant not in KALMAN_VARIANTS:
            fail("kalman.variant", f"{self.kalman_variant!r} is not one of {', '.join(KALMAN_VARIANTS)}")
        _check_range(fail, "mahony.k_p", [self.mahony_k_p])
        _check_range(fail, "mahony.k_i", [self.mahony_k_i])
        if not self.lls_leg_sets:
            fail("lls.leg_sets", "need at least one leg set")
        for ls in self.lls_leg_sets:
            if (len(ls) < 2 or len(set(ls)) != len(ls)
                    or not all(not isinstance(k, bool) and k in range(1, legs + 1) for k in ls)):
                fail("lls.leg_sets", f"{list(ls)}: need ≥ 2 distinct legs out of "
                     f"{', '.join(map(str, range(1, legs + 1)))}")
        _check_range(fail, "lls.cond_limit", [self.lls_cond_limit])
        for key, value in (("nr.iterations", self.nr_iterations), ("nr.initial_iterations", self.nr_initial_iterations)):
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 1000:
                fail(key, f"{_show(value)} not in 1..1000 (0 iterations would report the guess as the pose)")
        _check_range(fail, "nr.tol_mm", [self.nr_tol_mm])
        _check_range(fail, "nr.reuse_limit_mm", [self.nr_reuse_limit_mm])
        if len(self.nr_initial_guess) != len(coords):
            fail("nr.initial_guess", f"need [{', '.join(c.edge_name for c in coords)}], got {_show(self.nr_initial_guess)}")
        for angular, limits in ((False, ""), (True, "nr.gamma")):
            names = [c.edge_name for c in coords if c.angular == angular]
            values = [v for v, c in zip(self.nr_initial_guess, coords) if c.angular == angular]
            _check_range(fail, "nr.initial_guess", values, what=", ".join(names), limits=limits)
        if not 0 <= self.dead_imu_hold_s <= 3600:
            fail("orientation.dead_imu_hold_s", f"{self.dead_imu_hold_s} s not in [0, 3600] s")

    def initial_guess_pose(self, mechanism):
        """`nr_initial_guess` in the core's units (mm, rad) for the kind's `forward_nr`."""
        return pose_from_edge(mechanism, self.nr_initial_guess)

    # --- TOML ---------------------------------------------------------------------

    def to_toml(self) -> str:
        def arr(values):
            return "[" + ", ".join(repr(float(v)) if not isinstance(v, (list, tuple)) else arr(v) for v in values) + "]"

        def ints(values):
            return "[" + ", ".join(str(int(v)) for v in values) + "]"

        planar = self.declaration.planar
        head = [] if self.kind == DEFAULT_KIND else [f'kind = "{self.kind}"']
        spatial = [] if planar else [f'attitude = "{self.attitude}"']
        mahony = [] if planar else ["[mahony]", f"k_p = {self.mahony_k_p!r}", f"k_i = {self.mahony_k_i!r}", ""]
        return "\n".join(
            [
                "# Estimator configuration (hil.core.estimation.config); per-body lists: "
                f"{', '.join(body_names(self.declaration))}.",
                *head,
                "[orientation]",
                f'filter = "{self.filter}"',
                *spatial,
                f"accel_min_g = {self.accel_min_g!r}",
                f"max_dt_s = {self.max_dt_s!r}",
                f"dead_imu_hold_s = {self.dead_imu_hold_s!r}",
                "",
                "[complementary]",
                f"tau = {arr(self.tau)}",
                "",
                "[kalman]",
                f"q = {arr(self.kalman_q)}",
                f"r = {arr(self.kalman_r)}",
                f"p0 = {arr(self.kalman_p0)}",
                f'variant = "{self.kalman_variant}"',
                "",
                *mahony,
                "[lls]",
                "leg_sets = [" + ", ".join(ints(s) for s in self.lls_leg_sets) + "]",
                f"cond_limit = {self.lls_cond_limit!r}",
                "",
                "[nr]",
                f"iterations = {self.nr_iterations}",
                f"initial_iterations = {self.nr_initial_iterations}",
                f"initial_guess = {arr(self.nr_initial_guess)}",
                f"tol_mm = {self.nr_tol_mm!r}",
                f"reuse_limit_mm = {self.nr_reuse_limit_mm!r}",
                "",
            ]
        )

    @classmethod
    def from_toml(cls, text: str, source: str = "<string>", rig=None) -> "EstimatorConfig":
        """Read a configuration; with `rig`, for the rig's kind (its defaults fill missing keys,
        and a file naming another kind is refused)."""
        try:
            doc = parse_toml(text, source)
        except TextFileError as exc:
            raise EstimatorConfigError(exc.file, exc.key, exc.problem) from None
        top = TableReader(doc, source, "", EstimatorConfigError)
        rig_kind = None if rig is None else rig.mechanism.kind
        kind = top.string("kind", default=rig_kind or DEFAULT_KIND)
        if mechanism_kind(kind) is None:
            top.fail("kind", f"{kind!r} is not a registered mechanism kind")
        if rig_kind is not None and kind != rig_kind:
            top.fail("kind", f"the file is for {kind}, rig {rig.rig_id!r} is {rig_kind}")
        d = cls(**kind_defaults(kind if rig is None else rig.mechanism,
                                None if rig is None else getattr(rig, "workspace", None)))
        n = len(body_names(d.declaration))
        o = top.subtable("orientation", required=False)
        c = top.subtable("complementary", required=False)
        k = top.subtable("kalman", required=False)
        mh = top.subtable("mahony", required=False)
        lls = top.subtable("lls", required=False)
        nr = top.subtable("nr", required=False)

        def vec(r, name, count, default, per_body=False):
            if not r.has(name):
                r._seen.add(name)
                return default
            if per_body and not isinstance(r.table[name], list):
                return (r.number(name),) * count  # a scalar sets every body
            return tuple(map(float, r.matrix(name, (count,))))

        def pairs(r, name, default):
            if not r.has(name):
                r._seen.add(name)
                return default
            value = r.table[name]
            if isinstance(value, list) and len(value) == 2 and not any(isinstance(v, list) for v in value):
                return (tuple(map(float, r.matrix(name, (2,)))),) * n  # one pair sets every body
            return tuple(map(tuple, r.matrix(name, (n, 2)).tolist()))

        kw = dict(
            filter=o.string("filter", default=d.filter, choices=FILTERS),
            attitude=o.string("attitude", default=d.attitude, choices=ATTITUDES),
            accel_min_g=o.number("accel_min_g", default=d.accel_min_g),
            max_dt_s=o.number("max_dt_s", default=d.max_dt_s),
            dead_imu_hold_s=o.number("dead_imu_hold_s", lo=0.0, hi=3600.0, default=d.dead_imu_hold_s),
            tau=vec(c, "tau", n, d.tau, per_body=True),
            kalman_q=pairs(k, "q", d.kalman_q),
            kalman_r=vec(k, "r", n, d.kalman_r, per_body=True),
            kalman_p0=vec(k, "p0", 2, d.kalman_p0),
            kalman_variant=k.string("variant", default=d.kalman_variant, choices=tuple(KALMAN_VARIANTS)),
            mahony_k_p=mh.number("k_p", default=d.mahony_k_p),
            mahony_k_i=mh.number("k_i", default=d.mahony_k_i),
            lls_cond_limit=lls.number("cond_limit", default=d.lls_cond_limit),
            nr_iterations=nr.integer("iterations", lo=1, hi=1000, default=d.nr_iterations),
            nr_initial_iterations=nr.integer("initial_iterations", lo=1, hi=1000, default=d.nr_initial_iterations),
            nr_initial_guess=vec(nr, "initial_guess", len(d.nr_initial_guess), d.nr_initial_guess),
            nr_tol_mm=nr.number("tol_mm", default=d.nr_tol_mm),
            nr_reuse_limit_mm=nr.number("reuse_limit_mm", default=d.nr_reuse_limit_mm),
        )
        if lls.has("leg_sets"):
            sets = lls._get("leg_sets", None, True)
            if not isinstance(sets, list) or not all(isinstance(s, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in s) for s in sets):
                lls.fail("leg_sets", "expected a list of lists of leg numbers, e.g. [[1, 3], [1, 2, 3]]")
            kw["lls_leg_sets"] = tuple(tuple(s) for s in sets)
        for r in (o, c, k, mh, lls, nr, top):
            r.finish()
        cfg = cls.__new__(cls)
        for name, value in {**d.__dict__, **kw}.items():
            object.__setattr__(cfg, name, value)
        cfg.validate(source)
        return cfg

    @classmethod
    def load(cls, path, rig=None) -> "EstimatorConfig":
        path = Path(path)
        try:
            text = read_text(path, max_bytes=TOML_MAX_BYTES)
        except TextFileError as exc:
            raise EstimatorConfigError(exc.file, exc.key, exc.problem) from None
        return cls.from_toml(text, str(path), rig)

    def save(self, path) -> None:
        Path(path).write_text(self.to_toml(), encoding="utf-8")
