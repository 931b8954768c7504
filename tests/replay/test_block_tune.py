"""`hil tune` of a long recording reads it in blocks, keeping only the fit's inputs, and fits
what one pass fits: the emulated session replayed in blocks of a few dozen samples, with an
overlap far shorter than the session (so the cut matters), against the one-pass replay."""

import numpy as np
import pytest

from hil.host.replay import replay_session
from hil.host.replay_stream import StreamSettings
from hil.host.tuning import tune_config
from hil.host.tuning_series import SeriesCollector, tune_series

OVERLAP = 60  # samples (1 s): longer than the dead-IMU hold (0.3 s) and a time step, far shorter than the session


def _series(session, stream: bool):
    collector = SeriesCollector()
    settings = StreamSettings(block_bytes=4096, warmup=OVERLAP, collect=collector)
    result = replay_session(session, stream=stream, stream_settings=settings)
    return result, collector, tune_series(result, collector)


@pytest.fixture(scope="module")
def both(emulated_session):
    return _series(emulated_session, stream=False), _series(emulated_session, stream=True)


def test_blockwise_fit_inputs_are_the_one_pass_arrays(both):
    (one, _, whole), (streamed, collector, blocks) = both
    assert one.estimates is not None and streamed.estimates is None  # really one pass, really streamed
    assert collector.blocks > 10 and whole.t_s.size > 5 * OVERLAP
    for name in ("t_s", "angle_acc_deg", "rate_dps", "dt_s", "truth_angles_deg"):
        a, b = getattr(whole, name), getattr(blocks, name)
        assert a.shape == b.shape, name
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12, equal_nan=True, err_msg=name)
    assert (blocks.samples, blocks.lost, blocks.angle_names) == (whole.samples, whole.lost, whole.angle_names)


def test_blockwise_fit_equals_the_one_pass_fit(both):
    (one, _, whole), (_streamed, _, blocks) = both
    fits = [tune_config(one.config, s.angle_acc_deg, s.rate_dps, s.dt_s, s.truth_angles_deg, s.angle_names)
            for s in (whole, blocks)]
    for a, b in zip(fits[0].complementary + fits[0].kalman, fits[1].complementary + fits[1].kalman):
        for field in a.__dataclass_fields__:
            np.testing.assert_allclose(getattr(b, field), getattr(a, field), rtol=1e-9, atol=0, err_msg=field)
