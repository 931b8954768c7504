"""`hil bench faults`: every fault a bench meets, at several sample rates, on the emulator and on
the firmware under simavr; for each, whether the session ended as it should, the host's counters
against what was injected, the corrupted samples recorded (must be 0) and the data kept after the
fault.

Each case is a full session (`hil run --emulate` equivalent: handshake, configure, setpoints, live
estimates, every topic recorded) of `--seconds` of a sine trajectory at one rate, with one fault at
`--fault-at` device seconds after power-on:

| fault | injected | a clean end is |
|---|---|---|
| tx-drop, tx-corrupt | device→host bytes dropped / altered at 1e-3 per byte | completes |
| rx-drop, rx-corrupt | host→device bytes dropped / altered at 5e-3 per byte | completes |
| stall | the device loop freezes for 0.5 s | completes |
| reboot | the device resets (new boot id) | completes, one reboot seen |
| disconnect | the link goes away for good | "device link lost" error, finished recording |
| dead-imu | IMU 1 (leg2) stops answering | completes, its valid bit clear from then on |

Ground truth is what the device emitted: a tap (`fault_model.FaultTap`) in place of the
endpoint's TX fault channel keeps every frame before the fault is applied. A recorded sample is
*corrupted* when no sent sample has the same device time and the same IMU, pot, drive and state
fields. The expectations for the counters are derived from the injector's exact counts
(`fault_model`'s docstring gives the model and its 5 σ bounds).

The virtual board injects link faults at its UART (`ByteFaults`, as the emulator) and a dead IMU
by taking the MPU-9250 off the simulated bus (`VirtualBoard.set_imu_present`). A stall and a
reboot are not supported there: the board's clock is simavr's cycle counter, so the firmware
cannot be frozen while time goes on, and libvboard exposes no reset.
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
import time
import traceback
from pathlib import Path

from firmware_proto import messages as m
from hil.perf import fault_model as fm
from hil.commands._args import number, seed as seed_number
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.errors import HilError
from hil.core.kinematics.interface import check_session_kind
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import sine_trajectory
from hil.devices.urls.devices import local_device_url
from hil.devices.virtual_board import DEFAULT_FIRMWARE, VirtualBoardError, load_library, virtual_board_factory

FAULTS = ("tx-drop", "tx-corrupt", "rx-drop", "rx-corrupt", "stall", "reboot", "disconnect", "dead-imu")
TARGETS = ("emulator", "vboard")
TX_RATE = 1e-3  # per byte: about one SAMPLE frame in twelve is hit, enough for the statistics
RX_RATE = 5e-3  # per byte: host frames are short and few; a command still gets through in 4 tries
STALL_S = 0.5
DEAD_IMU = 1
VBOARD_UNSUPPORTED = {
    "stall": "not supported on vboard: its clock is simavr's cycle counter, the firmware cannot freeze while time runs",
    "reboot": "not supported on vboard: libvboard exposes no CPU reset",
}
LINK_LOST = "device link lost"


def fault_config(fault: str, at_s: float) -> FaultConfig:
    return {
        "tx-drop": FaultConfig(tx_drop_rate=TX_RATE),
        "tx-corrupt": FaultConfig(tx_corrupt_rate=TX_RATE),
        "rx-drop": FaultConfig(rx_drop_rate=RX_RATE),
        "rx-corrupt": FaultConfig(rx_corrupt_rate=RX_RATE),
        "stall": FaultConfig(stall_at_s=at_s, stall_s=STALL_S),
        "reboot": FaultConfig(reboot_at_s=at_s),
        "disconnect": FaultConfig(disconnect_at_s=at_s),
        "dead-imu": FaultConfig(imu_dead=DEAD_IMU, imu_dead_at_s=at_s),
    }[fault]


class _DeadImuAt:
    """A virtual board whose IMU `imu` leaves the bus at device time `at_us` (a device endpoint)."""

    def __init__(self, board, imu: int, at_us: float):
        self.board, self.imu, self.at_us, self.done = board, imu, at_us, False

    def __getattr__(self, name):  # receive, next_event_us, note_tx_skipped, disconnected, now_us, close
        return getattr(self.board, name)

    def advance(self, until_us: float) -> list[bytes]:
        if self.done or until_us < self.at_us:
            return self.board.advance(until_us)
        frames = self.board.advance(self.at_us)
        self.board.set_imu_present(self.imu, False)
        self.done = True
        return frames + self.board.advance(until_us)


def _factory(target: str, fault: str, at_s: float, endpoints: list):
    """A SessionConfig.device_factory that taps both fault channels of the endpoint it builds."""
    make_board = virtual_board_factory() if target == "vboard" else None

    def factory(rig, config):
        if target == "emulator":
            dev = EmulatedDevice(rig, config)
        else:
            dev = make_board(rig, config)
        dev.tx_faults = fm.FaultTap(dev.tx_faults, keep=True)
        dev.rx_faults = fm.FaultTap(dev.rx_faults)
        endpoints.append(dev)
        if target == "vboard" and fault == "dead-imu":
            return _DeadImuAt(dev, DEAD_IMU, at_s * 1e6)
        return dev

    return factory


def _read_samples(path: Path) -> list[dict]:
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        return [json.loads(msg.data) for _, _, msg in reader.iter_messages(topics=["/device/sample"],
                                                                            log_time_order=False)]


def run_case(rig, target: str, fault: str, rate_hz: float, *, seconds: float, at_s: float, speed: float,
             seed: int, workdir: Path, attempts: int = 3) -> dict:
    """One (target, fault, rate) session. The fault time is on the device clock from power-on; a
    session whose stream started after it (a slow handshake on a loaded host) tested nothing, so it
    is run again, up to `attempts` times."""
    case = {"target": target, "fault": fault, "rate_hz": rate_hz}
    if target == "vboard" and fault in VBOARD_UNSUPPORTED:
        return {**case, "supported": False, "note": VBOARD_UNSUPPORTED[fault], "clean": None}
    for attempt in range(1, attempts + 1):
        result = _session(rig, target, fault, rate_hz, seconds=seconds, at_s=at_s, speed=speed, seed=seed,
                          workdir=workdir)
        first = result.pop("_first_sample_s", None)
        result["attempts"] = attempt
        result["stream_started_s"] = first
        if first is not None and first < at_s:
            break
        result["clean"] = False
        result["note"] = f"the stream started at {first} s, not before the fault at {at_s:g} s: nothing was tested"
    return {**case, **result}


def _session(rig, target: str, fault: str, rate_hz: float, *, seconds: float, at_s: float, speed: float,
             seed: int, workdir: Path) -> dict:
    faults = fault_config(fault, at_s)
    endpoint_faults = FaultConfig() if target == "vboard" and fault == "dead-imu" else faults
    endpoints: list = []
    out = Path(tempfile.mkdtemp(dir=workdir)) / f"{target}-{fault}-{int(rate_hz)}.mcap"
    cfg = SessionConfig(rig=rig, trajectory=sine_trajectory(rig, seconds), out=out, rate_hz=rate_hz,
                        port=local_device_url(rig, EmulatorConfig(seed=seed, faults=endpoint_faults), speed=speed,
                                              factory=_factory(target, fault, at_s, endpoints)),
                        work_mode=m.WorkMode.LENGTHS_IMUS_CONTROL, watchdog_ms=500)
    runner = SessionRunner(cfg, progress=False)
    start = time.perf_counter()
    error, bug = None, None
    try:
        stats = runner.run()
    except HilError as exc:
        stats, error = runner.stats, str(exc)
    except Exception as exc:  # noqa: BLE001 - a crash is this case's result, the matrix goes on
        stats, error, bug = runner.stats, f"{type(exc).__name__}: {exc}", traceback.format_exc(limit=4)
    finally:
        for dev in endpoints:
            if hasattr(dev, "close"):
                dev.close()
    wall_s = time.perf_counter() - start
    if not endpoints:
        return {"supported": True, "clean": False, "error": error, "bug": bug, "wall_s": wall_s}
    result = evaluate(fault, at_s, rate_hz, endpoints[0], stats, out, error, bug)
    out.unlink(missing_ok=True)
    return {"supported": True, "wall_s": round(wall_s, 2), **result}


def evaluate(fault: str, at_s: float, rate_hz: float, dev, stats, out: Path, error: str | None,
             bug: str | None) -> dict:
    """Everything the case reports, from the session's counters, the recording and the tap."""
    part = out.with_name(out.name + ".part")
    finished = out.exists() and not part.exists()
    recorded, read_error = [], None
    try:
        recorded = _read_samples(out) if finished else []
    except Exception as exc:  # noqa: BLE001 - an unreadable recording is a result
        read_error = f"{type(exc).__name__}: {exc}"
    sent = fm.sent_stream(dev.tx_faults, dev.n_imu)
    matched, corrupted = fm.match_recording(recorded, sent.samples)
    after = fm.after_fault_mask(sent.samples, fault, at_s * 1e6)
    recorded_after = sum(1 for i in matched if i is not None and after[i])
    sent_after = sum(after)

    link = stats.link or {}
    dec = link.get("decoder", {})
    decode_errors = sum(v for k, v in dec.items() if k not in ("frames", "bytes", "truncated"))
    host = {"samples_received": stats.samples, "frames_lost": link.get("frames_lost"), "crc": dec.get("crc", 0),
            "cobs": dec.get("cobs", 0), "length": dec.get("length", 0),
            "other_decode_errors": decode_errors - dec.get("crc", 0) - dec.get("cobs", 0) - dec.get("length", 0),
            "reboots": stats.reboots, "command_retries": link.get("command_retries"),
            "invalid_imu_samples": stats.invalid_imu_samples,
            "device_status": dict(stats.device_status), "summary_samples_sent": stats.device_status.get("samples_sent")}
    skipped = getattr(dev, "tx_skipped_by_link", None)
    if skipped is None:
        skipped = dev.counters.tx_frames_skipped
    checks: dict[str, dict] = {}
    received_ok = stats.samples == len(recorded)
    checks["recorded_equals_received"] = {"observed": len(recorded), "expected": stats.samples, "pass": received_ok}
    checks["corrupted_samples_recorded"] = {"observed": corrupted, "expected": 0, "pass": corrupted == 0}

    injected: dict = {"tx": fm.link_expectation(dev.tx_faults).as_dict(),
                      "rx": fm.link_expectation(dev.rx_faults).as_dict(),
                      "sample_frames_sent": len(sent.samples), "sample_frames_damaged": sum(sent.damaged),
                      "device_frames_skipped": skipped}
    if fault.startswith("tx-"):
        exp = fm.link_expectation(dev.tx_faults)
        checks["decoder_errors_vs_damaged_frames"] = exp.check(decode_errors)
        checks["frames_lost_vs_damaged_frames"] = exp.check(link.get("frames_lost", -1), slack=skipped)
        checks["samples_received_binomial"] = fm.survival_check(len(sent.samples), sent.frame_bytes,
                                                               exp.rate_per_byte, stats.samples)
    else:
        checks["no_loss_device_to_host"] = {"observed": {"frames_lost": link.get("frames_lost"),
                                                         "decode_errors": decode_errors},
                                            "expected": 0, "pass": link.get("frames_lost") == 0 and decode_errors == 0}
        missing = [i for i in range(len(sent.samples)) if i not in set(matched)]
        checks["samples_received_vs_sent"] = {"observed": stats.samples, "expected": len(sent.samples),
                                              **_missing_allowed(fault, missing, sent.samples, after)}
    if fault.startswith("rx-"):
        exp = fm.link_expectation(dev.rx_faults)
        st = stats.device_status
        dev_errors = st.get("rx_crc_errors", 0) + st.get("rx_framing_errors", 0) if st else None
        checks["device_rx_errors_vs_damaged_frames"] = (exp.check(dev_errors) if dev_errors is not None else
                                                        {"observed": None, "pass": False, "note": "no final STATUS"})
    if fault == "reboot":
        checks["one_reboot_seen"] = {"observed": stats.reboots, "expected": 1, "pass": stats.reboots == 1}
    checks["summary_sent_figure"] = _summary_sent_check(stats, len(sent.samples),
                                                        exact=error is None and fault != "reboot")
    if fault == "stall":
        t = [r["t_device_us"] for r in recorded]
        gap_s = max((b - a for a, b in zip(t, t[1:])), default=0) * 1e-6
        checks["stall_gap_in_recording"] = {"observed_s": round(gap_s, 4), "expected_s": STALL_S,
                                            "pass": abs(gap_s - STALL_S) <= 2.0 / rate_hz}
    if fault == "dead-imu":
        # a sample is stamped when it starts and reads its IMUs after that: one that started
        # within a period before the fault may have read the IMU either side of it
        bit, period_us, at_us = 1 << DEAD_IMU, 1e6 / rate_hz, at_s * 1e6
        wrong = sum(1 for r, i in zip(recorded, matched)
                    if i is not None and bool(r["state"] & bit) == after[i]
                    and not at_us - period_us <= r["t_device_us"] < at_us)
        checks["dead_imu_valid_bit"] = {"observed_wrong": wrong, "expected": 0, "pass": wrong == 0}

    expected_error = LINK_LOST if fault == "disconnect" else None
    if expected_error is None:
        outcome_ok = error is None
    else:
        outcome_ok = error is not None and expected_error in error and "\n" not in error
    # ended cleanly: the expected end, a finished readable recording, nothing corrupted in it
    clean = bool(outcome_ok and bug is None and finished and read_error is None and corrupted == 0)
    return {
        "_first_sample_s": sent.samples[0].t_us * 1e-6 if sent.samples else None,
        "clean": clean, "checks_pass": all(c["pass"] for c in checks.values()),
        "expected_end": expected_error or "completes", "error": error, "bug": bug,
        "recording_finished": finished, "recording_error": read_error,
        "host": host, "injected": injected, "checks": checks,
        "corrupted_samples_recorded": corrupted,
        "after_fault": {"sent": sent_after, "recorded": recorded_after,
                        "kept": round(recorded_after / sent_after, 4) if sent_after else None},
    }


def _missing_allowed(fault: str, missing: list[int], sent: list, after: list[bool]) -> dict:
    """Sent samples the host never got. None may go missing, except: a disconnect loses what was
    in flight, the tail of the stream (at most 0.1 s of device time); a reboot loses what was
    still in the device's TX queue at the reset, the samples just before the new boot (at most
    0.05 s), as a real controller's UART ring is lost when it resets."""
    if not missing:
        return {"missing": 0, "pass": True}
    if fault == "disconnect":
        end = len(sent)
        window_s = 0.1
    elif fault == "reboot" and any(after):
        end = after.index(True)
        window_s = 0.05
    else:
        return {"missing": len(missing), "pass": False}
    tail = missing == list(range(end - len(missing), end))
    span_s = (sent[end - 1].t_us - sent[missing[0]].t_us) * 1e-6
    return {"missing": len(missing), "missing_span_s": round(span_s, 4), "allowed_window_s": window_s,
            "pass": bool(tail and span_s <= window_s)}


def _summary_sent_check(stats, sent: int, exact: bool) -> dict:
    """The session summary's "N received of M sent": never fewer than the N the host received nor
    more than the device sent; exactly what it sent when the host saw its final count (`exact`:
    the session completed without a reboot, whose lost TX queue the host cannot count)."""
    row = dict(stats.rows()).get("samples", "")
    found = re.search(r"of (\d+) sent", row)
    claimed = int(found.group(1)) if found else None
    ok = claimed is None or (stats.samples <= claimed <= sent and (claimed == sent or not exact))
    return {"observed": row, "expected_sent": sent, "exact": exact, "pass": bool(ok)}


def _csv(kind, allowed=None):
    def parse(text: str) -> list:
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"must be a comma-separated list, got {text!r}")
        if allowed is not None:
            unknown = [t for t in items if t not in allowed]
            if unknown:
                raise argparse.ArgumentTypeError(f"unknown {', '.join(unknown)}; choose from {', '.join(allowed)}")
            return items
        try:
            return [kind(t) for t in items]
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(f"{exc} (in {text!r})") from None

    return parse


def register(subparsers) -> None:
    p = subparsers.add_parser("faults", help="fault matrix: each fault at several rates, emulator and virtual board",
                              description=__doc__.splitlines()[0])
    p.add_argument("--rig", default="planar_3rpr_paper")
    p.add_argument("--rates", type=_csv(number("Hz", 1.0, 2000.0)), default=[100.0, 200.0, 500.0],
                   help="sample rates, Hz (comma-separated; default 100,200,500)")
    p.add_argument("--targets", type=_csv(str, TARGETS), default=list(TARGETS),
                   help="emulator, vboard or both (default both)")
    p.add_argument("--faults", type=_csv(str, FAULTS), default=list(FAULTS),
                   help=f"faults to run (default all: {','.join(FAULTS)})")
    p.add_argument("--seconds", type=number("seconds", 0.5, 600.0), default=3.0,
                   help="trajectory length per session, device seconds (default 3)")
    p.add_argument("--fault-at", type=number("seconds", 0.0, 600.0, lo_open=True), default=1.5,
                   help="device time of the fault after power-on, s (default 1.5; streaming starts within ~1 s)")
    p.add_argument("--speed", type=number("", 0.01, 100.0), default=3.0,
                   help="emulator device clock vs wall clock (default 3)")
    p.add_argument("--vboard-speed", type=number("", 0.01, 10.0), default=0.25,
                   help="virtual board device clock vs wall clock (default 0.25: simavr keeps up on a shared core)")
    p.add_argument("--seed", type=seed_number, default=1)
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.set_defaults(func=main)


def main(args) -> int:
    from rich.console import Console
    from rich.progress import Progress

    if args.fault_at >= args.seconds:
        raise HilError(f"--fault-at {args.fault_at:g} s: must come before the end of the --seconds "
                       f"{args.seconds:g} s session (the stream starts near device time 0)")
    rig = resolve_rig(args.rig)
    check_session_kind(rig.mechanism, args.rig)
    if "vboard" in args.targets:
        if not DEFAULT_FIRMWARE.exists():
            raise VirtualBoardError(f"{DEFAULT_FIRMWARE}: firmware not built; run `make build` or pass --targets emulator")
        load_library()
    combos = [(t, f, r) for t in args.targets for f in args.faults for r in args.rates]
    cases = []
    with tempfile.TemporaryDirectory(prefix="hil-bench-faults-") as tmp, \
            Progress(transient=True, console=Console(stderr=True)) as progress:
        task = progress.add_task("fault matrix", total=len(combos))
        for target, fault, rate in combos:
            progress.update(task, description=f"{target} {fault} {rate:g} Hz")
            speed = args.speed if target == "emulator" else args.vboard_speed
            cases.append(run_case(rig, target, fault, rate, seconds=args.seconds, at_s=args.fault_at, speed=speed,
                                  seed=args.seed, workdir=Path(tmp)))
            progress.advance(task)
    ran = [c for c in cases if c.get("supported")]
    doc = {"benchmark": "faults", "seconds": args.seconds, "fault_at_s": args.fault_at, "speed": args.speed,
           "vboard_speed": args.vboard_speed, "seed": args.seed, "tx_rate_per_byte": TX_RATE,
           "rx_rate_per_byte": RX_RATE, "stall_s": STALL_S, "dead_imu": DEAD_IMU, "sigmas": fm.SIGMAS,
           "cases": cases, "all_clean": all(c["clean"] for c in ran),
           "all_checks_pass": all(c.get("checks_pass", False) for c in ran),
           "not_clean": [f"{c['target']} {c['fault']} {c['rate_hz']:g} Hz" for c in ran if not c["clean"]],
           "failed_checks": {f"{c['target']} {c['fault']} {c['rate_hz']:g} Hz":
                             [k for k, v in c.get("checks", {}).items() if not v["pass"]]
                             for c in ran if not c.get("checks_pass", False)}}
    if args.json:
        print(json.dumps(doc))
        return 0
    print_table(doc)
    return 0


def _counters_text(c: dict) -> str:
    h = c["host"]
    return (f"crc {h['crc']} cobs {h['cobs']} len {h['length']} other {h['other_decode_errors']} "
            f"lost {h['frames_lost']}")


def _injected_text(c: dict) -> str:
    inj = c["injected"]
    if c["fault"].startswith(("tx-", "rx-")):
        d = inj[c["fault"][:2]]
        return f"{d['dropped'] + d['corrupted']} B hit, {d['frames_damaged_min']} frames"
    return "-"


def print_table(doc: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"fault matrix: {doc['seconds']:g} s sessions, fault at {doc['fault_at_s']:g} s "
                        f"(emulator ×{doc['speed']:g}, vboard ×{doc['vboard_speed']:g})")
    for col in ("target", "fault", "rate", "clean", "received/sent", "host counters", "injected",
                "checks", "corrupted", "kept after fault"):
        table.add_column(col, justify="left" if col in ("target", "fault", "host counters") else "right")
    for c in doc["cases"]:
        if not c.get("supported"):
            table.add_row(c["target"], c["fault"], f"{c['rate_hz']:g} Hz", "-", c["note"], "", "", "", "", "")
            continue
        if "checks" not in c:
            table.add_row(c["target"], c["fault"], f"{c['rate_hz']:g} Hz", "NO", "", c["error"] or "", "", "", "", "")
            continue
        failed = [k for k, v in c["checks"].items() if not v["pass"]]
        a = c["after_fault"]
        table.add_row(c["target"], c["fault"], f"{c['rate_hz']:g} Hz", "yes" if c["clean"] else "NO",
                      f"{c['host']['samples_received']}/{c['injected']['sample_frames_sent']}", _counters_text(c),
                      _injected_text(c), "pass" if not failed else "FAIL " + ",".join(failed),
                      str(c["corrupted_samples_recorded"]),
                      "-" if a["kept"] is None else f"{a['recorded']}/{a['sent']}")
    console = Console()
    console.print(table)
    for c in doc["cases"]:
        if c.get("supported") and not c["clean"]:
            console.print(f"not clean: {c['target']} {c['fault']} {c['rate_hz']:g} Hz: {c.get('error') or ''}")
    for name, failed in doc["failed_checks"].items():
        console.print(f"failed checks: {name}: {', '.join(failed)}")
