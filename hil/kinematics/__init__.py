"""Mechanism kinds.

A rig file names its mechanism with ``[mechanism] kind = "..."``. Each kind is a
class registered here under that name; it parses its own geometry keys from the
rig file and carries the geometry the kinematics functions of its module use.
Adding the spatial 3-RPS, 3-RRS, the tripod or a 6-UPS platform means adding a
module with one registered class; the rig loader and the pipeline stay as they are.

A kind class provides:
- ``kind`` (str), ``planar`` (bool: the rig loader then requires in-plane gravity), ``pose_names`` (edge units, e.g. ``("x_mm", "y_mm", "gamma_deg")``),
  ``body_names`` (bodies IMUs may sit on), ``n_actuators``;
- ``from_table(reader)``: build the geometry from the ``[mechanism]`` table through a
  validating reader (see ``hil.rig.TableReader``), raising ``RigFileError`` on bad keys;
- optionally ``check_rig(rig, reader)``: cross-checks once the whole rig is loaded.
"""

from __future__ import annotations

MECHANISM_KINDS: dict[str, type] = {}


def register_kind(cls: type) -> type:
    """Class decorator: make ``cls`` loadable as ``[mechanism] kind = cls.kind``."""
    if cls.kind in MECHANISM_KINDS:
        raise ValueError(f"mechanism kind {cls.kind!r} registered twice")
    MECHANISM_KINDS[cls.kind] = cls
    return cls


def mechanism_kind(name: str) -> type | None:
    return MECHANISM_KINDS.get(name)


from hil.kinematics import planar_3rpr as _planar_3rpr  # noqa: E402,F401  (registers its kind)
