"""What `hil bench firmware` runs for a rig: the rows of a Table-2-style table (a CONFIGURE
work mode, its label and the work it includes, the paper's figure where the row is the paper's)
and the targets the issues set for the rig's rows.

The planar 3-RPR's rows are the reference paper's Table 2 (hil.core.table2, with its measured
rates). Any other rig gets the same work modes described with its own counts and actuator
values, without a paper figure; its firmware answers CONFIGURE for the rows it implements
(rows 5-7 need the kind's on-board estimators, onboard.h), and the benchmark reports the
others as refused. A new profile (another set of rows or targets for the same rig) is another
function returning `BenchRow`s here."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from firmware_proto import messages as m
from hil.core.estimation.config import EstimatorConfig
from hil.core.kinematics import DEFAULT_KIND
from hil.core.table2 import TABLE2

_W = m.WorkMode


@dataclass(frozen=True)
class BenchRow:
    mode: int  # CONFIGURE.work_mode
    label: str  # "1" … "7", "5a" …: the paper's row names
    work: str  # what the row does on board
    paper_rate_hz: float | None  # the paper's measured rate (its Table 2), where the row is the paper's
    reads_imus: bool
    reads_pots: bool


@dataclass(frozen=True)
class Target:
    label: str  # the row it applies to
    min_hz: float  # bus-corrected rate at least
    what: str


_READS_IMUS = {_W.IMUS, _W.LENGTHS_IMUS_CONTROL, _W.RAW_ANGLES, _W.COMPLEMENTARY, _W.KALMAN, _W.LLS_RAW,
               _W.LLS_COMPLEMENTARY, _W.LLS_KALMAN}


def _row(mode, work, paper_rate_hz=None) -> BenchRow:
    mode = int(mode)
    return BenchRow(mode, TABLE2[mode].label, work, paper_rate_hz, mode in _READS_IMUS, mode != _W.IMUS)


def is_paper_rig(rig) -> bool:
    """The paper's bench (the default kind): its rows carry the paper's Table 2 figures."""
    return rig.mechanism.kind == DEFAULT_KIND


def rows_for_rig(rig) -> list[BenchRow]:
    """Every work mode, in Table 2's order, described for `rig`."""
    if is_paper_rig(rig):
        return [_row(mode, row.work, row.paper_rate_hz) for mode, row in TABLE2.items()]
    n_imu, n_act = len(rig.imus), len(rig.actuators)
    rotary = all(a.kind == "rotary" for a in rig.mechanism.actuators)
    values = "crank angles" if rotary else "lengths"
    n_angles = sum(len(b.angles) for b in rig.mechanism.bodies)
    iterations = EstimatorConfig.for_rig(rig).nr_iterations
    return [
        _row(_W.LENGTHS, f"{values} only ({n_act} pots)"),
        _row(_W.IMUS, f"orientation measurement ({n_imu} IMUs)"),
        _row(_W.LENGTHS_CONTROL, f"#1 + {values[:-1]} control"),
        _row(_W.LENGTHS_IMUS_CONTROL, f"#1 + #2 + {values[:-1]} control"),
        _row(_W.RAW_ANGLES, f"#4 + raw angles ({n_angles})"),
        _row(_W.COMPLEMENTARY, "#4 + complementary filter"),
        _row(_W.KALMAN, "#4 + Kalman filter"),
        _row(_W.LLS_RAW, "#5a + orientation-based pose"),
        _row(_W.LLS_COMPLEMENTARY, "#5b + orientation-based pose"),
        _row(_W.LLS_KALMAN, "#5c + orientation-based pose"),
        _row(_W.NR, f"#3 + Newton-Raphson, {iterations} fixed iterations"),
    ]


# The issues' targets, by rig file: bus-corrected rates (issue 2: the paper's bench; issue 11:
# the 6-UPS; issue 12 sets none for the 3-RPS/3-RRS rows, only that they are measured).
TARGETS: dict[str, list[Target]] = {
    "planar_3rpr_paper": [Target("4", 400.0, "4 IMUs + 3 pots + a SAMPLE frame (row 4)")],
    "stewart_6ups_bench": [Target("4", 250.0, "7 IMUs + 6 pots + a SAMPLE frame (row 4)")]
    + [Target(label, 60.0, f"orientation-based pose on board (row {label})") for label in ("6a", "6b", "6c")],
}


def _stem(rig) -> str:
    return Path(rig.source_path).stem if getattr(rig, "source_path", None) else ""


def targets_for_rig(rig) -> list[Target]:
    return TARGETS.get(_stem(rig), [])


# How far the rows with control drive the legs (every other one out, the others in), by rig file
# where the benchmark's default does not suit it. The tripod gimbal's 10 mm platform on 206 mm legs
# assembles only within a few millimetres of its home lengths (20 mm away its loops do not close),
# and its stabilising motion is hundredths of a millimetre: its controller holds the legs where
# they are (within the 50 um deadband), and row 7's solve follows the pots' noise.
# The paper's planar bench assembles only near its home lengths in the alternating pattern:
# 20 mm out-in-out asks for (237.6, 175.5, 227.1) mm, which no pose assembles (forward_all finds
# none up to 8 mm; at 5 mm it finds two). Driven there, the plant jammed at the closest it could
# reach, near a singularity (Jacobian condition 4,900), and row 7 timed NR chasing the
# potentiometers' noise there, 2-3 Newton steps a sample: a property of where the benchmark
# parked the bench, not of the firmware (BENCHMARKS.md, "Both profiles beside the paper").
SETPOINT_OFFSETS_MM: dict[str, float] = {"tripod_gimbal": 0.0, "tripod_gimbal_eq15": 0.0,
                                         "planar_3rpr_paper": 5.0, "planar_3rpr_paper_dynamics": 5.0}


def setpoint_offset_mm(rig, default_mm: float) -> float:
    return SETPOINT_OFFSETS_MM.get(_stem(rig), default_mm)


def select_rows(rig, modes: str | None, error: type[Exception]) -> list[BenchRow]:
    """The rows of `--modes` (comma-separated labels, any case; all rows when empty), in the
    table's order; `error` naming the unknown labels and the rig's rows."""
    rows = rows_for_rig(rig)
    if not modes:
        return rows
    wanted = [s.strip().lower() for s in modes.split(",")]
    unknown = sorted(set(wanted) - {r.label for r in rows})
    if unknown:
        raise error(f"--modes: unknown row(s) {', '.join(unknown)} (rows: {', '.join(r.label for r in rows)})")
    return [r for r in rows if r.label in wanted]
