"""The reference paper's Table 2: for each on-board work mode (CONFIGURE.work_mode, the
`WorkMode` enum declared in firmware_proto/messages.toml), the row's label, the work it
includes and the sampling rate the paper measured on its Arduino Mega. The one copy of that
table: the emulator's timing model, the firmware benchmark and the report read it here."""

from __future__ import annotations

from typing import NamedTuple

from firmware_proto.messages import WorkMode as W


class Table2Row(NamedTuple):
    label: str  # the paper's row name: "1" … "7", "5a" …
    work: str  # what the row does on board
    paper_rate_hz: float


TABLE2: dict[int, Table2Row] = {
    W.LENGTHS: Table2Row("1", "length measurement (3 lengths)", 399.71),
    W.IMUS: Table2Row("2", "orientation measurement (4 IMUs)", 71.27),
    W.LENGTHS_CONTROL: Table2Row("3", "#1 + length control", 293.88),
    W.LENGTHS_IMUS_CONTROL: Table2Row("4", "#1 + #2 + length control", 57.85),
    W.RAW_ANGLES: Table2Row("5a", "#4 + raw angles", 70.95),
    W.COMPLEMENTARY: Table2Row("5b", "#4 + orientation filtering (complementary filter)", 60.41),
    W.KALMAN: Table2Row("5c", "#4 + orientation filtering (Kalman filter)", 53.02),
    W.LLS_RAW: Table2Row("6a", "#5a + linear least-squares formulation", 46.20),
    W.LLS_COMPLEMENTARY: Table2Row("6b", "#5b + linear least-squares formulation", 44.82),
    W.LLS_KALMAN: Table2Row("6c", "#5c + linear least-squares formulation", 40.82),
    W.NR: Table2Row("7", "#3 + Newton Raphson algorithm", 3.82),
}
PAPER_RATE_HZ: dict[int, float] = {mode: row.paper_rate_hz for mode, row in TABLE2.items()}
WORK_MODES = tuple(TABLE2)
# lengths + IMUs + length control: what a streaming session needs, and what the paper's
# experiment streamed at (row 4's 57.85 Hz)
DEFAULT_WORK_MODE = int(W.LENGTHS_IMUS_CONTROL)
