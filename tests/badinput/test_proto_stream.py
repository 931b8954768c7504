"""Bad input of `hil proto decode -` with a recording piped in (read record by record, never
held whole): each damaged, truncated, foreign or mixed stream is refused in one line."""

import json

import pytest

from tests.badinput.conftest import Case, check_case
from tests.badinput.test_longreplay import _joined
from tests.replay.recordings import damage_chunk, foreign_mcap, rewrite, session_bytes

ARGV = ["proto", "decode", "-", "--summary-only"]
RECOVER = "save it to a file and run `hil recover` on it"


def _bad_message(topic, index, data):
    return json.dumps({"data_b64": "%%%"}).encode() if (topic == "/wire/rx" and index == 5) else data


def _truncated():
    data = session_bytes()
    return data[: len(data) // 2]


# (id, the stdin bytes, made when the case runs: the recording is made once per test process, last line)
STREAMS = [
    ("stdin-truncated-recording", _truncated, "hil: error: <stdin>: truncated MCAP stream (it ends inside a record, "
     f"before the end magic); {RECOVER}"),
    ("stdin-damaged-chunk", lambda: damage_chunk(session_bytes(), 2),
     f"hil: error: <stdin>: damaged MCAP stream (CRC mismatch); {RECOVER}"),
    ("stdin-garbage-after-magic", lambda: b"\x89MCAP0\r\n" + b"\x01" * 100,
     f"hil: error: <stdin>: damaged MCAP stream (unreadable records: RecordLengthLimitExceeded); {RECOVER}"),
    ("stdin-foreign-recording", foreign_mcap,
     "hil: error: <stdin>: no /wire/rx topic (a foreign recording? its topics: /camera/points, /lidar)"),
    ("stdin-joined-sessions", _joined, "hil: error: <stdin>: two different 'rig' metadata records (they differ in "
     "path, toml): a file of mixed rigs or sessions, e.g. recordings joined by concatenation; replay each session's "
     "own recording"),
    ("stdin-bad-wire-message", lambda: rewrite(session_bytes(), _bad_message),
     "hil: error: <stdin>: topic /wire/rx message 5: key 'data_b64' must be base64 text, got \"%%%\" (not what "
     "hil records: a foreign or damaged recording)"),
]


@pytest.mark.parametrize("case_id, stdin, stderr", STREAMS, ids=[s[0] for s in STREAMS])
def test_bad_input(case_id, stdin, stderr, tmp_path, capfd):
    check_case(Case(case_id, ARGV, stderr, stdin=stdin(), subprocess=True), tmp_path, capfd)
