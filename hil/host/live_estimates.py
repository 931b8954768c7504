"""The live session's estimates: the streaming estimator (`hil.core.estimation.pipeline`) on each
decoded sample, one /estimate/live value per LLS leg set and one for NR. Replay re-runs the same
estimators in batch form and compares them with these (`hil.host.live_check`)."""

from __future__ import annotations

from typing import Any

from firmware_proto import messages as m
from firmware_proto.samples import as_sample
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import StreamingEstimator
from hil.host.recording import finite_or_none


class LiveEstimates:
    """Streaming estimator → /estimate/live values (method, x_mm, y_mm, gamma_deg; None for NaN;
    status: the method's STATUS_* bits, so a recording says which live NR samples did not converge;
    NR's residual_mm: its length residual, mm)."""

    def __init__(self, rig, config: EstimatorConfig):
        self.estimator = StreamingEstimator(rig, config)
        self._n = len(rig.imus)

    def update(self, t_us: int, sample: m.Sample | m.SamplePots) -> list[dict[str, Any]]:
        sample = as_sample(sample, self._n)
        raw = sample.imu
        imu = [raw[6 * i: 6 * i + 6] for i in range(self._n)]
        est = self.estimator.update(t_us, imu, sample.pot)
        out = [{"t_us": t_us, "method": name, "x_mm": finite_or_none(v[0]), "y_mm": finite_or_none(v[1]),
                "gamma_deg": finite_or_none(v[2]), "status": int(v[5])} for name, v in est.lls.items()]
        if est.nr is not None:
            # NR's own bits (Estimates.nr_status in replay) and length residual (nr_residual_mm);
            # an unconverged pose is NaN, i.e. null
            out.append({"t_us": t_us, "method": "nr", "x_mm": finite_or_none(est.nr[0]),
                        "y_mm": finite_or_none(est.nr[1]), "gamma_deg": finite_or_none(est.nr[2]),
                        "status": int(est.nr[5]), "residual_mm": finite_or_none(est.nr[6])})
        return out
