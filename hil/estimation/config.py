"""Estimator configuration: the one source of filter, LLS and Newton-Raphson settings.

Used by the batch and streaming pipelines, replay and filter tuning. Defaults are the
paper's: tau = 0.93 for every body (Section 3.2), Kalman Q = diag(0.001, 0.005) and
R = 3.75, 0.5, 3.75, 1.5 for leg 1, 2, 3 and the platform (eq. 23), Newton-Raphson with
3 iterations per sample from the initial guess of eq. (24).

Per-body lists are in the order leg1, leg2, leg3, platform (``BODIES``), whatever
order the rig lists its IMUs in. TOML layout (``save`` writes it, ``load`` reads it):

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
    [lls]
    leg_sets = [[1, 3], [1, 2, 3]] # 1-based legs; [1, 3] is the paper's base case, [1, 2, 3] the fusion
    cond_limit = 1e4
    [nr]
    iterations = 3
    initial_iterations = 20        # until the first converged sample (cold start from initial_guess)
    initial_guess = [230.0, 150.0, 45.0]   # x_mm, y_mm, gamma_deg (eq. 24)
    tol_mm = 1e-6
    reuse_limit_mm = 1.0           # a pose warm-starts the next sample only if its length error is below
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from hil.errors import HilError
from hil.rig import TableReader
from hil.textfile import TOML_MAX_BYTES, TextFileError, parse_toml, read_text

BODIES = ("leg1", "leg2", "leg3", "platform")
FILTERS = ("accel", "complementary", "kalman")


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
}


def _show(value) -> str:
    text = repr(list(value) if isinstance(value, tuple) else value)
    return text if len(text) <= 80 else text[:79] + "…"


def _check_range(fail, key: str, values, count: int | None = None, *, what: str = "", limits: str = "") -> None:
    lo, hi, lo_open, hi_open, unit, why = LIMITS[limits or key]
    values = tuple(values)
    bounds = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{' ' + unit if unit else ''}"
    if count is not None and len(values) != count:
        order = " (leg1, leg2, leg3, platform)" if count == 4 else ""
        fail(key, f"need {count} values in {bounds}{order}, got {_show(values)}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            fail(key, f"{_show(v)} is not a number")
        if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi):
            target = f"{what} " if what else ""
            fail(key, f"{target}{v:g} is outside {bounds}{': ' + why if why else ''}")


@dataclass(frozen=True)
class EstimatorConfig:
    filter: str = "kalman"
    accel_min_g: float = 0.2
    max_dt_s: float = 0.5
    dead_imu_hold_s: float = 0.3  # frozen registers for this long: the IMU is dead (0 disables)
    tau: tuple[float, ...] = (0.93, 0.93, 0.93, 0.93)
    kalman_q: tuple[tuple[float, float], ...] = ((0.001, 0.005),) * 4
    kalman_r: tuple[float, ...] = (3.75, 0.5, 3.75, 1.5)
    kalman_p0: tuple[float, float] = (0.0, 0.0)
    lls_leg_sets: tuple[tuple[int, ...], ...] = ((1, 3), (1, 2, 3))
    lls_cond_limit: float = 1e4
    nr_iterations: int = 3
    nr_initial_iterations: int = 20  # until the first converged sample, started from eq. (24)
    nr_initial_guess: tuple[float, float, float] = (230.0, 150.0, 45.0)
    nr_tol_mm: float = 1e-6
    nr_reuse_limit_mm: float = 1.0  # a result with a larger length error is not the next guess

    def __post_init__(self):
        self.validate("<EstimatorConfig>")

    def with_(self, **changes) -> "EstimatorConfig":
        return replace(self, **changes)

    def validate(self, source: str):
        def fail(key, problem):
            raise EstimatorConfigError(source, key, problem)

        if self.filter not in FILTERS:
            fail("orientation.filter", f"{self.filter!r} is not one of {', '.join(FILTERS)}")
        _check_range(fail, "orientation.accel_min_g", [self.accel_min_g])
        _check_range(fail, "orientation.max_dt_s", [self.max_dt_s])
        _check_range(fail, "complementary.tau", self.tau, 4)
        if len(self.kalman_q) != 4 or any(not isinstance(q, (tuple, list)) or len(q) != 2 for q in self.kalman_q):
            fail("kalman.q", f"need 4 pairs [q_angle, q_bias] (leg1, leg2, leg3, platform), got {_show(self.kalman_q)}")
        _check_range(fail, "kalman.q", [v for q in self.kalman_q for v in q])
        _check_range(fail, "kalman.r", self.kalman_r, 4)
        _check_range(fail, "kalman.p0", self.kalman_p0, 2)
        if not self.lls_leg_sets:
            fail("lls.leg_sets", "need at least one leg set")
        for legs in self.lls_leg_sets:
            if (len(legs) < 2 or len(set(legs)) != len(legs)
                    or not all(not isinstance(k, bool) and k in (1, 2, 3) for k in legs)):
                fail("lls.leg_sets", f"{list(legs)}: need ≥ 2 distinct legs out of 1, 2, 3")
        _check_range(fail, "lls.cond_limit", [self.lls_cond_limit])
        for key, value in (("nr.iterations", self.nr_iterations), ("nr.initial_iterations", self.nr_initial_iterations)):
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 1000:
                fail(key, f"{_show(value)} not in 1..1000 (0 iterations would report the guess as the pose)")
        _check_range(fail, "nr.tol_mm", [self.nr_tol_mm])
        _check_range(fail, "nr.reuse_limit_mm", [self.nr_reuse_limit_mm])
        if len(self.nr_initial_guess) != 3:
            fail("nr.initial_guess", f"need [x_mm, y_mm, gamma_deg], got {_show(self.nr_initial_guess)}")
        _check_range(fail, "nr.initial_guess", self.nr_initial_guess[:2], what="x_mm, y_mm")
        _check_range(fail, "nr.initial_guess", self.nr_initial_guess[2:], what="gamma_deg", limits="nr.gamma")
        if not 0 <= self.dead_imu_hold_s <= 3600:
            fail("orientation.dead_imu_hold_s", f"{self.dead_imu_hold_s} s not in [0, 3600] s")

    # --- TOML ---------------------------------------------------------------------

    def to_toml(self) -> str:
        def arr(values):
            return "[" + ", ".join(repr(float(v)) if not isinstance(v, (list, tuple)) else arr(v) for v in values) + "]"

        def ints(values):
            return "[" + ", ".join(str(int(v)) for v in values) + "]"

        return "\n".join(
            [
                "# Estimator configuration (hil.estimation.config); per-body lists: leg1, leg2, leg3, platform.",
                "[orientation]",
                f'filter = "{self.filter}"',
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
                "",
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
    def from_toml(cls, text: str, source: str = "<string>") -> "EstimatorConfig":
        try:
            doc = parse_toml(text, source)
        except TextFileError as exc:
            raise EstimatorConfigError(exc.file, exc.key, exc.problem) from None
        d = cls()
        top = TableReader(doc, source, "", EstimatorConfigError)
        o = top.subtable("orientation", required=False)
        c = top.subtable("complementary", required=False)
        k = top.subtable("kalman", required=False)
        lls = top.subtable("lls", required=False)
        nr = top.subtable("nr", required=False)

        def vec(r, name, n, default):
            if not r.has(name):
                r._seen.add(name)
                return default
            return tuple(map(float, r.matrix(name, (n,))))

        kw = dict(
            filter=o.string("filter", default=d.filter, choices=FILTERS),
            accel_min_g=o.number("accel_min_g", default=d.accel_min_g),
            max_dt_s=o.number("max_dt_s", default=d.max_dt_s),
            dead_imu_hold_s=o.number("dead_imu_hold_s", lo=0.0, hi=3600.0, default=d.dead_imu_hold_s),
            tau=vec(c, "tau", 4, d.tau),
            kalman_q=tuple(map(tuple, k.matrix("q", (4, 2)).tolist())) if k.has("q") else d.kalman_q,
            kalman_r=vec(k, "r", 4, d.kalman_r),
            kalman_p0=vec(k, "p0", 2, d.kalman_p0),
            lls_cond_limit=lls.number("cond_limit", default=d.lls_cond_limit),
            nr_iterations=nr.integer("iterations", lo=1, hi=1000, default=d.nr_iterations),
            nr_initial_iterations=nr.integer("initial_iterations", lo=1, hi=1000, default=d.nr_initial_iterations),
            nr_initial_guess=vec(nr, "initial_guess", 3, d.nr_initial_guess),
            nr_tol_mm=nr.number("tol_mm", default=d.nr_tol_mm),
            nr_reuse_limit_mm=nr.number("reuse_limit_mm", default=d.nr_reuse_limit_mm),
        )
        k._seen.add("q")
        if lls.has("leg_sets"):
            sets = lls._get("leg_sets", None, True)
            if not isinstance(sets, list) or not all(isinstance(s, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in s) for s in sets):
                lls.fail("leg_sets", "expected a list of lists of leg numbers, e.g. [[1, 3], [1, 2, 3]]")
            kw["lls_leg_sets"] = tuple(tuple(s) for s in sets)
        for r in (o, c, k, lls, nr, top):
            r.finish()
        cfg = cls.__new__(cls)
        for name, value in {**d.__dict__, **kw}.items():
            object.__setattr__(cfg, name, value)
        cfg.validate(source)
        return cfg

    @classmethod
    def load(cls, path) -> "EstimatorConfig":
        path = Path(path)
        try:
            text = read_text(path, max_bytes=TOML_MAX_BYTES)
        except TextFileError as exc:
            raise EstimatorConfigError(exc.file, exc.key, exc.problem) from None
        return cls.from_toml(text, str(path))

    def save(self, path) -> None:
        Path(path).write_text(self.to_toml(), encoding="utf-8")
