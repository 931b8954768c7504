"""The stabiliser's apply clock: the device instant a setpoint sent now acts at."""

from __future__ import annotations

import pytest

from hil.host.stabilizer import ApplyClock

PERIOD = 0.005
OFFSET = 1234.5  # host clock minus device clock, s


def _clock(speed=1.0):
    clock = ApplyClock(PERIOD, stamped=True, speed=speed)
    # the fastest arrival seen: 0.2 ms after the stamp
    clock.arrived(0.5, (0.5 + OFFSET + 0.0002) / speed)
    return clock


@pytest.mark.parametrize("late, answer, periods", [
    (0.0, 0.0003, 0), (0.0012, 0.0030, 0), (0.0030, 0.0025, 1), (0.0, 0.0107, 2),
    # a sample 30 ms late is a device behind its clock: only a period of it counts
    (0.030, 0.0001, 1),
])
def test_stamped_clock_finds_the_sample_instant_the_device_has_reached(late, answer, periods):
    for speed in (1.0, 0.5):
        clock = _clock(speed)
        t_dev = 1.0
        arrival = (t_dev + OFFSET + 0.0002 + late) / speed
        clock.arrived(t_dev, arrival)
        got = clock.apply_time(t_dev, arrival + answer / speed)
        assert got == pytest.approx(t_dev + periods * PERIOD)


def test_fixed_clock_adds_its_lead_and_a_stamped_one_does_before_any_arrival():
    assert ApplyClock(PERIOD, stamped=False, fixed_lead_s=0.002).apply_time(3.0, 99.0) == pytest.approx(3.002)
    assert ApplyClock(PERIOD, stamped=True).apply_time(3.0, 99.0) == 3.0
