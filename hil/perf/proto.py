"""`hil bench proto`: encode and decode throughput of SAMPLE frames (frames/s) for the
Python streaming path, the Python bulk path and the host C codec, and wire bytes per
SAMPLE, and the cycles the ATmega2560 build takes per SAMPLE (under simavr). Medians over
repeated runs, by process CPU time (the rate one core achieves
while other processes share the machine) and by wall time; the C figures come from
firmware_proto/c's proto_bench program, built here with gcc."""

from __future__ import annotations

import json
import os
import re
import shutil
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

from firmware_proto import StreamDecoder, decode_capture_arrays, encode_frame, messages
from hil.commands import _args

C_DIR = Path(__file__).resolve().parents[2] / "firmware_proto" / "c"

# Targets of the protocol's design (frames/s on one core), and the SAMPLE size budget.
TARGETS = {
    "python_stream_decode_fps": 250_000,
    "python_bulk_decode_fps": 1_000_000,
    "c_decode_fps": 10_000_000,
}
SAMPLE_WIRE_BUDGET = 72


def register(subparsers) -> None:
    p = subparsers.add_parser("proto", help="protocol codec throughput (Python streaming, Python bulk, C) and SAMPLE size")
    p.add_argument("--frames", type=_args.count, default=200_000, help="SAMPLE frames per Python streaming run")
    p.add_argument("--bulk-frames", type=_args.count, default=1_000_000, help="SAMPLE frames per bulk and C run")
    p.add_argument("--repeats", type=_args.count, default=5, help="runs per figure; the median is reported")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.set_defaults(func=main)


def realistic_samples(n: int, seed: int = 1) -> list:
    """SAMPLE messages with the value statistics of a resting rig plus noise: small gyro
    readings, gravity on one accelerometer axis, 10-bit pots; so their COBS encoding has
    the zero bytes real data has."""
    rng = np.random.default_rng(seed)
    accel = rng.normal(0, 300, (n, 4, 3)).astype(np.int64)
    accel[:, :, 1] += 16384
    gyro = rng.normal(0, 40, (n, 4, 3)).astype(np.int64)
    imu = np.concatenate([accel, gyro], axis=2).reshape(n, 24).clip(-32768, 32767)
    pot = rng.integers(0, 1024, (n, 3))
    drive = rng.integers(-127, 128, (n, 3))
    return [
        messages.Sample(t_us=(2000 * i) & 0xFFFFFFFF, imu=tuple(imu[i].tolist()), pot=tuple(pot[i].tolist()),
                        drive=tuple(drive[i].tolist()), state=0x0F)
        for i in range(n)
    ]


def _median_rate(count: int, fn, repeats: int) -> tuple[float, float]:
    """Median frames/s over the runs, by process CPU time (what one core achieves, even
    while other processes share it) and by wall time."""
    cpu_rates, wall_rates = [], []
    for _ in range(repeats):
        wall0, cpu0 = time.perf_counter(), time.process_time()
        fn()
        cpu_rates.append(count / (time.process_time() - cpu0))
        wall_rates.append(count / (time.perf_counter() - wall0))
    return statistics.median(cpu_rates), statistics.median(wall_rates)


def _c_bench(frames: int, repeats: int) -> dict:
    subprocess.run(["make", "--no-print-directory", "-s", "-C", str(C_DIR), "host"], check=True, capture_output=True)
    out = subprocess.run(
        [str(C_DIR / "build" / "host" / "proto_bench"), str(frames), str(repeats)],
        check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out)


AVR_CLOCK_HZ = 16_000_000  # the Mega 2560's crystal


def _avr_cycles() -> dict | None:
    """Cycles per SAMPLE encode and decode of the ATmega2560 build, counted by its timer 1
    under simavr (cycle-accurate); None where avr-gcc or simavr is missing."""
    if not (shutil.which("avr-gcc") and shutil.which("simavr")):
        return None
    subprocess.run(["make", "--no-print-directory", "-s", "-C", str(C_DIR), "avr-bench"], check=True,
                   capture_output=True)
    result = subprocess.run(
        ["simavr", "-m", "atmega2560", "-f", str(AVR_CLOCK_HZ), str(C_DIR / "build" / "avr" / "cycle_bench.elf")],
        capture_output=True, text=True, timeout=120,
    )
    text = re.sub(r"\x1b\[[0-9;]*m", "", result.stdout + result.stderr)
    m = re.search(r"encode_cycles (\d+) decode_cycles (\d+) wire_bytes (\d+) frames (\d+)", text)
    if not m:
        raise RuntimeError(f"cycle bench printed no result: {text.strip()[:200]}")
    encode, decode = int(m.group(1)), int(m.group(2))
    return {
        "avr_encode_cycles": encode,
        "avr_decode_cycles": decode,
        "avr_encode_us": round(encode / AVR_CLOCK_HZ * 1e6, 1),
        "avr_decode_us": round(decode / AVR_CLOCK_HZ * 1e6, 1),
    }


def run(frames: int, bulk_frames: int, repeats: int, progress=None) -> dict:
    def step(text):
        if progress:
            progress.update(task, description=text)
            progress.advance(task)

    task = progress.add_task("preparing", total=8) if progress else None
    samples = realistic_samples(frames)
    wire = [encode_frame(s, i & 0xFFFF) for i, s in enumerate(samples)]
    capture = b"".join(wire)
    step("Python encode")
    encode_fps = _median_rate(frames, lambda: [encode_frame(s, 1) for s in samples], repeats)

    def stream_decode():
        decoder = StreamDecoder()
        got = 0
        for i in range(0, len(capture), 4096):  # serial-read-sized chunks
            got += len(decoder.feed(capture[i : i + 4096]))
        assert got == frames

    step("Python streaming decode")
    stream_fps = _median_rate(frames, stream_decode, repeats)
    bulk_capture = capture * max(1, bulk_frames // frames)
    bulk_count = frames * max(1, bulk_frames // frames)
    step("Python bulk decode (arrays)")
    bulk_fps = _median_rate(bulk_count, lambda: decode_capture_arrays(bulk_capture), repeats)
    check = decode_capture_arrays(bulk_capture)
    assert check.counters.frames == bulk_count and check.counters.errors == 0
    step("Python bulk decode (objects)")
    objects_fps = _median_rate(frames, lambda: decode_capture_arrays(capture).frames(), repeats)
    step("C codec")
    c = _c_bench(bulk_frames, repeats)
    step("ATmega2560 under simavr")
    avr = _avr_cycles()
    step("done")
    sizes = [len(w) for w in wire]
    worst = encode_frame(messages.Sample(0xFFFFFFFF, (-1,) * 24, (1023,) * 3, (-127,) * 3, 0xFFFF), 0xFFFF)
    return {
        "python_encode_fps": round(encode_fps[0]),
        "python_stream_decode_fps": round(stream_fps[0]),
        "python_bulk_decode_fps": round(bulk_fps[0]),
        "python_bulk_objects_decode_fps": round(objects_fps[0]),
        "c_encode_fps": c["encode_fps"],
        "c_decode_fps": c["decode_block_fps"],
        "c_decode_byte_by_byte_fps": c["decode_byte_fps"],
        "wall": {
            "python_encode_fps": round(encode_fps[1]),
            "python_stream_decode_fps": round(stream_fps[1]),
            "python_bulk_decode_fps": round(bulk_fps[1]),
            "python_bulk_objects_decode_fps": round(objects_fps[1]),
            "c_encode_fps": c["encode_wall_fps"],
            "c_decode_fps": c["decode_block_wall_fps"],
            "c_decode_byte_by_byte_fps": c["decode_byte_wall_fps"],
        },
        "sample_wire_bytes": max(sizes + [len(worst)]),
        "sample_wire_bytes_min": min(sizes),
        "frames": frames,
        "bulk_frames": bulk_count,
        "repeats": repeats,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "avr": avr,
    }


def main(args) -> int:
    if args.json:
        result = run(args.frames, args.bulk_frames, args.repeats)
        result["targets"] = TARGETS
        result["sample_wire_budget"] = SAMPLE_WIRE_BUDGET
        print(json.dumps(result))
    else:
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
        from rich.table import Table

        console = Console()
        with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=console,
                      transient=True) as progress:
            result = run(args.frames, args.bulk_frames, args.repeats, progress)
        table = Table(title=f"SAMPLE frames/s per core (process CPU time), median of {args.repeats} runs")
        table.add_column("path")
        table.add_column("encode frames/s", justify="right")
        table.add_column("decode frames/s", justify="right")
        table.add_column("decode target", justify="right")
        table.add_row("Python streaming", f"{result['python_encode_fps']:,}", f"{result['python_stream_decode_fps']:,}",
                      f"{TARGETS['python_stream_decode_fps']:,}")
        table.add_row("Python bulk (arrays)", "", f"{result['python_bulk_decode_fps']:,}",
                      f"{TARGETS['python_bulk_decode_fps']:,}")
        table.add_row("Python bulk (objects)", "", f"{result['python_bulk_objects_decode_fps']:,}", "")
        table.add_row("C (block feed)", f"{result['c_encode_fps']:,}", f"{result['c_decode_fps']:,}",
                      f"{TARGETS['c_decode_fps']:,}")
        table.add_row("C (byte by byte)", "", f"{result['c_decode_byte_by_byte_fps']:,}", "")
        console.print(table)
        console.print(f"wire bytes per SAMPLE: {result['sample_wire_bytes']} "
                      f"(budget {SAMPLE_WIRE_BUDGET}, framing and CRC included)")
        if result["avr"]:
            a = result["avr"]
            console.print(f"ATmega2560 at 16 MHz (simavr): encode {a['avr_encode_cycles']} cycles "
                          f"({a['avr_encode_us']} µs), decode byte by byte {a['avr_decode_cycles']} cycles "
                          f"({a['avr_decode_us']} µs) per SAMPLE")
        wall = result["wall"]
        console.print(f"by wall time (load average {result['load_average_1min']}): "
                      f"Python streaming {wall['python_stream_decode_fps']:,}, bulk {wall['python_bulk_decode_fps']:,}, "
                      f"C {wall['c_decode_fps']:,} decoded frames/s")
    missed = [k for k, v in TARGETS.items() if result[k] < v]
    if result["sample_wire_bytes"] > SAMPLE_WIRE_BUDGET:
        missed.append("sample_wire_bytes")
    if missed and not args.json:
        print(f"below target on this run: {', '.join(missed)} (shared machine: compare medians over quiet runs)")
    return 0
