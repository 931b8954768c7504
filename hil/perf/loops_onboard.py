"""`hil bench loops-onboard`: the on-board loop solve's cost on the virtual board, cycle by cycle.

The firmware's row 7 for a loop file (firmware_proto/firmware/estimators_loops.c: the tripod
paper's loop-closure direct kinematics in float, Newton's least-squares steps warm-started sample
to sample) is built for the rig's generated rig_config.h into a scratch directory together with a
timing harness (firmware_proto/firmware/bench/loops_steps.c), run on simavr (cycle-exact, 16 MHz),
and its parts are reported in cycles and milliseconds: the trigonometry of the pair angles, a walk
of the circuits (the closure residual), the same walk keeping the twists (B^T C), forming B^T B,
its Cholesky factorisation, the solve; whole samples (the cold start from the home assembly, samples
whose counts moved by the pots' noise, a sample whose counts did not move). A Newton step is a walk
with the twists, B^T B, Cholesky and the solve: steps/s = 16 MHz / its cycles. The row's own rate
is `hil bench firmware --rig RIG --modes 7` (it adds the sampling, the controller and the frames).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from hil.commands import _args
from hil.core.rig import resolve_rig
from hil.devices.virtual_board import REPO_ROOT, VirtualBoard
from hil.errors import HilError

FIRMWARE_DIR = REPO_ROOT / "firmware_proto" / "firmware"
HARNESS = FIRMWARE_DIR / "bench" / "loops_steps.c"
F_CPU_HZ = 16_000_000
PARTS = ("trig", "walk", "walk_twists", "normal", "cholesky", "solve", "pose")
TIMEOUT_US = 30e6


class LoopsOnboardError(HilError):
    """The rig has no on-board loop solve, or its harness could not be built or run."""


def _build(rig_arg: str, out: Path, nudge: int) -> Path:
    header = out / "rig_config.h"
    gen = subprocess.run([sys.executable, str(FIRMWARE_DIR / "gen_rig_config.py"), "--rig", rig_arg, "--out",
                          str(header)], capture_output=True, text=True)
    if gen.returncode != 0:
        raise LoopsOnboardError(f"--rig {rig_arg}: {(gen.stderr or gen.stdout).strip().splitlines()[-1]}")
    if "RIG_ONBOARD_KIND_LOOPS" not in header.read_text():
        raise LoopsOnboardError(f"--rig {rig_arg}: its firmware has no on-board loop solve (a loop file's "
                                "direct kinematics, estimators_loops.c)")
    if shutil.which("avr-gcc") is None:
        raise LoopsOnboardError("avr-gcc is missing: install gcc-avr and avr-libc (make test does, as root)")
    elf = out / "loops_steps.elf"
    cc = subprocess.run(["avr-gcc", "-std=c99", "-mmcu=atmega2560", f"-DF_CPU={F_CPU_HZ}UL", "-O2", "-Wall",
                         f"-I{FIRMWARE_DIR}", f"-I{REPO_ROOT / 'firmware_proto' / 'c'}", f'-DRIG_CONFIG="{header}"',
                         f"-DBENCH_NUDGE={nudge}", "-o", str(elf), str(HARNESS), "-lm"],
                        capture_output=True, text=True)
    if cc.returncode != 0:
        raise LoopsOnboardError(f"{HARNESS}: avr-gcc failed: {(cc.stderr or cc.stdout).strip().splitlines()[0]}")
    return elf


def _run(rig, elf: Path) -> dict[str, list[int]]:
    out = b""
    with VirtualBoard(rig, elf) as board:
        while b"end\n" not in out:
            if board.now_us > TIMEOUT_US:
                raise LoopsOnboardError(f"{elf}: no result within {TIMEOUT_US / 1e6:.0f} s of simulated time")
            out += board.advance_raw(board.now_us + 100_000.0)
    parts: dict[str, list[int]] = {}
    for line in out.decode("ascii", "replace").splitlines():
        name, _, value = line.partition(" ")
        if value.isdigit():
            parts.setdefault(name, []).append(int(value))
    return parts


def measure(rig_arg: str, nudge: int = 2) -> dict:
    rig = resolve_rig(rig_arg)
    with tempfile.TemporaryDirectory(prefix="loops_onboard_") as tmp:
        parts = _run(rig, _build(rig_arg, Path(tmp), nudge))
    missing = [p for p in PARTS + ("sample_cold", "sample_same") if p not in parts]
    if missing:
        raise LoopsOnboardError(f"--rig {rig_arg}: the harness did not report {', '.join(missing)}")
    step = sum(parts[p][0] for p in ("walk_twists", "normal", "cholesky", "solve"))
    moved = sorted(parts.get("sample_moved", []))
    return {
        "rig": rig.rig_id, "f_cpu_hz": F_CPU_HZ, "nudge_counts": nudge,
        "cycles": {p: parts[p][0] for p in PARTS},
        "newton_step_cycles": step, "steps_per_s": F_CPU_HZ / step,
        "sample_cold_cycles": parts["sample_cold"][0],
        "sample_moved_cycles_median": moved[len(moved) // 2] if moved else None,
        "samples_moved": len(moved), "samples_failed": len(parts.get("sample_failed", [])),
        "sample_same_cycles": parts["sample_same"][0],
    }


def run(args) -> int:
    from rich.console import Console
    from rich.table import Table

    with Console(stderr=True).status(f"building and running the loop-solve harness for {args.rig} on simavr"):
        result = measure(args.rig, args.nudge)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    table = Table(title=f"On-board loop solve, {result['rig']} (estimators_loops.c on the simulated ATmega2560, "
                        "16 MHz)")
    for col in ("part", "cycles", "ms"):
        table.add_column(col, justify="left" if col == "part" else "right")
    rows = [(p, result["cycles"][p]) for p in PARTS] + [
        ("Newton step (walk with twists + B^T B + Cholesky + solve)", result["newton_step_cycles"]),
        ("sample: cold start from the home assembly", result["sample_cold_cycles"]),
        (f"sample: counts moved {args.nudge} (median of {result['samples_moved']})", result["sample_moved_cycles_median"]),
        ("sample: counts unchanged", result["sample_same_cycles"])]
    for name, c in rows:
        table.add_row(name, "—" if c is None else f"{c:,}", "—" if c is None else f"{c / F_CPU_HZ * 1e3:.2f}")
    out = Console()
    out.print(table)
    out.print(f"Newton steps: {result['steps_per_s']:.1f} /s on board; samples that failed: {result['samples_failed']}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("loops-onboard", help="the on-board loop solve's cost on the virtual board",
                                   description=__doc__.splitlines()[0])
    parser.add_argument("--rig", default="tripod_gimbal", help="loop file or name (default tripod_gimbal)")
    parser.add_argument("--nudge", type=_args.count, default=2,
                        help="counts the pots move between the timed samples (default 2)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.set_defaults(func=run)
