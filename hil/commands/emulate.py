"""`hil emulate`: an emulated bench controller on a pseudo-terminal, reached like hardware."""

from __future__ import annotations

import signal
import sys
import threading
import time

from hil.commands import _args
from hil.devices.emulator.options import add_emulator_arguments
from hil.devices.emulator.pty import PtyLink, check_link_path
from hil.core.kinematics.interface import check_session_kind
from hil.core.rig import resolve_rig
from hil.devices.urls.devices import endpoint_from_args


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "emulate", help="run an emulated bench controller on a pty (prints its path)",
        description="Open a pseudo-terminal with an emulated controller behind it. Any serial client "
                    "(hil run --port PATH, pyserial, a terminal program) talks to it like to the Arduino.",
    )
    parser.add_argument("--rig", required=True, help="rig file or name in rigs/ (e.g. planar_3rpr_paper)")
    parser.add_argument("--link", metavar="PATH", help="also make a stable symlink to the pty at PATH")
    parser.add_argument("--duration", type=_args.wall_s, default=None, metavar="S",
                        help="stop after S seconds of wall-clock time (default: run until Ctrl-C)")
    parser.add_argument("--firmware", metavar="FW.elf",
                        help="run this firmware image on the simavr virtual board instead of the Python device "
                             "(e.g. firmware_proto/firmware/build/firmware.elf; see docs/firmware.md)")
    add_emulator_arguments(parser)
    parser.set_defaults(func=main)


def device_endpoint(args, rig):
    """The device behind the pty, built as an emu:// (or, with --firmware, a vboard://) URL builds it."""
    return endpoint_from_args("vboard" if args.firmware else "emu", rig, args)


def main(args) -> int:
    if args.link:
        check_link_path(args.link)  # before the device (the virtual board loads firmware) starts
    rig = resolve_rig(args.rig)
    check_session_kind(rig.mechanism, args.rig)
    endpoint = device_endpoint(args, rig)
    link = PtyLink(endpoint, speed=args.speed, link_path=args.link)
    stop = threading.Event()

    def _on_signal(signum, frame):
        stop.set()

    previous = signal.signal(signal.SIGTERM, _on_signal)
    link.start()
    where = f"{link.path} (link {args.link})" if args.link else link.path
    print(f"hil emulate: rig {rig.rig_id} on {where}; Ctrl-C to stop", flush=True)
    started = time.monotonic()
    try:
        while not stop.is_set():
            if link.wait(0.2):
                break  # the device loop ended by itself (a disconnect fault)
            if args.duration is not None and time.monotonic() - started >= args.duration:
                break
    except KeyboardInterrupt:
        pass
    finally:
        link.stop()
        signal.signal(signal.SIGTERM, previous)
    if link.error is not None:
        print(f"hil emulate: device loop failed: {type(link.error).__name__}: {link.error}", file=sys.stderr)
        return 1
    reason = "disconnect fault" if getattr(endpoint, "disconnected", False) else "stopped"
    print(f"hil emulate: {reason}; {link.bytes_in} bytes in, {link.bytes_out} bytes out, "
          f"{link.frames_skipped} frames skipped", flush=True)
    return 0
