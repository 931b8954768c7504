"""The loop-closure part of rig_config.h (gen_rig_config.py): the constants of estimators_loops.c,
the on-board form of the loop file's direct kinematics (hil.core.loops: the tripod paper's
iteration, eqs. 3-12, warm-started sample to sample), Table 2 row 7 for such a rig.

Everything comes from the rig's compiled loop model (`hil.core.loops.model.LoopModel`, reached
through the mechanism object): the circuits as factor chains (each factor a constant 3x4 link or
pair matrix, or the elementary motion of one pair variable with its sign), the base-to-platform
path, which variables are actuated (in actuator order) and unknown, the closed home assembly the
solve starts from, the length scale that weighs translations against rotations; the iteration
counts from the rig's estimator configuration. Rows 5-6 (the IMU angles) are not built for these
rigs: RIG_ONBOARD_ORIENTATION 0 makes CONFIGURE refuse them."""

from __future__ import annotations

import numpy as np

from hil.core.estimation.config import EstimatorConfig
from hil.core.loops.closure import SLOTS
from hil.core.loops.model import LoopModel

# estimators_loops.c's fixed buffers (its limits): a rig beyond them gets no on-board solve
MAX_VARS = 24
MAX_UNKNOWNS = 16
MAX_CONSTRAINTS = 4
MAX_CHAIN = 32  # factors of one chain
# float32 resolves the tripod's 206 mm legs to ~1.5e-5 mm, and a circuit's product of 19 factors
# closes to ~5e-5 mm at best (measured on the virtual board): the on-board iteration stops once every
# closure entry is below this (mm; rotation entries times the length scale), 6x that floor, as the
# host's 1e-10 mm cannot be met in single precision
FLOAT_TOL_MM = 3e-4
# Cholesky pivots below this fraction of the largest diagonal entry of B^T B flag the closure
# singular: float32 keeps ~7 digits, so B's condition beyond ~3e3 (a pivot ratio of 1e-7) is
# rounding. The tripod's home assembly has a condition of ~42 (a ratio of ~6e-4).
PIVOT_RATIO_FLOOR = 1e-7
CONSTANT = 0x80  # factor code: a constant matrix (low bits: its index)


def model_of(mech) -> LoopModel | None:
    loops = getattr(mech, "loops", None)
    model = getattr(loops, "model", None)
    return model if isinstance(model, LoopModel) else None


def serves(mech) -> bool:
    """Whether estimators_loops.c solves this mechanism: a compiled loop model within the module's
    buffers, prismatic actuators (counts -> mm as the host's pot_to_length_mm) and a spatial pose."""
    model = model_of(mech)
    if model is None or len(mech.pose_coordinates) != 6:
        return False
    chains = [c.factors for c in model.circuits] + [model.platform_path]
    return (len(model.variable_names) <= MAX_VARS and int(model.passive.sum()) <= MAX_UNKNOWNS
            and len(model.circuits) <= MAX_CONSTRAINTS and all(len(c) <= MAX_CHAIN for c in chains)
            and all(a.kind == "prismatic" for a in mech.actuators))


def _chains(model: LoopModel):
    """Per factor of every circuit, then of the platform path: (code, argument, sign) and the
    constant matrices' top three rows."""
    constants: list[list[float]] = []
    codes: list[tuple[int, int, int]] = []
    first = [0]
    slot_of: dict[int, int] = {}
    for chain in [c.factors for c in model.circuits] + [model.platform_path]:
        for f in chain:
            if f.constant is None:
                slot = SLOTS.index(f.slot)
                if slot_of.setdefault(f.variable, slot) != slot:
                    raise SystemExit(f"loop variable {model.variable_names[f.variable]} moves along two slots")
                codes.append((slot, f.variable, int(f.sign)))
            else:
                codes.append((CONSTANT | len(constants), 0, 1))
                constants.append(np.asarray(f.constant, dtype=float)[:3].ravel().tolist())
        first.append(len(codes))
    return codes, first, constants, slot_of


def _common_prefix(a, b) -> int:
    n = 0
    for fa, fb in zip(a, b):
        same = (fa.constant is None and fb.constant is None and (fa.variable, fa.slot, fa.sign) == (fb.variable, fb.slot,
                                                                                                   fb.sign)) or \
               (fa.constant is not None and fb.constant is not None and np.array_equal(fa.constant, fb.constant))
        if not same:
            break
        n += 1
    return n


def lines(rig, f32, array) -> list[str]:
    mech = rig.mechanism
    model = model_of(mech)
    config = EstimatorConfig.for_rig(rig)
    codes, first, constants, slot_of = _chains(model)
    n_vars = len(model.variable_names)
    column, n_unknown = [], 0
    for unknown in model.passive.tolist():
        column.append(n_unknown if unknown else -1)
        n_unknown += bool(unknown)
    rotation = [1 if slot_of.get(i, 0) % 2 else 0 for i in range(n_vars)]
    for k, c in enumerate(model.circuits):
        if not np.array_equal(c.target, np.eye(4)):
            raise SystemExit(f"circuit {k}: a closure's target is E")
    angles = sum(len(b.angles) for b in mech.bodies)
    chains = [list(c.factors) for c in model.circuits]
    shared = min((_common_prefix(chains[0], c) for c in chains[1:]), default=0)
    path_shared = min(_common_prefix(chains[0], list(model.platform_path)), len(chains[0]) - 1)
    # the products with a constant's zero entries are skipped (a float product is a library call)
    nonzero = [sum(1 << e for e, v in enumerate(k) if v != 0.0) for k in constants]
    return [
        "/* the loop-closure direct kinematics on board (Table 2 row 7): estimators_loops.c, behind onboard.h;",
        " * generated by gen_onboard_loops.py from the rig's compiled loop model (hil.core.loops). Rows 5-6",
        " * (the IMU angles) are not built for this kind: CONFIGURE refuses them. */",
        "#define RIG_ONBOARD_ESTIMATORS 1",
        "#define RIG_ONBOARD_KIND_LOOPS 1",
        "#define RIG_ONBOARD_ORIENTATION 0",
        f"#define RIG_ONBOARD_ANGLE_COUNT {angles}u /* the kind's body angles: NaN in row 7 */",
        f"#define RIG_ONBOARD_POSE_COUNT {len(mech.pose_coordinates)}u /* x y z mm, roll pitch yaw deg */",
        f"#define RIG_MAX_DT_S {f32(config.max_dt_s)}",
        "",
        f"/* {n_vars} pair variables ({', '.join(model.variable_names)}), {n_unknown} unknown in the",
        " * direct kinematics; the actuated ones in actuator order */",
        f"#define RIG_LOOPS_VARS {n_vars}u",
        f"#define RIG_LOOPS_UNKNOWNS {n_unknown}u",
        f"#define RIG_LOOPS_COLUMN {array(column, lambda v: str(int(v)))}",
        f"#define RIG_LOOPS_ROTATION {array(rotation, lambda v: f'{int(v)}u')}",
        f"#define RIG_LOOPS_ACTUATED {array(model.actuated.tolist(), lambda v: f'{int(v)}u')}",
        f"#define RIG_LOOPS_HOME_Q {array(mech.home_q.tolist())}",
        f"#define RIG_LOOPS_LENGTH_SCALE {f32(model.length_scale)}",
        "",
        f"/* {len(model.circuits)} circuits (closures to E), then the base-to-platform path: factor ranges, and",
        " * per factor (code, variable, sign): code 0-5 the elementary motion of the variable along",
        f" * {', '.join(SLOTS)}; code 0x80 | i the constant matrix i (top three rows, row-major) */",
        f"#define RIG_LOOPS_CONSTRAINTS {len(model.circuits)}u",
        f"#define RIG_LOOPS_FIRST {array(first, lambda v: f'{int(v)}u')}",
        f"#define RIG_LOOPS_FACTORS {array(codes, lambda v: str(int(v)))}",
        f"#define RIG_LOOPS_SHARED_PREFIX {shared}u /* leading factors every circuit shares with the first */",
        f"#define RIG_LOOPS_PATH_SHARED {path_shared}u /* leading factors of the platform path that are the first circuit's */",
        f"#define RIG_LOOPS_CONSTANT_COUNT {len(constants)}u",
        f"#define RIG_LOOPS_CONSTANT_MATRICES {array(constants)}",
        f"#define RIG_LOOPS_CONSTANT_NONZERO {array(nonzero, lambda v: f'0x{v:03X}u')}",
        "",
        "/* the iteration: steps per sample (warm-started) and on the first sample, stopping tolerance (mm),",
        " * singular floor (pivot over largest diagonal of B^T B) */",
        f"#define RIG_NR_ITERATIONS {int(config.nr_iterations)}u",
        f"#define RIG_NR_INITIAL_ITERATIONS {int(config.nr_initial_iterations)}u",
        f"#define RIG_LOOPS_TOL_MM {f32(max(config.nr_tol_mm, FLOAT_TOL_MM))}",
        f"#define RIG_LOOPS_PIVOT_RATIO {f32(PIVOT_RATIO_FLOOR)}",
        "",
    ]

