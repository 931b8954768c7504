"""The device side of emu:// and vboard://: a URL → an endpoint behind a `PtyLink`.

The URL's query is parsed by an argparse parser holding exactly the options of `hil emulate`
(`add_emulator_arguments`), so a URL parameter and the CLI flag of the same name accept the same
values and refuse the others with the same words. `hil emulate` builds its endpoint here too.
"""

from __future__ import annotations

import argparse
import itertools
import threading
from collections.abc import Callable

from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.devices.emulator.faults import FaultConfigError
from hil.devices.emulator.options import add_emulator_arguments, emulator_config_from_args
from hil.devices.emulator.pty import PtyLink
from hil.errors import HilError
from hil.core.rig import Rig, resolve_rig
from hil.devices.urls import DeviceUrlError, device_url, split_url
from hil.devices.virtual_board import virtual_board_factory

_TRUE = ("", "1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


class _UrlParser(argparse.ArgumentParser):
    """argparse's checks, with its complaints turned into one DeviceUrlError naming the URL."""

    def __init__(self, url: str, scheme: str):
        super().__init__(prog=f"{scheme}://", add_help=False, exit_on_error=False)
        self.url = url

    def error(self, message):  # noqa: D102 - argparse's hook; never exits
        raise DeviceUrlError(f"{self.url}: {message.replace('argument --', 'parameter ')}")


def _parser(url: str, scheme: str) -> _UrlParser:
    parser = _UrlParser(url, scheme)
    add_emulator_arguments(parser)
    if scheme == "vboard":
        parser.add_argument("--elf", default=None, help="firmware image (default: the built firmware)")
    return parser


def parse_options(url: str) -> tuple[str, str, argparse.Namespace]:
    """(scheme, rig spec, options as `hil emulate` would have parsed them) from a device URL."""
    scheme, rig, pairs = split_url(url)
    parser = _parser(url, scheme)
    actions = {a.option_strings[0][2:]: a for a in parser._actions if a.option_strings}
    argv: list[str] = []
    seen: set[str] = set()
    for key, value in pairs:
        if key not in actions:
            raise DeviceUrlError(f"{url}: unknown parameter {key!r} (known: {', '.join(sorted(actions))})")
        if key in seen:
            raise DeviceUrlError(f"{url}: parameter {key} is given twice")
        seen.add(key)
        if isinstance(actions[key], argparse._StoreTrueAction):
            if value.lower() in _TRUE:
                argv.append(f"--{key}")
            elif value.lower() not in _FALSE:
                raise DeviceUrlError(f"{url}: parameter {key}: must be 1 or 0, got {value!r}")
        else:
            argv.append(f"--{key}={value}")
    try:
        args = parser.parse_args(argv)
    except argparse.ArgumentError as exc:
        parser.error(str(exc))
    return scheme, rig, args


def url_from_args(scheme: str, rig_spec: str, args: argparse.Namespace) -> str:
    """The URL of the device that `hil emulate`'s flags in `args` describe (only the options that
    differ from their defaults are written): how `hil run --emulate` names its device."""
    params = {}
    for action in _parser("", scheme)._actions:
        if action.option_strings and hasattr(args, action.dest):
            value = getattr(args, action.dest)
            if value != action.default:
                params[action.option_strings[0][2:]] = value
    return device_url(scheme, rig_spec, **params)


def _config(url: str, args: argparse.Namespace, rig: Rig | None = None) -> EmulatorConfig:
    try:
        return emulator_config_from_args(args, rig)
    except FaultConfigError as exc:
        raise DeviceUrlError(f"{url}: {str(exc).replace('--', '')}") from None


def endpoint_from_args(scheme: str, rig: Rig, args: argparse.Namespace, *, url: str | None = None):
    """The device a URL (or `hil emulate`'s flags) describes: the emulator, or the virtual board
    running `args.elf` (or `args.firmware`, hil emulate's flag)."""
    config = _config(url, args, rig) if url is not None else emulator_config_from_args(args, rig)
    if scheme == "vboard":
        firmware = getattr(args, "elf", None) or getattr(args, "firmware", None)
        return virtual_board_factory(firmware)(rig, config)
    return EmulatedDevice(rig, config)


# In-process devices that a URL cannot describe (a subclass, a tap on its faults, a model that is not
# a CLI option): registered by local_device_url, opened once by the URL it returns.
_LOCAL: dict[str, tuple[Rig, EmulatorConfig, float, Callable]] = {}
_TOKENS = itertools.count(1)
_LOCK = threading.Lock()


def local_device_url(rig: Rig, config: EmulatorConfig | None = None, *, speed: float = 1.0,
                     factory: Callable | None = None) -> str:
    """An `emu://` URL for a device built in this process by `factory(rig, config)` (default the
    emulator), paced at `speed` x wall time; the URL opens once (as a device is plugged in once)."""
    if not speed > 0:
        raise DeviceUrlError(f"emulator speed must be positive, got {speed}")
    with _LOCK:
        token = str(next(_TOKENS))
        _LOCAL[token] = (rig, config or EmulatorConfig(), float(speed), factory or EmulatedDevice)
    return f"emu://{rig.rig_id}?local={token}"


def _open_local(url: str, pairs: list[tuple[str, str]]) -> PtyLink:
    token = dict(pairs)["local"]
    if len(pairs) != 1:
        raise DeviceUrlError(f"{url}: parameter local takes no other parameter (its device is already built)")
    with _LOCK:
        entry = _LOCAL.pop(token, None)
    if entry is None:
        raise DeviceUrlError(f"{url}: no in-process device {token} (made by local_device_url, opened once)")
    rig, config, speed, factory = entry
    return PtyLink(factory(rig, config), speed=speed)


def open_link(url: str) -> PtyLink:
    """The device of `url` behind a new pty; not started (the device's clock starts at `.start()`)."""
    _, _, pairs = split_url(url)
    if any(key == "local" for key, _ in pairs):
        return _open_local(url, pairs)
    scheme, rig_spec, args = parse_options(url)
    try:
        rig = resolve_rig(rig_spec)
    except HilError as exc:
        raise DeviceUrlError(f"{url}: {exc}") from None
    try:
        endpoint = endpoint_from_args(scheme, rig, args, url=url)
    except DeviceUrlError:
        raise
    except HilError as exc:  # the virtual board's refusals (firmware missing, a fault it cannot inject)
        raise DeviceUrlError(f"{url}: {exc}") from None
    return PtyLink(endpoint, speed=args.speed)
