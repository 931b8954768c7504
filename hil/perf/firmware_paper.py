"""`hil bench firmware --profile paper`: Table 2 by the firmware built as the paper's sketch ran.

The paper profile (`make -C firmware_proto/firmware PROFILE=paper`, build/paper/firmware.elf;
docs/firmware.md) is the same firmware source with the Arduino Wire library's default 100 kHz
I2C, each sample printed as one line of text with Table 2's "displayed data" (link_text.h) at
115200 baud through a 64-byte transmit ring (Arduino's HardwareSerial), the lengths scaled in
float and row 7's Newton-Raphson running exactly three iterations.

115200 baud is assumed because the paper does not state its serial speed and it is the
fastest rate the Arduino IDE's serial monitor and plotter offer in their menu that Table 2's
rows allow: at 9600 baud row 1's four values (26-27 bytes a line) alone would take 28 ms a
sample, against the 2.5 ms row 1 measured; at 115200 they take 2.3 ms.

The virtual board runs with its real bus timing (vboard.h: the TWI at the bit rate TWBR sets,
10-bit UART bytes), so no correction is applied: the rate is the simulated CPU's. It is
measured from the lines' arrival (the time of each line's CR LF leaving the UART, to within
`STEP_US`), over `samples` intervals after the first `WARMUP_LINES` lines (while the 64-byte
ring first fills, a line costs less than in the steady state), as 1 / the mean interval; the
mean of the printed dt fields (rows that display one) is reported beside it.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import asdict, dataclass

import numpy as np

from firmware_proto import StreamDecoder, encode_frame, messages as m
from hil.core.rig import resolve_rig
from hil.devices.virtual_board import I2C_BIT_US, REPO_ROOT, VirtualBoard
from hil.errors import HilError
from hil.perf.firmware_rows import BenchRow, is_paper_rig, select_rows, setpoint_offset_mm

PAPER_FIRMWARE = REPO_ROOT / "firmware_proto" / "firmware" / "build" / "paper" / "firmware.elf"
BAUD = 115200
I2C_HZ = 100_000
# Table 2's "displayed data" column: how many values each row printed
DISPLAYED = {"1": 4, "2": 16, "3": 4, "4": 16, "5a": 5, "5b": 5, "5c": 5, "6a": 4, "6b": 4, "6c": 4, "7": 4}
WARMUP_LINES = 8
STEP_US = 250.0
BOOT_US = 40_000.0
SETPOINT_OFFSET_MM = 20.0
LIMIT_FACTOR = 1.25  # rows further from the paper than this ratio are explained in BENCHMARKS.md


class PaperProfileError(HilError):
    """A `hil bench firmware --profile paper` option the paper profile cannot serve."""


@dataclass
class TextRate:
    mode: str
    work: str
    displayed: int  # values a line, as Table 2's column
    bytes_per_line: float
    samples: int
    rate_hz: float
    paper_rate_hz: float
    printed_dt_rate_hz: float | None  # 1 / mean of the printed dt fields; None where no dt is displayed
    i2c_bus_us_per_sample: float  # the bus traffic of a sample at 100 kHz
    i2c_limit_hz: float | None


class RowRefused(Exception):
    pass


def _sensor_mask(rig, row: BenchRow) -> int:
    imus = (1 << len(rig.imus)) - 1 if row.reads_imus else 0
    return imus | (int(m.SensorMask.POTS) if row.reads_pots else 0)


def measure_row(rig, firmware, row: BenchRow, samples: int, seed: int) -> TextRate:
    """Run one row on a fresh board until WARMUP_LINES + samples + 1 lines arrived."""
    board = VirtualBoard(rig, firmware, seed=seed, real_bus_timing=True)
    try:
        decoder = StreamDecoder()
        decoder.feed(b"".join(board.advance(BOOT_US)))
        board.receive(encode_frame(m.Configure(period_us=100, sensor_mask=_sensor_mask(rig, row), work_mode=row.mode,
                                               watchdog_ms=0), 1))
        if any(isinstance(f.msg, m.Nack) for f in decoder.feed(b"".join(board.advance(board.now_us + 5000)))):
            raise RowRefused(row.label)
        offset_mm = setpoint_offset_mm(rig, SETPOINT_OFFSET_MM)  # the fast profile's, by rig file
        targets = [min(a.max_length_mm, max(a.min_length_mm, length + offset_mm * (-1 if k % 2 else 1)))
                   for k, (a, length) in enumerate(zip(rig.actuators, board.plant.state.lengths_mm))]
        board.receive(encode_frame(m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)), 2))
        board.receive(encode_frame(m.Start(), 3))
        wanted = WARMUP_LINES + samples + 1
        pending = b""
        lines: list[bytes] = []
        arrival_us: list[float] = []
        start_us = board.now_us
        first = None
        while len(lines) < wanted:
            pending += board.advance_raw(board.now_us + STEP_US)
            if b"\x00" in pending:  # a frame delimiter: the image streams the fast profile's frames
                raise PaperProfileError(f"--firmware {firmware}: streams binary frames, not the paper profile's "
                                        "text lines (build it: make -C firmware_proto/firmware PROFILE=paper)")
            *done, pending = pending.split(b"\r\n")
            lines += done
            arrival_us += [board.now_us] * len(done)
            if first is None and len(lines) >= WARMUP_LINES:
                first = board.i2c_timing()
            if not lines and board.now_us > start_us + 1e6:
                raise PaperProfileError(f"--firmware {firmware}: no text line within 1 s of START in row {row.label}")
        last = board.i2c_timing()
        lines, arrival_us = lines[WARMUP_LINES:wanted], arrival_us[WARMUP_LINES:wanted]
        fields = [line.split(b"\t") for line in lines]
        counts = {len(f) for f in fields}
        if counts != {DISPLAYED[row.label]}:
            raise RuntimeError(f"row {row.label}: lines of {sorted(counts)} values, Table 2 displays "
                               f"{DISPLAYED[row.label]}")
        mean_us = (arrival_us[-1] - arrival_us[0]) / samples
        shows_dt = not (row.reads_imus and row.label in ("2", "4"))
        dt_rate = 1e6 / float(np.mean([int(f[-1]) for f in fields[1:]])) if shows_dt else None
        # every sample reads each IMU once: the bus time of a sample is that of a read round
        reads = last.imu_reads[0] - first.imu_reads[0] if last.imu_reads else 0
        bits = (last.real_bus_us - first.real_bus_us) / I2C_BIT_US
        bus_us = bits * (1e6 / I2C_HZ) / reads if reads else 0.0
        return TextRate(
            mode=row.label, work=row.work, displayed=DISPLAYED[row.label],
            # the bytes of the lines the intervals end with
            bytes_per_line=float(np.mean([len(line) + 2 for line in lines[1:]])), samples=samples,
            rate_hz=1e6 / mean_us, paper_rate_hz=row.paper_rate_hz, printed_dt_rate_hz=dt_rate,
            i2c_bus_us_per_sample=bus_us, i2c_limit_hz=1e6 / bus_us if bus_us > 0 else None,
        )
    finally:
        board.close()


def median_rates(runs: list[TextRate]) -> TextRate:
    first = runs[0]
    dts = [r.printed_dt_rate_hz for r in runs if r.printed_dt_rate_hz is not None]
    limits = [r.i2c_limit_hz for r in runs if r.i2c_limit_hz is not None]
    return TextRate(
        mode=first.mode, work=first.work, displayed=first.displayed,
        bytes_per_line=statistics.median(r.bytes_per_line for r in runs), samples=first.samples,
        rate_hz=statistics.median(r.rate_hz for r in runs), paper_rate_hz=first.paper_rate_hz,
        printed_dt_rate_hz=statistics.median(dts) if dts else None,
        i2c_bus_us_per_sample=statistics.median(r.i2c_bus_us_per_sample for r in runs),
        i2c_limit_hz=statistics.median(limits) if limits else None,
    )


NOTE = (f"paper profile: I2C {I2C_HZ // 1000} kHz, text lines at {BAUD} baud (117647 baud as the Arduino core sets it) "
        "through a 64-byte TX ring, float lengths, NR with exactly 3 iterations; the virtual board at its real bus "
        "timing (no correction); rate = 1 / mean interval between the lines' arrival")


def _firmware(rig, args):
    if not is_paper_rig(rig):
        raise PaperProfileError(f"--profile paper: the paper's Table 2 is of its planar bench; rig {rig.rig_id} "
                                f"(--rig {args.rig}) is another kind (use --profile fast)")
    firmware = args.firmware or PAPER_FIRMWARE
    try:
        VirtualBoard(rig, firmware).close()
    except HilError as exc:
        option = f"--firmware {args.firmware}" if args.firmware else "--profile paper"
        hint = "" if args.firmware else " (build it: make -C firmware_proto/firmware PROFILE=paper)"
        raise PaperProfileError(f"{option}: {exc}{hint}") from None
    return firmware


def run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    rig = resolve_rig(args.rig)
    rows = select_rows(rig, args.modes, PaperProfileError)
    firmware = _firmware(rig, args)
    console = Console(stderr=True)
    results: list[TextRate] = []
    refused: list[BenchRow] = []
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[last]}"), console=console, transient=args.json) as progress:
        task = progress.add_task("Table 2, paper profile, on the virtual board", total=len(rows) * args.repeats, last="")
        for row in rows:
            runs = []
            try:
                for r in range(args.repeats):
                    runs.append(measure_row(rig, firmware, row, args.samples, seed=args.seed + r))
                    progress.update(task, advance=1, last=f"row {row.label}: {runs[-1].rate_hz:.1f} Hz")
            except RowRefused:
                refused.append(row)
                progress.update(task, advance=args.repeats - len(runs), last=f"row {row.label}: refused")
                continue
            results.append(median_rates(runs))
    if args.json:
        print(json.dumps({"rig": rig.rig_id, "profile": "paper", "firmware": str(firmware), "samples": args.samples,
                          "repeats": args.repeats, "baud": BAUD, "i2c_hz": I2C_HZ, "note": NOTE,
                          "modes": [asdict(r) for r in results],
                          "refused": [{"mode": r.label, "work": r.work} for r in refused]}, indent=2))
        return 0
    table = Table(title=f"Table 2, paper profile, on the virtual board: {rig.rig_id} ({args.samples} samples, "
                        f"median of {args.repeats} seeds)")
    for col in ("row", "included work", "displayed", "bytes/line", "rate Hz", "printed dt Hz", "paper Hz", "×paper",
                "I²C limit Hz", "within 25 %"):
        table.add_column(col, justify="left" if col == "included work" else "right")
    for r in results:
        ratio = r.rate_hz / r.paper_rate_hz
        table.add_row(r.mode, r.work, str(r.displayed), f"{r.bytes_per_line:.1f}", f"{r.rate_hz:.2f}",
                      "—" if r.printed_dt_rate_hz is None else f"{r.printed_dt_rate_hz:.2f}", f"{r.paper_rate_hz:.2f}",
                      f"{ratio:.2f}", "—" if r.i2c_limit_hz is None else f"{r.i2c_limit_hz:.1f}",
                      "yes" if 1 / LIMIT_FACTOR <= ratio <= LIMIT_FACTOR else "no")
    out = Console()
    out.print(table)
    out.print(f"note: {NOTE}")
    order = [r.mode for r in sorted(results, key=lambda r: -r.rate_hz)]
    paper_order = [r.mode for r in sorted(results, key=lambda r: -r.paper_rate_hz)]
    out.print(f"order by rate: {' > '.join(order)} (paper: {' > '.join(paper_order)})")
    if refused:
        out.print(f"refused by the firmware: rows {', '.join(r.label for r in refused)}")
    return 0
