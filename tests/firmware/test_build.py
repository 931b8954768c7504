"""The firmware builds from the repository with avr-gcc, within its flash and RAM budget,
from a rig_config.h that matches its generator."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from hil.virtual_board import REPO_ROOT

FIRMWARE_DIR = REPO_ROOT / "firmware_proto" / "firmware"

pytestmark = pytest.mark.firmware

FLASH_BUDGET = 32 * 1024
RAM_BUDGET = 4 * 1024


def _sections(elf) -> dict[str, int]:
    out = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


@pytest.mark.parametrize("image", ["firmware.elf", "firmware-tca9548a.elf"])
def test_image_fits_flash_and_ram_budget(built, image):
    sizes = _sections(FIRMWARE_DIR / "build" / image)
    flash = sizes[".text"] + sizes.get(".data", 0)
    ram = sizes.get(".data", 0) + sizes.get(".bss", 0)
    assert 4096 < flash <= FLASH_BUDGET
    assert 0 < ram <= RAM_BUDGET


def test_build_prints_flash_and_ram_use(built, tmp_path):
    # a fresh build into a scratch directory, so images in use elsewhere stay untouched
    clean = subprocess.run(["make", "-C", str(FIRMWARE_DIR), f"BUILD={tmp_path}", f"{tmp_path}/firmware.elf"],
                           capture_output=True, text=True, timeout=240)
    assert clean.returncode == 0, clean.stderr
    line = next(l for l in clean.stdout.splitlines() if "flash" in l and "RAM" in l)
    flash, ram = (int(v) for v in re.findall(r"(?:flash|RAM) (\d+) B", line))
    sizes = _sections(tmp_path / "firmware.elf")
    assert flash == sizes[".text"] + sizes[".data"]
    assert ram == sizes[".data"] + sizes[".bss"]


def test_hex_image_matches_elf_text(built):
    hex_text = (FIRMWARE_DIR / "build" / "firmware.hex").read_text()
    data_bytes = sum(int(line[1:3], 16) for line in hex_text.splitlines() if line[7:9] == "00")
    sizes = _sections(FIRMWARE_DIR / "build" / "firmware.elf")
    assert data_bytes == sizes[".text"] + sizes[".data"]


def test_rig_config_header_is_generated_from_the_rig_file():
    result = subprocess.run([sys.executable, str(FIRMWARE_DIR / "gen_rig_config.py"), "--check"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_firmware_uses_the_hosts_schema_hash(make_board):
    from firmware_proto import PROTO_MAJOR, PROTO_MINOR, SCHEMA_HASH
    from firmware_proto import messages as m

    info = make_board().query(m.GetInfo(), m.Info)
    assert (info.proto_major, info.proto_minor, info.schema_hash) == (PROTO_MAJOR, PROTO_MINOR, SCHEMA_HASH)
    assert info.device_kind == 2  # the board's identification strap
    assert bytes(info.rig_id).rstrip(b"\0").decode() == "3rpr-paper"


def test_virtual_board_refuses_a_file_that_is_not_an_avr_image(built, rig, tmp_path):
    from hil.errors import HilError
    from hil.virtual_board import VirtualBoard

    bogus = tmp_path / "firmware.elf"
    bogus.write_bytes(b"\x7fELF" + bytes(60))  # an ELF header for no machine
    with pytest.raises(HilError, match="firmware.elf: not an AVR ELF image"):
        VirtualBoard(rig, bogus)
    with pytest.raises(HilError, match="missing.elf: firmware not found"):
        VirtualBoard(rig, tmp_path / "missing.elf")
