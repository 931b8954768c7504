"""Replay of a long recording in blocks, in memory that does not grow with its length.

The recording's messages are read one MCAP chunk at a time (hil.host.mcap_json.open_topics)
and its /wire/rx bytes decoded a block at a time, cut just before a sample frame, so a sample
and the SIM_TRUTH sent after it are decoded together. Each block goes through the very steps a
one-pass replay runs over the whole recording (hil.host.replay), with what they need from the
blocks before it carried over:

- device time unwrapping: the last sample's (u32, unwrapped) time;
- the estimators (every filter, LLS, NR): the overlap of hil.host.replay_blocks;
- ground truth: the last two truth rows, so the first samples interpolate across the cut;
- lost samples: the last frame's sequence number and kind; the sample period is the
  configured one, else the first block's median;
- the live-versus-replay check and /device/sample log times: the messages not yet matched, and
  the previous block's run for live messages the file holds after the next block's bytes.

The estimates CSV and the overlay MCAP are written as each block is computed; the statistics
accumulate in hil.core.evaluation.stream_stats (exact up to its EXACT_LIMIT samples, a KLL
sketch with its documented rank error beyond); the delays and the Table 2 mean period come from
the first block (the paper's 1000-sample window is inside it). The EvaluatedSession handed to the
report keeps, per pixel column of a time-series figure, the samples that hold any error's minimum
or maximum (hil.core.evaluation.decimate), and says so (`display_decimated`).
"""

from __future__ import annotations

import base64
import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firmware_proto import decode_capture_arrays
from hil.core.evaluation.decimate import display_columns, envelope_rows
from hil.core.evaluation.errors import angle_error_deg, pose_error
from hil.core.evaluation.evaluated import EvaluatedSession
from hil.core.evaluation.metrics import add_invalid_counts, compute_metrics, nr_invalid_note, pose_invalid_counts
from hil.core.evaluation.sampling import lost_samples_before, sampling_stats
from hil.core.evaluation.stream_stats import EXACT_LIMIT, StatsAccumulator
from hil.core.evaluation.assembly_modes import assembly_modes_metrics, assembly_modes_note
from hil.core.evaluation.nr_track import NrStatusCounts, nr_status_note, nr_status_step
from hil.core.kinematics.interface import pose_from_edge, pose_names, pose_to_edge
from hil.host.base_truth import MOVING_BASE_NOTE, world_platform_angles
from hil.host.heap import release_free_heap
from hil.host.live_check import compare_live
from hil.host.mcap_json import open_topics
from hil.host.recorded import RecordedMessages, ReplayError
from hil.host.recorded_samples import DecodedSamples, decoded_samples, frame_sequence
from hil.host.replay_dynamics import DYNAMICS_TOPIC, RecordedDynamics, dynamics_note
from hil.host.replay_blocks import WARMUP_SAMPLES, BlockEstimators
from hil.host.replay_outputs import CsvWriter, OverlayWriter
from hil.host.truth import GroundTruth, simulation_truth, truth_on_samples

BLOCK_BYTES = 1 << 21  # ~16k samples of a planar session with simulation truth
DELAY_WINDOW = 16384  # samples the delays and the Table 2 window are measured over
DISPLAY_COLUMNS = 1200  # pixel columns of the widest time-series panel
TOPICS = ["/wire/rx", "/estimate/live", "/sim/truth", "/device/sample", DYNAMICS_TOPIC]


@dataclass
class StreamSettings:
    block_bytes: int = BLOCK_BYTES
    warmup: int = WARMUP_SAMPLES
    display_columns: int = DISPLAY_COLUMNS
    exact_limit: int = EXACT_LIMIT
    delay_window: int = DELAY_WINDOW
    # collect(run over overlap + block, overlap length, the block's EvaluatedSession), called as
    # each block is evaluated: what a caller keeps of it (hil tune: the fit's inputs)
    collect: Callable | None = None


def _cat(parts, empty_shape=(0,)):
    return np.concatenate(parts) if parts else np.empty(empty_shape)


class _Merged:
    """The live-versus-replay check summed over blocks."""

    def __init__(self):
        self.doc = None

    def add(self, part: dict | None) -> None:
        if part is None:
            return
        if self.doc is None:
            self.doc = {**part, "methods": dict(part["methods"]), "nr_residual": dict(part["nr_residual"])}
            return
        d = self.doc
        d["compared"] += part["compared"]
        d["unmatched"] += part["unmatched"]
        d["validity_differs"] += part["validity_differs"]
        d["max_abs_diff"] = max(d["max_abs_diff"], part["max_abs_diff"])
        for m, n in part["methods"].items():
            d["methods"][m] = d["methods"].get(m, 0) + n
        r, q = d["nr_residual"], part["nr_residual"]
        d["nr_residual"] = {"compared": r["compared"] + q["compared"], "validity_differs": r["validity_differs"]
                            + q["validity_differs"], "max_abs_diff_mm": max(r["max_abs_diff_mm"], q["max_abs_diff_mm"])}


class StreamingReplay:
    """One pass over a recording in blocks; `run()` returns (EvaluatedSession, output paths)."""

    def __init__(self, recorded: RecordedMessages, rig, config, live_config, *, out_dir=None, label=None,
                 source: dict, notes: list[str], prepare_out=None, progress=None, settings=StreamSettings(),
                 period_us=None):
        self.recorded, self.rig, self.config, self.live_config = recorded, rig, config, live_config
        self.path = recorded.path
        self.mech = rig.mechanism
        self.axes = pose_names(self.mech)
        self.settings = settings
        self.out_dir = None if out_dir is None else Path(out_dir)
        self.prepare_out = prepare_out
        self.progress = progress
        self.label = label or self.path.stem
        self.source, self.notes = source, notes
        self.period_us = period_us
        span = recorded.span_ns
        self.duration_s = max((span[1] - span[0]) * 1e-9, 1e-6)
        # carried state
        self.t_offset = None
        self.t0_us = None
        self.estimators = BlockEstimators(rig, config, settings.warmup)
        self.truth_tail: GroundTruth | None = None
        self.last_frame = None  # (seq, is_sample, is_truth) of the last decoded frame
        self.pending_live: list[dict] = []
        self.pending_sim: list[dict] = []
        self.log_times: dict[int, int] = {}
        self.first_log_ns = None
        self.stats: dict = {}
        self.n = self.lost_total = self.crc = self.missing_truth = 0
        self.window: list[dict] = []  # the first blocks' evaluated arrays (delays, Table 2 window)
        self.window_n = 0
        self.dead = None
        self.nr_invalid = None  # invalid_samples.pose summed over blocks
        self.display: list[dict] = []
        self.live = _Merged()
        self._live_prev = None  # (run over overlap + block, its samples, the block's first t_us)
        self.live_too_late = 0  # /estimate/live messages stored more than a block after their sample
        self.csv = self.overlay = None
        self._overlay_pending = None
        self.gt_kind = "simulation"
        self.dynamics = RecordedDynamics(self.path, rig)  # issue 12: the recorded actuator forces
        # issue 15, item 8: NR's status codes, scanned block by block as one pass scans them
        self.nr_check = None
        self.nr_counts = NrStatusCounts() if self.mech.planar and "forward_all" in self.mech.capabilities else None

    # --- reading ---------------------------------------------------------------------------

    def run(self):
        buf = bytearray()
        start = time.perf_counter()
        with open_topics(self.path, TOPICS, need="/wire/rx", damaged_tail="warn") as reader:
            try:
                for message in reader.messages():
                    topic, data = message.topic, message.data
                    if topic == "/wire/rx":
                        buf += base64.b64decode(data["data_b64"])
                        if len(buf) >= self.settings.block_bytes:
                            buf = self._block(bytes(buf), final=False)
                    elif topic == "/device/sample" and self.out_dir is not None:
                        # only the overlay uses them, and only its writing prunes them: kept
                        # without an overlay (hil report) they grew by a dict entry a sample
                        self.log_times[int(data["t_us"])] = message.log_time_ns
                        if self.first_log_ns is None:
                            self.first_log_ns = message.log_time_ns
                    elif topic == "/estimate/live":
                        self.pending_live.append(data)
                    elif topic == "/sim/truth":
                        self.pending_sim.append(data)
                    elif topic == DYNAMICS_TOPIC:
                        self.dynamics.add(message)
                self._block(bytes(buf), final=True)
                if self.overlay is not None:
                    self._flush_overlay()
            finally:
                for writer in (self.csv, self.overlay):
                    if writer is not None:
                        writer.close()
            if reader.lost:
                self.notes.append(reader.lost)
                self.lost_chunk = reader.lost
            else:
                self.lost_chunk = None
        if self.n == 0:
            raise ReplayError(f"{self.path}: no SAMPLE or SAMPLE_POTS frames in the recorded bytes of /wire/rx")
        self.wall_s = time.perf_counter() - start
        return self._finish()

    def _cut(self, data: bytes, final: bool):
        """(decoded arrays, bytes carried to the next block): cut before the last sample frame."""
        if final:
            return decode_capture_arrays(data), b""
        end = data.rfind(b"\x00") + 1
        arrays = decode_capture_arrays(data[:end])
        last = max((int(t["index"][-1]) for name, t in arrays.tables.items()
                    if name in ("SAMPLE", "SAMPLE_POTS") and len(t["index"])), default=None)
        if last is None or last == 0:
            return None, data
        delims = np.flatnonzero(np.frombuffer(data, dtype=np.uint8, count=end) == 0)
        cut = int(delims[last - 1]) + 1
        return decode_capture_arrays(data[:cut]), data[cut:]

    def _block(self, data: bytes, final: bool) -> bytearray:
        arrays, carry = self._cut(data, final)
        if arrays is None:
            return bytearray(carry)
        samples = decoded_samples(arrays, str(self.path), self.rig, len(data), self.t_offset)
        if samples is None:
            self.crc += arrays.counters.crc
            return bytearray(carry)
        self.t_offset = (int(samples.t_device_us[-1]), int(samples.t_us[-1]))
        if self.t0_us is None:
            self.t0_us = int(samples.t_us[0])
        self._evaluate(samples)
        # the block's transients are freed among the few arrays that live on: without this the
        # freed pages stay resident and RSS grows with the recording (hil.host.heap)
        release_free_heap()
        if self.progress is not None:
            self.progress(self.n)
        return bytearray(carry)

    # --- one block ---------------------------------------------------------------------------

    def _sampling(self, samples: DecodedSamples) -> np.ndarray:
        seq, is_sample, is_truth = frame_sequence(samples)
        t = samples.t_us
        if self.period_us is None:
            self.period_us = float(np.median(np.diff(t))) if t.size > 2 else None
        carried = self.last_frame
        self.last_frame = (int(seq[-1]), bool(is_sample[-1]), bool(is_truth[-1]), int(t[-1]))
        if carried is None:
            return lost_samples_before(seq, is_sample, is_truth, t, self.period_us)
        seq = np.concatenate([[carried[0]], seq])
        is_sample = np.concatenate([[carried[1]], is_sample])
        is_truth = np.concatenate([[carried[2]], is_truth])
        if carried[1]:
            lost = lost_samples_before(seq, is_sample, is_truth, np.concatenate([[carried[3]], t]), self.period_us)
            return lost[1:]
        # a non-sample frame leads: its gap goes to this block's first sample, uncapped by time
        return lost_samples_before(seq, is_sample, is_truth, None, None)

    def _truth(self, samples: DecodedSamples):
        rec = dataclasses.replace(self.recorded, sim_truth=self.pending_sim)
        gt = simulation_truth(samples, rec, self.rig)
        self.pending_sim = []
        if gt is None:
            raise ReplayError(f"{self.path}: no simulation truth recorded (a hardware session); give --video "
                              "or record camera frames")
        if self.truth_tail is not None:
            tail = self.truth_tail
            gt = GroundTruth(gt.kind, np.concatenate([tail.t_us, gt.t_us]), np.concatenate([tail.pose, gt.pose]),
                             np.concatenate([tail.angles, gt.angles]), gt.alignment)
        self.truth_tail = GroundTruth(gt.kind, gt.t_us[-2:], gt.pose[-2:], gt.angles[-2:], gt.alignment)
        self.gt_kind = gt.kind
        pose, angles, lengths, joints = truth_on_samples(self.rig, gt, samples.t_us)
        angles, moving = world_platform_angles(self.rig, samples, angles)
        if moving and MOVING_BASE_NOTE not in self.notes:
            self.notes.append(MOVING_BASE_NOTE)
        return pose, angles, lengths, joints

    def _log_times(self, t_us: np.ndarray) -> np.ndarray:
        known = self.log_times
        out = np.array([known.get(int(t), -1) for t in t_us], dtype=np.int64)
        last = int(t_us[-1])
        self.log_times = {t: v for t, v in known.items() if t > last}
        if np.all(out >= 0):
            return out
        return (self.first_log_ns or 0) + (t_us - self.t0_us) * 1000

    def _evaluate(self, samples: DecodedSamples) -> None:
        cfg, rig, mech = self.config, self.rig, self.mech
        lost = self._sampling(samples)
        run, run_ext, ext, k = self.estimators.run(samples)
        self._check_live(samples, run_ext, ext)
        pose, angles, truth_lengths, joints = self._truth(samples)
        pose, angles = pose_to_edge(mech, pose), np.degrees(angles)
        est = run.by_filter[cfg.filter]
        dead = est.imu_dead[k:]
        self.dead = dead.sum(axis=0) if self.dead is None else self.dead + dead.sum(axis=0)
        if est.nr_status is not None:
            self.nr_invalid = add_invalid_counts(self.nr_invalid,
                                                 {"nr": pose_invalid_counts(est.nr_status[k:], run.poses["nr"])})
        self.missing_truth += int(np.sum(~np.all(np.isfinite(pose), axis=1)))
        names = {"pose_names": self.axes, "angle_names": tuple(est.angle_names),
                 "body_names": tuple(b.name for b in mech.bodies), "length_names": tuple(a.name for a in mech.actuators)}
        self.names = names
        t_s = (samples.t_us - self.t0_us) * 1e-6
        codes = None
        if self.nr_counts is not None and est.nr_converged is not None:
            codes, checked, self.nr_check = nr_status_step(
                mech, t_s, run.lengths_mm, pose_from_edge(mech, run.poses["nr"]), pose_from_edge(mech, pose),
                est.nr_converged[k:], self.nr_check)
            self.nr_counts.add(t_s, codes, checked)
        block = EvaluatedSession(label=self.label, t_s=t_s, truth_pose=pose, truth_angles_deg=angles,
                                 truth_joints_mm=joints, angles_deg=run.angles_deg, poses=run.poses,
                                 lengths_mm=run.lengths_mm, truth_lengths_mm=truth_lengths,
                                 metrics={"source": {"ground_truth": self.gt_kind}}, config_summary="", kind=mech.kind,
                                 **names, nr_status=codes,
                                 nr_residual_mm=None if est.nr_residual_mm is None else est.nr_residual_mm[k:])
        series = self._accumulate(block)
        if self.settings.collect is not None:
            self.settings.collect(run_ext, k, block)
        if self.window_n < self.settings.delay_window:
            self.window.append({"block": block, "lost": lost, "dead": dead, "t_us": samples.t_us})
            self.window_n += samples.t_us.size
        self.lost_total += int(lost.sum()) if self.n else int(lost[1:].sum())
        self.crc += samples.counters.crc
        self.n += samples.t_us.size
        rows = envelope_rows(display_columns(t_s, self.duration_s, self.settings.display_columns), series)
        self.display.append(_rows_of(block, rows))
        self._write(block, samples.t_us)

    def _check_live(self, samples: DecodedSamples, run_ext, ext: DecodedSamples) -> None:
        """The live check of the /estimate/live messages due by this block's last sample, each
        against rows computed with the estimators' whole history: this block's own (not its
        overlap, where they restart) or, for a message the file holds after the next block's
        wire bytes (a live estimator running behind), the previous block's; an older one is
        unmatched."""
        first_t, last_t = int(samples.t_us[0]), int(samples.t_us[-1])
        due = [m for m in self.pending_live if int(m["t_us"]) <= last_t]
        self.pending_live = [m for m in self.pending_live if int(m["t_us"]) > last_t]
        groups = [([m for m in due if int(m["t_us"]) >= first_t], run_ext, ext)]
        late = [m for m in due if int(m["t_us"]) < first_t]
        prev = self._live_prev
        if late and prev is not None:
            groups.append(([m for m in late if int(m["t_us"]) >= prev[2]], prev[0], prev[1]))
            late = [m for m in late if int(m["t_us"]) < prev[2]]
        self.live_too_late += len(late)
        self._live_prev = (run_ext, ext, first_t)
        for messages, r, s in groups:
            if messages:
                self.live.add(compare_live(dataclasses.replace(self.recorded, live_estimates=messages),
                                           self.live_config, r, self.config, self.rig, s))

    def _accumulate(self, block: EvaluatedSession) -> np.ndarray:
        """Feed this block's errors to the statistics; returns them (N, K) for the display."""
        cols = []

        def add(key, values):
            acc = self.stats.get(key)
            if acc is None:
                acc = self.stats[key] = StatsAccumulator(self.settings.exact_limit)
            acc.add(values)
            cols.append(values)

        for method, est in block.poses.items():
            err = pose_error(est, block.truth_pose, self.axes)
            for axis in self.axes:
                add(("pose", method, axis), err[axis])
        for filt, est in block.angles_deg.items():
            err = angle_error_deg(est, block.truth_angles_deg)
            for j, name in enumerate(block.angle_names):
                add(("orientation", filt, name), err[:, j])
        length_err = block.lengths_mm - block.truth_lengths_mm
        for j, leg in enumerate(block.length_names):
            add(("lengths", leg), length_err[:, j])
        return np.column_stack(cols)

    def _write(self, block: EvaluatedSession, t_us: np.ndarray) -> None:
        if self.out_dir is None:
            return
        if self.csv is None:
            if self.prepare_out is not None:
                self.prepare_out()
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self.csv = CsvWriter(self.out_dir / "estimates.csv")
            self.overlay = OverlayWriter(self.out_dir / "estimates.mcap", self.axes)
        self.csv.add(block)
        # the /device/sample messages of a block's last samples may follow its wire bytes in the
        # file: its overlay is written once the next block has been read
        self._flush_overlay()
        self._overlay_pending = (block, t_us)

    def _flush_overlay(self) -> None:
        if self._overlay_pending is not None:
            block, t_us = self._overlay_pending
            self.overlay.add(block, t_us, self._log_times(t_us))
            self._overlay_pending = None

    # --- the whole recording ---------------------------------------------------------------------

    def _finish(self):
        w = {k: [part[k] for part in self.window] for k in ("lost", "dead", "t_us")}
        w = {k: np.concatenate(v) for k, v in w.items()}
        first = _concat_sessions([part["block"] for part in self.window])
        sampling = sampling_stats(w["t_us"], w["lost"], crc_errors=0)
        sampling = dataclasses.replace(sampling, samples=self.n, lost=self.lost_total, crc_errors=int(self.crc))
        period_s = (sampling.mean_period_us or 1e4) * 1e-6
        if self.missing_truth:
            self.notes.append(f"{self.missing_truth} of {self.n} samples have no ground truth nearby "
                              "(excluded from statistics)")
        live = self.live.doc
        if live is not None:
            live["unmatched"] += self.live_too_late
            self.notes.append(f"live estimates ({live['filter']} filter): {live['compared']} compared, "
                              f"max |replayed − live| = {live['max_abs_diff']:.3g}"
                              + (f", {live['validity_differs']} with a pose on one side only" if live["validity_differs"] else ""))
        source = dict(self.source, ground_truth=self.gt_kind, live_check=live)
        # the delays over the first block (the document's layout from the one-pass function)
        metrics = compute_metrics(period_s=period_s, truth_pose=first.truth_pose, truth_angles_deg=first.truth_angles_deg,
                                  angles_deg=first.angles_deg, poses=first.poses, lengths_mm=first.lengths_mm,
                                  truth_lengths_mm=first.truth_lengths_mm, sampling=sampling, source=source,
                                  imu_dead=w["dead"], **self.names)
        for key, acc in self.stats.items():
            section = metrics
            for part in key[:-1]:
                section = section[part]
            section[key[-1]] = acc.result().to_dict()
        metrics["invalid_samples"] = {"imu_dead": {b: int(n) for b, n in zip(self.names["body_names"], self.dead)}}
        if self.nr_invalid is not None:
            metrics["invalid_samples"]["pose"] = self.nr_invalid
        exact = all(acc.exact for acc in self.stats.values())
        metrics["source"]["statistics"] = {"blocks": "streamed", "percentiles": "exact" if exact else "kll",
                                           "exact_limit": self.settings.exact_limit,
                                           "delay_window_samples": int(first.t_s.size)}
        mech = self.mech
        if not mech.planar and "forward_all" in mech.capabilities and all(c.independent for c in mech.pose_coordinates):
            # issue 11's section as hil.host.replay computes it, over the first blocks (its
            # instants and warm starts sample the trajectory; the window is documented)
            metrics["assembly_modes"] = assembly_modes_metrics(
                mech, first.lengths_mm, pose_from_edge(mech, first.truth_pose),
                np.radians(first.angles_deg[self.config.filter]), same_mode_mm=10.0, same_mode_deg=3.0)
            metrics["assembly_modes"]["window_samples"] = int(first.t_s.size)
            self.notes.append(assembly_modes_note(metrics["assembly_modes"]))
        if self.nr_counts is not None and self.nr_counts.samples:
            metrics["nr_status"] = self.nr_counts.section()
            self.notes.append(nr_status_note(metrics["nr_status"]))
        # issue 12 (a long recording made before /sim/dynamics has no section: the
        # recomputation needs every sample's truth at once)
        dynamics = self.dynamics.section(self.n)
        if dynamics is not None:
            metrics["dynamics"] = dynamics
            self.notes.append(dynamics_note(dynamics))
        dead = metrics["invalid_samples"]["imu_dead"]
        if any(dead.values()):
            self.notes.append("dead IMU (registers frozen for " + f"{self.config.dead_imu_hold_s:g} s): "
                              + ", ".join(f"{body} {n} samples" for body, n in dead.items() if n)
                              + " with NaN angles, excluded from statistics")
        note = nr_invalid_note(metrics["invalid_samples"])
        if note:
            self.notes.append(note)
        d = {k: [part[k] for part in self.display] for k in self.display[0]}
        session = EvaluatedSession(
            label=self.label, t_s=_cat(d["t_s"]), truth_pose=_cat(d["truth_pose"]),
            truth_angles_deg=_cat(d["truth_angles_deg"]), truth_joints_mm=_cat(d["truth_joints_mm"]),
            angles_deg={f: _cat([p[f] for p in d["angles_deg"]]) for f in d["angles_deg"][0]},
            poses={m: _cat([p[m] for p in d["poses"]]) for m in d["poses"][0]},
            lengths_mm=_cat(d["lengths_mm"]), truth_lengths_mm=_cat(d["truth_lengths_mm"]), metrics=metrics,
            config_summary="", config_toml=self.config.to_toml(), kind=self.mech.kind, **self.names,
            notes=list(self.notes), display_decimated=True)
        paths = {}
        if self.csv is not None:
            paths = {"estimates_csv": self.csv.path, "overlay_mcap": self.overlay.path}
        return session, paths, sampling


def _concat_sessions(blocks: list[EvaluatedSession]) -> EvaluatedSession:
    if len(blocks) == 1:
        return blocks[0]
    first = blocks[0]
    return dataclasses.replace(
        first, t_s=_cat([b.t_s for b in blocks]), truth_pose=_cat([b.truth_pose for b in blocks]),
        truth_angles_deg=_cat([b.truth_angles_deg for b in blocks]),
        truth_joints_mm=_cat([b.truth_joints_mm for b in blocks]),
        angles_deg={f: _cat([b.angles_deg[f] for b in blocks]) for f in first.angles_deg},
        poses={m: _cat([b.poses[m] for b in blocks]) for m in first.poses},
        lengths_mm=_cat([b.lengths_mm for b in blocks]), truth_lengths_mm=_cat([b.truth_lengths_mm for b in blocks]))


def _rows_of(block: EvaluatedSession, rows) -> dict:
    return {"t_s": block.t_s[rows], "truth_pose": block.truth_pose[rows], "truth_angles_deg": block.truth_angles_deg[rows],
            "truth_joints_mm": block.truth_joints_mm[rows],
            "angles_deg": {f: a[rows] for f, a in block.angles_deg.items()},
            "poses": {m: p[rows] for m, p in block.poses.items()},
            "lengths_mm": block.lengths_mm[rows], "truth_lengths_mm": block.truth_lengths_mm[rows]}
