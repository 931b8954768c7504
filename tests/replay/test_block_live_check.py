"""The live check of a replay in blocks compares each /estimate/live message with the rows the
blocks computed for its sample, also when the file holds the message after the next block's
wire bytes (a live estimator running behind the device): not with the next block's overlap,
where the estimators restart.

The recording's live values are replaced by what the replay in blocks itself computed for each
sample in its own block (so a correct check finds no difference at all, whatever the overlap)
and stored half a block late; the overlap is kept short, so an overlap's rows differ from the
block rows of the same samples (the Kalman filter restarted 30 samples earlier: the check
compared with them found 69 mm)."""

import io
import json

import numpy as np
from mcap.reader import make_reader

from hil.host.mcap_json import read_topics
from hil.host.replay import replay_session
from hil.host.replay_stream import StreamSettings
from .recordings import copy_header

WARMUP = 30
BLOCK_BYTES = 4096


def _delayed(data: bytes, values: dict, lag: int) -> bytes:
    """The recording with every /estimate/live message holding `values` (t_us, method) -> (x, y,
    gamma) and stored after the /device/sample message `lag` samples later (schemas, channels
    and metadata kept; small chunks, so the blocks see the messages in this order)."""
    reader = make_reader(io.BytesIO(data))
    order, later, seen = [], [], 0
    for _s, channel, message in reader.iter_messages(log_time_order=False):
        if channel.topic == "/estimate/live":
            doc = json.loads(message.data)
            doc.update(zip(("x_mm", "y_mm", "gamma_deg"), values[(doc["t_us"], doc["method"])]))
            later.append((seen + lag, channel.id, json.dumps(doc, separators=(",", ":")).encode()))
            continue
        order.append((channel.id, message.data))
        if channel.topic == "/device/sample":
            seen += 1
            while later and later[0][0] <= seen:
                order.append(later.pop(0)[1:])
    order += [m[1:] for m in later]
    out, writer, channel_ids = copy_header(reader, "test delay", chunk_size=4096)
    for k, (cid, raw) in enumerate(order):
        writer.add_message(channel_ids[cid], log_time=k, data=raw, publish_time=k, sequence=k)
    writer.finish()
    return out.getvalue()


def _collect(values, cut, live_filter):
    """StreamSettings.collect keeping, per block, its own rows' values as the live check reads them."""

    def collect(run, k, block):
        cut.append(block.t_s.size)
        est = run.by_filter[live_filter]
        t = est.t_us[k:]
        tracks = {name: (tr.x_mm, tr.y_mm, tr.gamma_deg) for name, tr in est.lls.items()}
        tracks["nr"] = (est.nr_x_mm, est.nr_y_mm, est.nr_gamma_deg)
        for name, cols in tracks.items():
            for i, ti in enumerate(t.tolist()):
                values[(ti, name)] = tuple(None if np.isnan(c[k + i]) else float(c[k + i]) for c in cols)

    return collect


def test_late_live_messages_are_checked_against_their_own_blocks_rows(emulated_session, tmp_path):
    values, cut = {}, []
    first = replay_session(emulated_session, stream=True,
                           stream_settings=StreamSettings(block_bytes=BLOCK_BYTES, warmup=WARMUP,
                                                          collect=_collect(values, cut, "kalman")))
    assert first.config.filter == "kalman" and len(cut) > 5
    _, messages = read_topics(emulated_session, ["/estimate/live"])
    assert all((m.data["t_us"], m.data["method"]) in values for m in messages)
    lag = int(np.min(cut[1:-1])) // 2  # a message stored half a block after its sample
    late = tmp_path / "late.mcap"
    late.write_bytes(_delayed(emulated_session.read_bytes(), values, lag))
    check = replay_session(late, stream=True, stream_settings=StreamSettings(block_bytes=BLOCK_BYTES, warmup=WARMUP))
    live = check.session.metrics["source"]["live_check"]
    assert live["unmatched"] == 0 and live["compared"] == len(messages)
    assert live["max_abs_diff"] == 0.0 and live["validity_differs"] == 0
