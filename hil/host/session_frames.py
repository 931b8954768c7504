"""What a session does with each frame the device sends: record it on its topic (the per-sample
JSON through `hil.host.session_topics`), count it (`hil.host.session_stats`), feed the live
estimates and the camera feed, and, on the device clock, send the setpoints and status requests
that are due (`hil.host.setpoints`). The runner (`hil.host.session`) owns the session's life and
hands every received frame here, in order."""

from __future__ import annotations

import time
from typing import Callable

from firmware_proto import messages as m
from firmware_proto.codec import message_fields
from firmware_proto.samples import IMU_VALID_BITS, SAMPLE_TYPES, imu_valid_mask
from hil.core.rig import pot_to_length_mm
from hil.host.device import ReceivedFrame, info_fields
from hil.host.device_time import U32Unwrap
from hil.host.recording import finite_or_none
from hil.host.session_stats import DeviceSampleCount, SessionStats
from hil.host.session_topics import SessionTopics
from hil.host.setpoints import SetpointSchedule


class FrameHandler:
    """Records and counts the frames of one session into `recorder` and `stats`; `estimators`
    (hil.host.live_estimates.LiveEstimates) and `camera` (hil.host.camera_feed) are optional."""

    def __init__(self, config, recorder, client, stats: SessionStats, *, estimators=None, camera=None,
                 on_sample: Callable[[SessionStats], None] | None = None):
        self.config = config
        self.recorder = recorder
        self.client = client
        self.stats = stats
        self.estimators = estimators
        self.camera = camera
        self.on_sample = on_sample
        self.sending = True  # False once the link is lost: frames are still recorded, nothing is sent
        self.device_count = DeviceSampleCount()  # SessionStats.device_samples_sent, across reboots
        self.t0_us: int | None = None  # device time of the session's start on this boot's clock
        self._unwrap = U32Unwrap()
        # a setpoint source fed with the samples (the stabiliser) replaces the trajectory's
        self._source = config.setpoints
        self._schedule = self._source if self._source is not None else SetpointSchedule(config.trajectory)
        self._elapsed_before_us = 0  # session time already run before the last reboot
        self._lost_at_last = 0
        rig = config.rig
        self._topics = SessionTopics(rig)
        # protocol 2.0: the sample arrays are sized by the rig (the handshake checked the
        # device's counts against it)
        self._no_imu = (0,) * (6 * len(rig.imus))
        self._all_imus_valid = imu_valid_mask(len(rig.imus))

    @property
    def elapsed_us(self) -> int | None:
        """Session time on the device clock, over all boots (None before this boot's first sample)."""
        if self.t0_us is None or self.stats.last_t_us is None:
            return None
        return self.stats.last_t_us - self.t0_us

    def new_boot(self) -> None:
        """The device rebooted: its counters and clock restart; session time continues from
        where it was."""
        self.device_count.rebooted()
        self.stats.device_samples_sent = self.device_count.at_last_status
        if self.t0_us is not None and self.stats.last_t_us is not None:
            self._elapsed_before_us = self.stats.last_t_us - self.t0_us
        self._unwrap = U32Unwrap()
        self.t0_us = None

    def handle(self, frame: ReceivedFrame) -> None:
        msg = frame.msg
        if isinstance(msg, SAMPLE_TYPES):
            self.handle_sample(frame)
        elif isinstance(msg, m.SimTruth):
            t = self._unwrap.peek(msg.t_us)
            self.recorder.write_json(self._topics.TRUTH_TOPIC,
                                     self._topics.sim_truth(t, msg.pose, msg.length_mm, msg.angle_deg),
                                     frame.t_host_ns, t * 1000)
            self.stats.sim_truth += 1
            if self.camera is not None:
                self.camera.on_truth(t, msg.pose)
        elif isinstance(msg, m.SimDynamics):
            t = self._unwrap.peek(msg.t_us)
            self.recorder.write_json(self._topics.DYNAMICS_TOPIC, self._topics.sim_dynamics(
                t, msg.force_needed, msg.force_got, msg.saturated), frame.t_host_ns, t * 1000)
            self.stats.sim_dynamics += 1
        elif isinstance(msg, m.SimBase):
            t = self._unwrap.peek(msg.t_us)
            self.recorder.write_json(self._topics.BASE_TOPIC, self._topics.sim_base(
                t, msg.base_rpy_deg, msg.base_mm, msg.platform_rpy_deg), frame.t_host_ns, t * 1000)
            self.stats.sim_base += 1
        elif isinstance(msg, m.Status):
            self.record_status(msg, frame.t_host_ns)
        elif isinstance(msg, m.Log):
            self.recorder.write("/device/log", {"level": msg.level, "text": bytes(msg.text).decode("utf-8", "replace")},
                                frame.t_host_ns)
        elif isinstance(msg, m.Info):
            self.recorder.write("/device/info", {"fields": info_fields(msg)}, frame.t_host_ns)
        elif isinstance(msg, m.Onboard):
            t = self._unwrap.peek(msg.t_us)
            self.recorder.write("/device/onboard", {
                "t_us": t, "work_mode": msg.work_mode, "angle_deg": [finite_or_none(v) for v in msg.angle_deg],
                "pose": [finite_or_none(v) for v in msg.pose], "compute_us": msg.compute_us,
            }, frame.t_host_ns, t * 1000)
        elif isinstance(msg, m.Nack):
            self.recorder.write("/device/log", {"level": 2, "text": (
                f"host: NACK for message 0x{msg.acked_id:02x} seq {msg.acked_seq}, reason {msg.reason}")},
                frame.t_host_ns)

    def record_status(self, status: m.Status, t_ns: int) -> None:
        fields_ = message_fields(status)
        self.device_count.status(status.samples_sent)
        self.stats.device_samples_sent = self.device_count.at_last_status
        self.stats.device_status = {k: v for k, v in fields_.items() if k != "uptime_us"}
        self.recorder.write("/device/status", {"device": fields_, "host": self.client.counters.as_dict()}, t_ns)

    def handle_sample(self, frame: ReceivedFrame) -> None:
        msg = frame.msg
        rec = self.recorder
        st = self.stats
        t_us = self._unwrap(msg.t_us)
        t_ns = frame.t_host_ns
        pub = t_us * 1000
        now = time.monotonic()
        st.last_sample_wall = now
        if st.first_sample_wall is None:
            st.first_sample_wall = now
        if st.last_t_us is not None and self.t0_us is not None and frame.frames_lost == self._lost_at_last:
            dt = t_us - st.last_t_us
            if dt > 0:  # consecutive samples, nothing lost between them
                st.dt_sum_us += dt
                st.dt_count += 1
        self._lost_at_last = frame.frames_lost
        if self.t0_us is None:  # first sample, or first after a reboot
            self.t0_us = st.first_t_us = t_us - self._elapsed_before_us
            self._schedule.restart(t_us, self.t0_us)
        st.last_t_us = t_us
        st.samples += 1
        self.device_count.sample_received()
        # SAMPLE_POTS (a stream that reads no IMU) is recorded as a SAMPLE with zero IMU registers
        # and its IMU valid bits clear, as PROTOCOL.md says receivers treat it; no /imu/* messages.
        has_imu = type(msg) is m.Sample
        state = msg.state if has_imu else msg.state & ~IMU_VALID_BITS
        if state & m.SampleState.OVERRUN:
            st.overruns_flagged += 1
        if state & m.SampleState.WATCHDOG:
            st.watchdog_samples += 1
        if state & self._all_imus_valid != self._all_imus_valid:
            st.invalid_imu_samples += 1
        # the per-sample topics, formatted from their schemas (hil.host.session_topics)
        write = rec.write_json
        topics = self._topics
        imu = msg.imu if has_imu else self._no_imu
        write(topics.SAMPLE_TOPIC, topics.sample(t_us, msg.t_us, frame.seq, imu, msg.pot, msg.drive, state), t_ns, pub)
        if has_imu:
            for topic, data in topics.imus(t_us, imu, state):
                write(topic, data, t_ns, pub)
        lengths = pot_to_length_mm(self.config.rig, msg.pot).tolist()
        for topic, data in topics.actuators(t_us, msg.pot, lengths, msg.drive):
            write(topic, data, t_ns, pub)
        if self.estimators is not None:
            for est in self.estimators.update(t_us, msg):
                if "residual_mm" in est:  # NR's
                    data = topics.estimate_nr(t_us, est["x_mm"], est["y_mm"], est["gamma_deg"], est["status"],
                                              est["residual_mm"])
                else:
                    data = topics.estimate(t_us, est["method"], est["x_mm"], est["y_mm"], est["gamma_deg"],
                                           est.get("status"))
                write(topics.ESTIMATE_TOPIC, data, t_ns, pub)
                st.estimates += 1
        if self._source is not None:
            self._source.observe(t_us, imu, state, t_ns)
        if self.on_sample is not None:
            self.on_sample(st)
        if not self.sending:
            return
        # setpoints and status requests follow the device clock
        targets = self._schedule.setpoint_due(t_us)
        if targets is not None:
            self.client.set_targets(targets)
            self.recorder.write("/setpoint", {"t_us": t_us, "target_mm": [float(v) for v in targets]}, t_ns, pub)
            st.setpoints += 1
            if self._source is not None:
                self.recorder.write(self._source.topic, self._source.state(t_us), t_ns, pub)
        if self._schedule.status_due(t_us):
            self.client.send(m.GetStatus())
