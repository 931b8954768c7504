"""`hil bench soak` for 0.1 device minutes: zero loss, RSS and file figures present and consistent
with the kept recording; the growth analysis on hand-made rows."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from hil.perf import soak
from hil.cli import main as hil_main


@pytest.fixture(scope="module")
def short_soak(tmp_path_factory):
    keep = tmp_path_factory.mktemp("soak")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = hil_main(["bench", "soak", "--minutes", "0.1", "--rate", "200", "--speed", "2", "--every", "0.5",
                         "--keep", str(keep), "--json"])
    assert code == 0
    return json.loads(buf.getvalue()), keep


def test_short_soak_has_zero_loss_and_its_recording_holds_every_sample(short_soak):
    from mcap.reader import make_reader

    doc, keep = short_soak
    assert doc["error"] is None and doc["zero_loss"] and doc["loss_total"] == 0
    assert doc["samples_sent"] == doc["samples_recorded"] >= 0.1 * 60 * 200
    assert doc["device_minutes"] >= 0.1
    files = list(keep.glob("*.mcap"))
    assert len(files) == 1 and doc["recording_bytes"] == files[0].stat().st_size
    with open(files[0], "rb") as fh:
        summary = make_reader(fh).get_summary()
    counts = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
    assert counts["/device/sample"] == doc["samples_recorded"]


def test_short_soak_reports_positive_rss_and_a_file_that_only_grows(short_soak):
    doc, _ = short_soak
    rows = doc["rows"]
    assert len(rows) >= 4
    assert all(r["rss_bytes"] > 10 * 2**20 for r in rows)  # a Python with numpy is well above 10 MiB
    assert doc["rss_first_after_warmup_bytes"] > 0 and doc["rss_last_bytes"] > 0
    assert doc["rss_growth_pct"] == pytest.approx(
        100 * (doc["rss_last_bytes"] - doc["rss_first_after_warmup_bytes"]) / doc["rss_first_after_warmup_bytes"])
    sizes = [r["file_bytes"] for r in rows]
    assert sizes == sorted(sizes) and sizes[-1] > 0
    # bytes per device second, against the finished file over the session's device time
    per_s = doc["recording_bytes"] / (doc["device_minutes"] * 60)
    assert 0.5 * per_s < doc["file_bytes_per_device_s"] < 2.0 * per_s


def test_growth_analysis_on_known_rows():
    t = np.arange(0.0, 100.0, 5.0)
    rows = [{"device_s": float(x), "file_bytes": int(1000 + 250 * x), "rss_bytes": 100_000_000 + int(x) * 10_000}
            for x in t]
    rows.append({"device_s": 95.0, "file_bytes": 10**9, "rss_bytes": 1, "final": True})  # not in the fit
    out = soak.analyse(rows, total_device_s=100.0)
    assert out["warmup_device_s"] == 10.0  # 10 % of 100 s, above the 1 s minimum
    assert out["rss_first_after_warmup_bytes"] == 100_100_000  # the row at 10 s
    assert out["rss_growth_pct"] == pytest.approx(100 * (95 - 10) * 10_000 / 100_100_000)
    assert out["file_bytes_per_device_s"] == pytest.approx(250.0)
    assert out["file_growth_r2"] == pytest.approx(1.0) and out["rss_flat"]
