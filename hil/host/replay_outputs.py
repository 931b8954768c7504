"""Replay's per-sample outputs of an EvaluatedSession: estimates.csv and the estimates.mcap that
Foxglove overlays on the recording (layout: docs/metrics.md). Columns, topics and schemas follow
the session's kind: its pose coordinates' edge names and its body angles; the planar 3-RPR's are
x_mm, y_mm, gamma_deg and leg1..leg3, platform, as they have always been."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hil import __version__
from hil.core.evaluation.errors import POSE_AXES, angle_error_deg, pose_error
from hil.core.evaluation.paper_claims import with_paper_comparison
from hil.host.mcap_batch import add_messages
from hil.host.mcap_writer import compact_writer


def _numbers(values) -> list[str]:
    """JSON text of each value of a column: json.dumps's float text, null where not finite."""
    v = np.asarray(values, dtype=float)
    return [repr(x) if ok else "null" for x, ok in zip(v.tolist(), np.isfinite(v).tolist())]


def _arrays(values) -> list[str]:
    """JSON text of each row of an (N, K) array: [a,b,...]."""
    v = np.asarray(values, dtype=float)
    flat = _numbers(v.ravel())
    k = v.shape[1] if v.ndim == 2 else 1
    return ["[" + ",".join(flat[i:i + k]) + "]" for i in range(0, len(flat), k)]


def _constant(text: str, n: int) -> list[str]:
    return [json.dumps(text)] * n


def _objects(t_us, fields) -> list[bytes]:
    """Each row's JSON object {"t_us": ..., then `fields` in order}, encoded."""
    keys = [json.dumps(k) + ":" for k, _ in fields]
    columns = [c for _, c in fields]
    out = []
    for i, t in enumerate(np.asarray(t_us, dtype=np.int64).tolist()):
        out.append(('{"t_us":' + str(t) + "," + ",".join(k + c[i] for k, c in zip(keys, columns)) + "}").encode())
    return out


def csv_columns(session) -> tuple[list[str], np.ndarray]:
    """Per-sample table of estimates and errors of an EvaluatedSession: (header, (N, K) values).
    Columns follow the kind: `truth_<pose edge name>`, `truth_<body angle>_deg` (e.g.
    `truth_leg1.u1_deg` on a U-joint leg), per filter and method the estimates and their
    `err_` columns, then per actuator the lengths."""
    axes, angles = session.pose_names, session.angle_names
    names: list[str] = ["t_s", *(f"truth_{a}" for a in axes)]
    cols: list[np.ndarray] = [session.t_s, *session.truth_pose.T]
    names += [f"truth_{imu}_deg" for imu in angles]
    cols += list(session.truth_angles_deg.T)
    for filt, est in session.angles_deg.items():
        err = angle_error_deg(est, session.truth_angles_deg)
        names += [f"{filt}_{imu}_deg" for imu in angles] + [f"err_{filt}_{imu}_deg" for imu in angles]
        cols += list(est.T) + list(err.T)
    for method, est in session.poses.items():
        err = pose_error(est, session.truth_pose, axes)
        names += [f"{method}_{a}" for a in axes] + [f"err_{method}_{a}" for a in axes]
        cols += list(est.T) + [err[a] for a in axes]
    for k, leg in enumerate(session.length_names):
        names += [f"length_{leg}_mm", f"truth_length_{leg}_mm", f"err_length_{leg}_mm"]
        cols += [session.lengths_mm[:, k], session.truth_lengths_mm[:, k],
                 session.lengths_mm[:, k] - session.truth_lengths_mm[:, k]]
    return names, np.column_stack(cols)


class CsvWriter:
    """estimates.csv written block by block as replay computes it (the header with the first)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._stream = open(self.path, "w", encoding="utf-8", newline="")
        self._header = True

    def add(self, session) -> None:
        names, values = csv_columns(session)
        # 10 significant digits: enough to compare replayed and live numbers sample for sample.
        np.savetxt(self._stream, values, delimiter=",", header=",".join(names) if self._header else "",
                   comments="", fmt="%.10g")
        self._header = False

    def close(self) -> Path:
        self._stream.close()
        return self.path


def write_csv(session, path: Path) -> Path:
    writer = CsvWriter(path)
    try:
        writer.add(session)
    finally:
        writer.close()
    return path


def overlay_schemas(axes=POSE_AXES) -> dict:
    """The overlay topics' JSON schemas for a kind's pose edge names (the planar x/y/γ by
    default); `angle_deg` / `error_deg` / `length_error_mm` are in body-angle / actuator order."""
    num = {"type": ["number", "null"]}
    return {
        "hil.ReplayPose": {
            "type": "object",
            "properties": {k: num for k in (*axes, *(f"err_{a}" for a in axes))}
            | {"t_us": {"type": "integer"}, "method": {"type": "string"}},
        },
        "hil.ReplayOrientation": {
            "type": "object",
            "properties": {"t_us": {"type": "integer"}, "filter": {"type": "string"},
                           "angle_deg": {"type": "array"}, "error_deg": {"type": "array"}},
        },
        "hil.ReplayTruth": {
            "type": "object",
            "properties": {"t_us": {"type": "integer"}, "kind": {"type": "string"}}
            | {a: num for a in axes} | {"angle_deg": {"type": "array"}, "length_error_mm": {"type": "array"}},
        },
    }


OVERLAY_SCHEMAS = overlay_schemas()


class OverlayWriter:
    """estimates.mcap written block by block: estimates and errors at the recorded samples' log
    times, so Foxglove shows them on the recording's timeline when both files are opened together.
    The chunk index is kept compact (hil.host.mcap_writer), so memory does not grow with length."""

    def __init__(self, path: Path, pose_names):
        from mcap.writer import CompressionType

        self.path = Path(path)
        self._stream = open(self.path, "wb")
        self._writer = compact_writer(self._stream, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"parallel-hil {__version__} replay")
        self._axes = tuple(pose_names)
        self._schema_ids = {name: self._writer.register_schema(name, "jsonschema",
                                                               json.dumps({"title": name, **s}).encode())
                            for name, s in overlay_schemas(self._axes).items()}
        self._channels: dict[str, int] = {}
        self._seq = 0

    def _channel(self, topic: str, schema: str) -> int:
        if topic not in self._channels:
            self._channels[topic] = self._writer.register_channel(topic, "json", self._schema_ids[schema])
        return self._channels[topic]

    def add(self, session, t_us: np.ndarray, log_time_ns: np.ndarray) -> None:
        writer, axes = self._writer, self._axes
        pose_err = {m: pose_error(est, session.truth_pose, axes) for m, est in session.poses.items()}
        angle_err = {f: angle_error_deg(est, session.truth_angles_deg) for f, est in session.angles_deg.items()}
        length_err = session.lengths_mm - session.truth_lengths_mm
        kind = session.ground_truth_kind
        # Each topic's JSON text for the whole block, built column by column: the same text as
        # json.dumps of each message (keys in the same order, floats by repr, null for NaN),
        # without building a dict per message.
        texts = [(self._channel("/replay/truth", "hil.ReplayTruth"), _objects(t_us, [
            ("kind", _constant(kind, t_us.size)), *((a, _numbers(session.truth_pose[:, k])) for k, a in enumerate(axes)),
            ("angle_deg", _arrays(session.truth_angles_deg)), ("length_error_mm", _arrays(length_err))]))]
        for method, est in session.poses.items():
            e = pose_err[method]
            texts.append((self._channel(f"/replay/pose/{method}", "hil.ReplayPose"), _objects(t_us, [
                ("method", _constant(method, t_us.size)), *((a, _numbers(est[:, k])) for k, a in enumerate(axes)),
                *((f"err_{a}", _numbers(e[a])) for a in axes)])))
        for filt, est in session.angles_deg.items():
            texts.append((self._channel(f"/replay/orientation/{filt}", "hil.ReplayOrientation"), _objects(t_us, [
                ("filter", _constant(filt, t_us.size)), ("angle_deg", _arrays(est)),
                ("error_deg", _arrays(angle_err[filt]))])))
        seq = self._seq
        logs, pubs = np.asarray(log_time_ns, dtype=np.int64).tolist(), (np.asarray(t_us, dtype=np.int64) * 1000).tolist()

        def messages():
            s = seq
            for i, (log_ns, pub_ns) in enumerate(zip(logs, pubs)):
                for channel, text in texts:
                    yield channel, log_ns, pub_ns, s & 0xFFFFFFFF, text[i]
                    s += 1

        add_messages(writer, messages())
        self._seq = seq + len(logs) * len(texts)

    def close(self) -> Path:
        try:
            self._writer.finish()
        finally:
            self._stream.close()
        return self.path


def write_overlay_mcap(session, t_us: np.ndarray, log_time_ns: np.ndarray, path: Path) -> Path:
    """The overlay MCAP of a whole EvaluatedSession (OverlayWriter with one block)."""
    writer = OverlayWriter(path, session.pose_names)
    try:
        writer.add(session, t_us, log_time_ns)
    finally:
        writer.close()
    return path


def write_replay_outputs(result, out_dir) -> dict[str, Path]:
    """estimates.csv, estimates.mcap (Foxglove overlay) and metrics.json of a
    hil.host.replay.ReplayResult into `out_dir`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if getattr(result, "written", None):
        paths = dict(result.written)  # a streaming replay wrote them block by block
    else:
        paths = {
            "estimates_csv": write_csv(result.session, out / "estimates.csv"),
            "overlay_mcap": write_overlay_mcap(result.session, result.samples.t_us, result.log_time_ns,
                                               out / "estimates.mcap"),
        }
    metrics_path = out / "metrics.json"
    metrics = with_paper_comparison(result.session.metrics, result.session.kind)  # issue 15, item 3
    metrics_path.write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    paths["metrics"] = metrics_path
    return paths
