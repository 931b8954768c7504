"""Bad device URLs (`--port emu://…`, `vboard://…`): each is refused in one line naming the URL and
the parameter, before any file is created, with the words the matching `hil emulate` flag uses."""

from tests.badinput.conftest import RIGS, Case, check_case, parametrize

RUN = ["run", "--rig", "planar_3rpr_paper", "--trajectory", "sine", "--duration", "1", "--no-progress",
       "--out", "{tmp}/s.mcap"]
EMU = "emu://planar_3rpr_paper"
KNOWN = ("accel-bias-mps2, accel-dlpf-cfg, accel-drift-mps2-per-sqrt-s, accel-scale-error, accel-white-mps2, "
         "backlash-mm, device-speedup, disturbance, disturbance-rpm, dlpf, dlpf-cfg, fault-disconnect-at, "
         "fault-imu-dead, fault-imu-dead-at, "
         "fault-mute-samples-at, fault-reboot-at, fault-rx-corrupt, fault-rx-drop, fault-stall, fault-stall-at, "
         "fault-tx-corrupt, fault-tx-drop, geometry-seed, gyro-bias-dps, gyro-drift-dps-per-sqrt-s, gyro-scale-error, "
         "gyro-vibration-dps, gyro-white-dps, i2c-clock-khz, jitter-us, joint-error-mm, no-sim-truth, noise-scale, "
         "pot-gain-error, pot-noise-lsb, pot-offset-mm, seed, sequential-reads, smplrt-div, speed, vibration-mps2")
_ELF_AT = KNOWN.index("fault-disconnect-at")  # vboard's own parameter, in alphabetical order


def _run(url: str) -> list[str]:
    return [*RUN, "--port", url]


CASES = [
    Case("unknown-parameter", _run(f"{EMU}?sed=1"),
         f"hil: error: {EMU}?sed=1: unknown parameter 'sed' (known: {KNOWN})"),
    Case("seed-negative", _run(f"{EMU}?seed=-1"),
         f"hil: error: {EMU}?seed=-1: parameter seed: must be an integer in [0, 2^64 - 1], got '-1'"),
    Case("speed-nan", _run(f"{EMU}?speed=nan"),
         f"hil: error: {EMU}?speed=nan: parameter speed: must be a finite number in [0.01, 1000], got 'nan'"),
    Case("speed-zero", _run(f"{EMU}?speed=0"),
         f"hil: error: {EMU}?speed=0: parameter speed: must be a finite number in [0.01, 1000], got '0'"),
    Case("noise-scale-too-large", _run(f"{EMU}?noise-scale=1e9"),
         f"hil: error: {EMU}?noise-scale=1e9: parameter noise-scale: must be a finite number in [0, 100], "
         "got '1e9'"),
    Case("joint-error-not-a-number", _run(f"{EMU}?joint-error-mm=abc"),
         f"hil: error: {EMU}?joint-error-mm=abc: parameter joint-error-mm: must be a finite number of mm "
         "in [0, 50], got 'abc'"),
    Case("fault-rate-one", _run(f"{EMU}?fault-tx-drop=1"),
         f"hil: error: {EMU}?fault-tx-drop=1: parameter fault-tx-drop: must be a finite number in [0, 1), got '1'"),
    Case("fault-time-without-fault", _run(f"{EMU}?fault-stall=1"),
         f"hil: error: {EMU}?fault-stall=1: fault-stall needs fault-stall-at S (when the stall starts)"),
    Case("flag-not-0-or-1", _run(f"{EMU}?no-sim-truth=maybe"),
         f"hil: error: {EMU}?no-sim-truth=maybe: parameter no-sim-truth: must be 1 or 0, got 'maybe'"),
    Case("parameter-twice", _run(f"{EMU}?seed=1&seed=2"),
         f"hil: error: {EMU}?seed=1&seed=2: parameter seed is given twice"),
    Case("parameter-without-value", _run(f"{EMU}?seed"),
         f"hil: error: {EMU}?seed: malformed query 'seed': write key=value pairs joined by '&'"),
    Case("no-rig", _run("emu://?seed=1"),
         "hil: error: emu://?seed=1: no rig: write emu://RIG (a name in rigs/ or a rig file)"),
    Case("unknown-rig", _run("emu://nosuch_rig"),
         "hil: error: emu://nosuch_rig: nosuch_rig: (file): no such rig file, nor a rig of that name in rigs/; "
         "the shipped rigs are " + ", ".join(sorted(p.stem for p in RIGS.glob("*.toml")))),
    Case("local-device-not-registered", _run(f"{EMU}?local=999"),
         f"hil: error: {EMU}?local=999: no in-process device 999 (made by local_device_url, opened once)"),
    Case("unknown-scheme", _run("emux://planar_3rpr_paper"),
         "hil: error: emux://planar_3rpr_paper: cannot open the port: invalid URL, protocol 'emux' not known"),
    Case("vboard-firmware-missing", _run("vboard://planar_3rpr_paper?elf={tmp}/none.elf"),
         "hil: error: vboard://planar_3rpr_paper?elf={tmp}/none.elf: {tmp}/none.elf: firmware not found; "
         "run `make build`"),
    Case("vboard-unknown-parameter", _run("vboard://planar_3rpr_paper?firmware=x.elf"),
         "hil: error: vboard://planar_3rpr_paper?firmware=x.elf: unknown parameter 'firmware' "
         f"(known: {KNOWN[:_ELF_AT]}elf, {KNOWN[_ELF_AT:]})"),
]


@parametrize(CASES)
def test_bad_device_url(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
