"""The rig file of a calibrated bench: the original rig file's text with the calibrated joint
coordinates and potentiometer mappings written over the nominal ones.

Everything else of the file (comments, IMUs, camera, workspace) is kept as it was, so the
result is a rig file every command accepts (it is parsed back and checked against the
calibration before it is returned). Potentiometer zero and slope errors go into the
actuators' `min_length_mm` and `stroke_mm`, the rig format's counts-to-length mapping
(`hil.core.calibration.corrected_pot_mapping`); backlash has no key in the format and is left
out (the calibration reports it).
"""

from __future__ import annotations

import re

import numpy as np

from hil.core.calibration import CalibrationError, CalibrationResult, corrected_pot_mapping, joint_fields
from hil.core.rig import loads_rig
from hil.errors import HilError

_DIGITS = 4  # 0.1 µm: far below any calibration's uncertainty


def _number(v: float) -> str:
    return f"{round(float(v), _DIGITS):.{_DIGITS}f}".rstrip("0").rstrip(".") if v == v else "nan"


def _array_text(value: np.ndarray) -> str:
    if value.ndim == 1:
        return "[" + ", ".join(_number(v) for v in value) + "]"
    return "[" + ", ".join(_array_text(row) for row in value) + "]"


def _replace_key(text: str, key: str, value_text: str, source: str) -> str:
    """`key = <value>` (a number or a bracketed array, possibly over several lines) replaced once."""
    match = re.search(rf"(?m)^(\s*){re.escape(key)}\s*=\s*", text)
    if match is None:
        raise CalibrationError(f"{source}: no `{key} =` line to write the calibration into")
    start = match.end()
    if text[start:start + 1] == "[":
        depth, end = 0, start
        for end in range(start, len(text)):
            depth += {"[": 1, "]": -1}.get(text[end], 0)
            if depth == 0:
                break
        end += 1
    else:
        end = re.match(r"[^\s#]*", text[start:]).end() + start
    return text[:start] + value_text + text[end:]


def calibrated_rig_text(rig, result: CalibrationResult, *, note: str = "") -> str:
    """The text of `rig`'s file with the calibration written in; `note` goes into a comment
    at the top (what was calibrated from what)."""
    source = rig.source_path
    text = rig.source_text
    mechanism_at = re.search(r"(?m)^\[mechanism\]\s*$", text)
    if mechanism_at is None:
        raise CalibrationError(f"{source}: no [mechanism] table")
    head, body = text[:mechanism_at.end()], text[mechanism_at.end():]
    section_end = re.search(r"(?m)^\[", body)
    section, rest = (body[:section_end.start()], body[section_end.start():]) if section_end else (body, "")
    for field in joint_fields(result.geometry):
        section = _replace_key(section, field, _array_text(np.asarray(getattr(result.geometry, field))), source)
    text = head + section + rest
    zero, stroke = corrected_pot_mapping([a.min_length_mm for a in rig.actuators],
                                         [a.stroke_mm for a in rig.actuators], result.offset_mm, result.gain)
    parts = re.split(r"(?m)^(?=\[\[actuators\]\]\s*$)", text)
    if len(parts) - 1 != len(rig.actuators):
        raise CalibrationError(f"{source}: {len(parts) - 1} [[actuators]] tables found in the text, "
                               f"the rig has {len(rig.actuators)}")
    for k in range(len(rig.actuators)):
        block = parts[k + 1]
        # the block ends at the next table header after its own first line
        first = block.find("\n") + 1
        cut = re.search(r"(?m)^\[", block[first:])
        own, after = (block[:first + cut.start()], block[first + cut.start():]) if cut else (block, "")
        own = _replace_key(own, "min_length_mm", _number(zero[k]), source)
        own = _replace_key(own, "stroke_mm", _number(stroke[k]), source)
        parts[k + 1] = own + after
    text = "".join(parts)
    if note:
        text = "".join(f"# {line}\n" for line in note.splitlines()) + text
    try:
        calibrated = loads_rig(text, f"{source} (calibrated)")
    except HilError as exc:
        raise CalibrationError(f"the calibrated rig file does not load: {exc}") from None
    for field in joint_fields(result.geometry):
        if not np.allclose(getattr(calibrated.mechanism, field), getattr(result.geometry, field), atol=10 ** -_DIGITS):
            raise CalibrationError(f"{source}: the calibrated {field} did not survive writing the rig file")
    return text
