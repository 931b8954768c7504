"""The emulated controller: speaks firmware_proto byte for byte, on a simulated clock.

`EmulatedDevice` is a *device endpoint*, the interface `hil.devices.emulator.pty.PtyLink` (and any other
transport) drives; the simavr virtual board offers the same methods:

    receive(data: bytes) -> None         bytes from the host, as they arrive on its RX line
    advance(until_us: float) -> list[bytes]
                                         run the device up to device time `until_us` (µs since
                                         the link started) and return the frames it sends
    next_event_us() -> float             when it next has something to do (for pacing)
    note_tx_skipped(n) -> None           the link dropped n frames for a full TX buffer
    disconnected: bool                   the link must go away (a disconnect fault)

Inside: the firmware's command handling (PING, GET_INFO, CONFIGURE, START/STOP, GET_STATUS,
SET_TARGETS with ACK/NACK), the sample scheduler (`timing.SampleScheduler`), the watchdog, the
plant and sensor models (`Plant`, `ImuModel`, `PotModel`), SIM_TRUTH for evaluation, and the
faults of `FaultConfig`. Sequence numbers count every frame sent, per direction, from 0 at boot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from firmware_proto import (
    FLAG_ACK_REQUESTED,
    PROTO_MAJOR,
    PROTO_MINOR,
    SCHEMA_HASH,
    StreamDecoder,
    encode_frame,
    encode_raw,
)
from firmware_proto import messages as m
from hil import __version__
from hil.devices.emulator.base_frames import MovingBase
from hil.devices.emulator.dynamics_frames import DynamicsFrames
from hil.devices.emulator.faults import ByteFaults, FaultConfig
from hil.devices.emulator.imu_model import ImuBank, ImuModel, ImuNoise
from hil.devices.emulator.imu_timing import ImuTiming, ImuTimingConfig, ideal_at_reads
from hil.devices.emulator.onboard_work import OnboardWork
from hil.devices.emulator.plant import ActuatorParams, Plant, leg_angles, truth_geometry
from hil.devices.emulator.pot_model import PotModel, PotNoise
from hil.devices.emulator.timing import DEFAULT_SPEEDUP, DEFAULT_WORK_MODE, WORK_MODES, SampleScheduler, work_cost_us
from hil.core.kinematics.interface import pose_to_edge

DEVICE_KIND_EMULATOR = int(m.DeviceKind.EMULATOR)
NACK_UNKNOWN_ID, NACK_BAD_LENGTH, NACK_BAD_VALUE, NACK_BUSY, NACK_INCOMPATIBLE = (int(r) for r in m.NackReason)
STATE_WATCHDOG_STOPPED = int(m.SampleState.WATCHDOG)
STATE_OVERRAN = int(m.SampleState.OVERRUN)
SENSOR_IMUS = int(m.SensorMask.IMUS)
SENSOR_POTS = int(m.SensorMask.POTS)
ALL_SENSORS = SENSOR_IMUS | SENSOR_POTS  # what a CONFIGURE may name; a rig's own is `sensors_of(rig)`
# What each row of Table 2 reads (CONFIGURE.sensor_mask can only narrow it) and whether the
# on-device length controller runs (rows 1 and 2 only measure).
_W = m.WorkMode
MODE_SENSORS = {_W.LENGTHS: SENSOR_POTS, _W.IMUS: SENSOR_IMUS, _W.LENGTHS_CONTROL: SENSOR_POTS, _W.NR: SENSOR_POTS}
MODES_WITHOUT_CONTROL = (_W.LENGTHS, _W.IMUS)
IDLE_STEP_US = 5000.0  # plant step while not streaming (actuators still move)
MAX_BLOCK_SAMPLES = 64  # samples computed together (vectorised kinematics and sensors)


def _u32(t_us: float) -> int:
    return int(t_us) & 0xFFFFFFFF


def _truth_angle_columns(mechanism) -> list[int] | None:
    """The pose columns that are the non-leg bodies' angles (planar: gamma; 6-UPS: roll,
    pitch), so SIM_TRUTH takes them from the pose instead of a second inverse; None when a
    body's angles are not pose coordinates."""
    names = [c.name for c in mechanism.pose_coordinates]
    wanted = [a for b in mechanism.bodies if b.role != "leg" for a in b.angles]
    return [names.index(a) for a in wanted] if all(a in names for a in wanted) else None


def _column_index(columns):
    """Pose columns as a slice where they are contiguous (a view per block, not a fancy-index
    copy), else an index array; None stays None."""
    if columns is None:
        return None
    if columns and columns == list(range(columns[0], columns[-1] + 1)):
        return slice(columns[0], columns[-1] + 1)
    return np.array(columns, dtype=np.intp)


def sensors_of(rig) -> int:
    """The SensorMask of a rig's sensors: one bit per IMU, and the potentiometers."""
    return (1 << len(rig.imus)) - 1 | SENSOR_POTS


@dataclass
class EmulatorConfig:
    """Everything that makes one emulated bench; the rig gives the geometry and sensors."""

    seed: int = 1
    # true joint positions differ from the rig file by this (rms): about 1 mm, what the paper's
    # manufacturing and assembly tolerances left (its Fig. 7 length errors, Section 3.3)
    joint_error_mm: float = 1.0
    # Seed of the true geometry alone. The paper's workspace lies close to a singularity, so
    # some joint error draws make lengths along a trajectory unassemblable (the plant jams);
    # the default draw drives the demo's trajectory (seed 1) without binding, though along some
    # other trajectory seeds NR on the nominal rig loses track near the singularity.
    geometry_seed: int = 7
    imu_noise: ImuNoise = field(default_factory=ImuNoise)
    pot_noise: PotNoise = field(default_factory=PotNoise)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    jitter_us: float = 20.0
    speedup: float = DEFAULT_SPEEDUP  # work-mode cost = paper's Table 2 period / speedup
    min_period_us: int = 100
    sim_truth: bool = True
    faults: FaultConfig = field(default_factory=FaultConfig)
    # the MPU-9250s' low-pass filters and the IMUs' sequential reads (imu_timing)
    imu_timing: ImuTimingConfig = field(default_factory=ImuTimingConfig)
    # a moving base (hil.core.disturbance.UavParams, `--disturbance uav`), None: a still one
    disturbance: object = None

    @classmethod
    def for_rig(cls, rig, **overrides) -> EmulatorConfig:
        """The bench of the rig file's `[emulator]` table (hil.core.error_model; the defaults
        without one), with `overrides` (other fields of this class) on top."""
        e = rig.error_model
        base = dict(
            joint_error_mm=e.joint_error_mm, geometry_seed=e.geometry_seed,
            imu_noise=imu_noise_of(e),
            pot_noise=PotNoise(noise_lsb=e.pot_noise_lsb, offset_mm=e.pot_offset_mm, gain_error=e.pot_gain_error,
                               backlash_mm=e.backlash_mm),
            imu_timing=ImuTimingConfig.from_error_model(e))
        return cls(**{**base, **overrides})


def imu_noise_of(model) -> ImuNoise:
    """An error model's (hil.core.error_model.ErrorModel) IMU terms, scaled by its noise_scale."""
    return ImuNoise(
        accel_white_mps2=model.accel_white_mps2, gyro_white_dps=model.gyro_white_dps,
        accel_bias_mps2=model.accel_bias_mps2, gyro_bias_dps=model.gyro_bias_dps,
        accel_drift_mps2_per_sqrt_s=model.accel_drift_mps2_per_sqrt_s,
        gyro_drift_dps_per_sqrt_s=model.gyro_drift_dps_per_sqrt_s, accel_scale_error=model.accel_scale_error,
        gyro_scale_error=model.gyro_scale_error, vibration_mps2=tuple(model.vibration_mps2),
        gyro_vibration_dps=model.gyro_vibration_dps).scaled(model.noise_scale)


@dataclass
class DeviceCounters:
    """Monotonic since boot; reported in STATUS."""

    rx_crc_errors: int = 0
    rx_framing_errors: int = 0
    tx_frames_skipped: int = 0
    loop_overruns: int = 0
    i2c_errors: int = 0
    watchdog_trips: int = 0
    samples_sent: int = 0


class EmulatedDevice:
    """A simulated controller for `rig`; see the module docstring for the endpoint interface."""

    def __init__(self, rig, config: EmulatorConfig | None = None):
        self.rig = rig
        self.config = config or EmulatorConfig.for_rig(rig)
        cfg = self.config
        seeds = np.random.SeedSequence(cfg.seed).spawn(8)
        self._rng_boot = np.random.default_rng(seeds[0])
        self.truth = truth_geometry(rig, np.random.default_rng(cfg.geometry_seed), cfg.joint_error_mm)
        self.plant = Plant(rig, self.truth, np.random.default_rng(seeds[2]), cfg.actuator)
        imu_rngs = [np.random.default_rng(s) for s in seeds[3].spawn(len(rig.imus))]
        self.imus = [ImuModel(rig, i, imu_rngs[i], cfg.imu_noise) for i in range(len(rig.imus))]
        self.imu_bank = ImuBank(self.imus)
        self.imu_timing = ImuTiming(cfg.imu_timing, len(rig.imus))
        self._read_offsets_s = self.imu_timing.offsets_us * 1e-6
        self._timed_imus = bool(rig.imus) and (cfg.imu_timing.dlpf or cfg.imu_timing.sequential_reads)
        # the potentiometers' calibration errors are the bench's, like its joints: from the geometry seed
        self.pots = PotModel(rig, np.random.default_rng(seeds[4]), cfg.pot_noise,
                             bench_rng=np.random.default_rng([cfg.geometry_seed, 4]))
        self._rng_sched = np.random.default_rng(seeds[5])
        self.rx_faults = ByteFaults(np.random.default_rng(seeds[6]), cfg.faults.rx_drop_rate, cfg.faults.rx_corrupt_rate)
        self.tx_faults = ByteFaults(np.random.default_rng(seeds[7]), cfg.faults.tx_drop_rate, cfg.faults.tx_corrupt_rate)
        self._rig_id = tuple(rig.rig_id.encode("ascii")[:16].ljust(16, b"\0"))
        # the SAMPLE shape of this rig (protocol 2.0: arrays sized by the rig)
        self.n_imu, self.n_act = len(rig.imus), len(rig.actuators)
        self.sensors = sensors_of(rig)
        self._sample_key = m.Sample.LAYOUT.key_of_counts({"n_imu": self.n_imu, "n_act": self.n_act})
        self._pots_key = m.SamplePots.LAYOUT.key_of_counts({"n_act": self.n_act})
        self._truth_angles = _column_index(_truth_angle_columns(rig.mechanism))
        self._truth_shapes: dict = {}  # (n_pose, n_angle) -> SIM_TRUTH's payload shape
        self._dynamics = DynamicsFrames.of_plant(self.plant, self.n_act)  # SIM_DYNAMICS: a force-limited plant
        self._base = MovingBase.of_config(cfg.disturbance, cfg.seed)  # SIM_BASE and the IMUs' world motion
        self.imu_bank.set_base(None if self._base is None else self._base.disturbance)
        self._all_imus = (1 << self.n_imu) - 1
        self._fw_version = tuple(int(p) for p in __version__.split(".")[:3])
        self.now_us = 0.0  # simulation time since the link started
        self._plant_us = 0.0  # time the plant has been stepped to
        self.disconnected = False
        self.boots = 0
        self.sent_samples: list[m.Sample | m.SamplePots] = []  # what left the device, before TX faults
        self.keep_sent = False
        self._reboot_done = False
        self._stall_done = False
        self._boot(0.0)

    # --- boot and state --------------------------------------------------------------

    def _boot(self, at_us: float) -> None:
        self.boots += 1
        self.boot_id = int(self._rng_boot.integers(1, 2**32))
        self._boot_us = at_us
        self.counters = DeviceCounters()
        self._tx_seq = 0
        self._decoder = StreamDecoder()
        self.streaming = False
        self.period_us = 10000
        self.sensor_mask = self.sensors
        self.work_mode = DEFAULT_WORK_MODE
        self.watchdog_ms = 0
        self._last_host_us = at_us
        self._watchdog_tripped = False
        self._scheduler: SampleScheduler | None = None
        self._read_mask = self.sensors
        self._onboard: OnboardWork | None = None
        self._rx_held: list[bytes] = []
        self._out: list[bytes] = []
        self.plant.set_targets(self.plant.state.lengths_mm)
        self.plant.set_stopped(False)
        self.plant.set_controlled(True)

    def device_time_us(self, t_us: float | None = None) -> int:
        """The device's own microsecond clock (since its last boot, wrapping at 2^32)."""
        return _u32((self.now_us if t_us is None else t_us) - self._boot_us)

    def info(self) -> m.Info:
        return m.Info(
            proto_major=PROTO_MAJOR,
            proto_minor=PROTO_MINOR,
            schema_hash=SCHEMA_HASH,
            fw_version=self._fw_version,
            boot_id=self.boot_id,
            rig_id=self._rig_id,
            imu_count=self.n_imu,
            act_count=self.n_act,
            sensor_mask=self.sensors,
            device_kind=DEVICE_KIND_EMULATOR,
            min_period_us=self.config.min_period_us,
        )

    def status(self) -> m.Status:
        c = self.counters
        return m.Status(
            uptime_us=self.device_time_us(),
            rx_crc_errors=c.rx_crc_errors,
            rx_framing_errors=c.rx_framing_errors,
            tx_frames_skipped=c.tx_frames_skipped,
            loop_overruns=c.loop_overruns,
            i2c_errors=c.i2c_errors,
            watchdog_trips=c.watchdog_trips,
            samples_sent=c.samples_sent,
        )

    # --- endpoint interface ----------------------------------------------------------

    def receive(self, data: bytes) -> None:
        if not data or self.disconnected:
            return
        data = self.rx_faults.apply(data)
        if self._stalled(self.now_us):
            self._rx_held.append(data)
            return
        self._handle_rx(data)

    def note_tx_skipped(self, n: int = 1) -> None:
        self.counters.tx_frames_skipped += n

    def next_event_us(self) -> float:
        if self._scheduler is not None and self.streaming:
            return self._scheduler.peek_us()
        return self.now_us + IDLE_STEP_US

    def advance(self, until_us: float) -> list[bytes]:
        """Run to `until_us`; return the frames sent meanwhile (after TX faults)."""
        faults = self.config.faults
        while not self.disconnected:
            if faults.disconnect_at_s is not None and until_us >= faults.disconnect_at_s * 1e6:
                self._run_to(faults.disconnect_at_s * 1e6)
                self.disconnected = True
                break
            if faults.reboot_at_s is not None and not self._reboot_done and until_us >= faults.reboot_at_s * 1e6:
                self._run_to(faults.reboot_at_s * 1e6)
                self._reboot_done = True
                self._boot(self.now_us)
                self._send(m.Log(level=1, text=b"boot"))
                continue
            self._run_to(until_us)
            break
        out, self._out = self._out, []
        return out

    # --- internals -------------------------------------------------------------------

    def _stalled(self, t_us: float) -> bool:
        f = self.config.faults
        return f.stall_at_s is not None and f.stall_at_s * 1e6 <= t_us < (f.stall_at_s + f.stall_s) * 1e6

    def _run_to(self, until_us: float) -> None:
        f = self.config.faults
        if f.stall_at_s is not None and not self._stall_done and until_us >= f.stall_at_s * 1e6:
            stall_end = (f.stall_at_s + f.stall_s) * 1e6
            self._run_samples(min(until_us, f.stall_at_s * 1e6))
            if until_us < stall_end:
                self._idle_plant(until_us)
                return
            self._stall_done = True
            self._idle_plant(stall_end)
            if self._scheduler is not None:
                self._scheduler.block_until(stall_end)
            held, self._rx_held = self._rx_held, []
            for chunk in held:
                self._handle_rx(chunk)
        self._run_samples(until_us)

    def _idle_plant(self, until_us: float) -> None:
        # Without streaming the mechanism still moves; the plant is stepped in whole idle steps
        # (the firmware loop applies commands at its next iteration, not between them).
        while until_us - self._plant_us >= IDLE_STEP_US:
            self.plant.step(IDLE_STEP_US * 1e-6)
            self._plant_us += IDLE_STEP_US
        self.now_us = max(self.now_us, until_us)

    def _watchdog_deadline_us(self) -> float:
        if self.watchdog_ms and not self._watchdog_tripped:
            return self._last_host_us + self.watchdog_ms * 1000.0
        return math.inf

    def _run_samples(self, until_us: float) -> None:
        while True:
            sched = self._scheduler
            if not (self.streaming and sched is not None):
                self._idle_plant(until_us)
                return
            deadline = self._watchdog_deadline_us()
            times, overran = [], []
            while len(times) < MAX_BLOCK_SAMPLES and sched.peek_us() <= until_us:
                if sched.peek_us() > deadline:
                    break
                t, o = sched.next_sample()
                times.append(t)
                overran.append(o)
            if times:
                self._sample_block(times, overran)
                continue
            if sched.peek_us() <= until_us and sched.peek_us() > deadline:
                # host silent for longer than the watchdog allows: stop the actuators
                self._watchdog_tripped = True
                self.counters.watchdog_trips += 1
                self.plant.set_stopped(True)
                continue
            self.now_us = max(self.now_us, until_us)
            return

    def _sample_block(self, times: list[float], overran: list[bool]) -> None:
        t = np.asarray(times)
        dts_us, prev = [], self._plant_us
        for now in times:
            dts_us.append(now - prev)
            prev = now
        dts_s = np.array(dts_us) * 1e-6
        state = self.plant.step_many(dts_s)
        self._plant_us = times[-1]
        self.now_us = max(self.now_us, times[-1])
        n = len(times)
        mask = self._read_mask
        f = self.config.faults
        ideal = None
        phi = state.inverse_angles_rad
        if self._timed_imus and mask & self._all_imus:
            if phi is None and self.config.sim_truth:  # before the IMUs' instants evict the kind's memo
                phi = leg_angles(state.geometry, state.pose)  # of these poses (one leg solve less a block)
            # each IMU's registers as latched when it is read, through its low-pass filters
            # (a block that reads no IMU skips it: nothing of it is sent)
            ideal = ideal_at_reads(self.imu_bank, state, self._read_offsets_s)
            ideal = self.imu_timing.filter_at_offsets(t * 1e-6, ideal)
        readings = self.imu_bank.read(state, dts_s, ideal)  # every model draws, read or not, as the device ticks
        dead = f.imu_dead
        if readings and (mask & self._all_imus) == self._all_imus and not (dead is not None and 0 <= dead < self.n_imu):
            # every IMU read and alive (a session's usual block): one concatenation
            imu_raw = np.concatenate(readings, axis=1)
            readings = ()
            valid = np.full(n, self._all_imus, dtype=np.int64)
        else:
            imu_raw = np.zeros((n, 6 * self.n_imu), dtype=np.int64)
            valid = np.zeros(n, dtype=np.int64)
        always_valid = 0
        for i, raw in enumerate(readings):
            if not mask & (1 << i):
                continue
            if f.imu_dead == i:
                alive = t < f.imu_dead_at_s * 1e6
                self.counters.i2c_errors += int(np.count_nonzero(~alive))
                imu_raw[alive, 6 * i: 6 * i + 6] = raw[alive]
                valid[alive] |= 1 << i
            else:
                imu_raw[:, 6 * i: 6 * i + 6] = raw
                always_valid |= 1 << i
        valid |= always_valid
        pots = self.pots.read(state.lengths_mm) if mask & SENSOR_POTS else np.zeros((n, self.n_act), dtype=np.int64)
        flags = valid | np.where(state.stopped, STATE_WATCHDOG_STOPPED, 0) | np.where(overran, STATE_OVERRAN, 0)
        self.counters.loop_overruns += int(sum(overran))
        pots_only = not mask & SENSOR_IMUS  # as the firmware: SAMPLE_POTS when no IMU is read (PROTOCOL.md §7)
        kind = m.SamplePots if pots_only else m.Sample
        key = self._pots_key if pots_only else self._sample_key
        shape = kind.LAYOUT.shape(key)
        # Every sample of the block as the flat row its payload struct packs (int() of the
        # device time truncates, as astype does), converted to Python ints in one call.
        t_us = (t - self._boot_us).astype(np.int64) & 0xFFFFFFFF
        columns = [t_us[:, None], np.full((n, 1), key), pots, state.drive, flags[:, None]]
        if not pots_only:
            columns.insert(2, imu_raw)
        rows = np.concatenate(columns, axis=1).tolist()
        sim_truth = self.config.sim_truth
        if sim_truth:
            if phi is None:
                phi = leg_angles(state.geometry, state.pose)
            pose = state.pose
            platform = (pose[:, self._truth_angles] if self._truth_angles is not None
                        else state.geometry.body_angles(pose)[:, phi.shape[1]:])
            n_pose, n_angle = pose.shape[1], phi.shape[1] + platform.shape[1]
            truth_shape = self._truth_shapes.get((n_pose, n_angle))
            if truth_shape is None:
                truth_shape = self._truth_shapes[n_pose, n_angle] = m.SimTruth.LAYOUT.shape(
                    m.SimTruth.LAYOUT.key_of_counts({"n_pose": n_pose, "n_act": self.n_act, "n_angle": n_angle}))
            truth_counts = (n_pose | self.n_act << 4, n_angle)
            truth_rows = np.concatenate([pose_to_edge(state.geometry, pose), state.lengths_mm, np.degrees(phi),
                                         np.degrees(platform)], axis=1).tolist()
        onboard = self._onboard if self._onboard is not None and self._onboard.active else None
        keep = self.keep_sent
        pack_sample, sample_id = shape.payload.pack, kind.MSG_ID
        if sim_truth:
            pack_truth, truth_id = truth_shape.payload.pack, m.SimTruth.MSG_ID
            dyn = None if self._dynamics is None else self._dynamics.payloads(t_us, state)
            base = None if self._base is None else self._base.payloads(t_us, state.t_s, state.pose)
        apply_faults = self.tx_faults.apply
        out = self._out
        seq = self._tx_seq
        if f.mute_samples_at_s is not None:
            # a hung sampling task: the loop still runs (the plant moves, commands are answered),
            # only nothing is sampled or sent from then on
            n = int(np.count_nonzero(t < f.mute_samples_at_s * 1e6))
        for j in range(n):
            row = rows[j]
            out.append(apply_faults(encode_raw(sample_id, 0, seq, pack_sample(*row))))
            seq = (seq + 1) & 0xFFFF
            if keep or onboard is not None:
                sample = kind(*shape.args(tuple(row)))
                if keep:
                    self.sent_samples.append(sample)
                if onboard is not None:
                    self._tx_seq = seq
                    self._send(onboard.update(sample))
                    seq = self._tx_seq
            if sim_truth:
                out.append(apply_faults(encode_raw(truth_id, 0, seq, pack_truth(row[0], *truth_counts, *truth_rows[j]))))
                seq = (seq + 1) & 0xFFFF
                if dyn is not None:
                    out.append(apply_faults(encode_raw(DynamicsFrames.MSG_ID, 0, seq, dyn[j])))
                    seq = (seq + 1) & 0xFFFF
                if base is not None:
                    out.append(apply_faults(encode_raw(MovingBase.MSG_ID, 0, seq, base[j])))
                    seq = (seq + 1) & 0xFFFF
        self._tx_seq = seq
        self.counters.samples_sent += n

    def _send(self, msg, flags: int = 0) -> None:
        frame = encode_frame(msg, self._tx_seq, flags)
        self._tx_seq = (self._tx_seq + 1) & 0xFFFF
        self._out.append(self.tx_faults.apply(frame))

    def _handle_rx(self, data: bytes) -> None:
        before = self._decoder.counters
        crc0 = before.crc
        framing0 = before.cobs + before.length + before.oversize + before.unknown_id + before.incompatible
        frames = self._decoder.feed(data)
        c = self._decoder.counters
        self.counters.rx_crc_errors += c.crc - crc0
        self.counters.rx_framing_errors += (c.cobs + c.length + c.oversize + c.unknown_id + c.incompatible) - framing0
        for frame in frames:
            self._last_host_us = self.now_us
            if self._watchdog_tripped:
                self._watchdog_tripped = False
                self.plant.set_stopped(False)
            self._command(frame)

    def _ack(self, frame) -> None:
        if frame.flags & FLAG_ACK_REQUESTED:
            self._send(m.Ack(acked_id=frame.msg.MSG_ID, acked_seq=frame.seq))

    def _nack(self, frame, reason: int) -> None:
        self._send(m.Nack(acked_id=frame.msg.MSG_ID, acked_seq=frame.seq, reason=reason))

    def _command(self, frame) -> None:
        msg = frame.msg
        if isinstance(msg, m.Ping):
            self._ack(frame)
            self._send(m.Pong(host_time_us=msg.host_time_us, device_time_us=self.device_time_us()))
        elif isinstance(msg, m.GetInfo):
            self._ack(frame)
            self._send(self.info())
        elif isinstance(msg, m.GetStatus):
            self._ack(frame)
            self._send(self.status())
        elif isinstance(msg, m.Configure):
            if self.streaming:
                self._nack(frame, NACK_BUSY)
            elif (msg.period_us < self.config.min_period_us or msg.work_mode not in WORK_MODES
                  or msg.sensor_mask & ~self.sensors or msg.sensor_mask == 0):
                self._nack(frame, NACK_BAD_VALUE)
            else:
                self.period_us = msg.period_us
                self.sensor_mask = msg.sensor_mask
                self.work_mode = msg.work_mode
                self.watchdog_ms = msg.watchdog_ms
                self._ack(frame)
        elif isinstance(msg, m.Start):
            if not self.streaming:
                self.streaming = True
                self._read_mask = self.sensor_mask & MODE_SENSORS.get(self.work_mode, self.sensors)
                self.plant.set_controlled(self.work_mode not in MODES_WITHOUT_CONTROL)
                self._onboard = OnboardWork(self.rig, self.work_mode)
                self._scheduler = SampleScheduler(
                    period_us=self.period_us,
                    cost_us=work_cost_us(self.work_mode, self.config.speedup),
                    jitter_us=self.config.jitter_us,
                    rng=self._rng_sched,
                    start_us=self.now_us + self.period_us,
                )
            self._ack(frame)
        elif isinstance(msg, m.Stop):
            self.streaming = False
            self._scheduler = None
            self.plant.set_targets(self.plant.state.lengths_mm)  # STOP stops the actuators
            self.plant.set_controlled(True)
            self._ack(frame)
        elif isinstance(msg, m.SetTargets):
            lo = [a.min_length_mm for a in self.rig.actuators]
            hi = [a.max_length_mm for a in self.rig.actuators]
            targets = [v / 1000.0 for v in msg.length_um]
            if len(targets) != self.n_act:
                self._nack(frame, NACK_BAD_LENGTH)  # a SET_TARGETS for another rig (PROTOCOL.md §6)
            elif any(t < a - 1e-9 or t > b + 1e-9 for t, a, b in zip(targets, lo, hi)):
                self._nack(frame, NACK_BAD_VALUE)
            else:
                self.plant.set_targets(targets)
                self._ack(frame)
        else:
            # a valid frame of a device-to-host message: not a command
            self._nack(frame, NACK_UNKNOWN_ID)


def free_run(device: EmulatedDevice, trajectory, rate_hz: float, seconds: float, setpoint_ms: float):
    """Drive `device` without a transport or a clock: configure and start it, then send a
    trajectory setpoint every `setpoint_ms` of device time and yield the frames each step
    emits. Used where the emulator's raw speed or its exact output for a seed is measured."""
    seq = 0

    def send(msg, flags=0):
        nonlocal seq
        device.receive(encode_frame(msg, seq, flags))
        seq += 1

    send(m.Configure(period_us=int(round(1e6 / rate_hz)), sensor_mask=device.sensors, work_mode=_W.LENGTHS_IMUS_CONTROL, watchdog_ms=0),
         FLAG_ACK_REQUESTED)
    send(m.Start(), FLAG_ACK_REQUESTED)
    t_us = 0.0
    while t_us < seconds * 1e6:
        send(m.SetTargets(length_um=tuple(int(v * 1000) for v in trajectory.lengths_at(t_us * 1e-6))))
        t_us += setpoint_ms * 1000.0
        yield device.advance(t_us)
