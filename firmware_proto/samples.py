"""The two kinds of sample on the wire, SAMPLE and SAMPLE_POTS, seen as one.

A device sends SAMPLE_POTS instead of SAMPLE when its work mode and sensor mask read no
IMU (PROTOCOL.md section 7). Receivers treat it as a SAMPLE whose IMU registers are all
zero and invalid (IMU valid bits clear): `as_sample` widens one message to the rig's IMU
count, `sample_columns` merges the bulk decoder's two tables into SAMPLE-shaped columns in
wire order. Since protocol 2.0 the arrays are sized by the rig (n_imu, n_act): nothing
here assumes the planar rig's 4 IMUs and 3 actuators.
"""

from __future__ import annotations

import numpy as np

from firmware_proto import messages as m

SAMPLE_TYPES = (m.Sample, m.SamplePots)
SAMPLE_NAMES = tuple(cls.NAME for cls in SAMPLE_TYPES)
REGISTERS_PER_IMU = 6  # accel x, y, z then gyro x, y, z (SAMPLE.imu is i16[6*n_imu])
IMU_VALID_BITS = int(m.SampleState.IMU_VALID)


def is_sample(msg) -> bool:
    return isinstance(msg, SAMPLE_TYPES)


def imu_valid_mask(n_imu: int) -> int:
    """The state bits of IMUs 1..n_imu (all of a rig's IMUs valid)."""
    return (1 << n_imu) - 1


def as_sample(msg: m.Sample | m.SamplePots, n_imu: int) -> m.Sample:
    """`msg` as a SAMPLE of a rig with `n_imu` IMUs; a SAMPLE_POTS gets 6·n_imu zero IMU
    registers and its IMU valid bits cleared."""
    if isinstance(msg, m.Sample):
        return msg
    return m.Sample(t_us=msg.t_us, imu=(0,) * (REGISTERS_PER_IMU * n_imu), pot=msg.pot, drive=msg.drive,
                    state=msg.state & ~IMU_VALID_BITS & 0xFFFF)


def sample_columns(tables: dict[str, dict[str, np.ndarray]], n_imu: int | None = None) -> dict[str, np.ndarray] | None:
    """SAMPLE and SAMPLE_POTS rows of a `CaptureArrays.tables` as one table in wire order:
    `index`, `seq`, `flags`, `t_us`, `imu` (n, 6·n_imu; zero for SAMPLE_POTS rows), `pot`
    and `drive` (n, n_act), `state`, `has_imu` (True for SAMPLE rows) and the per-row
    counts `n_imu` (of the sample as sent, 0 for SAMPLE_POTS) and `n_act`. The widths are
    `n_imu` when given (the rig's; a SAMPLE_POTS-only capture has no other source) and
    otherwise the largest counts in the capture; a row with fewer is zero-padded (the
    caller compares the per-row counts with its rig's). None if the capture holds neither."""
    parts = [(name, tables[name]) for name in SAMPLE_NAMES if name in tables and len(tables[name]["index"])]
    if not parts:
        return None
    if n_imu is None:
        n_imu = max((int(t["n_imu"].max()) for name, t in parts if name == m.Sample.NAME), default=0)
    n_act = max(int(t["n_act"].max()) for _, t in parts)
    width = REGISTERS_PER_IMU * n_imu
    columns: dict[str, list[np.ndarray]] = {k: [] for k in ("index", "seq", "flags", "t_us", "imu", "pot", "drive",
                                                              "state", "has_imu", "n_imu", "n_act")}
    for name, table in parts:
        n = len(table["index"])
        for key in ("index", "seq", "flags", "t_us"):
            columns[key].append(np.asarray(table[key], dtype=np.int64))
        columns["pot"].append(np.asarray(table["pot"][:, :n_act], dtype=np.int64))
        columns["drive"].append(np.asarray(table["drive"][:, :n_act], dtype=np.int64))
        columns["n_act"].append(np.asarray(table["n_act"], dtype=np.int64))
        state = np.asarray(table["state"], dtype=np.int64)
        if name == m.Sample.NAME:
            imu = np.zeros((n, width), dtype=np.int64)
            have = min(width, table["imu"].shape[1])
            imu[:, :have] = table["imu"][:, :have]
            columns["imu"].append(imu)
            columns["has_imu"].append(np.ones(n, dtype=bool))
            columns["n_imu"].append(np.asarray(table["n_imu"], dtype=np.int64))
        else:
            columns["imu"].append(np.zeros((n, width), dtype=np.int64))
            columns["has_imu"].append(np.zeros(n, dtype=bool))
            columns["n_imu"].append(np.zeros(n, dtype=np.int64))
            state = state & ~IMU_VALID_BITS
        columns["state"].append(state)
    merged = {k: np.concatenate(v) for k, v in columns.items()}
    if len(parts) > 1:
        order = np.argsort(merged["index"], kind="stable")
        merged = {k: v[order] for k, v in merged.items()}
    return merged
