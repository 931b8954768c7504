"""Devices chosen by URL: `--port` takes a serial port, a pty, any pyserial URL, or an emulated device.

Two schemes are registered with pyserial (`serial.protocol_handler_packages`, one module
`protocol_<scheme>` per scheme, each with a class `Serial`):

- `emu://RIG?seed=1&speed=1&...` the Python device emulator (`hil.devices.emulator`) behind a real pty;
- `vboard://RIG?elf=PATH&speed=0.25&...` the firmware on the simavr virtual board behind a pty.

RIG is a rig name in rigs/ or a path to a rig file (`emu://rigs/x.toml`, `emu:///abs/x.toml`).
Every query parameter is an option of `hil emulate` without its leading `--` (`noise-scale=0.5`,
`fault-tx-drop=0.01`, `no-sim-truth=1`), checked by the same argparse types; a bad URL or value is
one `DeviceUrlError` naming the URL and the parameter. The host opens such a URL like any other
port and never imports the emulator: pyserial imports the scheme's module on first use.

This module is imported by hil.host.transport to register the schemes; it stays free of device code.
"""

from __future__ import annotations

import urllib.parse

import serial

from hil.errors import HilError

PACKAGE = __name__
# Devices that send SIM_TRUTH (the simulation's exact pose), which the synthetic camera films.
SIMULATED_SCHEMES = ("emu", "vboard")


class DeviceUrlError(HilError):
    """An emu:// or vboard:// URL that names no device: unknown parameter, bad value, unknown rig."""


def register() -> None:
    """Let pyserial's serial_for_url open emu:// and vboard:// (idempotent)."""
    if PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(PACKAGE)


def scheme_of(port: str) -> str | None:
    return port.split("://", 1)[0].lower() if "://" in port else None


def is_simulated(port: str) -> bool:
    """True for a device that simulates the mechanism (and so can send SIM_TRUTH)."""
    return scheme_of(port) in SIMULATED_SCHEMES


def device_url(scheme: str, rig: str, **params) -> str:
    """`scheme://RIG?k=v&...` with parameter names as the CLI spells them (`noise_scale` →
    `noise-scale`); None and False values are left out, True is written `1`, a float in full
    (repr), so the URL gives the device exactly these values."""
    query = []
    for key, value in params.items():
        if value is None or value is False:
            continue
        query.append((key.replace("_", "-"), "1" if value is True else repr(value) if isinstance(value, float)
                      else str(value)))
    text = f"{scheme}://{urllib.parse.quote(str(rig), safe='/:._-')}"
    return f"{text}?{urllib.parse.urlencode(query)}" if query else text


def split_url(url: str) -> tuple[str, str, list[tuple[str, str]]]:
    """(scheme, rig spec, query pairs in order); the rig spec is everything between `://` and `?`."""
    scheme = scheme_of(url)
    if scheme not in SIMULATED_SCHEMES:
        raise DeviceUrlError(f"{url}: not an emu:// or vboard:// URL")
    rest = url.split("://", 1)[1]
    rig, _, query = rest.partition("?")
    rig = urllib.parse.unquote(rig)
    if not rig:
        raise DeviceUrlError(f"{url}: no rig: write {scheme}://RIG (a name in rigs/ or a rig file)")
    try:
        pairs = urllib.parse.parse_qsl(query, keep_blank_values=True, strict_parsing=bool(query))
    except ValueError:
        raise DeviceUrlError(f"{url}: malformed query {query!r}: write key=value pairs joined by '&'") from None
    return scheme, rig, pairs


register()
