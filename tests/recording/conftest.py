"""Independent MCAP readers for the recording tests.

`mcap_js` reads files with the TypeScript MCAP implementation (@mcap/core, a second codebase
from the Python library the writer uses), installed once with npm into a cache directory."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).parent / "mcap_js"


def _cache_dir() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "parallel-hil" / "mcap-js"


@pytest.fixture(scope="session")
def mcap_js():
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        pytest.skip("node and npm are needed for the TypeScript MCAP reader")
    target = _cache_dir()
    target.mkdir(parents=True, exist_ok=True)
    shutil.copy(HERE / "package.json", target / "package.json")
    shutil.copy(HERE / "verify.mjs", target / "verify.mjs")
    if not (target / "node_modules" / "@mcap" / "core").exists():
        done = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--silent"], cwd=target,
                              capture_output=True, text=True, timeout=240)
        if done.returncode != 0:
            pytest.fail(f"npm install of @mcap/core failed: {done.stderr[-2000:]}")

    def verify(path) -> dict:
        done = subprocess.run([node, str(target / "verify.mjs"), str(path)], capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 0, f"@mcap/core rejected {path}: {done.stderr[-2000:]}"
        return json.loads(done.stdout)

    return verify
