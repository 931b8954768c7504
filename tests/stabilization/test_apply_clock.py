"""The stabiliser's apply clock: the device instant a setpoint sent now acts at."""

from __future__ import annotations

import numpy as np
import pytest

from hil.host.stabilizer import ApplyClock

PERIOD = 0.005


def test_stamped_clock_finds_the_sample_instant_the_device_has_reached():
    rng = np.random.default_rng(0)
    clock = ApplyClock(PERIOD, stamped=True)
    offset = 1234.5  # host clock minus device clock, s
    # samples arrive in batches: each one between 0.2 ms and one batch (5 ms) after its stamp
    t = np.arange(0, 2.0, PERIOD)
    for ti in t:
        clock.arrived(ti, ti + offset + 0.0002 + rng.uniform(0, 0.005))
    clock.arrived(t[-1] + PERIOD, t[-1] + PERIOD + offset + 0.0002)  # one arrival on the fixed latency
    for behind in (0.0, 0.0012, 0.0049, 0.0051, 0.0107):
        t_dev = 1.0
        got = clock.apply_time(t_dev, t_dev + offset + 0.0002 + behind)
        assert got == pytest.approx(t_dev + PERIOD * np.floor(behind / PERIOD + 1e-6))


def test_fixed_clock_adds_its_lead_and_a_stamped_one_does_before_any_arrival():
    assert ApplyClock(PERIOD, stamped=False, fixed_lead_s=0.002).apply_time(3.0, 99.0) == pytest.approx(3.002)
    assert ApplyClock(PERIOD, stamped=True).apply_time(3.0, 99.0) == 3.0
