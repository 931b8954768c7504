"""`hil recover` keeps every intact chunk of a damaged recording, reports the time range it lost
and exits 1; the expected content is computed independently with mcap's own reader."""

import struct
import subprocess
import sys

import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import breakup_chunk, StreamReader

from hil.host.recording import PART_SUFFIX, Recorder
from hil.host.recovery import recover
from tests.recording.test_recording import SAMPLE, _read_all

DAMAGED = 3  # index of chunk 4
CHUNK_HEADER = 1 + 8 + 8 + 8 + 8 + 4 + 4  # opcode, length, start, end, size, crc, compression length


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    """A recording of 7+ chunks with unique, increasing log times and metadata between chunks."""
    path = tmp_path_factory.mktemp("orig") / "s.mcap"
    rec = Recorder(path, chunk_size=12 * 1024, flush_interval_s=3600.0)
    rec.metadata("rig", {"toml": "[rig]\nname = 'x'\n"})
    for i in range(900):
        t = 1_000_000_000 + i * 5_000_000
        rec.write("/device/sample", {**SAMPLE, "t_us": i * 5000, "t_device_us": i * 5000, "seq": i}, t, t)
        rec.write_wire("/wire/rx", bytes([i & 0xFF, 1, 2, 3]), t + 1)
        if i == 600:
            rec.metadata("late", {"note": "written after several chunks"})
    rec.metadata("summary", {"samples": 900})
    rec.close()
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        chunks = sorted(reader.get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 7
    return path, chunks


def _chunk_messages(path, index):
    """The messages inside one chunk, read with mcap's stream reader (not hil.host.recovery)."""
    with open(path, "rb") as fh:
        chunks = [r for r in StreamReader(fh, emit_chunks=True).records if type(r).__name__ == "Chunk"]
    return [(m.channel_id, m.log_time, m.data) for m in breakup_chunk(chunks[index]) if isinstance(m, Message)]


def _damage(tmp_path, path, offset, bits=0x01):
    data = bytearray(path.read_bytes())
    data[offset] ^= bits
    part = tmp_path / ("s.mcap" + PART_SUFFIX)
    part.write_bytes(bytes(data))
    return part


def _expected(path, chunks):
    messages, metadata = _read_all(path)
    with open(path, "rb") as fh:
        by_id = {cid: ch.topic for cid, ch in make_reader(fh).get_summary().channels.items()}
    lost = {(by_id[cid], t, data) for cid, t, data in _chunk_messages(path, DAMAGED)}
    assert lost
    return [m[:3] for m in messages if m[:3] not in lost], metadata


def _check_recovered(report, path, chunks):
    want, want_meta = _expected(path, chunks)
    got, got_meta = _read_all(report.output)
    assert [m[:3] for m in got] == want
    assert {k: v for k, v in got_meta.items() if k != "recovery"} == want_meta
    assert report.lost_anything and len(report.lost) == 1


def test_a_flipped_byte_in_chunk_4_loses_only_that_chunk_and_its_time_range(tmp_path, original):
    path, chunks = original
    c = chunks[DAMAGED]
    compressed_at = c.chunk_start_offset + CHUNK_HEADER + len(c.compression) + 8
    part = _damage(tmp_path, path, compressed_at + c.compressed_size // 2)
    report = recover(part)
    _check_recovered(report, path, chunks)
    lost = report.lost[0]
    assert (lost.start_ns, lost.end_ns) == (c.message_start_time, c.message_end_time) and lost.from_header
    assert lost.offset == c.chunk_start_offset and lost.resumed_at == c.chunk_start_offset + c.chunk_length


def test_a_flipped_opcode_loses_the_gap_between_the_intact_neighbours(tmp_path, original):
    path, chunks = original
    part = _damage(tmp_path, path, chunks[DAMAGED].chunk_start_offset, bits=0x40)
    report = recover(part)
    _check_recovered(report, path, chunks)
    lost = report.lost[0]
    assert lost.start_ns == chunks[DAMAGED - 1].message_end_time
    assert lost.end_ns == chunks[DAMAGED + 1].message_start_time
    assert lost.start_ns < chunks[DAMAGED].message_start_time <= chunks[DAMAGED].message_end_time < lost.end_ns


def test_a_garbled_chunk_length_resyncs_on_the_next_record(tmp_path, original):
    path, chunks = original
    part = _damage(tmp_path, path, chunks[DAMAGED].chunk_start_offset + 1 + 6, bits=0x10)  # length, byte 6
    report = recover(part)
    _check_recovered(report, path, chunks)
    assert report.lost[0].end_ns == chunks[DAMAGED + 1].message_start_time


def test_the_cli_exits_1_and_names_the_loss_and_0_when_nothing_was_lost(tmp_path, original):
    path, chunks = original
    c = chunks[DAMAGED]
    part = _damage(tmp_path, path, c.chunk_start_offset + CHUNK_HEADER + len(c.compression) + 8 + 100)
    done = subprocess.run([sys.executable, "-m", "hil", "recover", str(part)], capture_output=True, text=True)
    assert done.returncode == 1, done.stderr
    assert "LOST bytes" in done.stdout and "the chunk's own time range" in done.stdout
    whole = tmp_path / ("whole.mcap" + PART_SUFFIX)
    whole.write_bytes(path.read_bytes())
    done = subprocess.run([sys.executable, "-m", "hil", "recover", str(whole)], capture_output=True, text=True)
    assert done.returncode == 0 and "LOST" not in done.stdout, done.stdout + done.stderr
    assert [m[:3] for m in _read_all(tmp_path / "whole.mcap")[0]] == [m[:3] for m in _read_all(path)[0]]


def test_a_torn_last_record_is_not_a_loss(tmp_path, original):
    path, chunks = original
    c = chunks[-2]
    part = tmp_path / ("cut.mcap" + PART_SUFFIX)
    part.write_bytes(path.read_bytes()[: c.chunk_start_offset + c.chunk_length // 2])
    report = recover(part)
    assert not report.lost_anything and "incomplete record" in report.stopped_by
    got = [m[:3] for m in _read_all(report.output)[0]]
    assert got == [m[:3] for m in _read_all(path)[0]][: len(got)] and len(got) > 0


def test_chunk_index_offsets_in_the_fixture_point_at_chunks(original):
    path, chunks = original
    data = path.read_bytes()
    for c in chunks:
        assert data[c.chunk_start_offset] == 0x06
        assert struct.unpack_from("<Q", data, c.chunk_start_offset + 1)[0] == c.chunk_length - 9
