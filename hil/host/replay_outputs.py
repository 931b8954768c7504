"""Replay's per-sample outputs of an EvaluatedSession: estimates.csv and the estimates.mcap that
Foxglove overlays on the recording (layout: docs/metrics.md). Columns, topics and schemas follow
the session's kind: its pose coordinates' edge names and its body angles; the planar 3-RPR's are
x_mm, y_mm, gamma_deg and leg1..leg3, platform, as they have always been."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import orjson

from hil import __version__
from hil.core.evaluation.errors import POSE_AXES, angle_error_deg, pose_error
from hil.core.evaluation.paper_claims import with_paper_comparison
from hil.host.mcap_batch import BatchWriter, add_message_arrays
from hil.host.mcap_writer import compact_writer


def _tokens(values) -> np.ndarray:
    """The JSON text of each value, in an object array of `values`' shape: json.dumps's float
    text (the shortest repr that reads back to the same double), null where not finite.

    orjson writes the numbers of the whole array in one call (some 50 ns a number, against 1 µs
    for repr in a Python loop); its text differs from repr only below 1e-4 in magnitude, where repr
    switches to the exponent form (1e-05, 2.5e-07; orjson 0.00001, 2.5e-7): those few are
    rewritten by repr, so the text stays json.dumps's byte for byte (tested)."""
    v = np.ascontiguousarray(values, dtype=float)
    out = np.empty(v.shape, dtype=object)
    if v.size == 0:
        return out
    flat = v.ravel()
    text = orjson.dumps(flat, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1].split(b",")
    with np.errstate(invalid="ignore"):
        tiny = np.flatnonzero((np.abs(flat) < 1e-4) & (flat != 0.0))
    for i in tiny.tolist():
        text[i] = repr(float(flat[i])).encode()
    out.reshape(-1)[:] = text
    return out


def _row_texts(values) -> np.ndarray:
    """Each row of an (N, K) array as the text between the brackets of its JSON array, "a,b,...":
    one piece a row (orjson's rows, those with a number below 1e-4 rewritten as `_tokens`)."""
    v = np.ascontiguousarray(values, dtype=float).reshape(len(values), -1)
    out = np.empty(v.shape[0], dtype=object)
    if v.shape[0] == 0:
        return out
    if v.shape[1] == 0:
        out[:] = b""
        return out
    rows = orjson.dumps(v, option=orjson.OPT_SERIALIZE_NUMPY)[2:-2].split(b"],[")
    with np.errstate(invalid="ignore"):
        tiny = np.flatnonzero(((np.abs(v) < 1e-4) & (v != 0.0)).any(axis=1))
    for i in tiny.tolist():
        rows[i] = b",".join(_tokens(v[i]).tolist())
    out[:] = rows
    return out


def _integers(values) -> np.ndarray:
    v = np.ascontiguousarray(values, dtype=np.int64)
    out = np.empty(v.shape, dtype=object)
    if v.size:
        out[:] = orjson.dumps(v, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1].split(b",")
    return out


class _Objects:
    """The JSON objects of a block's messages, one per row, built column by column: constant
    text (keys, punctuation, a topic's fixed strings) and per-row number text, joined once."""

    def __init__(self, t_us):
        self.n = len(t_us)
        self.parts: list = [b'{"t_us":', _integers(t_us)]

    def _const(self, text: bytes) -> None:
        if isinstance(self.parts[-1], bytes):
            self.parts[-1] += text
        else:
            self.parts.append(text)

    def string(self, key: str, value: str) -> "_Objects":
        self._const(("," + json.dumps(key) + ":" + json.dumps(value)).encode())
        return self

    def number(self, key: str, tokens) -> "_Objects":
        self._const(("," + json.dumps(key) + ":").encode())
        self.parts.append(tokens)
        return self

    def array(self, key: str, values) -> "_Objects":
        """An (N, K) array as each row's JSON array [a,b,...]."""
        self._const(("," + json.dumps(key) + ":[").encode())
        self.parts.append(_row_texts(values))
        self._const(b"]")
        return self

    def encoded(self) -> list[bytes]:
        """Each row's object, encoded: every piece of every row joined in one call, then cut at
        the newline that ends each row (JSON text has no raw newline)."""
        if self.n == 0:
            return []
        self._const(b"}\n")
        table = np.empty((self.n, len(self.parts)), dtype=object)
        for j, part in enumerate(self.parts):
            table[:, j] = part
        return b"".join(table.ravel().tolist()).split(b"\n")[:-1]


def csv_columns(session) -> tuple[list[str], np.ndarray]:
    """Per-sample table of estimates and errors of an EvaluatedSession: (header, (N, K) values).
    Columns follow the kind: `truth_<pose edge name>`, `truth_<body angle>_deg` (e.g.
    `truth_leg1.u1_deg` on a U-joint leg), per filter and method the estimates and their
    `err_` columns, then per actuator the lengths, then NR's status code and length residual
    (mm) where replay has them."""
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
    if session.nr_status is not None:  # hil.core.evaluation.nr_track's codes (metrics.json nr_status.codes)
        names.append("nr_status")
        cols.append(session.nr_status)
    if session.nr_residual_mm is not None:
        names.append("nr_residual_mm")
        cols.append(session.nr_residual_mm)
    return names, np.column_stack(cols)


OVERLAY_BATCH = 4096  # samples whose CSV rows or overlay text are built at once


def csv_text(values) -> str:
    """CSV rows of an (N, K) array: each number as the shortest text that reads back to the same
    double (orjson's, the whole block in one call: savetxt's "%.10g" cost 40 µs a sample, a third
    of a replay, and rounded to 10 digits), `nan` where a value does not exist."""
    v = np.ascontiguousarray(values, dtype=float)
    if v.size == 0:
        return "\n" * v.shape[0]
    text = orjson.dumps(v, option=orjson.OPT_SERIALIZE_NUMPY)[2:-2].replace(b"],[", b"\n").replace(b"null", b"nan")
    out = text.decode("ascii") + "\n"
    if np.isinf(v).any():  # orjson writes an infinity as null too: those rows by repr
        lines = out.split("\n")
        for i in np.flatnonzero(np.isinf(v).any(axis=1)).tolist():
            lines[i] = ",".join("nan" if x != x else repr(x) for x in v[i].tolist())
        out = "\n".join(lines)
    return out


class CsvWriter:
    """estimates.csv written block by block as replay computes it (the header with the first)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._stream = open(self.path, "w", encoding="utf-8", newline="")
        self._header = True

    def add(self, session) -> None:
        names, values = csv_columns(session)
        if self._header:
            self._stream.write(",".join(names) + "\n")
            self._header = False
        for lo in range(0, values.shape[0], OVERLAY_BATCH):  # a few MB of text at a time
            self._stream.write(csv_text(values[lo:lo + OVERLAY_BATCH]))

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


def _rows(session, rows) -> dict:
    """The arrays of an EvaluatedSession the overlay writes, cut to `rows`."""
    return {"kind": session.ground_truth_kind, "truth_pose": session.truth_pose[rows],
            "truth_angles_deg": session.truth_angles_deg[rows], "lengths_mm": session.lengths_mm[rows],
            "truth_lengths_mm": session.truth_lengths_mm[rows],
            "poses": {m: p[rows] for m, p in session.poses.items()},
            "angles_deg": {f: a[rows] for f, a in session.angles_deg.items()}}


class OverlayWriter:
    """estimates.mcap written block by block: estimates and errors at the recorded samples' log
    times, so Foxglove shows them on the recording's timeline when both files are opened together.
    The chunk index is kept compact (hil.host.mcap_writer), so memory does not grow with length."""

    def __init__(self, path: Path, pose_names):
        self.path = Path(path)
        self._stream = open(self.path, "wb")
        self._writer = compact_writer(self._stream, writer_class=BatchWriter)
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
        t_us, log_time_ns = np.asarray(t_us, dtype=np.int64), np.asarray(log_time_ns, dtype=np.int64)
        # a few thousand rows at a time: the text of a batch is some 1.5 kB a sample
        for lo in range(0, t_us.size, OVERLAY_BATCH):
            rows = slice(lo, min(lo + OVERLAY_BATCH, t_us.size))  # the session's rows of these samples
            self._add(_rows(session, rows), t_us[rows], log_time_ns[rows])

    def _add(self, part: dict, t_us: np.ndarray, log_time_ns: np.ndarray) -> None:
        axes = self._axes
        truth_pose = part["truth_pose"]
        pose_err = {m: pose_error(est, truth_pose, axes) for m, est in part["poses"].items()}
        angle_err = {f: angle_error_deg(est, part["truth_angles_deg"]) for f, est in part["angles_deg"].items()}
        # Each topic's JSON text, built column by column: the same text as json.dumps of each
        # message (keys in the same order, floats by repr, null for NaN), without a dict per message.
        truth = _Objects(t_us).string("kind", part["kind"])
        pose_text = _tokens(truth_pose)
        for k, a in enumerate(axes):
            truth.number(a, pose_text[:, k])
        truth.array("angle_deg", part["truth_angles_deg"])
        truth.array("length_error_mm", part["lengths_mm"] - part["truth_lengths_mm"])
        texts = [(self._channel("/replay/truth", "hil.ReplayTruth"), truth.encoded())]
        for method, est in part["poses"].items():
            obj, est_text = _Objects(t_us).string("method", method), _tokens(est)
            err_text = _tokens(np.column_stack([pose_err[method][a] for a in axes]))
            for k, a in enumerate(axes):
                obj.number(a, est_text[:, k])
            for k, a in enumerate(axes):
                obj.number(f"err_{a}", err_text[:, k])
            texts.append((self._channel(f"/replay/pose/{method}", "hil.ReplayPose"), obj.encoded()))
        for filt, est in part["angles_deg"].items():
            obj = _Objects(t_us).string("filter", filt).array("angle_deg", est).array("error_deg", angle_err[filt])
            texts.append((self._channel(f"/replay/orientation/{filt}", "hil.ReplayOrientation"), obj.encoded()))
        n, topics = t_us.size, len(texts)
        # message order: sample by sample, each sample's topics in order
        data = np.empty((n, topics), dtype=object)
        for j, (_channel, text) in enumerate(texts):
            data[:, j] = text
        channels = np.tile(np.array([c for c, _ in texts], dtype=np.int64), n)
        add_message_arrays(self._writer, channels, np.repeat(log_time_ns, topics), np.repeat(t_us * 1000, topics),
                           self._seq + np.arange(n * topics, dtype=np.int64), data.ravel().tolist())
        self._seq += n * topics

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
