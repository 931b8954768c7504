"""Bad input to tripod sessions and the moving base (issue 13, item 3): `--disturbance` and
`--disturbance-rpm` on `hil run --emulate`, `hil perf emulator` and in an emu:// URL, a rig
without [disturbance.uav], a planar rig, a camera the tripod does not have, and a malformed
[disturbance.uav] table or servo key in a rig file. Each is one line, exit 2, and no file appears."""

from __future__ import annotations

from pathlib import Path

from tests.badinput.conftest import RIGS, Case, check_case, parametrize

TRIPOD = (RIGS / "tripod_gimbal.toml").read_text(encoding="utf-8")
RUN = ["run", "--emulate", "--rig", "tripod_gimbal", "--duration", "1", "--out", "{tmp}/s.mcap"]


def _tripod(old: str, new: str):
    assert TRIPOD.count(old) == 1, old

    def setup(tmp: Path) -> None:
        (tmp / "rig.toml").write_text(TRIPOD.replace(old, new), encoding="utf-8")
    return setup


def _run_rig(*extra: str) -> list[str]:
    return ["run", "--emulate", "--rig", "{tmp}/rig.toml", "--duration", "1", "--out", "{tmp}/s.mcap", *extra]


RPM_RULE = "must be a finite number of rev/min in (0, 100000]"

CASES = [
    Case("unknown-disturbance", RUN + ["--disturbance", "uva"],
         "hil run: error: argument --disturbance: invalid choice: 'uva' (choose from 'none', 'uav')"),
    Case("rpm-nan", RUN + ["--disturbance", "uav", "--disturbance-rpm", "nan"],
         f"hil run: error: argument --disturbance-rpm: {RPM_RULE}, got 'nan'"),
    Case("rpm-negative", RUN + ["--disturbance", "uav", "--disturbance-rpm=-360"],
         f"hil run: error: argument --disturbance-rpm: {RPM_RULE}, got '-360'"),
    Case("rpm-zero", RUN + ["--disturbance", "uav", "--disturbance-rpm", "0"],
         f"hil run: error: argument --disturbance-rpm: {RPM_RULE}, got '0'"),
    Case("rpm-typo", RUN + ["--disturbance", "uav", "--disturbance-rpm", "36O"],
         f"hil run: error: argument --disturbance-rpm: {RPM_RULE}, got '36O'"),
    Case("rpm-without-disturbance", RUN + ["--disturbance-rpm", "400"],
         "hil: error: --disturbance-rpm needs --disturbance uav"),
    Case("rig-without-uav-table", ["run", "--emulate", "--rig", "stewart_6ups_bench", "--duration", "1", "--out",
                                   "{tmp}/s.mcap", "--disturbance", "uav"],
         "hil: error: --disturbance uav: rig '6ups-desk' ({rigs}/stewart_6ups_bench.toml) has no [disturbance.uav] "
         "table (rpm, blades, orders, amplitudes: rigs/README.md)"),
    Case("planar-rig", ["run", "--emulate", "--rig", "planar_3rpr_paper", "--duration", "1", "--out", "{tmp}/s.mcap",
                        "--disturbance", "uav"],
         "hil: error: --disturbance uav: rig '3rpr-paper' is planar; a moving base needs a spatial mechanism"),
    Case("url-unknown-disturbance", ["run", "--port", "emu://tripod_gimbal?disturbance=uva", "--rig", "tripod_gimbal",
                                     "--duration", "1", "--out", "{tmp}/s.mcap"],
         "re:hil: error: emu://tripod_gimbal\\?disturbance=uva: parameter disturbance: invalid choice: 'uva' "
         "\\(choose from 'none', 'uav'\\).*"),
    Case("table-rpm-nan", _run_rig("--disturbance", "uav"),
         "hil: error: {tmp}/rig.toml: disturbance.uav.rpm: must be finite, got nan",
         setup=_tripod("rpm = 360.0", "rpm = nan")),
    Case("table-rpm-negative", _run_rig("--disturbance", "uav"),
         "hil: error: {tmp}/rig.toml: disturbance.uav.rpm: -360 outside the allowed range (0.0, 100000.0]",
         setup=_tripod("rpm = 360.0", "rpm = -360.0")),
    Case("table-key-typo", _run_rig(),
         "hil: error: {tmp}/rig.toml: disturbance.uav.rpmm: unknown key (misspelt?)",
         setup=_tripod("rpm = 360.0", "rpmm = 360.0")),
    Case("table-amplitudes-per-order", _run_rig(),
         "hil: error: {tmp}/rig.toml: disturbance.uav.roll_deg: expected shape [3], got [2]",
         setup=_tripod("roll_deg = [0.5, 0.2, 0.08]", "roll_deg = [0.5, 0.2]")),
    Case("table-negative-amplitude", _run_rig(),
         "hil: error: {tmp}/rig.toml: disturbance.uav.pitch_deg: -0.2 is negative (deg)",
         setup=_tripod("pitch_deg = [0.5, 0.2, 0.08]", "pitch_deg = [0.5, -0.2, 0.08]")),
    Case("table-orders-not-integers", _run_rig(),
         "hil: error: {tmp}/rig.toml: disturbance.uav.orders: expected a list of integer orders of f1, e.g. "
         "[1, 2, 3], got [1, 2.5, 3]",
         setup=_tripod("orders = [1, 2, 3]", "orders = [1, 2.5, 3]")),
    Case("table-band-reversed", _run_rig(),
         "hil: error: {tmp}/rig.toml: disturbance.uav.broadband_band_hz: expected [low, high] with low < high, "
         "got [40.0, 2.0]",
         setup=_tripod("broadband_band_hz = [2.0, 40.0]", "broadband_band_hz = [40.0, 2.0]")),
    Case("perf-rig-without-uav-table", ["perf", "emulator", "--rig", "stewart_6ups_bench", "--disturbance", "uav",
                                        "--seconds", "1", "--repeats", "1"],
         "hil: error: --disturbance uav: rig '6ups-desk' has no [disturbance.uav] table"),
    Case("perf-unknown-disturbance", ["perf", "emulator", "--rig", "tripod_gimbal", "--disturbance", "UAV"],
         "hil perf emulator: error: argument --disturbance: invalid choice: 'UAV' (choose from 'none', 'uav')"),
    Case("tripod-camera-without-table", RUN + ["--camera", "synthetic"],
         "hil: error: {rigs}/tripod_gimbal.toml: camera: missing: --camera synthetic needs a [camera] table in the "
         "rig file"),
    Case("servo-tau-zero", _run_rig(),
         "hil: error: {tmp}/rig.toml: actuators[0].motor_tau_s: 0 outside the allowed range [0.0001, 10.0]",
         setup=_tripod("adc_bits = 12\nmotor_tau_s = 0.005\nfull_speed_error_mm = 2.0\ndeadband_mm = 0.002\n\n[[actuators]]\n"
                       "name = \"slide2\"", "adc_bits = 12\nmotor_tau_s = 0.0\nfull_speed_error_mm = 2.0\n"
                       "deadband_mm = 0.002\n\n[[actuators]]\nname = \"slide2\"")),
]


@parametrize(CASES)
def test_bad_disturbance_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
