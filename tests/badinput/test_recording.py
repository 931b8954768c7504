"""Bad inputs of recording, recovery and output paths: each refused with one line, exit 2, and
no file changed (a replaced, truncated or deleted recording is the worst a bench can do)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from hil.devices.emulator.device import EmulatorConfig
from hil.host.recording import DIGEST_KEY, Recorder, metadata_digest
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url
from tests.badinput.conftest import Case, check_case, parametrize, run_hil

RUN = ["run", "--emulate", "--rig", "planar_3rpr_paper", "--trajectory", "sine", "--duration", "2", "--no-progress"]


def _recording(path: Path) -> None:
    with Recorder(path) as rec:
        rec.metadata("rig", {"toml": "x"})
        rec.write("/device/log", {"level": 1, "text": "hello"}, 1)


def _files(*names: str):
    def setup(tmp: Path) -> None:
        for name in names:
            if name.endswith("/"):
                (tmp / name).mkdir()
            elif name.endswith(".mcap"):
                _recording(tmp / name)
            else:
                (tmp / name).write_text("mine\n")
    return setup


def _links(tmp: Path) -> None:
    (tmp / "foreign").symlink_to("/etc/hostname")


CASES = [
    Case("run-out-existing-without-force", [*RUN, "--out", "s.mcap"],
         "hil: error: s.mcap: the file exists; give --force to replace it (the old file is kept as s.mcap.bak "
         "until the new recording is complete)", setup=_files("s.mcap")),
    Case("run-out-dev-null", [*RUN, "--out", "/dev/null", "--force"],
         "hil: error: /dev/null: not a regular file (a device, pipe or socket); it is never replaced"),
    Case("run-out-a-folder", [*RUN, "--out", "d", "--force"],
         "hil: error: d: is a folder; give a file name", setup=_files("d/")),
    Case("run-out-missing-folder", [*RUN, "--out", "nope/s.mcap"],
         "hil: error: nope/s.mcap: the folder nope does not exist"),
    Case("run-out-below-a-file", [*RUN, "--out", "file.txt/s.mcap"],
         "hil: error: file.txt/s.mcap: file.txt is a file, not a folder", setup=_files("file.txt")),
    Case("run-leftover-part", [*RUN, "--out", "s.mcap"],
         "hil: error: s.mcap.part: left by an interrupted recording; salvage it first with "
         "`hil recover s.mcap.part` (or move it away)", setup=_files("s.mcap.part")),
    Case("run-force-with-old-backup", [*RUN, "--out", "s.mcap", "--force"],
         "hil: error: s.mcap.bak: the backup of an earlier --force run is still there; move it away first",
         setup=_files("s.mcap", "s.mcap.bak")),
    Case("recover-out-onto-existing", ["recover", "x.mcap.part", "--out", "s.mcap"],
         "hil: error: s.mcap: the file exists; hil recover never replaces a file: give a new name for --out",
         setup=_files("s.mcap", "x.mcap.part")),
    Case("recover-a-folder", ["recover", "d.mcap.part"], "hil: error: d.mcap.part: is a folder, not a recording",
         setup=_files("d.mcap.part/")),
    Case("recover-missing", ["recover", "nope.mcap.part"], "hil: error: nope.mcap.part: no such file"),
    Case("recover-not-mcap", ["recover", "x.mcap.part"],
         "hil: error: x.mcap.part: not an MCAP recording (no MCAP magic at the start)", setup=_files("x.mcap.part")),
    Case("emulate-link-onto-file", ["emulate", "--rig", "planar_3rpr_paper", "--link", "file.txt", "--duration", "0.1"],
         "hil: error: --link file.txt: exists and is a regular file; hil emulate replaces only its own old "
         "symlink to a pty", setup=_files("file.txt")),
    Case("emulate-link-onto-folder", ["emulate", "--rig", "planar_3rpr_paper", "--link", "d", "--duration", "0.1"],
         "hil: error: --link d: exists and is a folder; hil emulate replaces only its own old symlink to a pty",
         setup=_files("d/")),
    Case("emulate-link-onto-foreign-symlink",
         ["emulate", "--rig", "planar_3rpr_paper", "--link", "foreign", "--duration", "0.1"],
         "hil: error: --link foreign: exists and is a symlink to /etc/hostname, not to a pty; hil emulate "
         "replaces only its own old symlink to a pty", setup=_links),
    Case("replay-out-foreign-folder", ["replay", "s.mcap", "--out", "d"],
         "hil: error: d: the folder is not empty and was not written by hil replay; give an empty or new "
         "folder for --out", setup=_files("s.mcap", "d/", "d/notes.txt")),
    Case("report-out-a-file", ["report", "s.mcap", "--out", "file.txt"],
         "hil: error: file.txt: not a folder; give a folder for --out", setup=_files("s.mcap", "file.txt")),
    Case("tune-out-a-users-file", ["tune", "s.mcap", "--out", "file.txt"],
         "hil: error: file.txt: the file exists; hil tune replaces only a configuration it wrote itself; give "
         "a new name for --out", setup=_files("s.mcap", "file.txt")),
]


@parametrize(CASES)
def test_bad_recording_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)


def test_demo_refuses_a_foreign_folder(tmp_path, capfd):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "thesis.tex").write_text("mine\n")
    check_case(Case("demo-out-foreign-folder", ["demo", "--out", "d", "--no-progress"],
                    "hil: error: d: the folder is not empty and was not written by hil demo; give an empty or new "
                    "folder for --out"), tmp_path, capfd)


@pytest.fixture(scope="module")
def short_session(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("session") / "session.mcap"
    rig = resolve_rig("planar_3rpr_paper")
    config = SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "sine", 2.0, 0), out=out, rate_hz=100.0,
                           port=local_device_url(rig, EmulatorConfig(seed=1), speed=4.0), trajectory_spec="sine")
    SessionRunner(config, progress=False).run()
    return out


def _rewrite(src: Path, dst: Path, edit) -> None:
    """Copy a recording record for record with mcap's writer, editing its metadata."""
    with open(src, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        messages = list(reader.iter_messages(log_time_order=False))
    with open(dst, "wb") as out:
        writer = Writer(out)
        writer.start()
        schemas = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channels = {cid: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id])
                    for cid, c in summary.channels.items()}
        for _schema, channel, message in messages:
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        for name, values in metadata:
            writer.add_metadata(name, edit(name, values))
        writer.finish()


def _rig_340_to_350(name, values):
    if name == "rig":
        assert "[340.0, 0.0]" in values["toml"]
        values = {**values, "toml": values["toml"].replace("[340.0, 0.0]", "[350.0, 0.0]")}
    return values


def test_replay_refuses_a_recording_whose_rig_text_was_altered(short_session, tmp_path, capfd):
    _rewrite(short_session, tmp_path / "s.mcap", _rig_340_to_350)
    check_case(Case("replay-tampered-rig", ["replay", "s.mcap", "--out", "r"],
                    "hil: error: s.mcap: metadata record 'rig' does not match its sha256: the recording's metadata "
                    "was altered after it was recorded (give --trust-metadata to use it anyway)"),
                    tmp_path, capfd)
    code, out, err = run_hil(["replay", "s.mcap", "--out", "r", "--trust-metadata"], capfd=capfd, cwd=tmp_path)
    assert code == 0, err
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())


def test_a_recording_without_checksums_replays_with_a_warning(short_session, tmp_path, capfd):
    _rewrite(short_session, tmp_path / "old.mcap",
             lambda name, values: {k: v for k, v in values.items() if k != "sha256"})
    code, out, err = run_hil(["replay", "old.mcap", "--out", "r"], capfd=capfd, cwd=tmp_path)
    assert code == 0, err
    assert ("hil: warning: old.mcap: metadata rig, estimator, session, device carry no checksum "
            "(an older recording); not verified") in err.splitlines()


def test_output_folders_are_reused_only_by_the_same_command(short_session, tmp_path, capfd):
    os.symlink(short_session, tmp_path / "s.mcap")
    assert run_hil(["replay", "s.mcap", "--out", "r"], capfd=capfd, cwd=tmp_path)[0] == 0
    first = (tmp_path / "r" / "metrics.json").stat().st_mtime_ns
    assert run_hil(["replay", "s.mcap", "--out", "r"], capfd=capfd, cwd=tmp_path)[0] == 0
    assert (tmp_path / "r" / "metrics.json").stat().st_mtime_ns >= first
    assert json.loads((tmp_path / "r" / ".hil-output").read_text())["command"] == "replay"
    check_case(Case("report-into-replay-folder", ["report", "s.mcap", "--out", "r"],
                    "hil: error: r: the folder holds the output of hil replay, not of hil report; give another "
                    "folder for --out"), tmp_path, capfd)


def _as_protocol_1(name, values):
    """The device record of a recording made before protocol 2.0, its digest made anew so that
    only the protocol check can refuse it."""
    if name == "device":
        values = {k: v for k, v in values.items() if k != DIGEST_KEY}
        values = {**values, "proto_major": "1", "proto_minor": "0"}
        values[DIGEST_KEY] = metadata_digest(name, values)
    return values


def test_replay_refuses_a_recording_of_another_protocol_major(short_session, tmp_path, capfd):
    _rewrite(short_session, tmp_path / "s.mcap", _as_protocol_1)
    check_case(Case("replay-protocol-1", ["replay", "s.mcap", "--out", "r"],
                    "hil: error: s.mcap: recorded with protocol 1.0 (its device's INFO); this hil decodes protocol "
                    "2.x: replay it with the parallel-hil version that recorded it"), tmp_path, capfd)
