"""hil.host.textfile, the reader of every user text file (rig and estimator TOML, trajectory and
points CSV): regular files only, a size cap, UTF-8 with or without BOM, TOML failures typed."""

import os
import tomllib

import pytest

from hil.host.textfile import TextFileError, decode_utf8, parse_toml, read_bytes, read_text


def test_bom_is_dropped_and_text_kept(tmp_path):
    path = tmp_path / "a.txt"
    path.write_bytes(b"\xef\xbb\xbfh\xc3\xa9\n")
    assert read_text(path) == "hé\n"
    path.write_bytes(b"h\xc3\xa9\n")
    assert read_text(path) == "hé\n"


@pytest.mark.parametrize("data", [b"ok\n\xff", b"\xef\xbb\xbfab\ncd\xc3(", b"\n\n\n\xe9t\xe9", b"ab\xed\xa0\x80"])
def test_a_bad_byte_is_named_by_its_offset_in_the_file_and_its_line(data):
    with pytest.raises(TextFileError) as info:
        decode_utf8(data, "f.txt")
    # plain UTF-8 reads a BOM as U+FEFF, so its offsets count from the file's first byte
    with pytest.raises(UnicodeDecodeError) as plain:
        data.decode("utf-8")
    good = plain.value.start
    line = data[:good].count(b"\n") + 1
    assert info.value.problem == f"not UTF-8 text: byte 0x{data[good]:02x} at byte offset {good} (line {line})"


def test_size_cap(tmp_path):
    path = tmp_path / "big.txt"
    path.write_bytes(b"x" * 101)
    assert read_bytes(path, max_bytes=101) == b"x" * 101
    with pytest.raises(TextFileError, match="101 bytes, larger than the limit of 100 bytes"):
        read_bytes(path, max_bytes=100)


def test_special_files(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, kind in ((fifo, "a FIFO"), ("/dev/zero", "a device"), (tmp_path, "a directory")):
        with pytest.raises(TextFileError, match=f"cannot read points file: {kind}, expected a regular file"):
            read_text(path, what="points file")
    with pytest.raises(TextFileError, match="cannot read: No such file or directory"):
        read_text(tmp_path / "missing")


def test_a_symlink_to_a_regular_file_is_read(tmp_path):
    (tmp_path / "real.txt").write_text("x")
    os.symlink(tmp_path / "real.txt", tmp_path / "link.txt")
    assert read_text(tmp_path / "link.txt") == "x"


@pytest.mark.parametrize("text,problem", [
    ("a = 1\nb = " + "1" * 4301, "not valid TOML: an integer with more than 4300 digits at line 2"),
    ("a = " + "[" * 3000 + "]" * 3000, "not valid TOML: arrays or tables nested too deeply"),
    ("a = = 1", "not valid TOML: Invalid value (at line 1, column 5)"),
])
def test_toml_failures_are_text_file_errors_with_the_line_where_known(text, problem):
    with pytest.raises(TextFileError) as info:
        parse_toml(text, "c.toml")
    assert info.value.key == "(syntax)" and info.value.problem == problem
    assert str(info.value) == f"c.toml: {problem}"


def test_toml_that_parses_is_tomllibs():
    text = 'x = 1\n[t]\ny = [1.5, "a"]\nbig = ' + "9" * 400 + "\n"
    assert parse_toml(text, "c.toml") == tomllib.loads(text)
