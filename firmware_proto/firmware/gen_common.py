"""What every part of rig_config.h's generation shares (gen_rig_config.py and the kinds'
gen_onboard_*.py): C float literals, brace initialisers, the IMU axis mappings as signed
permutations, constants snapped to exact 0 and ±1, and the on-board Newton-Raphson's float
tolerance."""

from __future__ import annotations

import numpy as np

# float32 resolves lengths near 220 mm to ~2e-5 mm, so the on-board Newton-Raphson's stopping
# and warm-start tests use this tolerance instead of the host's 1e-6 mm
FLOAT_NR_TOL_MM = 1e-3


def f32(value: float) -> str:
    text = f"{float(value):.9g}"
    if not any(ch in text for ch in ".en"):
        text += ".0"  # a C float literal needs a point or an exponent
    return text + "f"


def array(values, fmt=f32) -> str:
    return "{ " + ", ".join(array(v, fmt) if isinstance(v, (list, tuple)) else fmt(v) for v in values) + " }"


def signed_axes(R, where: str = "R_body_sensor") -> list[tuple[int, int]]:
    """Per body axis (row of R_body_sensor): (sensor axis index, sign). The rig's axis
    mappings make R a signed permutation, so f_b = R f_s picks and negates components;
    that is exactly what the host's products with 0 and ±1 compute, without the float
    multiplications (about 140 cycles each on the AVR)."""
    out = []
    for row in np.asarray(R, dtype=float).tolist():
        nonzero = [(i, v) for i, v in enumerate(row) if abs(v) > 1e-12]
        if len(nonzero) != 1 or abs(abs(nonzero[0][1]) - 1.0) > 1e-12:
            raise SystemExit(f"{where}: {np.asarray(R).tolist()} is not a signed axis permutation: the firmware "
                             "needs axis mappings")
        out.append((nonzero[0][0], int(round(nonzero[0][1]))))
    return out


def snap(values) -> list[float]:
    """Entries within 1e-12 of 0 or +-1 as exactly that: the firmware skips products with 0 and 1
    (estimators_6ups.c's constant kinds), and a double's 6e-17 for cos(pi/2) is no value a float32
    sum it enters could resolve."""
    out = []
    for v in np.asarray(values, dtype=float).ravel().tolist():
        for exact in (0.0, 1.0, -1.0):
            if abs(v - exact) < 1e-12:
                v = exact
        out.append(v)
    return out


def column_filters(config, col_body) -> list[str]:
    """The orientation filters' constants per angle column, each column taking its body's gains
    (`col_body[j]`: the body of column j) from the estimator configuration."""
    return [
        "/* Orientation filters per angle column (its body's gains), eqs. (4)-(6) and (23) */",
        f"#define RIG_COMPLEMENTARY_TAU {array([config.tau[j] for j in col_body])}",
        f"#define RIG_KALMAN_Q_ANGLE {array([config.kalman_q[j][0] for j in col_body])}",
        f"#define RIG_KALMAN_Q_BIAS {array([config.kalman_q[j][1] for j in col_body])}",
        f"#define RIG_KALMAN_R {array([config.kalman_r[j] for j in col_body])}",
        f"#define RIG_KALMAN_P0_ANGLE {f32(config.kalman_p0[0])}",
        f"#define RIG_KALMAN_P0_BIAS {f32(config.kalman_p0[1])}",
        f"#define RIG_MAX_DT_S {f32(config.max_dt_s)}",
    ]
