"""The C99 fast forms that sit beside numpy references (the loop solver, the 6-UPS homotopy
tracker and orientation DK, the 3-RPS/3-RRS direct kinematics and constrained motion): `make build` compiles each as a
host shared library (firmware_proto/<module>/Makefile through firmware_proto/host_library.mk),
and its Python module opens it here through ctypes, declares its functions and keeps it. A
missing or unloadable library is the module's own error naming the file and the make command;
the callers then fall back to the reference form."""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

REPO_ROOT = Path(__file__).resolve().parents[2]


def library_path(module: str, filename: str) -> Path:
    """Where `make build` puts firmware_proto/<module>'s library."""
    return REPO_ROOT / "firmware_proto" / module / filename


def open_library(path: Path, what: str, error: type[Exception], declare: Callable[[ctypes.CDLL], None]) -> ctypes.CDLL:
    """The library at `path` with its functions declared by `declare(lib)` (which may check the
    library's constants and raise `error`); `error` naming `what` and the file if it is not built
    or does not load."""
    if not path.exists():
        raise error(f"{path}: {what} not built; run `make build` (or make -C {path.parent})")
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise error(f"{path}: cannot load: {exc}") from exc
    declare(lib)
    return lib


def available(module: ModuleType, error: type[Exception]) -> bool:
    """Whether `module`'s library is built and loads, tried once: the module keeps the library
    in `_lib` once `module.load_library()` opened it and the reason it did not in `_missing`
    (module attributes, so a test can reset them; the callers' default forms depend on it)."""
    if module._lib is not None:
        return True
    if module._missing is not None:
        return False
    try:
        module.load_library()
    except error as exc:
        module._missing = str(exc)
        return False
    return True
