"""The two kinds of sample on the wire, SAMPLE and SAMPLE_POTS, seen as one.

A device sends SAMPLE_POTS instead of SAMPLE when its work mode and sensor mask read no
IMU (PROTOCOL.md section 7). Receivers treat it as a SAMPLE whose IMU registers are all
zero and invalid (state bits 0-3 clear): `as_sample` widens one message, `sample_columns`
merges the bulk decoder's two tables into SAMPLE-shaped columns in wire order.
"""

from __future__ import annotations

import numpy as np

from firmware_proto import messages as m

SAMPLE_TYPES = (m.Sample, m.SamplePots)
SAMPLE_NAMES = tuple(cls.NAME for cls in SAMPLE_TYPES)
IMU_REGISTERS = len(m.Sample().imu)
IMU_VALID_BITS = int(m.SampleState.IMU_VALID)
NO_IMU = (0,) * IMU_REGISTERS  # the IMU registers a SAMPLE_POTS stands for


def is_sample(msg) -> bool:
    return isinstance(msg, SAMPLE_TYPES)


def as_sample(msg: m.Sample | m.SamplePots) -> m.Sample:
    """`msg` as a SAMPLE; a SAMPLE_POTS gets zero IMU registers and its IMU valid bits cleared."""
    if isinstance(msg, m.Sample):
        return msg
    return m.Sample(t_us=msg.t_us, imu=NO_IMU, pot=msg.pot, drive=msg.drive, state=msg.state & ~IMU_VALID_BITS & 0xFF)


def sample_columns(tables: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray] | None:
    """SAMPLE and SAMPLE_POTS rows of a `CaptureArrays.tables` as one table in wire order:
    `index`, `seq`, `flags`, `t_us`, `imu` (n, 24; zero for SAMPLE_POTS rows), `pot`, `drive`,
    `state`, and `has_imu` (True for SAMPLE rows). None if the capture holds neither."""
    parts = [(name, tables[name]) for name in SAMPLE_NAMES if name in tables and len(tables[name]["index"])]
    if not parts:
        return None
    columns: dict[str, list[np.ndarray]] = {k: [] for k in ("index", "seq", "flags", "t_us", "imu", "pot", "drive",
                                                              "state", "has_imu")}
    for name, table in parts:
        n = len(table["index"])
        for key in ("index", "seq", "flags", "t_us"):
            columns[key].append(np.asarray(table[key], dtype=np.int64))
        columns["pot"].append(np.asarray(table["pot"], dtype=np.int64).reshape(n, 3))
        columns["drive"].append(np.asarray(table["drive"], dtype=np.int64).reshape(n, 3))
        state = np.asarray(table["state"], dtype=np.int64)
        if name == m.Sample.NAME:
            columns["imu"].append(np.asarray(table["imu"], dtype=np.int64).reshape(n, IMU_REGISTERS))
            columns["has_imu"].append(np.ones(n, dtype=bool))
        else:
            columns["imu"].append(np.zeros((n, IMU_REGISTERS), dtype=np.int64))
            columns["has_imu"].append(np.zeros(n, dtype=bool))
            state = state & ~IMU_VALID_BITS
        columns["state"].append(state)
    merged = {k: np.concatenate(v) for k, v in columns.items()}
    if len(parts) > 1:
        order = np.argsort(merged["index"], kind="stable")
        merged = {k: v[order] for k, v in merged.items()}
    return merged
