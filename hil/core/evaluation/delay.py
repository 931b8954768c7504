"""Time delay of an estimate behind its reference, from the phase of their cross-spectrum.

Filtering delays (the paper's Section 3.2: one sample for the complementary filter, 2.5
samples for the Kalman filter). A delay d multiplies the estimate's spectrum by e^(−iωd), so
the cross-spectrum phase is φ(ω) = −ωd; the delay is the weighted least-squares slope of φ
over ω (Hannan & Thomson 1973, "Estimating group delay", Technometrics 15(4)): each
frequency is weighted by the inverse variance of its phase estimate, ω²·γ²/(1 − γ²) for
coherence γ² averaged over K overlapping segments, and only frequencies whose coherence is
significant at 5 % over all bins enter. The same weights give the delay's standard error.

Why not the peak of the time-domain cross-correlation (what this module did before): the
peak of slow signals is broad, so slow errors of the estimate (gyro drift, low-passed
accelerometer noise) that happen to correlate with the motion move it by several samples,
in either direction, from one session to the next. The phase fit lets only frequencies where
estimate and reference agree speak, and says how sure it is: an accelerometer-only leg angle
on the paper's 14 s trajectory moves so little that no estimator can time it to better than
a sample or so, and `se_samples` shows that instead of a confident wrong number.

The estimate is then shifted by the whole-sample part of that first fit and fitted again, so
the residual phase stays well inside ±π/2 over the band that counts; a pure shift of a
band-limited signal by d samples is recovered to a few hundredths of a sample.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

# Segment length of the cross-spectrum (samples): 128 at 57.85 Hz gives 0.45 Hz bins and
# eleven half-overlapping segments in the paper's 14 s. Coherence from fewer segments is too
# noisy to weight by (longer segments, finer bins, made the delays of the paper's sessions
# scatter several times more); shorter records use shorter segments, at least five of them.
_SEGMENT = 128
_MIN_SEGMENTS = 5
_MIN_SEGMENT = 16
_SIGNIFICANCE = 0.05
# Larger residual phases are beyond what one whole-sample realignment leaves in the band.
_MAX_PHASE_RAD = 0.5 * np.pi
# γ² of a noise-free shift is 1 in every bin, the leakage between window bins too: the cap
# bounds the weights, and bins with less than this fraction of the reference's peak cross
# power (leakage, rounding) are left out.
_MAX_COHERENCE = 0.999
_MIN_POWER = 1e-2


@dataclass(frozen=True)
class Delay:
    """Delay of the estimate behind the reference: positive means the estimate lags.
    `se_samples`: its standard error from the phase fit (None with the delay)."""

    samples: float | None
    ms: float | None
    se_samples: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def _fill_gaps(x: np.ndarray, finite: np.ndarray) -> np.ndarray:
    # A few missing samples (no ground truth nearby) bridged linearly: a gap of zeros would
    # be a step that every segment's spectrum sees.
    idx = np.arange(x.size)
    return np.interp(idx, idx[finite], x[finite])


def _phase_fit(est: np.ndarray, ref: np.ndarray, segment: int) -> tuple[float, float] | None:
    """(delay, standard error) in samples of `est` behind `ref`, or None with no coherent band."""
    step = segment // 2
    starts = range(0, est.size - segment + 1, step)
    k = len(starts)
    if k < 2:
        return None
    window = np.hanning(segment)
    sxy = np.zeros(segment // 2 + 1, dtype=complex)
    sxx = np.zeros(segment // 2 + 1)
    syy = np.zeros(segment // 2 + 1)
    sdy = np.zeros(segment // 2 + 1, dtype=complex)
    rate = np.gradient(ref)  # central difference: gain sin(ω)/ω, undone below
    for s in starts:
        a, b, r = est[s:s + segment], ref[s:s + segment], rate[s:s + segment]
        fa = np.fft.rfft((a - a.mean()) * window)
        fb = np.fft.rfft((b - b.mean()) * window)
        fr = np.fft.rfft((r - r.mean()) * window)
        sxy += fa * np.conj(fb)
        sxx += fa.real ** 2 + fa.imag ** 2
        syy += fb.real ** 2 + fb.imag ** 2
        sdy += fr * np.conj(fb)
    # A bin holds the leakage of the frequencies near it, whose phase turns at their own
    # rate, not the bin's: each bin's frequency is the one its content has, from the
    # reference's rate spectrum (D = iω·R for a sinusoid of frequency ω, whichever bin).
    with np.errstate(invalid="ignore", divide="ignore"):
        omega = np.arcsin(np.clip(np.where(syy > 0, sdy.imag / syy, 0.0), -1.0, 1.0))
    power = sxx * syy
    with np.errstate(invalid="ignore", divide="ignore"):
        coherence = np.where(power > 0, (sxy.real ** 2 + sxy.imag ** 2) / power, 0.0)
    coherence = np.minimum(coherence, _MAX_COHERENCE)
    phase = np.angle(sxy)
    # coherence of K segments of unrelated noise exceeds 1 − α^(1/(K−1)) with probability α;
    # α shared among the bins (Bonferroni), else white noise finds a coherent bin or three
    threshold = 1.0 - (_SIGNIFICANCE / omega.size) ** (1.0 / (k - 1))
    cross = np.abs(sxy)
    use = ((np.arange(omega.size) > 0) & (omega > 0) & (coherence > threshold) & (np.abs(phase) < _MAX_PHASE_RAD)
           & (cross >= _MIN_POWER * cross.max()))
    if not use.any():
        return None
    # var(φ) ≈ (1 − γ²) / (2Kγ²): weights of the slope fit φ = −ω·d
    weight = 2.0 * k * coherence[use] / (1.0 - coherence[use])
    w_omega2 = weight * omega[use] ** 2
    delay = float(-np.sum(weight * omega[use] * phase[use]) / np.sum(w_omega2))
    return delay, float(1.0 / np.sqrt(np.sum(w_omega2)))


def _shifted(est: np.ndarray, ref: np.ndarray, lag: int) -> tuple[np.ndarray, np.ndarray]:
    # Pairs estimate[n] with reference[n − lag]: what remains is the delay beyond `lag`.
    if lag >= 0:
        return est[lag:], ref[: ref.size - lag]
    return est[: est.size + lag], ref[-lag:]


def estimate_delay(estimate, reference, period_s: float, max_lag_samples: int = 20) -> Delay:
    """Delay of `estimate` behind `reference`, both sampled at the same instants.

    Samples missing from either series are bridged linearly (runs of them are few: the
    statistics exclude what has no ground truth). Returns Delay(None, None) when the series
    are constant, too short for two segments, share no coherent band, or the delay exceeds
    `max_lag_samples`."""
    est = np.asarray(estimate, dtype=float).ravel()
    ref = np.asarray(reference, dtype=float).ravel()
    if est.shape != ref.shape:
        raise ValueError(f"estimate has {est.size} samples, reference {ref.size}")
    finite = np.isfinite(est) & np.isfinite(ref)
    if finite.sum() < 2 * _MIN_SEGMENT:
        return Delay(None, None)
    first, last = np.flatnonzero(finite)[[0, -1]]
    keep = slice(first, last + 1)
    est, ref, finite = est[keep], ref[keep], finite[keep]
    est, ref = _fill_gaps(est, finite), _fill_gaps(ref, finite)
    lag, fit = 0, None
    # one realignment at most: on a noisy record (standard error of a sample or more) a
    # second pass would walk the lag by its own noise
    for _ in range(2):
        a, b = _shifted(est, ref, lag)
        segment = int(min(_SEGMENT, 2 ** int(np.log2(max(2 * a.size // (_MIN_SEGMENTS + 1), 1)))))
        if segment < _MIN_SEGMENT:
            return Delay(None, None)
        fit = _phase_fit(a, b, segment)
        if fit is None:
            return Delay(None, None)
        if lag or abs(fit[0]) < 0.5:
            break
        lag = int(round(fit[0]))
        if abs(lag) > max_lag_samples:
            return Delay(None, None)
    samples = lag + fit[0]
    if abs(samples) > max_lag_samples:
        return Delay(None, None)
    return Delay(samples=samples, ms=samples * period_s * 1000.0, se_samples=fit[1])
