"""Mechanism kinds, and the registry the rest of the bench reaches them through.

A rig file names its mechanism with ``[mechanism] kind = "..."``. Each kind is a class in
its own module here, registered under that name with ``register_kind``; it implements the
``Mechanism`` interface of ``hil.core.kinematics.interface`` (pose coordinates, bodies, actuators,
inverse and direct kinematics with status, Jacobians, workspace sampling) and parses its own
geometry keys:

- ``from_table(reader)``: build the geometry from the ``[mechanism]`` table through a
  validating reader (``hil.core.rig_table.TableReader``), raising ``RigFileError`` on bad keys;
- optionally ``check_rig(rig, reader)``: cross-checks once the whole rig is loaded.

Importing this package imports every kind module in it (so each registers). Nothing outside
a kind's own module imports that module by name: code gets a kind object from
``rig.mechanism`` (or ``mechanism_kind(name)``) and talks to it through the interface
(tests/kinematics/test_interface.py checks both).
"""

from __future__ import annotations

import importlib
import pkgutil

MECHANISM_KINDS: dict[str, type] = {}

# The registry's default kind: what code given no rig means (``EstimatorConfig()``, a result
# without a recorded kind, the committed firmware configuration): the paper's planar bench.
# The only place outside a kind's module that names a kind (tests/test_architecture.py).
DEFAULT_KIND = "planar_3rpr"

# Modules of this package that are not kinds.
_NOT_KINDS = frozenset({"interface"})


def register_kind(cls: type) -> type:
    """Class decorator: make ``cls`` loadable as ``[mechanism] kind = cls.kind``."""
    if cls.kind in MECHANISM_KINDS:
        raise ValueError(f"mechanism kind {cls.kind!r} registered twice")
    MECHANISM_KINDS[cls.kind] = cls
    return cls


def mechanism_kind(name: str) -> type | None:
    return MECHANISM_KINDS.get(name)


def kind_modules() -> tuple[str, ...]:
    """The names of this package's kind modules (every module but the interface)."""
    return tuple(sorted(m.name for m in pkgutil.iter_modules(__path__)
                        if not m.name.startswith("_") and m.name not in _NOT_KINDS))


# Discovered rather than listed, so adding a kind is adding its module (as hil.commands does).
for _name in kind_modules():
    importlib.import_module(f"{__name__}.{_name}")
if DEFAULT_KIND not in MECHANISM_KINDS:
    raise ImportError(f"hil.core.kinematics: the default kind {DEFAULT_KIND!r} is not registered")
