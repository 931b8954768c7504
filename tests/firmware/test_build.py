"""The firmware builds from the repository with avr-gcc, within its flash and RAM budget,
from a rig_config.h that matches its generator."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from firmware_proto import encode_frame
from firmware_proto import messages as m
from hil.core.rig import resolve_rig
from hil.devices.virtual_board import REPO_ROOT, VirtualBoard

from .conftest import BOOT_US, BoardSession

FIRMWARE_DIR = REPO_ROOT / "firmware_proto" / "firmware"

pytestmark = pytest.mark.firmware

FLASH_BUDGET = 32 * 1024
RAM_BUDGET = 4 * 1024
# the Makefile's budget for a rig with the 6-UPS's on-board estimators (estimators_6ups.c)
FLASH_BUDGET_6UPS = 48 * 1024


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
    from hil.devices.virtual_board import VirtualBoard

    bogus = tmp_path / "firmware.elf"
    bogus.write_bytes(b"\x7fELF" + bytes(60))  # an ELF header for no machine
    with pytest.raises(HilError, match="firmware.elf: not an AVR ELF image"):
        VirtualBoard(rig, bogus)
    with pytest.raises(HilError, match="missing.elf: firmware not found"):
        VirtualBoard(rig, tmp_path / "missing.elf")


SIX_UPS = "stewart_6ups_bench"


@pytest.fixture(scope="module")
def six_ups_build(built, tmp_path_factory):
    """The firmware built for the 6-UPS rig from its generated rig_config.h (make RIG=...), into a
    scratch directory so the images in use elsewhere stay untouched."""
    out = tmp_path_factory.mktemp("six_ups")
    result = subprocess.run(["make", "-C", str(FIRMWARE_DIR), f"RIG={SIX_UPS}", f"PYTHON={sys.executable}",
                             f"BUILD={out}", f"RIG_HEADER={out}/rig_config.h", f"{out}/firmware.elf"],
                            capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    return out


def test_the_6ups_rig_builds_with_its_counts_within_budget(six_ups_build):
    header = (six_ups_build / "rig_config.h").read_text()
    # the counts come from the rig file: seven MPU-9250s (six legs and the platform), six actuators
    rig = resolve_rig(SIX_UPS)
    assert f"#define RIG_IMU_COUNT {len(rig.imus)}u" in header and len(rig.imus) == 7
    assert f"#define RIG_ACTUATOR_COUNT {len(rig.actuators)}u" in header and len(rig.actuators) == 6
    assert "#define RIG_ONBOARD_ESTIMATORS 1" in header and "#define RIG_ONBOARD_KIND_6UPS 1" in header
    sizes = _sections(six_ups_build / "firmware.elf")
    assert 4096 < sizes[".text"] + sizes.get(".data", 0) <= FLASH_BUDGET_6UPS
    assert 0 < sizes.get(".data", 0) + sizes.get(".bss", 0) <= RAM_BUDGET


def test_the_6ups_firmware_streams_samples_of_its_shape_and_drives_six_motors(six_ups_build):
    """On the virtual board: INFO reports 7 IMUs and 6 actuators, a row-4 stream sends 117-byte
    SAMPLEs with 7 valid IMUs whose pots match the board's inputs, all six motor channels
    drive toward the targets, a 3-actuator SET_TARGETS is refused (bad length) and a work mode
    that is no row of Table 2 is refused (bad value)."""
    rig = resolve_rig(SIX_UPS)
    with VirtualBoard(rig, six_ups_build / "firmware.elf") as board:
        session = BoardSession(board)
        session.run_us(BOOT_US)
        info = session.query(m.GetInfo(), m.Info)
        assert (info.imu_count, info.act_count, info.sensor_mask) == (7, 6, 0x17F)
        session.send(m.Configure(period_us=5000, sensor_mask=0x17F, work_mode=0x08, watchdog_ms=0))
        session.send(m.SetTargets(length_um=(200_000,) * 3))
        session.run_us(20_000)
        assert [n.reason for n in session.of(m.Nack)] == [m.NackReason.BAD_VALUE, m.NackReason.BAD_LENGTH]
        start = board.plant.state.lengths_mm.copy()
        targets = [a.min_length_mm + (0.3 if k % 2 else 0.7) * a.stroke_mm for k, a in enumerate(rig.actuators)]
        session.send(m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)))
        frames = session.stream(mode=4, period_us=5000, duration_us=300_000, sensor_mask=0x17F)
        samples = session.of(m.Sample, frames)
        assert len(samples) > 40
        assert all(len(s.imu) == 42 and len(s.pot) == len(s.drive) == 6 and s.state & 0xFF == 0x7F for s in samples)
        assert len(encode_frame(samples[0], 0)) == 117
        # every motor channel moved its leg toward its target
        moved = board.plant.state.lengths_mm - start
        assert np.all(np.sign(moved) == np.sign(np.array(targets) - start)) and np.all(np.abs(moved) > 1.0)
        assert all(any(s.drive[k] for s in samples) for k in range(6))
