"""SAMPLE and SAMPLE_POTS seen as one kind of sample (firmware_proto.samples)."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_proto import StreamDecoder, decode_capture_arrays, encode_frame
from firmware_proto import messages as m
from firmware_proto.samples import as_sample, is_sample, sample_columns


def test_sample_pots_widens_to_a_sample_without_valid_imus():
    pots = m.SamplePots(t_us=0xFFFFFFF0, pot=(1, 512, 1023), drive=(-127, 0, 127), state=0x33F)
    wide = as_sample(pots, 4)
    assert isinstance(wide, m.Sample)
    assert (wide.t_us, wide.pot, wide.drive) == (pots.t_us, pots.pot, pots.drive)
    assert wide.imu == (0,) * 24 and wide.state == 0x300  # IMU valid bits cleared, the rest kept
    assert as_sample(pots, 7).imu == (0,) * 42
    full = m.Sample(t_us=5, imu=tuple(range(24)), state=0x0F)
    assert as_sample(full, 4) is full
    assert is_sample(pots) and is_sample(full) and not is_sample(m.Ping())


@pytest.mark.parametrize("n_imu, n_act", [(4, 3), (7, 6)])
def test_sample_columns_merge_both_kinds_in_wire_order(n_imu, n_act):
    rng = np.random.default_rng(3)
    msgs = []
    for i in range(200):
        pot = tuple(int(v) for v in rng.integers(0, 1024, n_act))
        drive = tuple(int(v) for v in rng.integers(-127, 128, n_act))
        if rng.random() < 0.5:
            msgs.append(m.SamplePots(t_us=1000 * i, pot=pot, drive=drive, state=int(rng.integers(0, 1024)) & 0x300))
        else:
            msgs.append(m.Sample(t_us=1000 * i, imu=tuple(int(v) for v in rng.integers(-32768, 32768, 6 * n_imu)),
                                 pot=pot, drive=drive, state=int(rng.integers(0, 1024))))
        if i % 7 == 0:
            msgs.append(m.Log(level=1, text=b"x"))
    wire = b"".join(encode_frame(msg, seq) for seq, msg in enumerate(msgs))
    cols = sample_columns(decode_capture_arrays(wire).tables)
    expected = [(f.seq, as_sample(f.msg, n_imu)) for f in StreamDecoder().feed(wire) if is_sample(f.msg)]
    assert len(expected) == 200
    assert cols["imu"].shape == (200, 6 * n_imu) and cols["pot"].shape == cols["drive"].shape == (200, n_act)
    assert cols["seq"].tolist() == [s for s, _ in expected]
    assert cols["t_us"].tolist() == [e.t_us for _, e in expected]
    assert cols["imu"].tolist() == [list(e.imu) for _, e in expected]
    assert cols["pot"].tolist() == [list(e.pot) for _, e in expected]
    assert cols["drive"].tolist() == [list(e.drive) for _, e in expected]
    assert cols["state"].tolist() == [e.state for _, e in expected]
    assert cols["has_imu"].tolist() == [isinstance(msg, m.Sample) for msg in msgs if is_sample(msg)]
    assert cols["n_imu"].tolist() == [n_imu if isinstance(msg, m.Sample) else 0 for msg in msgs if is_sample(msg)]
    assert set(cols["n_act"].tolist()) == {n_act}
    pots_only = b"".join(encode_frame(msg, 0) for msg in msgs if isinstance(msg, m.SamplePots))
    assert sample_columns(decode_capture_arrays(pots_only).tables, n_imu)["imu"].shape[1] == 6 * n_imu
    assert sample_columns(decode_capture_arrays(encode_frame(m.Ping(), 0)).tables) is None
