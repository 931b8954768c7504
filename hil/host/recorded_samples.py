"""The samples of a recording, decoded from its recorded received wire bytes (`/wire/rx`) with
the bulk decoder the live session's decoder is tested equal to, and their sampling statistics
(Table 2: rate, lost samples, CRC errors) and recording log times."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_proto import decode_capture_arrays
from firmware_proto.samples import SAMPLE_NAMES, sample_columns
from hil.core.evaluation.sampling import lost_samples_before, sampling_stats
from hil.host.device_time import unwrap_u32
from hil.host.recorded import RecordedMessages, ReplayError


@dataclass
class DecodedSamples:
    """Sample frames (SAMPLE, and SAMPLE_POTS as SAMPLEs without valid IMUs) decoded from the
    recorded received bytes."""

    t_us: np.ndarray  # (N,) int64, unwrapped device time
    t_device_us: np.ndarray  # (N,) as on the wire (u32)
    seq: np.ndarray  # (N,) frame sequence numbers
    imu_raw: np.ndarray  # (N, 6·n_imu) int16 registers, per IMU accel xyz then gyro xyz (0 for SAMPLE_POTS)
    pot_raw: np.ndarray  # (N, n_act)
    drive: np.ndarray  # (N, n_act)
    state: np.ndarray  # (N,)
    counters: object  # firmware_proto.Counters of the whole capture
    tables: dict  # every decoded message table (SIM_TRUTH, ONBOARD, ...)


def decode_samples(rx_bytes: bytes, source: str = "<recording>", rig=None) -> DecodedSamples:
    """Decode every frame of the recorded received byte stream with the bulk decoder.

    The arrays are sized by the recorded counts (protocol 2.0), or by `rig`'s IMUs and
    actuators when given, which the recorded counts must then match (ReplayError naming both).
    Corrupted frames are counted in `counters` (the sampling table reports them), never raised.
    """
    samples = decoded_samples(decode_capture_arrays(rx_bytes), source, rig, len(rx_bytes))
    if samples is None:
        raise ReplayError(f"{source}: no SAMPLE or SAMPLE_POTS frames in the {len(rx_bytes)} recorded bytes of /wire/rx")
    return samples


def decoded_samples(arrays, source: str, rig, n_bytes: int, t_offset=None) -> DecodedSamples | None:
    """The DecodedSamples of bulk-decoded `arrays` (None without any sample frame). `t_offset`:
    (device u32, unwrapped) time of the last sample before these, so a recording decoded in
    blocks unwraps its device time exactly as one pass does."""
    table = sample_columns(arrays.tables, None if rig is None else len(rig.imus))
    if table is None:
        return None
    if rig is not None:
        sent_imus = table["n_imu"][table["has_imu"]]
        bad_imu = sent_imus[sent_imus != len(rig.imus)]
        bad_act = table["n_act"][table["n_act"] != len(rig.actuators)]
        if len(bad_imu) or len(bad_act):
            raise ReplayError(
                f"{source}: recorded samples carry {int(bad_imu[0]) if len(bad_imu) else len(rig.imus)} IMUs and "
                f"{int(bad_act[0]) if len(bad_act) else len(rig.actuators)} actuators; the recorded rig has "
                f"{len(rig.imus)} and {len(rig.actuators)}")
    t_dev = table["t_us"]
    if t_offset is None:
        t_us = unwrap_u32(t_dev)
    else:
        last_dev, last_us = t_offset
        t_us = unwrap_u32(np.concatenate([[last_dev], t_dev]))[1:] + (last_us - last_dev)
    return DecodedSamples(
        t_us=t_us,
        t_device_us=t_dev,
        seq=table["seq"],
        imu_raw=table["imu"],
        pot_raw=table["pot"],
        drive=table["drive"],
        state=table["state"],
        counters=arrays.counters,
        tables=arrays.tables,
    )


def session_sampling(samples: DecodedSamples, period_us=None):
    """Table 2 statistics of the decoded samples: rate, lost samples, CRC errors.
    `period_us`: the session's configured sample period, when the recording says."""
    all_seq, is_sample, is_truth = frame_sequence(samples)
    lost_before = lost_samples_before(all_seq, is_sample, is_truth, samples.t_us, period_us)
    return sampling_stats(samples.t_us, lost_before, crc_errors=samples.counters.crc)


def frame_sequence(samples: DecodedSamples):
    """Sequence numbers of all accepted device frames in wire order, and which are samples
    (SAMPLE or SAMPLE_POTS) and which SIM_TRUTH."""
    idx, seq, names = [], [], []
    for name, table in samples.tables.items():
        idx.append(np.asarray(table["index"], dtype=np.int64))
        seq.append(np.asarray(table["seq"], dtype=np.int64))
        names.append(np.full(len(table["index"]), name))
    idx, seq, names = np.concatenate(idx), np.concatenate(seq), np.concatenate(names)
    order = np.argsort(idx, kind="stable")
    return seq[order], np.isin(names[order], SAMPLE_NAMES), names[order] == "SIM_TRUTH"


def sample_log_times(recorded: RecordedMessages, samples: DecodedSamples) -> np.ndarray:
    """Recording log time of each replayed sample: from /device/sample, else device time
    shifted to the recording's first log time."""
    if recorded.sample_log_time_ns:
        known = dict(recorded.sample_log_time_ns)
        out = np.array([known.get(int(t), -1) for t in samples.t_us], dtype=np.int64)
        if np.all(out >= 0):
            return out
    base = recorded.sample_log_time_ns[0][1] if recorded.sample_log_time_ns else 0
    return base + (samples.t_us - samples.t_us[0]) * 1000
