"""Recordings are never overwritten or deleted: --force keeps a backup until the new file is
complete, .part files are exclusive and locked, a full disk keeps what was written, recover
never writes over a file, and every metadata record carries a digest replay can check."""

import errno
import hashlib
import json
import os
import threading

import pytest
from mcap.reader import make_reader

import hil.host.outputs
import hil.host.recording
from hil.cli import main as hil_main
from hil.host.outputs import OutputError, check_output_file
from hil.host.recording import PART_SUFFIX, Recorder, RecordingError
from hil.host.recovery import recover
from tests.recording.test_recording import SAMPLE, _read_all, _write_session


def _sample(rec, i):
    rec.write("/device/sample", {**SAMPLE, "t_us": i * 5000, "t_device_us": i * 5000, "seq": i}, 10**9 + i * 5_000_000)


def test_an_existing_recording_is_refused_without_force(tmp_path):
    path = tmp_path / "s.mcap"
    _write_session(path, n=20).close()
    before = path.read_bytes()
    with pytest.raises(OutputError, match="the file exists; give --force"):
        Recorder(path)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["s.mcap"]


def test_force_keeps_the_old_file_as_bak_until_the_new_one_is_complete(tmp_path):
    path = tmp_path / "s.mcap"
    _write_session(path, n=20).close()
    old = path.read_bytes()
    rec = Recorder(path, force=True)
    bak = tmp_path / "s.mcap.bak"
    assert bak.read_bytes() == old and not path.exists()
    for i in range(5):
        _sample(rec, i)
    rec.close()
    assert not bak.exists()
    messages, _ = _read_all(path)
    assert len(messages) == 5  # the new recording, not the old one's 60 messages


def test_force_puts_the_old_file_back_when_the_session_recorded_no_sample(tmp_path):
    path = tmp_path / "s.mcap"
    _write_session(path, n=20).close()
    old = path.read_bytes()
    with Recorder(path, force=True) as rec:
        rec.metadata("rig", {"toml": "x"})  # a session that failed at the port: metadata, no sample
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.mcap"]


def test_run_with_force_whose_port_cannot_be_opened_leaves_the_old_recording(tmp_path, capfd):
    path = tmp_path / "s.mcap"
    _write_session(path, n=20).close()
    old = path.read_bytes()
    code = hil_main(["run", "--port", str(tmp_path / "no-such-port"), "--rig", "planar_3rpr_paper",
                     "--trajectory", "sine", "--duration", "2", "--no-progress", "--out", str(path), "--force"])
    assert code == 2
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.mcap"]


def test_a_second_recorder_to_the_same_name_fails_at_once_and_truncates_nothing(tmp_path):
    path = tmp_path / "s.mcap"
    first = _write_session(path, n=200, flush_interval_s=0.0)
    part = first.part_path
    size = part.stat().st_size
    with pytest.raises(RecordingError, match="another hil process is recording to it"):
        Recorder(path)
    assert part.stat().st_size == size
    _sample(first, 999)
    first.close()
    assert len(_read_all(path)[0]) == 601


def test_a_leftover_part_is_refused_with_the_recover_command(tmp_path):
    path = tmp_path / "s.mcap"
    killed = _write_session(path, n=200, flush_interval_s=0.0)
    killed._file.close()  # what SIGKILL does to the lock: released, file left as it is
    part = path.with_name("s.mcap" + PART_SUFFIX)
    data = part.read_bytes()
    with pytest.raises(RecordingError) as info:
        Recorder(path)
    assert str(info.value) == (f"{part}: left by an interrupted recording; salvage it first with "
                               f"`hil recover {part}` (or move it away)")
    assert part.read_bytes() == data


def test_an_unwritable_folder_is_refused_before_anything_is_created(tmp_path, monkeypatch):
    real_access = os.access
    monkeypatch.setattr(hil.host.outputs.os, "access",
                        lambda p, mode: False if os.fspath(p) == os.fspath(tmp_path) else real_access(p, mode))
    with pytest.raises(OutputError, match=f"the folder {tmp_path} is not writable"):
        check_output_file(tmp_path / "s.mcap")
    with pytest.raises(OutputError, match="not writable"):
        Recorder(tmp_path / "s.mcap")
    assert list(tmp_path.iterdir()) == []


class _DiskFull:
    """os.write that accepts `budget` bytes, then fails as a full disk does."""

    def __init__(self, budget):
        self.budget = budget
        self.real = os.write

    def __call__(self, fd, data):
        if len(data) > self.budget:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.budget -= len(data)
        return self.real(fd, data)


def test_out_of_disk_keeps_the_part_and_every_later_write_fails_the_same_way(tmp_path, monkeypatch):
    path = tmp_path / "s.mcap"
    rec = Recorder(path, chunk_size=8 * 1024, flush_interval_s=0.0)
    rec.metadata("rig", {"toml": "x"})
    monkeypatch.setattr(hil.host.recording.os, "write", _DiskFull(60_000))
    written = 0
    with pytest.raises(RecordingError) as info:
        for i in range(100_000):
            _sample(rec, i)
            written += 1
    message = str(info.value)
    assert message == (f"{rec.part_path}: cannot write the recording: No space left on device (ENOSPC); the "
                       f"recording up to the last flushed chunk is kept and can be salvaged with "
                       f"`hil recover {rec.part_path}`")
    errors = []

    def writer():
        try:
            _sample(rec, 0)
        except Exception as exc:  # noqa: BLE001 - the test records what each thread saw
            errors.append(exc)

    threads = [threading.Thread(target=writer) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [type(e) for e in errors] == [RecordingError] * 4 and {str(e) for e in errors} == {message}
    with pytest.raises(RecordingError, match="ENOSPC"):
        rec.metadata("summary", {"samples": written})
    assert rec.close() == rec.part_path and rec.part_path.exists() and not path.exists()
    monkeypatch.undo()
    report = recover(rec.part_path)
    messages, metadata = _read_all(report.output)
    seqs = [json.loads(data)["seq"] for topic, _, data, _ in messages if topic == "/device/sample"]
    assert "rig" in metadata and seqs == list(range(len(seqs))) and 0 < len(seqs) <= written


def test_recover_writes_beside_an_existing_file_and_never_over_it(tmp_path, capfd):
    path = tmp_path / "s.mcap"
    _write_session(path, n=300).close()
    data = path.read_bytes()
    part = tmp_path / ("s.mcap" + PART_SUFFIX)
    part.write_bytes(data[: len(data) // 2])
    assert recover(part).output == tmp_path / "s.recovered.mcap"
    assert recover(part).output == tmp_path / "s.recovered-2.mcap"
    assert path.read_bytes() == data
    with pytest.raises(RecordingError, match="the file exists; hil recover never replaces a file"):
        recover(part, path)
    assert path.read_bytes() == data


def _canonical_digest(name, values):
    body = {k: v for k, v in values.items() if k != "sha256"}
    text = json.dumps({"metadata": body, "name": name}, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def test_every_metadata_record_carries_the_digest_of_its_content(tmp_path):
    path = tmp_path / "s.mcap"
    with Recorder(path) as rec:
        rec.metadata("rig", {"toml": "[rig]\nname = 'ü'\n", "path": "rigs/x.toml"})
        rec.metadata("session", {"configuration": {"rate_hz": 200.0}, "started_unix_s": 1.5})
    with open(path, "rb") as fh:
        records = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert set(records) == {"rig", "session"}
    for name, values in records.items():
        assert values["sha256"] == _canonical_digest(name, values)
    assert json.loads(records["session"]["configuration"]) == {"rate_hz": 200.0}
