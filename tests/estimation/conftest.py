import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from hil.core.rig import load_rig  # noqa: E402

PAPER = Path(__file__).resolve().parents[2] / "rigs" / "planar_3rpr_paper.toml"


@pytest.fixture(scope="session")
def rig():
    return load_rig(PAPER)
