"""The emulated firmware's work modes 5-7 (Table 2's on-board estimators): the host's streaming
estimator chain run on the rig's nominal geometry inside the emulator, its results sent in single
precision as ONBOARD frames, as the real firmware's `onboard.h` modules send theirs."""

from __future__ import annotations

import math
import time

from firmware_proto import messages as m
from firmware_proto.samples import as_sample
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import StreamingEstimator, leg_set_name

_W = m.WorkMode
# the attitude filter of each on-board row
ONBOARD_FILTER = {_W.RAW_ANGLES: "accel", _W.COMPLEMENTARY: "complementary", _W.KALMAN: "kalman",
                  _W.LLS_RAW: "accel", _W.LLS_COMPLEMENTARY: "complementary", _W.LLS_KALMAN: "kalman"}


class OnboardWork:
    """Work modes 5-7: the on-board estimators (hil.core.estimation's streaming chain, on the rig's
    nominal geometry, results sent in single precision as ONBOARD). `compute_us` is the time the
    estimators took on the emulator's processor (the loop cost itself is modelled by
    `timing.work_cost_us`, from Table 2)."""

    def __init__(self, rig, mode: int):
        self.mode = mode
        self.active = mode in ONBOARD_FILTER or mode == _W.NR
        if not self.active:
            return

        config = EstimatorConfig(filter=ONBOARD_FILTER.get(mode, "accel"), lls_leg_sets=((1, 3),))
        self._estimator = StreamingEstimator(rig, config)
        self._n = len(rig.imus)
        self._n_angles = sum(len(b.angles) for b in rig.mechanism.bodies)
        self._with_pose = mode in (_W.LLS_RAW, _W.LLS_COMPLEMENTARY, _W.LLS_KALMAN, _W.NR)

    def update(self, sample: m.Sample | m.SamplePots) -> m.Onboard:
        start = time.perf_counter()
        sample = as_sample(sample, self._n)
        imu = [sample.imu[6 * i: 6 * i + 6] for i in range(self._n)]
        est = self._estimator.update(sample.t_us, imu, sample.pot if self.mode == _W.NR else None)
        compute_us = max(1, min(0xFFFF, int((time.perf_counter() - start) * 1e6)))
        nan = math.nan
        if self.mode == _W.NR:
            angles = (nan,) * self._n_angles
            pose = est.nr[:3] if est.nr is not None and est.nr[3] else (nan, nan, nan)
        else:
            angles = tuple(est.angle_deg)
            lls = est.lls.get(leg_set_name((1, 3)))
            pose = lls[:3] if self._with_pose and lls is not None and lls[5] == 0 else (nan, nan, nan)
        return m.Onboard(t_us=sample.t_us, work_mode=self.mode, angle_deg=angles, pose=tuple(pose),
                         compute_us=compute_us)
