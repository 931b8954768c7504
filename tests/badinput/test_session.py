"""Bad inputs of a bench session: ports that are not ports, a refused connection, a device that
never answers and one that answers but never streams.

A session refused before it starts (the port cannot be opened) leaves no file; one that reached
the device keeps its recording (the wire bytes of what was tried), declared in `creates`."""

from pathlib import Path

from tests.badinput.conftest import Case, check_case, parametrize

RUN = ["run", "--rig", "planar_3rpr_paper", "--trajectory", "sine", "--duration", "2", "--no-progress",
       "--out", "{tmp}/s.mcap"]


def _regular_file(tmp: Path) -> None:
    (tmp / "notaport").write_text("not a serial port\n")


CASES = [
    Case("port-that-does-not-exist", [*RUN, "--port", "/dev/ttyNOPE"],
         "hil: error: /dev/ttyNOPE: cannot open the port: No such file or directory"),
    Case("port-is-a-regular-file", [*RUN, "--port", "{tmp}/notaport"],
         "hil: error: {tmp}/notaport: cannot open the port: it is a regular file, not a serial port",
         setup=_regular_file),
    Case("port-is-a-directory", [*RUN, "--port", "{tmp}"],
         "hil: error: {tmp}: cannot open the port: it is a directory, not a serial port"),
    Case("socket-connection-refused", [*RUN, "--port", "socket://127.0.0.1:1"],
         "hil: error: socket://127.0.0.1:1: cannot open the port: Connection refused"),
    # loop:// echoes the host's own PING: a port with no bench controller behind it
    Case("port-that-never-answers", [*RUN, "--port", "loop://"],
         "hil: error: loop://: no PONG answer to PING after 4 attempts of 0.30 s "
         "(is a bench controller on this port?)", creates=("s.mcap",)),
    Case("device-that-never-streams", [*RUN, "--emulate", "--speed", "3", "--fault-mute-samples-at", "0"],
         "hil: error: device stopped streaming: no sample for 1.0 s, 20 sample periods and at least 1 s "
         "after START, although it still answers; the recording {tmp}/s.mcap holds everything up to now",
         creates=("s.mcap",)),
    Case("device-that-stops-streaming", [*RUN, "--emulate", "--rate", "10", "--speed", "3",
                                         "--fault-mute-samples-at", "0.5"],
         "re:hil: error: device stopped streaming: no sample for 2\\.0 s, 20 sample periods and at least 1 s "
         "after [1-9][0-9]* samples, although it still answers; the recording {tmp}/s\\.mcap holds everything up to now",
         creates=("s.mcap",)),
]


@parametrize(CASES)
def test_bad_session_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
