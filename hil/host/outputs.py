"""What a command may write: checked before it starts, so that nothing the user did not name as
replaceable is ever replaced, and a bad path fails before a session runs, not after.

Output files (`check_output_file`): the folder exists and is writable, and the target is absent
or a regular file (a device node such as /dev/null, a pipe or a folder is never replaced); an
existing file is replaced only when the caller says so (`hil run --force`).

Output folders (`prepare_output_dir`, for `hil replay|report|demo --out DIR`): each gets a marker
file naming the command that wrote it. A folder may be written into again only by the same
command; an empty or absent folder is fine; any other non-empty folder is refused, since its
files are someone else's.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

from hil import __version__
from hil.errors import HilError

MARKER_NAME = ".hil-output"


class OutputError(HilError):
    """An output path that cannot or must not be written; names the path and why."""


def check_output_folder(folder: Path, for_path: Path) -> None:
    """The folder `for_path` goes into exists, is a folder and can be written."""
    if not folder.exists():
        for ancestor in folder.parents:
            if ancestor.exists() and not ancestor.is_dir():
                raise OutputError(f"{for_path}: {ancestor} is a file, not a folder")
        raise OutputError(f"{for_path}: the folder {folder} does not exist")
    if not folder.is_dir():
        raise OutputError(f"{for_path}: {folder} is a file, not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{for_path}: the folder {folder} is not writable")


def check_output_file(path: str | os.PathLike[str], *, replace: bool = False, hint: str = "") -> Path:
    """Refuse an output file path that is unusable or holds something that must not be replaced.

    `replace`: an existing regular file may be replaced; otherwise it is refused, with `hint`
    (how to allow it) appended to the message."""
    path = Path(path)
    check_output_folder(path.parent, path)
    if not os.path.lexists(path):
        return path
    try:
        mode = os.stat(path).st_mode
    except OSError:
        raise OutputError(f"{path}: a symlink to nothing ({os.readlink(path)}); it is not replaced") from None
    if stat.S_ISDIR(mode):
        raise OutputError(f"{path}: is a folder; give a file name")
    if not stat.S_ISREG(mode):
        raise OutputError(f"{path}: not a regular file (a device, pipe or socket); it is never replaced")
    if not replace:
        raise OutputError(f"{path}: the file exists{'; ' + hint if hint else ''}")
    return path


def _marker_command(folder: Path) -> str | None:
    try:
        return str(json.loads((folder / MARKER_NAME).read_text(encoding="utf-8"))["command"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def check_output_dir(folder: str | os.PathLike[str], command: str, *,
                     legacy_names: frozenset[str] = frozenset()) -> Path:
    """Refuse a folder `command` must not write into; changes nothing on disk, so a command
    can check its --out before it reads its inputs and still leave nothing behind when they fail.

    A folder marked by the same command may be reused (its outputs are rewritten); an empty or
    absent one (in a writable parent) is fine; anything else non-empty is refused. `legacy_names`:
    an unmarked folder holding only these names is an output of `command` from before the markers
    existed."""
    folder = Path(folder)
    if os.path.lexists(folder) and not folder.is_dir():
        raise OutputError(f"{folder}: not a folder; give a folder for --out")
    if folder.is_dir():
        if not os.access(folder, os.W_OK | os.X_OK):
            raise OutputError(f"{folder}: the folder is not writable")
        if any(folder.iterdir()):
            owner = _marker_command(folder)
            if owner is None and legacy_names and {p.name for p in folder.iterdir()} <= legacy_names:
                owner = command
            if owner is None:
                raise OutputError(f"{folder}: the folder is not empty and was not written by hil {command}; "
                                  "give an empty or new folder for --out")
            if owner != command:
                raise OutputError(f"{folder}: the folder holds the output of hil {owner}, not of hil {command}; "
                                  "give another folder for --out")
    else:
        check_output_folder(folder.parent, folder)
    return folder


def prepare_output_dir(folder: str | os.PathLike[str], command: str, *,
                       legacy_names: frozenset[str] = frozenset()) -> Path:
    """`check_output_dir`, then create the folder if absent and mark it as `command`'s."""
    folder = check_output_dir(folder, command, legacy_names=legacy_names)
    if not folder.is_dir():
        try:
            folder.mkdir()
        except OSError as exc:
            raise OutputError(f"{folder}: cannot create the folder: {exc.strerror}") from None
    marker = {"command": command, "software": f"parallel-hil {__version__}",
              "note": f"written by hil {command}; hil {command} --out may replace this folder's outputs"}
    try:
        (folder / MARKER_NAME).write_text(json.dumps(marker, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise OutputError(f"{folder / MARKER_NAME}: cannot write the output marker: {exc.strerror}") from None
    return folder
