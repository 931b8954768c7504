"""Bad inputs of `hil bench faults` and `hil bench soak`: refused at once with one line, exit 2,
nothing written."""

from tests.badinput.conftest import Case, check_case, parametrize

# the cases run `hil bench ...`, the alias; argparse names the command `hil perf`
FAULTS_USAGE = "hil perf faults: error: "
SOAK_USAGE = "hil perf soak: error: "

CASES = [
    Case("faults-rate-nan", ["bench", "faults", "--rates", "100,nan"],
         FAULTS_USAGE + "argument --rates: must be a finite number of Hz in [1, 2000], got 'nan' (in '100,nan')"),
    Case("faults-rate-zero", ["bench", "faults", "--rates", "0"],
         FAULTS_USAGE + "argument --rates: must be a finite number of Hz in [1, 2000], got '0' (in '0')"),
    Case("faults-rates-empty", ["bench", "faults", "--rates", ","],
         FAULTS_USAGE + "argument --rates: must be a comma-separated list, got ','"),
    Case("faults-unknown-target", ["bench", "faults", "--targets", "emulator,board"],
         FAULTS_USAGE + "argument --targets: unknown board; choose from emulator, vboard"),
    Case("faults-unknown-fault", ["bench", "faults", "--faults", "stall,tpyo"],
         FAULTS_USAGE + "argument --faults: unknown tpyo; choose from tx-drop, tx-corrupt, rx-drop, rx-corrupt, "
                        "stall, reboot, disconnect, dead-imu"),
    Case("faults-fault-at-negative", ["bench", "faults", "--fault-at", "-1"],
         FAULTS_USAGE + "argument --fault-at: must be a finite number of seconds in (0, 600], got '-1'"),
    Case("faults-fault-after-the-session", ["bench", "faults", "--seconds", "2", "--fault-at", "2.5"],
         "hil: error: --fault-at 2.5 s: must come before the end of the --seconds 2 s session "
         "(the stream starts near device time 0)"),
    Case("faults-speed-inf", ["bench", "faults", "--speed", "inf"],
         FAULTS_USAGE + "argument --speed: must be a finite number in [0.01, 100], got 'inf'"),
    Case("soak-minutes-zero", ["bench", "soak", "--minutes", "0"],
         SOAK_USAGE + "argument --minutes: must be a finite number of minutes in [0.05, 1440], got '0'"),
    Case("soak-rate-nan", ["bench", "soak", "--rate", "nan"],
         SOAK_USAGE + "argument --rate: must be a finite number of Hz in [1, 2000], got 'nan'"),
    Case("soak-speed-nan", ["bench", "soak", "--speed", "nan"],
         SOAK_USAGE + "argument --speed: must be a finite number in [0.1, 100], got 'nan'"),
    Case("soak-keep-missing-folder", ["bench", "soak", "--minutes", "0.05", "--keep", "{tmp}/nowhere"],
         "hil: error: --keep {tmp}/nowhere: not a directory (create it first)"),
    Case("soak-keep-a-file", ["bench", "soak", "--minutes", "0.05", "--keep", "{tmp}/a.mcap"],
         "hil: error: --keep {tmp}/a.mcap: not a directory (create it first)",
         setup=lambda tmp: (tmp / "a.mcap").write_bytes(b"not a folder")),
    Case("soak-keep-would-replace-a-recording", ["bench", "soak", "--minutes", "0.05", "--keep", "{tmp}"],
         "hil: error: --keep {tmp}: soak-500hz-0.05min.mcap is already there (from an earlier soak); "
         "move it away or keep into another folder",
         setup=lambda tmp: (tmp / "soak-500hz-0.05min.mcap").write_bytes(b"an earlier recording")),
]


@parametrize(CASES)
def test_bench_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
