"""Heavy optional dependencies loaded at their first use, not at import.

OpenCV takes ~0.3 s to import: a module-level `cv2 = lazy_module("cv2")` keeps the name at
module level (where every reader looks for it) while `hil --help`, or a command that never
touches an image, does not pay for it. importlib's LazyLoader runs the real import on the
first attribute access.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType


def lazy_module(name: str) -> ModuleType:
    """The module `name`, imported at its first attribute access (at once if already imported)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    return module
