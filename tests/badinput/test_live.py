"""Bad inputs of the live view (`hil run --live`): a port already in use is refused before the
session starts (no recording is created), a malformed address at parse time."""

import socket

import pytest

from tests.badinput.conftest import Case, check_case, parametrize

pytest.importorskip("foxglove")

# held for the whole module: the port the live view is asked for is in use
_BUSY = socket.socket()
_BUSY.bind(("127.0.0.1", 0))
_BUSY.listen(1)
BUSY_PORT = _BUSY.getsockname()[1]

RUN = ["run", "--emulate", "--rig", "planar_3rpr_paper", "--duration", "1", "--no-progress",
       "--out", "{tmp}/s.mcap"]

CASES = [
    Case("live-port-in-use", [*RUN, "--live", f"127.0.0.1:{BUSY_PORT}"],
         f"hil: error: --live 127.0.0.1:{BUSY_PORT}: the port is already in use; give another --live HOST:PORT"),
    Case("live-address-without-port", [*RUN, "--live", "localhost"],
         "hil run: error: argument --live: must be HOST:PORT (e.g. 127.0.0.1:8765), got 'localhost'"),
    Case("live-port-out-of-range", [*RUN, "--live", "127.0.0.1:70000"],
         "hil run: error: argument --live: must be HOST:PORT with an integer port in [0, 65535], "
         "got '127.0.0.1:70000'"),
    Case("live-unknown-host", [*RUN, "--live", "no-such-host.invalid:8765"],
         "re:hil: error: --live no-such-host\\.invalid:8765: unknown host \\(.*\\)"),
    Case("live-image-rate-nan", [*RUN, "--live", "127.0.0.1:0", "--live-image-rate", "nan"],
         "hil run: error: argument --live-image-rate: must be a finite number of Hz in [0, 1000], got 'nan'"),
]


@parametrize(CASES)
def test_bad_live_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
