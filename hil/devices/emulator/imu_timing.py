"""When an MPU-9250's registers were measured: its digital low-pass filters as configured, and
the skew of the IMUs read one after the other within a sample.

Pure and stepped by the caller:

    timing = ImuTiming(ImuTimingConfig(), imu_count=4)
    offsets_us = timing.read_offsets_us()          # (K,): IMU k is read at t + offsets_us[k]
    filtered = timing.filter(read_times_us, ideal) # (K, N, 6) the registers' ideal content

**The DLPF.** The register map (MPU-9250 Register Map rev 1.6, CONFIG and ACCEL_CONFIG2) gives
per setting only a bandwidth, a delay and the internal sampling rate (tables below). The model is
the filter it describes, run at that internal rate: a first-order low-pass whose pole gives the
table's bandwidth, y[n] = y[n−1] + α·(x[n] − y[n−1]) with α = 1 − exp(−2π·f_bw/f_s), followed
by the pipeline latency that makes up the table's delay (for every setting the table's delay is
the first-order filter's group delay 1/(2π·f_bw) plus 1.6–2.2 ms, except the wide 250/3600 Hz
settings; the remainder is the decimation and the register transfer, modelled as a pure latency
on the internal clock). The data registers are updated at f_s / (1 + SMPLRT_DIV) (only when the
DLPF is on, DLPF_CFG 1..6; otherwise at the internal rate) and a read returns the last update.
The ideal signal enters the filter linearly interpolated between the instants the emulator
evaluates it (each IMU's read instants): the trajectory's content is far below the sampling
rate, and the IMU's noise terms are the datasheet's output-referred levels, added after the
filter by `ImuBank.measure` as before.

**The read skew.** The firmware stamps a sample at the start of its loop iteration, then reads
the IMUs in the rig's order (firmware_proto/firmware/main.c, `sample`), each over I²C: the
register pointer written (START, address, register: 19 bit times), then a repeated START,
the address and the 14 data bytes (ACCEL_XOUT_H..GYRO_ZOUT_L) with their acknowledges and STOP
(137 bit times). The MPU-9250 latches its data registers for a burst read when the burst
starts, so IMU k's data are those of t + k·T_read + T_pointer, T = bits / I²C clock: 1.56 ms
per IMU at the Arduino Wire library's 100 kHz, 4.97 ms for the fourth IMU.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# CONFIG.DLPF_CFG with FCHOICE_B = 00: (bandwidth Hz, delay ms, internal rate Hz)
GYRO_DLPF = {0: (250.0, 0.97, 8000.0), 1: (184.0, 2.9, 1000.0), 2: (92.0, 3.9, 1000.0), 3: (41.0, 5.9, 1000.0),
             4: (20.0, 9.9, 1000.0), 5: (10.0, 17.85, 1000.0), 6: (5.0, 33.48, 1000.0), 7: (3600.0, 0.17, 8000.0)}
# ACCEL_CONFIG2.A_DLPF_CFG with ACCEL_FCHOICE_B = 0: (3 dB bandwidth Hz, delay ms, rate Hz)
ACCEL_DLPF = {0: (218.1, 1.88, 1000.0), 1: (218.1, 1.88, 1000.0), 2: (99.0, 2.88, 1000.0), 3: (44.8, 4.88, 1000.0),
              4: (21.2, 8.87, 1000.0), 5: (10.2, 16.83, 1000.0), 6: (5.05, 32.48, 1000.0), 7: (420.0, 1.38, 1000.0)}
# The sample rate divider applies when the gyro's DLPF is on (DLPF_CFG 1..6).
_DIVIDED = range(1, 7)
POINTER_BITS = 19  # START, address + W, register address, with acknowledges
BURST_BITS = 137  # repeated START, address + R, 14 data bytes, acknowledges, STOP


@dataclass(frozen=True)
class ImuTimingConfig:
    dlpf: bool = True
    dlpf_cfg: int = 0
    accel_dlpf_cfg: int = 0
    smplrt_div: int = 7
    sequential_reads: bool = True
    i2c_clock_khz: float = 100.0

    @classmethod
    def from_error_model(cls, model) -> ImuTimingConfig:
        return cls(dlpf=model.dlpf, dlpf_cfg=model.dlpf_cfg, accel_dlpf_cfg=model.accel_dlpf_cfg,
                   smplrt_div=model.smplrt_div, sequential_reads=model.sequential_reads,
                   i2c_clock_khz=model.i2c_clock_khz)


@dataclass(frozen=True)
class FilterStage:
    """One sensor's DLPF (accelerometer or gyro) as run: pole, latency, register update period."""

    alpha: float
    rate_hz: float
    latency_s: float
    update_s: float  # register update period

    @classmethod
    def of(cls, table_row, smplrt_div: int, divided: bool) -> FilterStage:
        bandwidth_hz, delay_ms, rate_hz = table_row
        alpha = 1.0 - np.exp(-2.0 * np.pi * bandwidth_hz / rate_hz)
        group_s = (1.0 - alpha) / alpha / rate_hz  # the one-pole filter's delay at low frequency
        update_s = (1.0 + smplrt_div) / rate_hz if divided else 1.0 / rate_hz
        # a read sees the last update: on average half an update period old
        latency_s = max(0.0, delay_ms * 1e-3 - group_s - 0.5 * update_s)
        return cls(float(alpha), rate_hz, latency_s, update_s)

    def delay_s(self) -> float:
        """The stage's mean delay at low frequency: filter, latency and register holding."""
        return (1.0 - self.alpha) / self.alpha / self.rate_hz + self.latency_s + 0.5 * self.update_s


def read_offsets_us(config: ImuTimingConfig, imu_count: int) -> np.ndarray:
    """(K,): when IMU k's data are latched, after the sample's timestamp (µs)."""
    if not config.sequential_reads:
        return np.zeros(imu_count)
    bit_us = 1e3 / config.i2c_clock_khz
    k = np.arange(imu_count)
    return (k * (POINTER_BITS + BURST_BITS) + POINTER_BITS) * bit_us


class ImuTiming:
    """The DLPF of a bank of K IMUs (6 axes each), stepped over blocks of reads.

    The one-pole recursion is evaluated where it is read: its output at tick n is
    Σ_m α(1−α)^m·x[n−m] over the taps whose weight is above 1e-6 of the first (the older
    input's share is below the registers' resolution), so only the read
    instants cost anything and the state is the recent input itself (the knots)."""

    def __init__(self, config: ImuTimingConfig, imu_count: int):
        self.config = config
        self.offsets_us = read_offsets_us(config, imu_count)
        divided = config.dlpf_cfg in _DIVIDED
        self.stages = (FilterStage.of(ACCEL_DLPF[config.accel_dlpf_cfg], config.smplrt_div, divided),
                       FilterStage.of(GYRO_DLPF[config.dlpf_cfg], config.smplrt_div, divided))
        self._k = imu_count
        self._taps = []
        for stage in self.stages:
            r = 1.0 - stage.alpha
            count = 1 if r <= 0.0 else int(np.ceil(np.log(_TAP_FLOOR) / np.log(r))) + 1
            self._taps.append(stage.alpha * r ** np.arange(count))
        # how far back the input is needed: the longest filter memory and its latency
        self._memory_s = max((len(w) + 1) / st.rate_hz + st.latency_s + st.update_s
                             for w, st in zip(self._taps, self.stages))
        self._closed = self._closed_form_tables()
        self._knot_t: list[np.ndarray] | None = None  # per IMU: recent read instants (s)
        self._knot_x: list[np.ndarray] | None = None  # per IMU: the ideal values there (M, 6)

    def _closed_form_tables(self):
        """`filter_at_offsets`' constants, both sensors stacked (accelerometer, gyro): rates,
        register update periods in ticks (None when every tick updates them), read offsets,
        latency + read offset, and the prefix sums of the tap weights w_m and of m·w_m (the
        oldest tap's weight with the older input's share, as in `filter`), padded with their
        totals to a common length."""
        weights = []
        for stage, taps in zip(self.stages, self._taps):
            w = taps.copy()
            w[-1] += (1.0 - stage.alpha) ** taps.size
            weights.append(w)
        rows = max(w.size for w in weights) + 1
        tables = np.zeros((2, rows, 2))  # [sensor, i]: Σ_{m < i} w_m, Σ_{m < i} m·w_m
        for i, w in enumerate(weights):
            np.cumsum(w, out=tables[i, 1:w.size + 1, 0])
            np.cumsum(np.arange(w.size) * w, out=tables[i, 1:w.size + 1, 1])
            tables[i, w.size + 1:] = tables[i, w.size]
        rate = np.array([st.rate_hz for st in self.stages]).reshape(2, 1, 1)
        per_update = np.array([max(1, int(round(st.update_s * st.rate_hz))) for st in self.stages],
                              dtype=np.int64).reshape(2, 1, 1)
        off = (self.offsets_us * 1e-6)[:, None]
        latency = np.array([st.latency_s for st in self.stages])
        shift = (latency[:, None] + off.T).reshape(2, self._k, 1, 1)
        total = tables[:, -1, 0].reshape(2, 1, 1)
        table_rows = (np.arange(2) * rows).reshape(2, 1, 1, 1)  # each sensor's first row in the flat tables
        return (rate, None if np.all(per_update == 1) else per_update, off, shift, tables.reshape(2 * rows, 2),
                total, table_rows)

    def filter(self, read_times_s: np.ndarray, ideal: np.ndarray) -> np.ndarray:
        """The registers' noise-free content (K, N, 6) for reads at `read_times_s` (K, N) of
        signals whose values there are `ideal` (K, N, 6). Off (`dlpf` false): `ideal`."""
        if not self.config.dlpf:
            return ideal
        read_times_s = np.asarray(read_times_s, dtype=float)
        if self._knot_t is None:
            # at rest since power-up: before the first read the input held its first value
            self._knot_t = [read_times_s[j, :1] for j in range(self._k)]
            self._knot_x = [ideal[j, :1] for j in range(self._k)]
        out = np.empty_like(ideal)
        for j in range(self._k):
            knot_t = np.concatenate([self._knot_t[j], read_times_s[j]])
            knot_x = np.concatenate([self._knot_x[j], ideal[j]])
            for stage, taps, cols in zip(self.stages, self._taps, (slice(0, 3), slice(3, 6))):
                per_update = max(1, int(round(stage.update_s * stage.rate_hz)))
                # the register update a read returns (the last at or before it), and the
                # ticks of input that update filtered (`latency_s` earlier, interpolated)
                at = np.floor(read_times_s[j] * stage.rate_hz + 1e-9).astype(np.int64)
                at -= at % per_update
                tick_t = (at[:, None] - np.arange(taps.size)[None, :]) / stage.rate_hz - stage.latency_s
                x = _interp_rows(tick_t, knot_t, knot_x[:, cols])  # (N, taps, 3)
                out[j, :, cols] = np.einsum("ntc,t->nc", x, taps) + (1.0 - stage.alpha) ** taps.size * x[:, -1]
            keep = knot_t >= knot_t[-1] - self._memory_s
            first = max(0, int(np.argmax(keep)) - 1)  # and the knot before, for the interpolation
            self._knot_t[j] = knot_t[first:]
            self._knot_x[j] = knot_x[first:]
        return out

    def filter_at_offsets(self, sample_times_s: np.ndarray, ideal: np.ndarray) -> np.ndarray:
        """`filter` for reads at `sample_times_s` (N,) + each IMU's `offsets_us`, as the device
        reads them (the emulator's form; tests check it equal to `filter`). An instance uses
        one form.

        Every IMU's knots are the same instants shifted by its offset, so one knot array serves
        the bank. The taps' sum over the piecewise-linear input is the same sum taken per knot
        interval in closed form: the taps m in [lo, hi) that fall between knots j and j+1 see
        x_j + (s_j − m)/(f_s·Δt_j)·(x_{j+1} − x_j), s_j being knot j's place on the tap axis,
        so they add A·x_j + (s_j·A − B)/(f_s·Δt_j)·(x_{j+1} − x_j) with A = Σ w_m and
        B = Σ m·w_m, differences of the weights' prefix sums. A read is then a weighted sum of
        the knots: one small matrix product per block for both sensors and every IMU, whatever
        the number of taps (the same sum up to rounding, its order changed)."""
        if not self.config.dlpf:
            return ideal
        t = np.asarray(sample_times_s, dtype=float)
        if self._knot_t is None:
            # at rest since power-up: the taps before the first knot hold its value
            knot_t, knot_x = t, ideal
        else:
            knot_t = np.concatenate([self._knot_t, t])
            knot_x = np.concatenate([self._knot_x, ideal], axis=1)  # (K, M, 6)
        k, n, m = self._k, len(t), len(knot_t)
        rate, per_update, off, shift, tables, total, table_rows = self._closed
        # (2 sensors, K, N): the register update each read returns, as `filter` finds it
        at = np.floor((t + off) * rate + 1e-9).astype(np.int64)
        if per_update is not None:
            at -= at % per_update
        # s[..., j]: the tap that filters the input at knot j (`filter`'s tick instants solved for m)
        s = at[..., None] - (knot_t + shift) * rate[..., None]  # (2, K, N, M)
        idx = np.floor(s).astype(np.intp)
        idx += 1  # taps m ≤ s_j are at or after knot j
        np.maximum(idx, 0, out=idx)
        np.minimum(idx, len(tables) // 2 - 1, out=idx)
        idx += table_rows
        g = tables.take(idx, axis=0)  # (2, K, N, M, 2): Σ_{m < idx} w_m and Σ_{m < idx} m·w_m
        g0 = g[..., 0]
        # e[j] = Σ_{m < idx_j} w_m + the slope term of the interval before knot j; a knot's
        # weight is e[j] − e[j+1] (taps older than the first knot hold its value, newer than
        # the last the last's)
        e = np.empty((2, k, n, m + 1))
        e[..., 0] = total
        e[..., m] = 0.0
        if m > 1:
            ab = g[..., :-1, :] - g[..., 1:, :]  # each interval's A and B
            a, b = ab[..., 0], ab[..., 1]
            span = (knot_t[1:] - knot_t[:-1]) * rate[..., None]  # (2, 1, 1, M − 1): the intervals in ticks
            inv = np.zeros(span.shape)
            np.divide(1.0, span, out=inv, where=span > 0)
            slope = s[..., :-1] * a
            slope -= b
            slope *= inv
            np.add(g0[..., 1:], slope, out=e[..., 1:m])
        w = e[..., :-1] - e[..., 1:]
        x = knot_x.reshape(k, m, 2, 3).transpose(2, 0, 1, 3)  # (2, K, M, 3)
        out = np.matmul(w, x).transpose(1, 2, 0, 3).reshape(k, n, 6)
        keep = knot_t >= knot_t[-1] - self._memory_s
        first = max(0, int(np.argmax(keep)) - 1)
        self._knot_t = knot_t[first:]
        self._knot_x = knot_x[:, first:]
        return out


# taps of the one-pole filter kept: weights down to this share of the first. The rest of the
# input's share goes to the oldest tap (exact for an input that was constant before it); a
# millionth of a change is far below one LSB of a register (1/32768 of its range)
_TAP_FLOOR = 1e-6


def _interp_rows(t: np.ndarray, knot_t: np.ndarray, knot_x: np.ndarray) -> np.ndarray:
    """np.interp of every column of `knot_x` (M, C) at the times `t` (any shape): held at the
    ends, as np.interp does."""
    tc = np.clip(t, knot_t[0], knot_t[-1])
    i = np.clip(np.searchsorted(knot_t, tc, side="right") - 1, 0, max(len(knot_t) - 2, 0))
    if len(knot_t) == 1:
        return np.broadcast_to(knot_x[0], t.shape + knot_x.shape[1:]).copy()
    t0, t1 = knot_t[i], knot_t[i + 1]
    span = t1 - t0
    f = np.divide(tc - t0, span, out=np.zeros_like(tc), where=span > 0)[..., None]
    return knot_x[i] + f * (knot_x[i + 1] - knot_x[i])


def ideal_at_reads(bank, state, offsets_s: np.ndarray) -> np.ndarray:
    """(K, N, 6): every IMU's ideal readings (`ImuBank.ideal_arrays`) at its own read instant,
    `offsets_s[k]` after the state's instants. The plant is taken on at constant acceleration
    over the offset (milliseconds; the plant's pose acceleration is smooth at that scale):
    pose + ṗ·δ + ½·p̈·δ², ṗ + p̈·δ."""
    offsets = np.asarray(offsets_s, dtype=float)
    if not np.any(offsets):
        return bank.ideal_arrays(state)
    # the kinematics once over every IMU's instants (K·N rows: IMU k's are rows k·N ..), each
    # IMU's readings only on its own rows
    pose = np.atleast_2d(state.pose)
    d = offsets[:, None, None]
    pd, pdd = np.atleast_2d(state.pose_dot), np.atleast_2d(state.pose_ddot)
    rows = (len(offsets) * pose.shape[0], pose.shape[1])
    pdd_rows = np.empty(d.shape[:1] + pdd.shape)
    pdd_rows[...] = pdd
    # each row's instant, for a moving base (hil.core.disturbance is a function of time)
    t_rows = (np.atleast_1d(state.t_s)[None, :] + offsets[:, None]).reshape(-1) if bank.base is not None else None
    return bank.ideal_arrays_own_rows(state, (pose + pd * d + 0.5 * pdd * d * d).reshape(rows),
                                      (pd + pdd * d).reshape(rows), pdd_rows.reshape(rows), t_rows)
