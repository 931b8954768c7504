"""Bad inputs of NR's live values (issue 15, item 8): a recording whose /estimate/live NR message
carries a residual or a status that is not what hil records is refused by `hil replay` in one
line naming the topic, the message and the key, with no output written (a residual that is not a
number would reach the live check as a Python error, a status of the wrong type was read as a
number); a null residual (a count outside the ADC) is what hil records, and replays."""

from __future__ import annotations

import json
from pathlib import Path

from tests.badinput.conftest import Case, check_case, parametrize
from tests.replay.recordings import rewrite, session_bytes

BAD = "(not what hil records: a foreign or damaged recording)"
# /estimate/live holds per sample lls2, lls3, then nr (hil.host.live_estimates): the first NR
# message is the topic's third
FIRST_NR = 2


def _live_nr(key: str, value):
    """Setup: the session with its first NR /estimate/live message's `key` set to `value`."""

    def change(topic, i, data):
        if topic != "/estimate/live" or i != FIRST_NR:
            return data
        doc = json.loads(data)
        assert doc["method"] == "nr"
        doc[key] = value
        return json.dumps(doc).encode()

    def setup(tmp: Path):
        (tmp / "s.mcap").write_bytes(rewrite(session_bytes(), change))

    return setup


def _line(key: str, what: str, got: str) -> str:
    return f"hil: error: s.mcap: topic /estimate/live message {FIRST_NR}: key {key!r} must be {what}, got {got} {BAD}"


CASES = [
    Case("replay-live-residual-text", ["replay", "s.mcap", "--out", "out"],
         _line("residual_mm", "a number or null", '"0.1 mm"'), setup=_live_nr("residual_mm", "0.1 mm")),
    Case("replay-live-residual-list", ["replay", "s.mcap", "--out", "out"],
         _line("residual_mm", "a number or null", "[1e-07]"), setup=_live_nr("residual_mm", [1e-7])),
    Case("replay-live-residual-bool", ["replay", "s.mcap", "--out", "out"],
         _line("residual_mm", "a number or null", "true"), setup=_live_nr("residual_mm", True)),
    Case("replay-live-status-text", ["replay", "s.mcap", "--out", "out"],
         _line("status", "an integer", '"2"'), setup=_live_nr("status", "2")),
    Case("replay-live-status-float", ["replay", "s.mcap", "--out", "out"],
         _line("status", "an integer", "2.5"), setup=_live_nr("status", 2.5)),
]


@parametrize(CASES)
def test_nr_live_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)


def test_a_null_residual_is_what_hil_records_and_replays(tmp_path, capfd):
    _live_nr("residual_mm", None)(tmp_path)
    ok = Case("replay-live-residual-null", ["replay", "s.mcap", "--out", "out"], "re:.*", code=0,
              creates=("out", "out/.hil-output", "out/estimates.csv", "out/estimates.mcap", "out/metrics.json"))
    check_case(ok, tmp_path, capfd)
