"""The layout's import rules (issue 10, "A layout that shows the architecture"), checked on the
source: every module of hil, vision and firmware_proto is parsed (ast) and its imports, at
module level and inside functions, are held against the rules below. A rule broken names the
module, the line and the import."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from hil.core.kinematics import MECHANISM_KINDS

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hil", "vision", "firmware_proto")

# The host shell: it talks to a device through a port and never to the emulator's internals
# (an emulated device is an emu:// or vboard:// URL, opened by pyserial through hil.devices.urls).
# Every module of the hil.host package but the pytest plugin, whose `bench` fixture starts an
# emulator for the user's own tests; and the URL registry, which names devices without loading them.
HOST_MODULES = tuple(sorted(
    f"hil.host.{p.stem}" for p in (ROOT / "hil" / "host").glob("*.py")
    if p.stem not in ("__init__", "pytest_plugin"))) + ("hil.devices.urls",)
DEVICE_PACKAGES = ("hil.devices.emulator", "hil.devices.virtual_board", "hil.devices.urls.devices", "hil.devices.urls.protocol_emu",
                   "hil.devices.urls.protocol_vboard")

# Modules of hil/core/kinematics that are not a kind: the interface and the registry.
KINEMATICS_SHARED = {"hil.core.kinematics", "hil.core.kinematics.interface"}
# Imports of a kind module by name outside hil/core/kinematics that remain while the kinds move behind
# the interface; each entry is (importing module, kind module). Empty: nothing left to move.
KIND_IMPORT_ALLOWED: set[tuple[str, str]] = set()

# In-function imports of the project's own modules, each with its reason. Everything else is
# imported at module level; only heavy third-party dependencies are imported lazily.
LAZY_PROJECT_IMPORTS = {
    # a pytest plugin (entry point pytest11): loaded into every pytest run of the environment,
    # bench or not, so it imports the harness only when the `bench` fixture is used
    "hil.host.pytest_plugin": "loaded into every pytest run",
}


@dataclass(frozen=True)
class Import:
    module: str  # the importing module
    line: int
    target: str  # the imported module (for `from X import y`, X.y when that is a module, else X)
    in_function: bool


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(name: str) -> bool:
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports_of(path: Path) -> list[Import]:
    module = _module_name(path)
    is_package = path.name == "__init__.py"
    found: list[Import] = []

    class Visitor(ast.NodeVisitor):
        depth = 0

        def visit_FunctionDef(self, node):
            self.depth += 1
            self.generic_visit(node)
            self.depth -= 1

        visit_AsyncFunctionDef = visit_FunctionDef

        def visit_Import(self, node):
            for alias in node.names:
                found.append(Import(module, node.lineno, alias.name, self.depth > 0))

        def visit_ImportFrom(self, node):
            base = _resolve(module, is_package, node)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append(Import(module, node.lineno, sub if _is_module(sub) else base, self.depth > 0))

    Visitor().visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
    return found


def _in_package(path: Path) -> bool:
    return all((folder / "__init__.py").is_file() for folder in path.relative_to(ROOT).parents
               if folder != Path("."))


def _all_imports() -> list[Import]:
    # Build scripts in folders that are not packages (firmware_proto/firmware/gen_rig_config.py
    # reads the rig to generate the firmware's configuration) are tools run by make, imported by
    # no module: they are not part of the packages' import graph.
    out = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if _in_package(path):
                out.extend(_imports_of(path))
    return out


IMPORTS = _all_imports()


def _top(name: str) -> str:
    return name.split(".")[0]


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _fmt(imports) -> str:
    return "; ".join(f"{i.module}:{i.line} imports {i.target}" for i in imports)


def test_the_scan_sees_the_project():
    # the checks below are only as good as the scan: it must find the known edges
    edges = {(i.module, i.target) for i in IMPORTS}
    assert ("hil.host.transport", "hil.devices.urls") in edges
    assert ("hil.errors", "vision.errors") in edges  # hil → vision, the one-way edge
    assert any(i.in_function for i in IMPORTS if i.module == "hil.host.pytest_plugin")


def test_vision_imports_nothing_from_hil():
    bad = [i for i in IMPORTS if _top(i.module) == "vision" and _top(i.target) == "hil"]
    assert not bad, f"vision must not import hil: {_fmt(bad)}"


def test_no_cycle_between_top_level_packages():
    graph: dict[str, set[str]] = {p: set() for p in PACKAGES}
    for i in IMPORTS:
        a, b = _top(i.module), _top(i.target)
        if b in graph and a != b:
            graph[a].add(b)

    def reaches(start: str, goal: str, seen: set[str]) -> bool:
        for nxt in graph[start]:
            if nxt == goal or (nxt not in seen and reaches(nxt, goal, seen | {nxt})):
                return True
        return False

    cycles = sorted(p for p in PACKAGES if reaches(p, p, {p}))
    assert not cycles, f"import cycle through {cycles}: {graph}"


def test_host_modules_do_not_import_the_devices():
    host = [m for m in HOST_MODULES if _is_module(m)]
    assert "hil.host.session" in host and "hil.host.transport" in host
    bad = [i for i in IMPORTS if any(_within(i.module, h) for h in host)
           and not any(_within(i.module, d) for d in DEVICE_PACKAGES)
           and any(_within(i.target, d) for d in DEVICE_PACKAGES)]
    assert not bad, f"the host opens devices by URL, never imports them: {_fmt(bad)}"


@pytest.mark.parametrize("module", [m for m in HOST_MODULES if _is_module(m)])
def test_importing_a_host_module_loads_no_device_code(module):
    # also through every module it imports in turn (run in a fresh interpreter)
    code = (f"import sys, {module}; "
            f"print(' '.join(sorted(m for m in sys.modules if m.startswith({DEVICE_PACKAGES!r}))))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "", f"import {module} loads {result.stdout.strip()}"


def test_no_module_outside_kinematics_imports_a_kind_by_name():
    kinds = {_module_name(p) for p in (ROOT / "hil" / "core" / "kinematics").glob("*.py")} - KINEMATICS_SHARED
    assert "hil.core.kinematics.planar_3rpr" in kinds
    bad = [i for i in IMPORTS if not _within(i.module, "hil.core.kinematics") and i.target in kinds
           and (i.module, i.target) not in KIND_IMPORT_ALLOWED]
    assert not bad, f"reach a kind through hil.core.kinematics' registry and interface: {_fmt(bad)}"


def test_project_modules_are_imported_at_module_level():
    bad = [i for i in IMPORTS if i.in_function and _top(i.target) in PACKAGES
           and i.module not in LAZY_PROJECT_IMPORTS]
    assert not bad, (f"import the project's modules at module level (only heavy third-party "
                     f"dependencies may be imported lazily): {_fmt(bad)}")


def test_the_lazy_allow_list_has_no_stale_entry():
    lazy = {i.module for i in IMPORTS if i.in_function and _top(i.target) in PACKAGES}
    assert set(LAZY_PROJECT_IMPORTS) <= lazy, f"no longer lazy: {set(LAZY_PROJECT_IMPORTS) - lazy}"


_BODY_TUPLES = {("leg1", "leg2", "leg3", "platform"), ("leg1", "leg2", "leg3")}
# Modules allowed to spell the planar bodies out (none left: the evaluation now derives them).
BODY_TUPLE_ALLOWED: set[str] = set()


def test_no_hard_coded_list_of_the_planar_bodies_outside_its_kind():
    # the body names come from the kind's declaration (hil.core.estimation.config.body_names, BODIES)
    bad = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if (not _in_package(path) or _module_name(path) == "hil.core.kinematics.planar_3rpr"
                    or _module_name(path) in BODY_TUPLE_ALLOWED):
                continue
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, (ast.Tuple, ast.List)) and all(
                        isinstance(e, ast.Constant) and isinstance(e.value, str) for e in node.elts):
                    if tuple(e.value for e in node.elts) in _BODY_TUPLES:
                        bad.append(f"{_module_name(path)}:{node.lineno}")
    assert not bad, f"derive body names from the kind: {bad}"


# Code outside a kind's module that names the kind (a string literal, not a docstring), each
# with its reason. Everything else reaches a kind through rig.mechanism, its interface
# attributes (planar, pose_coordinates, estimator_defaults, ...) or the registry.
KIND_LITERAL_ALLOWED = {
    ("hil.core.kinematics", "planar_3rpr"): "the registry's documented DEFAULT_KIND: what code given "
                                            "no rig (EstimatorConfig(), the committed firmware config) means",
}


def _kind_literals(path: Path, kinds) -> list[tuple[str, int]]:
    """(kind, line) of every string literal (docstrings aside) naming a kind as a word: not
    the rig names (planar_3rpr_paper) or an option (--rig-6ups) that contain it."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    words = {k: re.compile(r"(?<![\w-])" + re.escape(k) + r"(?![\w-])") for k in kinds}
    return [(k, node.lineno) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs
            for k, word in words.items() if word.search(node.value)]


def test_no_code_outside_a_kind_names_the_kind():
    homes = {kind: cls.__module__ for kind, cls in MECHANISM_KINDS.items()}
    assert {"planar_3rpr", "6ups"} <= set(homes)
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            module = _module_name(path)
            for kind, line in _kind_literals(path, homes):
                found.setdefault((module, kind), []).append(line)
    # the scan sees each kind's own declaration (kind = "...")
    assert all((home, kind) in found for kind, home in homes.items())
    bad = [f"{m}:{lines} names {kind!r}" for (m, kind), lines in found.items()
           if m != homes[kind] and (m, kind) not in KIND_LITERAL_ALLOWED]
    assert not bad, f"reach the kind through the rig's mechanism, its interface or the registry: {bad}"
    stale = set(KIND_LITERAL_ALLOWED) - set(found)
    assert not stale, f"no longer names the kind: {stale}"
