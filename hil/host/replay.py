"""Replay: re-run every estimator on a recorded session and evaluate it against ground truth.

Samples are decoded from the recorded raw wire bytes (`/wire/rx`) with the same decoder the
live session used, converted with the rig recorded in the file, and run through the same
estimators (`hil.core.estimation`) with the given configuration. Ground truth comes from, in order
of preference unless told otherwise: a video file given on the command line, the camera frames
recorded in the session (both through `vision.pipeline`), or the simulation truth of an
emulated session. The outputs say which one was used.

Units: ground truth is a pose in the kind's pose coordinates in the core's mm + rad (and body
angles in rad) from the moment it is read: `simulation_truth` converts SIM_TRUTH's and
/sim/truth's degrees, `optical_truth` vision's degrees, each with `pose_from_edge`. Replay
converts back once, with `pose_to_edge`, where it builds the EvaluatedSession (the edge form of
the CSV, the overlay MCAP, metrics.json and the report), whose columns are the kind's edge names.

This module is the orchestration (`replay_session`); each step is a module of its own: reading
the recording (hil.host.recorded), decoding its samples (hil.host.recorded_samples), ground
truth (hil.host.truth, its camera clock by hil.host.alignment), the estimators
(hil.host.replay_estimators), the live-versus-replay check (hil.host.live_check) and the
outputs (hil.host.replay_outputs).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil import __version__
from hil.core.estimation.chain import skipped_estimators
from hil.core.estimation.config import EstimatorConfig, defaults_origin
from hil.core.evaluation.evaluated import EvaluatedSession
from hil.core.evaluation.assembly_modes import assembly_modes_metrics, assembly_modes_note
from hil.core.evaluation.metrics import compute_metrics, nr_invalid_note, nr_pose_status
from hil.core.evaluation.nr_track import nr_status, nr_status_metrics, nr_status_note
from hil.core.kinematics.interface import pose_from_edge, pose_names, pose_to_edge
from hil.core.rig import loads_rig
from hil.host.base_truth import MOVING_BASE_NOTE, world_platform_angles
from hil.host.live_check import compare_live
from hil.host.recorded import ReplayError, json_metadata, read_header, read_recording, recorded_estimator_config
from hil.host.recorded_samples import DecodedSamples, decode_samples, sample_log_times, session_sampling
from hil.host.replay_dynamics import dynamics_note, dynamics_section
from hil.host.replay_rig import checked_replay_rig, rig_record
from hil.host.replay_estimators import EstimatorRun, config_summary, platform_angle_column, run_estimators
from hil.host.replay_stream import StreamingReplay, StreamSettings
from hil.host.truth import (GroundTruth, load_calibration, optical_truth, optical_truth_measures, simulation_truth,
                            truth_on_samples)


@dataclass
class ReplayResult:
    session: object  # hil.core.evaluation.evaluated.EvaluatedSession
    samples: DecodedSamples
    truth: GroundTruth
    estimates: EstimatorRun
    config: object  # EstimatorConfig
    log_time_ns: np.ndarray  # (N,) recording log time of each sample (for the overlay MCAP)
    live_check: dict | None
    notes: list[str]
    written: dict | None = None  # outputs a streaming replay wrote as it went (estimates CSV, overlay)


# A recording of more samples than this is replayed in blocks (hil.host.replay_stream): its
# memory stays that of one block. Shorter ones run in one pass, as they always have.
STREAM_MIN_SAMPLES = 16_000


def replay_session(path, *, video=None, config_path=None, truth: str = "auto", label: str | None = None,
                   calibration_path=None, console=None, trust_metadata: bool = False,
                   min_alignment_correlation: float | None = None, out_dir=None, prepare_out=None,
                   stream: bool | None = False, stream_settings: StreamSettings | None = None,
                   rig_path=None) -> ReplayResult:
    """Decode, estimate, find ground truth and evaluate one recording. `trust_metadata`: use the
    recorded metadata even if it does not match its digests. `min_alignment_correlation`: a
    --video whose clock alignment peaks lower is refused (default vision.timesync's).

    A recording of more than STREAM_MIN_SAMPLES samples with simulation truth is replayed in
    blocks when `stream` is None (True forces it; False, the default, is one pass for callers
    that need every sample's arrays: tune, calibrate), writing estimates.csv and estimates.mcap into
    `out_dir` as it goes (after calling `prepare_out`); its result's arrays are the decimated
    display rows and its metrics come from the accumulated statistics. `rig_path`: evaluate with
    that rig file instead of the recorded one (hil.host.replay_rig: it must have the same shape)."""
    path = Path(path)
    header = read_header(path, trust_metadata=trust_metadata)
    rig = loads_rig(header.metadata["rig"]["toml"], f"{path} metadata rig")
    if rig_path is not None:
        rig = checked_replay_rig(rig, rig_path, path)
    notes: list[str] = list(skipped_estimators(rig.mechanism))
    live_config = recorded_estimator_config(header, rig)
    if config_path is not None:
        config = EstimatorConfig.load(config_path, rig)
        origin = str(config_path)
    else:
        defaults = f"defaults ({defaults_origin(rig.mechanism.kind)})"
        config, origin = (live_config, "the recorded live configuration") if live_config else (EstimatorConfig.for_rig(rig), defaults)
    counts = header.topic_counts or {}
    frames_recorded = counts.get("/camera/image", 0) > 0
    simulated = video is None and (truth == "simulation" or (
        truth == "auto" and not (frames_recorded and optical_truth_measures(rig))))
    n_samples = counts.get("/device/sample", 0)
    if simulated and (stream or (stream is None and n_samples > STREAM_MIN_SAMPLES)):
        return _replay_streaming(header, rig, config, origin, live_config, label=label, console=console,
                                 out_dir=out_dir, prepare_out=prepare_out, settings=stream_settings or StreamSettings())
    want_frames = video is None and truth in ("auto", "frames")
    # the metadata was verified above: not twice (nor its warnings)
    recorded = read_recording(path, with_frames=want_frames, trust_metadata=True)
    if recorded.lost:
        _warn_lost(recorded.lost, console)
        notes.append(recorded.lost)
    samples = decode_samples(recorded.rx_bytes, str(path), rig)
    run = run_estimators(rig, config, samples)

    sim = simulation_truth(samples, recorded, rig)
    mech = rig.mechanism
    if truth == "auto":
        # a kind the camera cannot measure falls back to simulation truth
        truth = "video" if video is not None else (
            "frames" if recorded.frames and optical_truth_measures(rig) else "simulation")
    if truth in ("video", "frames"):
        if truth == "video" and video is None:
            raise ReplayError(f"{path}: --truth video needs --video")
        calibration = None
        if calibration_path is not None:
            calibration = load_calibration(calibration_path)
        gt = optical_truth(recorded, rig, samples, video=video if truth == "video" else None,
                           calibration=calibration, platform_rate_dps=run.rate_dps[:, platform_angle_column(mech)],
                           console=console,
                           min_correlation=min_alignment_correlation)
    else:
        if sim is None:
            raise ReplayError(f"{path}: no simulation truth recorded (a hardware session); give --video or record camera frames")
        gt = sim
    pose, angles, truth_lengths, joints = truth_on_samples(rig, gt, samples.t_us)
    if gt.kind == "simulation":
        angles, moving = world_platform_angles(rig, samples, angles)
        notes += [MOVING_BASE_NOTE] if moving else []
    # the one conversion to the edge form of every output (CSV, overlay, metrics.json, report)
    pose, angles = pose_to_edge(mech, pose), np.degrees(angles)
    axes = pose_names(mech)
    est = run.by_filter[config.filter]
    names = {"pose_names": axes, "angle_names": tuple(est.angle_names), "body_names": tuple(b.name for b in mech.bodies),
             "length_names": tuple(a.name for a in mech.actuators)}
    missing = int(np.sum(~np.all(np.isfinite(pose), axis=1)))
    if missing:
        notes.append(f"{missing} of {samples.t_us.size} samples have no ground truth nearby (excluded from statistics)")

    session_conf = json_metadata(recorded, "session", "configuration") or {}
    period = session_conf.get("period_us") if isinstance(session_conf, dict) else None
    sampling = session_sampling(samples, period if isinstance(period, (int, float)) and period > 0 else None)
    period_s = (sampling.mean_period_us or 1e4) * 1e-6
    live = compare_live(recorded, live_config, run, config, rig, samples)
    if live is not None:
        notes.append(f"live estimates ({live['filter']} filter): {live['compared']} compared, "
                     f"max |replayed − live| = {live['max_abs_diff']:.3g}"
                     + (f", {live['validity_differs']} with a pose on one side only" if live["validity_differs"] else ""))
    work_mode = session_conf.get("work_mode") if isinstance(session_conf, dict) else None
    source = _source(path, gt.kind, gt.alignment, video, origin, config, recorded, rig, work_mode, live)
    metrics = compute_metrics(period_s=period_s, truth_pose=pose, truth_angles_deg=angles, angles_deg=run.angles_deg,
                              poses=run.poses, lengths_mm=run.lengths_mm, truth_lengths_mm=truth_lengths,
                              sampling=sampling, source=source, imu_dead=est.imu_dead,
                              pose_status=nr_pose_status(est), **names)
    if not mech.planar and "forward_all" in mech.capabilities and all(c.independent for c in mech.pose_coordinates):
        # issue 11: the real modes along the trajectory, and NR vs the orientation-based pose
        # warm-started from a wrong one (the potentiometer lengths, the configured filter's angles);
        # spatial kinds with six free coordinates (a constrained kind's sessions come later)
        metrics["assembly_modes"] = assembly_modes_metrics(
            mech, run.lengths_mm, pose_from_edge(mech, pose), np.radians(run.angles_deg[config.filter]),
            same_mode_mm=10.0, same_mode_deg=3.0)
        notes.append(assembly_modes_note(metrics["assembly_modes"]))
    nr_codes = None
    if mech.planar and "forward_all" in mech.capabilities and est.nr_converged is not None:
        # issue 15, item 8: where NR did not converge or left the truth's assembly mode
        t_s = (samples.t_us - samples.t_us[0]) * 1e-6
        nr_codes, checked = nr_status(mech, t_s, run.lengths_mm, pose_from_edge(mech, run.poses["nr"]),
                                      pose_from_edge(mech, pose), est.nr_converged)
        metrics["nr_status"] = nr_status_metrics(t_s, nr_codes, checked)
        notes.append(nr_status_note(metrics["nr_status"]))
    # issue 12: the actuator forces the commanded motion needed and the true motion took
    # (the recomputation needs the plant's own motion: the simulation truth; recorded forces need neither)
    dynamics = dynamics_section(path, rig, samples.t_us, pose_from_edge(mech, pose), samples.t_device_us,
                                recompute=gt.kind == "simulation")
    if dynamics is not None:
        metrics["dynamics"] = dynamics
        notes.append(dynamics_note(dynamics))
    dead = metrics["invalid_samples"]["imu_dead"]
    if any(dead.values()):
        notes.append("dead IMU (registers frozen for " + f"{config.dead_imu_hold_s:g} s): "
                     + ", ".join(f"{body} {n} samples" for body, n in dead.items() if n)
                     + " with NaN angles, excluded from statistics")
    note = nr_invalid_note(metrics["invalid_samples"])
    if note:
        notes.append(note)
    summary = config_summary(config, origin, axes)
    session = EvaluatedSession(label=label or path.stem, t_s=(samples.t_us - samples.t_us[0]) * 1e-6, truth_pose=pose,
                               truth_angles_deg=angles, truth_joints_mm=joints, angles_deg=run.angles_deg,
                               poses=run.poses, lengths_mm=run.lengths_mm, truth_lengths_mm=truth_lengths,
                               metrics=metrics, config_summary=summary, config_toml=config.to_toml(), kind=mech.kind,
                               **names,
                               work_mode=work_mode, notes=list(notes), nr_status=nr_codes,
                               nr_residual_mm=est.nr_residual_mm)
    return ReplayResult(session, samples, gt, run, config, sample_log_times(recorded, samples), live, notes)


def _source(path, gt_kind, alignment, video, origin, config, recorded, rig, work_mode, live) -> dict:
    return {
        "session": str(path),
        "ground_truth": gt_kind,
        "ground_truth_alignment": alignment,
        "video": str(video) if video is not None else None,
        "configuration": {"origin": origin, "toml": config.to_toml()},
        "software_version": __version__,
        "recorded_software": recorded.metadata.get("session", {}).get("software"),
        "rig": rig.rig_id,
        "rig_file": rig_record(rig),
        "work_mode": work_mode,
        "live_check": live,
    }


def _replay_streaming(header, rig, config, origin, live_config, *, label, console, out_dir, prepare_out,
                      settings) -> ReplayResult:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    session_conf = json_metadata(header, "session", "configuration") or {}
    period = session_conf.get("period_us") if isinstance(session_conf, dict) else None
    period = period if isinstance(period, (int, float)) and period > 0 else None
    work_mode = session_conf.get("work_mode") if isinstance(session_conf, dict) else None
    notes: list[str] = list(skipped_estimators(rig.mechanism))
    source = _source(header.path, "simulation", {"method": "same device clock"}, None, origin, config, header, rig,
                     work_mode, None)
    total = (header.topic_counts or {}).get("/device/sample") or None
    with Progress(TextColumn("replay"), BarColumn(), MofNCompleteColumn(), TextColumn("samples"),
                  TextColumn("{task.fields[rate]:,.0f} samples/s"), TextColumn("ETA"), TimeRemainingColumn(),
                  console=console, transient=True, disable=console is None) as progress:
        task = progress.add_task("samples", total=total, rate=0.0)
        start = time.perf_counter()

        def on_block(done: int) -> None:
            progress.update(task, completed=done, rate=done / max(time.perf_counter() - start, 1e-9))

        replay = StreamingReplay(header, rig, config, live_config, out_dir=out_dir, label=label, source=source,
                                 notes=notes, prepare_out=prepare_out, progress=on_block, settings=settings,
                                 period_us=period)
        session, paths, _sampling = replay.run()
    if replay.lost_chunk:
        _warn_lost(replay.lost_chunk, console)
    session.config_summary = config_summary(config, origin, pose_names(rig.mechanism))
    session.work_mode = work_mode
    empty = np.empty(0)
    return ReplayResult(session, None, None, None, config, empty, session.metrics["source"]["live_check"], notes,
                        written=paths)


def _warn_lost(line: str, console) -> None:
    """The one-line warning of a recording replayed up to its damaged last chunk."""
    print(f"hil: warning: {line}", file=sys.stderr)
