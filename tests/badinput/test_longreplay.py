"""Bad input of long-recording replay and its benchmark: a file of two sessions joined together
is refused naming the metadata that differs; `hil perf longreplay`'s options name the option
and the value."""

import io
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from hil.host.recording import metadata_digest
from tests.badinput.conftest import RIGS, Case, check_case, parametrize
from tests.replay.recordings import session_bytes


def _joined() -> bytes:
    """Two recordings in one file, as a tool that concatenates MCAPs makes it: the metadata and
    the messages of both, the second's after the first's. The second is the first as if recorded
    on another rig (its rig record holds the 6-UPS rig file, with its digest)."""
    out = io.BytesIO()
    writer = Writer(out, compression=CompressionType.ZSTD)
    writer.start(profile="", library="concatenation")
    shift = 0
    for other_rig in (False, True):
        reader = make_reader(io.BytesIO(session_bytes()))
        summary = reader.get_summary()
        schemas = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channels = {cid: writer.register_channel(c.topic, c.message_encoding, schemas.get(c.schema_id, 0))
                    for cid, c in summary.channels.items()}
        for record in reader.iter_metadata():
            values = dict(record.metadata)
            if other_rig and record.name == "rig":
                values = {"toml": (RIGS / "stewart_6ups_bench.toml").read_text(), "path": "stewart_6ups_bench.toml"}
                values["sha256"] = metadata_digest("rig", values)
            writer.add_metadata(record.name, values)
        last = 0
        for _s, channel, message in reader.iter_messages(log_time_order=False):
            writer.add_message(channels[channel.id], log_time=message.log_time + shift, data=message.data,
                               publish_time=message.publish_time + shift, sequence=message.sequence)
            last = max(last, message.log_time + shift)
        shift = last + 1
    writer.finish()
    return out.getvalue()


def _put(name, data_fn):
    def setup(tmp: Path):
        (tmp / name).write_bytes(data_fn())
    return setup


MIXED = (r"re:hil: error: joined\.mcap: two different 'rig' metadata records \(they differ in path, toml\): "
         r"a file of mixed rigs or sessions, e\.g\. recordings joined by concatenation; replay each session's own "
         r"recording")
PERF = "hil perf longreplay: error: argument "

CASES = [
    Case("replay-joined-sessions", ["replay", "joined.mcap", "--out", "out"], MIXED, setup=_put("joined.mcap", _joined)),
    Case("report-joined-sessions", ["report", "joined.mcap", "--out", "out"], MIXED, setup=_put("joined.mcap", _joined)),
    Case("longreplay-minutes-typo", ["perf", "longreplay", "--minutes", "1,6O"],
         PERF + "--minutes: must be a finite number of minutes in (0, 1440], got '6O'"),
    Case("longreplay-minutes-nan", ["perf", "longreplay", "--minutes", "nan"],
         PERF + "--minutes: must be a finite number of minutes in (0, 1440], got 'nan'"),
    Case("longreplay-minutes-zero", ["perf", "longreplay", "--minutes", "0"],
         PERF + "--minutes: must be a finite number of minutes in (0, 1440], got '0'"),
    Case("longreplay-minutes-empty", ["perf", "longreplay", "--minutes", ","],
         PERF + "--minutes: must be a comma-separated list of minutes, got ','"),
    Case("longreplay-rate-nan", ["perf", "longreplay", "--rate", "nan"],
         PERF + "--rate: must be a finite number of Hz in [1, 10000], got 'nan'"),
    Case("longreplay-runs-zero", ["perf", "longreplay", "--runs", "0"],
         PERF + "--runs: must be an integer in [1, 1000000000], got '0'"),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
