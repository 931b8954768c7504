"""Rig files a user might hand over by mistake: typed values, duplicates, encodings, special
files and TOML that parses into values no float can hold."""

import os
import threading
from pathlib import Path

import pytest

from hil.core.rig import RigFileError, load_rig, loads_rig
from hil.host.textfile import TOML_MAX_BYTES

PAPER = Path(__file__).resolve().parents[2] / "rigs" / "planar_3rpr_paper.toml"
TEXT = PAPER.read_text(encoding="utf-8")


def _with(old, new, count=1):
    assert old in TEXT
    return TEXT.replace(old, new, count)


@pytest.mark.parametrize("old,new,key", [
    ("min_length_mm = 168.0", "min_length_mm = true", "actuators[0].min_length_mm"),
    ("adc_bits = 10", "adc_bits = true", "actuators[0].adc_bits"),
    ("[[40.0, 20.0]", "[[false, 20.0]", "mechanism.base_joints_mm"),
    ("[[40.0, 20.0]", '[["40.0", 20.0]', "mechanism.base_joints_mm"),
])
def test_booleans_and_strings_are_not_numbers(old, new, key):
    with pytest.raises(RigFileError) as info:
        loads_rig(_with(old, new), "r.toml")
    assert info.value.key == key


def test_duplicate_actuator_and_imu_names_are_refused():
    with pytest.raises(RigFileError, match="name 'leg1' used by more than one actuator") as info:
        loads_rig(_with('name = "leg2"', 'name = "leg1"'), "r.toml")
    assert info.value.key == "actuators"
    head, sep, tail = TEXT.rpartition('name = "leg3"')  # the last one is the IMU's
    with pytest.raises(RigFileError, match="name 'leg2' used by more than one IMU"):
        loads_rig(head + 'name = "leg2"' + tail, "r.toml")


@pytest.mark.parametrize("text,key,problem", [
    (_with("min_length_mm = 168.0", "min_length_mm = " + "9" * 400), "actuators[0].min_length_mm",
     "too large for a number"),
    (_with("[[40.0, 20.0]", "[[" + "9" * 400 + ", 20.0]"), "mechanism.base_joints_mm", "too large for a number"),
    (_with("min_length_mm = 168.0", "min_length_mm = " + "9" * 5000), "(syntax)", "more than 4300 digits at line"),
    (TEXT + "\nx = " + "[" * 5000 + "]" * 5000 + "\n", "(syntax)", "nested too deeply"),
    (TEXT + "\nx = " + "{b = " * 3000 + "1" + "}" * 3000 + "\n", "(syntax)", "nested too deeply"),
])
def test_toml_the_interpreter_cannot_hold_is_one_rig_file_error(text, key, problem):
    with pytest.raises(RigFileError, match=problem) as info:
        loads_rig(text, "r.toml")
    assert info.value.key == key and info.value.file == "r.toml"


def test_a_utf8_bom_is_accepted_and_the_rig_is_the_same(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + TEXT.encode("utf-8"))
    assert load_rig(path) == load_rig(PAPER)


def test_non_utf8_bytes_name_offset_and_line(tmp_path):
    data = TEXT.encode("utf-8").replace(b"reference bench", b"r\xe9f\xe9rence bench", 1)
    path = tmp_path / "latin1.toml"
    path.write_bytes(data)
    offset = data.index(b"\xe9")
    line = data[:offset].count(b"\n") + 1
    with pytest.raises(RigFileError, match=rf"not UTF-8 text: byte 0xe9 at byte offset {offset} \(line {line}\)"):
        load_rig(path)


def _refused_promptly(path):
    """load_rig in a thread: a loader that waits on the path (a FIFO without writer, /dev/zero)
    would keep it alive."""
    result = {}

    def target():
        try:
            load_rig(path)
        except RigFileError as exc:
            result["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(10.0)
    assert not thread.is_alive(), f"load_rig({path}) did not return"
    return result["error"]


def test_special_files_are_refused_without_reading(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, kind in ((fifo, "a FIFO"), (Path("/dev/zero"), "a device"), (tmp_path, "a directory")):
        err = _refused_promptly(path)
        assert err.key == "(file)" and f"{kind}, expected a regular file" in err.problem


def test_a_file_beyond_the_size_cap_is_refused(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(TEXT + "#" * TOML_MAX_BYTES + "\n", encoding="utf-8")
    with pytest.raises(RigFileError, match=f"larger than the limit of {TOML_MAX_BYTES} bytes"):
        load_rig(path)
