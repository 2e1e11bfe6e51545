"""The layer table of docs/architecture.md is the import rule of the code, and stays true.

Reads the table between ``<!-- layers -->`` markers of ``docs/architecture.md`` and
checks every module of ``ces_env``, ``controllers`` and ``training`` against it, with the
standard library's ``ast`` (no import is run):

* every module belongs to a package the table lists, and every listed package exists;
* a module imports (at any depth, lazily too) only its own package and the ones its row
  allows; the packages marked "no" in the Gymnasium column import neither Gymnasium nor
  an RL library;
* every module opens with a docstring, and one over 700 lines says why
  ("over 700 lines" in its docstring).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
PACKAGES = ("ces_env", "controllers", "training")
RL_OR_GYM = {"gymnasium", "gym", "stable_baselines3", "sb3_contrib", "torch", "ray"}
MAX_LINES = 700


def _layer_table() -> dict[str, tuple[set[str], bool]]:
    """Package -> (packages it may import, may it import Gymnasium)."""
    text = DOC.read_text()
    block = re.search(r"<!-- layers -->(.*?)<!-- /layers -->", text, re.S)
    assert block, f"{DOC} has no <!-- layers --> table"
    rows: dict[str, tuple[set[str], bool]] = {}
    for line in block.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 5 or not cells[1].startswith("`"):
            continue
        pkg = cells[1].strip("`")
        allowed = set(re.findall(r"`([\w.]+)`", cells[3]))
        gym = cells[4].lower().startswith("yes")
        rows[pkg] = (allowed, gym)
    assert rows, "the layer table has no rows"
    return rows


TABLE = _layer_table()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _package_of(module: str) -> str:
    """The most specific package of the table that holds ``module``."""
    best = ""
    for pkg in TABLE:
        if (module == pkg or module.startswith(pkg + ".")) and len(pkg) > len(best):
            best = pkg
    return best


MODULES = sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _is_module(name: str) -> bool:
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _imports(tree: ast.AST) -> set[str]:
    """Modules a tree imports; ``from pkg import sub`` counts as ``pkg.sub``."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            subs = [f"{node.module}.{a.name}" for a in node.names]
            if node.module.split(".")[0] in PACKAGES and all(map(_is_module, subs)):
                out.update(subs)
            else:
                out.add(node.module)
        elif isinstance(node, ast.ImportFrom):
            raise AssertionError(f"relative import at line {node.lineno}: use absolute "
                                 "imports (the table is read from them)")
    return out


def test_table_lists_existing_packages_only():
    for pkg in TABLE:
        path = ROOT.joinpath(*pkg.split("."))
        assert (path / "__init__.py").is_file(), f"the layer table lists {pkg}: no such package"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_module_respects_its_layer(path: Path):
    module = _module_name(path)
    own = _package_of(module)
    assert own, f"{module} is in no package of the layer table of {DOC.name}"
    allowed, gym_ok = TABLE[own]
    tree = ast.parse(path.read_text())
    for name in sorted(_imports(tree)):
        top = name.split(".")[0]
        if top in PACKAGES:
            target = _package_of(name)
            if target == own:
                continue
            assert target in allowed, (
                f"{module} imports {name} ({target}); the layer table lets {own} import "
                f"only {sorted(allowed) or 'nothing of the project'}")
        elif not gym_ok:
            assert top not in RL_OR_GYM, (
                f"{module} imports {name}: {own} must not import Gymnasium or RL libraries")


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_module_has_docstring_and_a_reason_when_long(path: Path):
    text = path.read_text()
    doc = ast.get_docstring(ast.parse(text))
    assert doc and len(doc) > 30, f"{path.relative_to(ROOT)} has no module docstring"
    n = len(text.splitlines())
    if n > MAX_LINES:
        assert "over 700 lines" in doc, (
            f"{path.relative_to(ROOT)} has {n} lines; split it by idea or say in its "
            "docstring why it is over 700 lines")
