"""Bad numbers, text files and configurations, through the real `hil` command line.

Every numeric option is refused at parse time (finite, in range, unit in the message); every
text file kind (rig TOML, estimator TOML, trajectory CSV, points CSV) that is not a regular,
UTF-8 file of the right shape gives one line naming the file. `hil run` cases fail before any
session starts: they create no file at all.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from tests.badinput.conftest import RIGS, Case, check_case, parametrize

RIG_TEXT = (RIGS / "planar_3rpr_paper.toml").read_text(encoding="utf-8")
RUN = ["run", "--emulate", "--rig", "planar_3rpr_paper", "--out", "{tmp}/s.mcap", "--no-progress"]
EMULATE = ["emulate", "--rig", "planar_3rpr_paper"]
FK = ["kin", "fk", "--rig", "planar_3rpr_paper"]
IK = ["kin", "ik", "--rig", "planar_3rpr_paper"]
CHECK = ["kin", "config", "--check", "{tmp}/est.toml"]
GOOD_CSV = "t_s,x_mm,y_mm,gamma_deg\n0,212.5,152.5,28\n1,213,152,28\n"


def _write(name: str, content: str | bytes):
    def setup(tmp: Path) -> None:
        path = tmp / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
    return setup


def _rig(replace_from: str, replace_to: str, count: int = 1, append: str = ""):
    assert replace_from in RIG_TEXT
    return _write("rig.toml", RIG_TEXT.replace(replace_from, replace_to, count) + append)


def _bad_byte(data: bytes) -> str:
    """What the message must say about the first non-UTF-8 byte, computed independently."""
    for i in range(len(data)):
        try:
            data[: i + 1].decode("utf-8")
        except UnicodeDecodeError as exc:
            if exc.reason != "unexpected end of data":
                off = exc.start
                line = data[:off].count(b"\n") + 1
                return f"byte 0x{data[off]:02x} at byte offset {off} (line {line})"
    raise AssertionError("valid UTF-8")


RIG_LATIN1 = b"# rig\n[rig]\nname = \"r\xe9f\"\n"
TRAJ_LATIN1 = b"t_s,x_mm,y_mm,gamma_deg\n0,212,152,28\n1,21\xff2,152,28\n"
CONFIG_LATIN1 = b"[orientation]\n# 0.2 g at 0\xb0\naccel_min_g = 0.2\n"
POINTS_LATIN1 = b"u_px,v_px,x_mm,y_mm\n1,2,3,\xff\n"
CALIBRATION_LATIN1 = b'{"format": "hil-calibration/1",\n "note": "\xb5m"}\n'


def _replace_last(text: str, old: str, new: str) -> str:
    """The last occurrence replaced: in the rig file, the [[imus]] tables come after [[actuators]]."""
    head, sep, tail = text.rpartition(old)
    assert sep
    return head + new + tail


def _fifo(tmp: Path) -> None:
    os.mkfifo(tmp / "fifo")


def _arg(prog: str, option: str, rule: str, value: str) -> str:
    return f"hil {prog}: error: argument {option}: must be {rule}, got {value!r}"


SECONDS_TRAJ = "a finite number of seconds in [0.01, 14400]"
FAULT_TIME = "a finite number of seconds in [0, 86400]"

CASES: list[Case] = [
    # --- hil run: numbers -------------------------------------------------------------------
    *[Case(f"run-duration-{v}", RUN + ["--duration", v], _arg("run", "--duration", SECONDS_TRAJ, v))
      for v in ("0", "-1", "nan", "inf", "1e9")],
    *[Case(f"run-rate-{v}", RUN + ["--rate", v], _arg("run", "--rate", "a finite number of Hz in [1, 10000]", v))
      for v in ("0", "1e-3", "nan", "20000")],
    Case("run-speed-nan", RUN + ["--speed", "nan"], _arg("run", "--speed", "a finite number in [0.01, 1000]", "nan")),
    Case("run-speed-0", RUN + ["--speed", "0"], _arg("run", "--speed", "a finite number in [0.01, 1000]", "0")),
    Case("run-seed-negative", RUN + ["--seed", "-1"], _arg("run", "--seed", "an integer in [0, 2^64 - 1]", "-1")),
    Case("run-seed-float", RUN + ["--seed", "1.5"], _arg("run", "--seed", "an integer in [0, 2^64 - 1]", "1.5")),
    Case("run-trajectory-seed-negative", RUN + ["--trajectory-seed", "-3"],
         _arg("run", "--trajectory-seed", "an integer in [0, 2^64 - 1]", "-3")),
    Case("run-noise-scale-nan", RUN + ["--noise-scale", "nan"],
         _arg("run", "--noise-scale", "a finite number in [0, 100]", "nan")),
    Case("run-jitter-negative", RUN + ["--jitter-us", "-5"],
         _arg("run", "--jitter-us", "a finite number of µs in [0, 10000]", "-5")),
    Case("run-joint-error-inf", RUN + ["--joint-error-mm", "inf"],
         _arg("run", "--joint-error-mm", "a finite number of mm in [0, 50]", "inf")),
    Case("run-device-speedup-0", RUN + ["--device-speedup", "0"],
         _arg("run", "--device-speedup", "a finite number in [0.01, 100000]", "0")),
    Case("run-work-mode-9", RUN + ["--work-mode", "9"],
         _arg("run", "--work-mode", "a work mode of the paper's Table 2: 1, 2, 3, 4, 0x5A, 0x5B, 0x5C, 0x6A, "
              "0x6B, 0x6C, 7", "9")),
    Case("run-watchdog-beyond-u16", RUN + ["--watchdog-ms", "70000"],
         _arg("run", "--watchdog-ms", "an integer of ms in [0, 65535]", "70000")),
    # --- hil run: faults --------------------------------------------------------------------
    Case("run-fault-rate-1", RUN + ["--fault-rx-drop", "1"],
         _arg("run", "--fault-rx-drop", "a finite number in [0, 1)", "1")),
    Case("run-fault-rate-nan", RUN + ["--fault-tx-corrupt", "nan"],
         _arg("run", "--fault-tx-corrupt", "a finite number in [0, 1)", "nan")),
    Case("run-fault-rates-sum", RUN + ["--fault-rx-drop", "0.6", "--fault-rx-corrupt", "0.5"],
         "hil: error: fault rx_drop_rate + rx_corrupt_rate = 1.1: must stay below 1 per byte"),
    Case("run-fault-stall-at-negative", RUN + ["--fault-stall-at", "-1"],
         _arg("run", "--fault-stall-at", FAULT_TIME, "-1")),
    Case("run-fault-stall-0", RUN + ["--fault-stall-at", "1", "--fault-stall", "0"],
         _arg("run", "--fault-stall", "a finite number of seconds in (0, 3600]", "0")),
    Case("run-fault-stall-without-start", RUN + ["--fault-stall", "2"],
         "hil: error: --fault-stall needs --fault-stall-at S (when the stall starts)"),
    Case("run-fault-imu-dead-at-nan", RUN + ["--fault-imu-dead", "1", "--fault-imu-dead-at", "nan"],
         _arg("run", "--fault-imu-dead-at", FAULT_TIME, "nan")),
    Case("run-fault-imu-dead-at-without-imu", RUN + ["--fault-imu-dead-at", "1"],
         "hil: error: --fault-imu-dead-at needs --fault-imu-dead INDEX (the IMU that stops)"),
    Case("run-fault-imu-index-4", RUN + ["--fault-imu-dead", "4"],
         _arg("run", "--fault-imu-dead", "an integer in [0, 3]", "4")),
    Case("run-fault-disconnect-inf", RUN + ["--fault-disconnect-at", "inf"],
         _arg("run", "--fault-disconnect-at", FAULT_TIME, "inf")),
    Case("run-fault-reboot-negative", RUN + ["--fault-reboot-at", "-0.5"],
         _arg("run", "--fault-reboot-at", FAULT_TIME, "-0.5")),
    # --- rig files --------------------------------------------------------------------------
    Case("rig-dev-zero", ["run", "--emulate", "--rig", "/dev/zero", "--out", "{tmp}/s.mcap"],
         "hil: error: /dev/zero: (file): cannot read: a device, expected a regular file"),
    Case("rig-directory", ["kin", "ik", "--rig", "{tmp}", "--pose", "212", "152", "28"],
         "hil: error: {tmp}: (file): cannot read: a directory, expected a regular file"),
    Case("rig-fifo", ["run", "--emulate", "--rig", "{tmp}/fifo", "--out", "{tmp}/s.mcap"],
         "hil: error: {tmp}/fifo: (file): cannot read: a FIFO, expected a regular file", setup=_fifo),
    Case("rig-missing", ["emulate", "--rig", "{tmp}/nope.toml"],
         "hil: error: {tmp}/nope.toml: (file): cannot read: No such file or directory"),
    Case("rig-name-typo", ["kin", "ik", "--rig", "planar_3rpr_papr", "--pose", "200", "150", "30"],
         "hil: error: planar_3rpr_papr: (file): no such rig file, nor a rig of that name in rigs/; did you mean "
         "planar_3rpr_paper? the shipped rigs are " + ", ".join(sorted(p.stem for p in RIGS.glob("*.toml")))),
    Case("rig-boolean-number", RUN[:3] + ["{tmp}/rig.toml"] + RUN[4:],
         "hil: error: {tmp}/rig.toml: actuators[0].min_length_mm: expected a number, got true (a boolean)",
         setup=_rig("min_length_mm = 168.0", "min_length_mm = true")),
    Case("rig-boolean-in-array", IK[:3] + ["{tmp}/rig.toml", "--pose", "212", "152", "28"],
         "hil: error: {tmp}/rig.toml: mechanism.base_joints_mm: expected numbers of shape [3, 2], "
         "got true (a boolean)", setup=_rig("[[40.0, 20.0]", "[[true, 20.0]")),
    Case("rig-string-in-array", IK[:3] + ["{tmp}/rig.toml", "--pose", "212", "152", "28"],
         "hil: error: {tmp}/rig.toml: mechanism.base_joints_mm: expected numbers of shape [3, 2], got '40.0'",
         setup=_rig("[[40.0, 20.0]", '[["40.0", 20.0]')),
    Case("rig-duplicate-actuator", ["emulate", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: actuators: name 'leg1' used by more than one actuator",
         setup=_rig('name = "leg2"', 'name = "leg1"')),
    Case("rig-duplicate-imu", ["emulate", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: imus: name 'platform' used by more than one IMU",
         setup=_write("rig.toml", _replace_last(RIG_TEXT, 'name = "leg2"', 'name = "platform"'))),
    Case("rig-integer-too-big-for-float", ["emulate", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: actuators[0].min_length_mm: integer 999999999999… (400 digits) is too "
         "large for a number (beyond ±1.8e308)", setup=_rig("min_length_mm = 168.0", "min_length_mm = " + "9" * 400)),
    Case("rig-integer-too-big-in-array", ["emulate", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: mechanism.base_joints_mm: an integer too large for a number (beyond ±1.8e308)",
         setup=_rig("[[40.0, 20.0]", "[[" + "9" * 400 + ", 20.0]")),
    Case("rig-integer-too-many-digits", ["emulate", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: (syntax): not valid TOML: an integer with more than 4300 digits at line 23",
         setup=_rig("min_length_mm = 168.0", "min_length_mm = " + "9" * 5000)),
    Case("rig-deep-nesting", ["emulate", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: (syntax): not valid TOML: arrays or tables nested too deeply",
         setup=_rig("[rig]", "[rig]", append="\nx = " + "[" * 5000 + "]" * 5000 + "\n")),
    Case("rig-not-utf8", ["emulate", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: (file): not UTF-8 text: " + _bad_byte(RIG_LATIN1),
         setup=_write("rig.toml", RIG_LATIN1)),
    Case("rig-nan", ["emulate", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: actuators[0].min_length_mm: must be finite, got nan",
         setup=_rig("min_length_mm = 168.0", "min_length_mm = nan")),
    Case("rig-syntax", ["emulate", "--rig", "{tmp}/rig.toml"],
         "hil: error: {tmp}/rig.toml: (syntax): not valid TOML: Expected newline or end of document after a "
         "statement (at line 23, column 20)",
         setup=_rig("min_length_mm = 168.0", "min_length_mm = 16 8")),
    # --- trajectory files -------------------------------------------------------------------
    Case("traj-nan", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: row 3, column x_mm: nan is not a finite number",
         setup=_write("t.csv", "t_s,x_mm,y_mm,gamma_deg\n0,212,152,28\n0.1,nan,152,28\n")),
    Case("traj-inf", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: row 4, column gamma_deg: -inf is not a finite number",
         setup=_write("t.csv", "t_s,x_mm,y_mm,gamma_deg\n0,212,152,28\n0.1,212,152,28\n0.2,212,152,-inf\n")),
    Case("traj-not-a-number", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: row 2, column y_mm: 'x' is not a number",
         setup=_write("t.csv", "t_s,x_mm,y_mm,gamma_deg\n0,212,x,28\n0.1,212,152,28\n")),
    Case("traj-empty", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: empty; expected a CSV with the header t_s,x_mm,y_mm,gamma_deg and rows",
         setup=_write("t.csv", "")),
    Case("traj-wrong-header", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: row 1: header 'time,x,y,gamma', expected the columns t_s,x_mm,y_mm,gamma_deg",
         setup=_write("t.csv", "time,x,y,gamma\n0,212,152,28\n1,212,152,28\n")),
    Case("traj-one-row", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: only 1 data row; a trajectory needs at least 2",
         setup=_write("t.csv", "t_s,x_mm,y_mm,gamma_deg\n0,212,152,28\n")),
    Case("traj-time-backwards", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: row 4, column t_s: t_s must increase (0.5 s after 1 s)",
         setup=_write("t.csv", "t_s,x_mm,y_mm,gamma_deg\n0,212,152,28\n1,212,152,28\n0.5,212,152,28\n")),
    Case("traj-too-long", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: spans 1e+300 s, longer than the limit of 14400 s",
         setup=_write("t.csv", "t_s,x_mm,y_mm,gamma_deg\n0,212,152,28\n1e300,212,152,28\n")),
    Case("traj-ragged-row", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: row 3: 3 fields, the header has 4",
         setup=_write("t.csv", "t_s,x_mm,y_mm,gamma_deg\n0,212,152,28\n1,212,152\n")),
    Case("traj-not-utf8", RUN + ["--trajectory", "file:{tmp}/t.csv"],
         "hil: error: {tmp}/t.csv: not UTF-8 text: " + _bad_byte(TRAJ_LATIN1), setup=_write("t.csv", TRAJ_LATIN1)),
    Case("traj-dev-zero", RUN + ["--trajectory", "file:/dev/zero"],
         "hil: error: /dev/zero: cannot read trajectory: a device, expected a regular file"),
    Case("traj-missing", RUN + ["--trajectory", "file:{tmp}/none.csv"],
         "hil: error: {tmp}/none.csv: cannot read trajectory: No such file or directory"),
    Case("traj-unknown-kind", RUN + ["--trajectory", "zigzag"],
         "hil: error: trajectory 'zigzag': expected random, sine, calibration or file:PATH"),
    # --- hil emulate ------------------------------------------------------------------------
    Case("emulate-duration-nan", EMULATE + ["--duration", "nan"],
         _arg("emulate", "--duration", "a finite number of seconds in (0, 604800]", "nan")),
    Case("emulate-seed-negative", EMULATE + ["--seed", "-1"],
         _arg("emulate", "--seed", "an integer in [0, 2^64 - 1]", "-1")),
    Case("emulate-speed-tiny", EMULATE + ["--speed", "1e-9"],
         _arg("emulate", "--speed", "a finite number in [0.01, 1000]", "1e-9")),
    Case("emulate-noise-scale-nan", EMULATE + ["--noise-scale", "nan"],
         _arg("emulate", "--noise-scale", "a finite number in [0, 100]", "nan")),
    Case("emulate-fault-imu-7", EMULATE + ["--fault-imu-dead", "7"],
         _arg("emulate", "--fault-imu-dead", "an integer in [0, 3]", "7")),
    # --- hil kin ----------------------------------------------------------------------------
    Case("fk-lengths-1e300", FK + ["--lengths", "1e300", "1e300", "1e300"],
         _arg("kin fk", "--lengths", "a finite number of mm in (0, 1e+06]", "1e300")),
    Case("fk-lengths-nan", FK + ["--lengths", "200", "nan", "200", "--ignore-limits"],
         _arg("kin fk", "--lengths", "a finite number of mm in (0, 1e+06]", "nan")),
    Case("fk-lengths-huge-no-mode", FK + ["--lengths", "1e6", "1e6", "1", "--ignore-limits"],
         "hil: lengths [1000000.0, 1000000.0, 1.0] mm: no real assembly mode (the legs cannot close)", code=1),
    Case("fk-iterations-0", FK + ["--lengths", "200", "200", "200", "--method", "nr", "--iterations", "0"],
         _arg("kin fk", "--iterations", "an integer in [1, 1000]", "0")),
    Case("fk-guess-inf", FK + ["--lengths", "200", "200", "200", "--method", "nr", "--guess", "230", "inf", "45"],
         _arg("kin fk", "--guess", "a finite number of mm or degrees in [-1e+06, 1e+06]", "inf")),
    Case("ik-pose-nan", IK + ["--pose", "nan", "150", "45"],
         _arg("kin ik", "--pose", "a finite number of mm or degrees in [-1e+06, 1e+06]", "nan")),
    Case("ik-pose-1e300", IK + ["--pose", "1e300", "150", "45"],
         _arg("kin ik", "--pose", "a finite number of mm or degrees in [-1e+06, 1e+06]", "1e300")),
    # --- estimator configurations -----------------------------------------------------------
    Case("config-q-1e308", CHECK,
         "hil: error: {tmp}/est.toml: kalman.q: 1e+308 is outside [0, 1e+06] deg² per sample: larger variances "
         "overflow the covariance",
         setup=_write("est.toml", "[kalman]\nq = [[1e308, 0.005], [0.001, 0.005], [0.001, 0.005], [0.001, 0.005]]\n")),
    Case("config-r-negative", CHECK,
         "hil: error: {tmp}/est.toml: kalman.r: -1 is outside [1e-09, 1e+06] deg²: the measurement variance must "
         "be positive and finite", setup=_write("est.toml", "[kalman]\nr = [-1, 0.5, 3.75, 1.5]\n")),
    Case("config-tau-1", CHECK,
         "hil: error: {tmp}/est.toml: complementary.tau: 1 is outside (0, 1): eq. (4) needs 0 < tau < 1",
         setup=_write("est.toml", "[complementary]\ntau = [0.9, 1.0, 0.9, 0.9]\n")),
    Case("config-tau-0", CHECK,
         "hil: error: {tmp}/est.toml: complementary.tau: 0 is outside (0, 1): eq. (4) needs 0 < tau < 1",
         setup=_write("est.toml", "[complementary]\ntau = [0, 0.9, 0.9, 0.9]\n")),
    Case("config-tau-nan", CHECK, "hil: error: {tmp}/est.toml: complementary.tau: all values must be finite",
         setup=_write("est.toml", "[complementary]\ntau = [nan, 0.9, 0.9, 0.9]\n")),
    Case("config-accel-min-meaningless", CHECK,
         "hil: error: {tmp}/est.toml: orientation.accel_min_g: 1.5 is outside [0, 0.9] g: in-plane gravity is at "
         "most 1 g, so above 0.9 g nearly every angle is flagged",
         setup=_write("est.toml", "[orientation]\naccel_min_g = 1.5\n")),
    Case("config-tol-meaningless", CHECK,
         "hil: error: {tmp}/est.toml: nr.tol_mm: 1e-300 is outside [1e-09, 10] mm: below 1e-9 mm no sample "
         "converges in double precision", setup=_write("est.toml", "[nr]\ntol_mm = 1e-300\n")),
    Case("config-boolean", CHECK,
         "hil: error: {tmp}/est.toml: kalman.p0: expected numbers of shape [2], got true (a boolean)",
         setup=_write("est.toml", "[kalman]\np0 = [true, 0.0]\n")),
    Case("config-leg-set-boolean", CHECK,
         "hil: error: {tmp}/est.toml: lls.leg_sets: expected a list of lists of leg numbers, e.g. [[1, 3], [1, 2, 3]]",
         setup=_write("est.toml", "[lls]\nleg_sets = [[true, 3]]\n")),
    Case("config-integer-too-big", CHECK,
         "hil: error: {tmp}/est.toml: lls.cond_limit: integer 999999999999… (400 digits) is too large for a "
         "number (beyond ±1.8e308)", setup=_write("est.toml", "[lls]\ncond_limit = " + "9" * 400 + "\n")),
    Case("config-deep", CHECK,
         "hil: error: {tmp}/est.toml: (syntax): not valid TOML: arrays or tables nested too deeply",
         setup=_write("est.toml", "[kalman]\nr = " + "[" * 5000 + "]" * 5000 + "\n")),
    Case("config-not-utf8", CHECK,
         "hil: error: {tmp}/est.toml: (file): not UTF-8 text: " + _bad_byte(CONFIG_LATIN1),
         setup=_write("est.toml", CONFIG_LATIN1)),
    Case("config-dev-zero", ["kin", "config", "--check", "/dev/zero"],
         "hil: error: /dev/zero: (file): cannot read: a device, expected a regular file"),
    # --- points files, vision numbers -------------------------------------------------------
    Case("points-not-utf8", ["vision", "calibrate", "--points", "{tmp}/p.csv", "--out", "{tmp}/cal.json"],
         "hil: error: {tmp}/p.csv: not UTF-8 text: " + _bad_byte(POINTS_LATIN1), setup=_write("p.csv", POINTS_LATIN1)),
    Case("points-nan", ["vision", "calibrate", "--points", "{tmp}/p.csv", "--out", "{tmp}/cal.json"],
         "hil: error: {tmp}/p.csv: line 2: not finite numbers: {'u_px': '1', 'v_px': '2', 'x_mm': '3', 'y_mm': 'nan'}",
         setup=_write("p.csv", "u_px,v_px,x_mm,y_mm\n1,2,3,nan\n")),
    Case("points-fifo", ["vision", "calibrate", "--points", "{tmp}/fifo", "--out", "{tmp}/cal.json"],
         "hil: error: {tmp}/fifo: cannot read points file: a FIFO, expected a regular file", setup=_fifo),
    *[Case(f"calibration-{name}", ["vision", "track", "{tmp}/v.mp4", "--rig", "planar_3rpr_paper",
                                   "--calibration", path, "--out", "{tmp}/poses.csv"], f"hil: error: {message}", setup=setup)
      for name, path, message, setup in [
          ("dev-zero", "/dev/zero", "/dev/zero: cannot read: a device, expected a regular file", None),
          ("fifo", "{tmp}/fifo", "{tmp}/fifo: cannot read: a FIFO, expected a regular file", _fifo),
          ("not-utf8", "{tmp}/cal.json", "{tmp}/cal.json: not UTF-8 text: " + _bad_byte(CALIBRATION_LATIN1),
           _write("cal.json", CALIBRATION_LATIN1)),
          ("deep", "{tmp}/cal.json", "{tmp}/cal.json: not a JSON calibration file (nested too deeply)",
           _write("cal.json", "[" * 100_000 + "]" * 100_000)),
      ]],
    Case("vision-mm-per-px-nan", ["vision", "calibrate", "--mm-per-px", "nan", "--origin-px", "0", "0",
                                  "--out", "{tmp}/cal.json"],
         _arg("vision calibrate", "--mm-per-px", "a finite number of mm in (0, 1000]", "nan")),
    Case("vision-square-negative", ["vision", "calibrate", "--checkerboard", "{tmp}/b.png", "--square-mm", "-20",
                                    "--out", "{tmp}/cal.json"],
         _arg("vision calibrate", "--square-mm", "a finite number of mm in (0, 10000]", "-20")),
    Case("vision-render-resolution-0", ["vision", "render", "{tmp}/v.mp4", "--rig", "planar_3rpr_paper",
                                        "--resolution", "0", "0"],
         _arg("vision render", "--resolution", "an integer of pixels in [16, 20000]", "0")),
    # --- hil demo, hil bench ----------------------------------------------------------------
    Case("demo-rate-0", ["demo", "--out", "{tmp}/d", "--rate", "0"],
         _arg("demo", "--rate", "a finite number of Hz in [1, 10000]", "0")),
    Case("demo-duration-nan", ["demo", "--out", "{tmp}/d", "--duration", "nan"],
         _arg("demo", "--duration", SECONDS_TRAJ, "nan")),
    # `hil bench` is an alias of `hil perf`: argparse names the command by its own name
    Case("bench-kin-n-0", ["bench", "kin", "--n", "0"],
         _arg("perf kin", "--n", "an integer in [1, 1000000000]", "0")),
    Case("perf-kin-n-0", ["perf", "kin", "--n", "0"],
         _arg("perf kin", "--n", "an integer in [1, 1000000000]", "0")),
]


@parametrize(CASES)
def test_bad_input_gives_one_line(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)


# --- hil replay --config: needs a recording to get as far as the configuration --------------------

@pytest.fixture(scope="module")
def session_file(tmp_path_factory):
    from tests.replay.conftest import record_emulated_session

    return record_emulated_session(tmp_path_factory.mktemp("session") / "s.mcap", duration_s=2.0, speed=8.0)


REPLAY_CONFIG_CASES = [
    ("not-utf8", CONFIG_LATIN1, "(file): not UTF-8 text: " + _bad_byte(CONFIG_LATIN1)),
    ("q-1e308", b"[kalman]\nq = [[1e308, 0.005], [0.001, 0.005], [0.001, 0.005], [0.001, 0.005]]\n",
     "kalman.q: 1e+308 is outside [0, 1e+06] deg² per sample: larger variances overflow the covariance"),
]


@pytest.mark.parametrize("name,content,problem", REPLAY_CONFIG_CASES, ids=[c[0] for c in REPLAY_CONFIG_CASES])
def test_replay_refuses_a_bad_configuration(session_file, tmp_path, capfd, name, content, problem):
    def setup(tmp: Path) -> None:
        shutil.copy(session_file, tmp / "s.mcap")
        (tmp / "est.toml").write_bytes(content)

    case = Case(f"replay-config-{name}", ["replay", "{tmp}/s.mcap", "--config", "{tmp}/est.toml", "--out", "{tmp}/rep"],
                f"hil: error: {{tmp}}/est.toml: {problem}", setup=setup)
    check_case(case, tmp_path, capfd)
