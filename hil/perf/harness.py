"""`hil bench harness`: the highest sample rate the harness records with zero loss, and the
recorder's throughput.

Zero-loss rate: for each rate, `hil emulate` runs as its own process (its own core, as a
device would be; its controller fast enough for the rate, `--device-speedup`) behind a real pty, and a full `hil run`-equivalent session (4 IMUs, 3 pots,
SIM_TRUTH, live estimates, every topic recorded) streams a sine trajectory from it. A rate
passes when no frame is lost (sequence gaps), no byte is corrupt, the device skipped no frame
for a full TX buffer, and the host kept up (it handled the last sample within 10 % of the device time after the first).
Recording throughput: `Recorder.write` of the session's per-sample message mix, messages/s.
Medians over repeats."""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hil.commands import _args
from hil.devices.emulator.options import DEVICE_SPEEDUP
from hil.core.estimation.config import BODIES
from hil.host.recording import Recorder
from hil.core.kinematics.interface import check_session_kind
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import sine_trajectory

TARGET_RATE_HZ = 1000.0


def register(subparsers) -> None:
    p = subparsers.add_parser("harness", help="highest zero-loss sample rate over the pty, recording throughput")
    p.add_argument("--rig", default="planar_3rpr_paper")
    p.add_argument("--rates", default="200,500,1000,1500,2000", help="sample rates to try, Hz (comma-separated)")
    p.add_argument("--seconds", type=_args.wall_s, default=5.0, help="session length per try (device = wall time)")
    p.add_argument("--repeats", type=_args.count, default=3, help="tries per rate; a rate passes when the median try passes")
    p.add_argument("--messages", type=_args.count, default=100_000, help="messages per recording-throughput run")
    p.add_argument("--device-speedup", type=DEVICE_SPEEDUP, default=100.0,
                   help="emulated controller speed vs the paper's Mega (default 100: work mode 4 then costs "
                        "173 µs, so the device is not what limits the rate)")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.set_defaults(func=main)


def _start_emulator(rig: str, link: Path, device_speedup: float) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "hil", "emulate", "--rig", rig, "--link", str(link),
                             "--device-speedup", str(device_speedup)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if "hil emulate" not in line:
        proc.kill()
        raise RuntimeError(f"emulator did not start: {line!r} {proc.stderr.read()[-500:]}")
    return proc


def session_try(rig, rig_name: str, rate_hz: float, seconds: float, workdir: Path, device_speedup: float) -> dict:
    link = workdir / f"emu-{os.getpid()}-{int(rate_hz)}"
    emu = _start_emulator(rig_name, link, device_speedup)
    try:
        out = workdir / f"bench-{int(rate_hz)}.mcap"
        cfg = SessionConfig(rig=rig, trajectory=sine_trajectory(rig, seconds), out=out, rate_hz=rate_hz,
                            port=str(link), watchdog_ms=1000)
        runner = SessionRunner(cfg, progress=False)
        error = None
        try:
            stats = runner.run()
        except Exception as exc:  # noqa: BLE001 - a failed try is a result of the benchmark
            stats, error = runner.stats, f"{type(exc).__name__}: {exc}"
        dec = stats.link.get("decoder", {})
        errors = sum(v for k, v in dec.items() if k not in ("frames", "bytes"))
        skipped = stats.device_status.get("tx_frames_skipped", 0)
        lag = stats.streaming_wall_s / max(stats.device_elapsed_s, 1e-9)
        passed = (error is None and stats.link.get("frames_lost", 1) == 0 and errors == 0 and skipped == 0
                  and stats.samples > 0.95 * rate_hz * seconds and lag < 1.1)
        messages = runner.recorder.message_count if runner.recorder else 0
        out.unlink(missing_ok=True)
        return {"rate_hz": rate_hz, "passed": passed, "samples": stats.samples,
                "achieved_rate_hz": stats.achieved_rate_hz, "frames_lost": stats.link.get("frames_lost"),
                "decode_errors": errors, "tx_frames_skipped": skipped, "wall_over_device_time": lag,
                "recorded_messages_per_s": messages / max(stats.streaming_wall_s, 1e-9), "error": error}
    finally:
        emu.terminate()
        try:
            emu.wait(timeout=10)
        except subprocess.TimeoutExpired:
            emu.kill()


def recorder_throughput(n: int, workdir: Path) -> float:
    """messages/s of the recorder for the per-sample mix of a session (sample, 4 IMUs, 3 actuators,
    truth, 3 estimates, wire chunk)."""
    imu = {"t_us": 0, "accel_mps2": [0.0123, 9.7981, 0.3342], "gyro_dps": [0.11, -0.23, 12.5], "valid": True}
    act = {"t_us": 0, "pot_raw": 512, "length_mm": 218.0547, "drive": -12}
    sample = {"t_us": 0, "t_device_us": 0, "seq": 0, "imu": [16384] * 24, "pot": [512, 500, 490],
              "drive": [0, -12, 30], "state": 15}
    truth = {"t_us": 0, "x_mm": 212.5, "y_mm": 152.5, "gamma_deg": 28.0, "length_mm": [215.7, 197.9, 205.6],
             "angle_deg": [35.1, 110.2, -25.3, 28.0]}
    est = {"t_us": 0, "method": "lls2", "x_mm": 212.4, "y_mm": 152.6, "gamma_deg": 28.1}
    mix = ([("/device/sample", sample)] + [(f"/imu/{n_}", imu) for n_ in BODIES]
           + [(f"/actuator/leg{k}", act) for k in (1, 2, 3)] + [("/sim/truth", truth)] + [("/estimate/live", est)] * 3)
    path = workdir / "throughput.mcap"
    rec = Recorder(path)
    start = time.perf_counter()
    i = 0
    while i < n:
        for topic, msg in mix:
            rec.write(topic, msg, i, i)
            i += 1
        rec.write_wire("/wire/rx", b"\x05" * 120, i)
        i += 1
    rec.close()
    rate = i / (time.perf_counter() - start)
    path.unlink(missing_ok=True)
    return rate


def main(args) -> int:
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    rig = resolve_rig(args.rig)
    check_session_kind(rig.mechanism, args.rig)
    rates = [float(r) for r in args.rates.split(",")]
    results = []
    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp, \
            Progress(transient=True, console=Console(stderr=True)) as progress:
        workdir = Path(tmp)
        task = progress.add_task("zero-loss sessions", total=len(rates) * args.repeats + args.repeats)
        for rate in rates:
            tries = []
            for _ in range(args.repeats):
                tries.append(session_try(rig, args.rig, rate, args.seconds, workdir, args.device_speedup))
                progress.advance(task)
            passes = sum(t["passed"] for t in tries)
            results.append({
                "rate_hz": rate, "passed": passes * 2 > len(tries), "passes": passes, "tries": len(tries),
                "achieved_rate_hz_median": statistics.median(t["achieved_rate_hz"] for t in tries),
                "frames_lost_median": statistics.median(t["frames_lost"] or 0 for t in tries),
                "wall_over_device_time_median": statistics.median(t["wall_over_device_time"] for t in tries),
                "recorded_messages_per_s_median": statistics.median(t["recorded_messages_per_s"] for t in tries),
                "errors": [t["error"] for t in tries if t["error"]],
            })
        throughput = []
        for _ in range(args.repeats):
            throughput.append(recorder_throughput(args.messages, workdir))
            progress.advance(task)
    best = max((r["rate_hz"] for r in results if r["passed"]), default=0.0)
    doc = {"benchmark": "harness", "seconds_per_try": args.seconds, "repeats": args.repeats,
           "device_speedup": args.device_speedup,
           "highest_zero_loss_rate_hz": best, "target_rate_hz": TARGET_RATE_HZ, "rates": results,
           "recorder_messages_per_s_median": statistics.median(throughput),
           "recorder_messages_per_s_runs": [round(v) for v in throughput]}
    if args.json:
        print(json.dumps(doc))
        return 0
    table = Table(title=f"harness over a pty, 4 IMUs, {args.seconds:g} s sessions, {args.repeats} tries per rate")
    for col in ("rate", "zero loss", "achieved", "frames lost", "wall/device time", "recorded msg/s"):
        table.add_column(col, justify="right")
    for r in results:
        table.add_row(f"{r['rate_hz']:g} Hz", f"{r['passes']}/{r['tries']}", f"{r['achieved_rate_hz_median']:.1f} Hz",
                      f"{r['frames_lost_median']:g}", f"{r['wall_over_device_time_median']:.2f}",
                      f"{r['recorded_messages_per_s_median']:.0f}")
    console = Console()
    console.print(table)
    console.print(f"highest zero-loss rate: {best:g} Hz (target {TARGET_RATE_HZ:g} Hz)")
    console.print(f"recorder throughput: {doc['recorder_messages_per_s_median']:.0f} messages/s "
                  f"(median of {args.repeats})")
    for r in results:
        for e in r["errors"]:
            console.print(f"  {r['rate_hz']:g} Hz: {e}")
    return 0
