"""The code of the README and the documentation pages imports only what exists.

Every fenced ``python`` block of ``README.md`` and of the markdown pages under ``docs/``
is parsed, and every module and name it imports is imported (nothing else of the block
is run, so the test stays fast): a page that still says ``from ces_env.layout import
...`` after a module moved, or imports a function that was renamed, fails here naming
the file, the line and the import.  A block preceded by the line ``<!-- no-test -->``
(an HTML comment: invisible on GitHub and on the site) is skipped, for code that is not
meant to be importable as written.

Also: the intersphinx inventories of ``docs/_inventories`` are what their script writes
from its table, so the two cannot drift apart.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP_MARKER = "<!-- no-test -->"
#: Generated or vendored folders of docs/ whose markdown is not ours.
EXCLUDED_DIRS = ("_build", "api/generated", "auto_examples")

_FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})\s*(?P<info>[^`\s]*)")


@dataclass(frozen=True)
class Block:
    """One fenced python block: its file, first code line (1-based) and source."""

    path: Path
    line: int
    source: str

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT) if self.path.is_absolute() else self.path}:" \
               f"{self.line}"


def python_blocks(text: str, path: Path) -> list[Block]:
    """The fenced ``python`` / ``py`` blocks of a markdown text not marked to skip.

    Parameters
    ----------
    text : str
        The markdown.
    path : Path
        Its file (for the messages).

    Returns
    -------
    list of Block
    """
    lines = text.splitlines()
    out: list[Block] = []
    k = 0
    while k < len(lines):
        m = _FENCE.match(lines[k])
        if not m:
            k += 1
            continue
        fence, info = m.group("fence"), m.group("info").lower()
        start = k + 1
        end = start
        while end < len(lines) and not lines[end].strip().startswith(fence):
            end += 1
        prev = next((ln.strip() for ln in reversed(lines[:k]) if ln.strip()), "")
        if info in ("python", "py") and prev != SKIP_MARKER:
            out.append(Block(path, start + 1, "\n".join(lines[start:end])))
        k = end + 1
    return out


def imports_of(block: Block) -> list[tuple[int, str, str | None]]:
    """``(line, module, name or None)`` of every absolute import of a block.

    Raises
    ------
    AssertionError
        The block is not valid Python (mark it ``<!-- no-test -->`` if it is not meant
        to be).
    """
    try:
        tree = ast.parse(block.source)
    except SyntaxError as exc:
        raise AssertionError(f"{block.where}: the python block does not parse "
                             f"(line {exc.lineno} of the block: {exc.msg})") from None
    out: list[tuple[int, str, str | None]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, a.name, None) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.extend((node.lineno, node.module, a.name) for a in node.names)
    return out


def missing_imports(block: Block) -> list[str]:
    """What the block imports that does not exist (empty when everything imports)."""
    problems = []
    for lineno, module, name in imports_of(block):
        where = f"{block.path.name}:{block.line + lineno - 1}"
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            problems.append(f"{where}: import {module}: {exc}")
            continue
        if name is None or name == "*" or hasattr(mod, name):
            continue
        if not (hasattr(mod, "__path__")
                and importlib.util.find_spec(f"{module}.{name}") is not None):
            problems.append(f"{where}: from {module} import {name}: {module} has no "
                            f"{name!r}")
    return problems


def doc_files() -> list[Path]:
    """README.md and every markdown page under docs/ (generated folders left out)."""
    pages = [p for p in sorted((ROOT / "docs").rglob("*.md"))
             if not any(part in p.relative_to(ROOT / "docs").as_posix()
                        for part in EXCLUDED_DIRS)]
    return [ROOT / "README.md", *pages]


BLOCKS = [b for p in doc_files() for b in python_blocks(p.read_text(encoding="utf-8"), p)]


def test_the_pages_have_python_blocks():
    # the collection itself must not silently find nothing (a changed fence syntax)
    names = {b.path.name for b in BLOCKS}
    assert {"README.md", "batched.md", "getting-started.md"} <= names, names


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: b.where)
def test_every_import_of_a_doc_block_exists(block: Block):
    problems = missing_imports(block)
    assert not problems, "\n".join(problems)


def test_the_checker_catches_a_missing_name_and_module():
    text = "\n".join([
        "# page", "", "```python",
        "import numpy as np",
        "from ces_env.physics.reduction import steady_map, no_such_function",
        "from ces_env.layout import CAR",
        "```", "", SKIP_MARKER, "```python", "from nowhere import nothing", "```", "",
        "```bash", "from nowhere import nothing", "```"])
    blocks = python_blocks(text, Path("page.md"))
    assert len(blocks) == 1 and blocks[0].line == 4
    problems = missing_imports(blocks[0])
    assert len(problems) == 2, problems
    assert "page.md:5" in problems[0] and "no_such_function" in problems[0]
    assert "page.md:6" in problems[1] and "ces_env.layout" in problems[1]


def test_a_block_that_does_not_parse_is_an_error():
    (block,) = python_blocks("```python\nfor x in\n```\n", Path("page.md"))
    with pytest.raises(AssertionError, match="page.md:2: the python block does not parse"):
        imports_of(block)


def test_inventories_are_what_their_table_writes(tmp_path: Path):
    spec = importlib.util.spec_from_file_location(
        "make_inventories", ROOT / "docs" / "_inventories" / "make_inventories.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    written = mod.main(tmp_path)
    assert {p.name for p in written} == {
        p.name for p in (ROOT / "docs" / "_inventories").glob("*.inv")}
    for p in written:
        shipped = ROOT / "docs" / "_inventories" / p.name
        assert p.read_bytes() == shipped.read_bytes(), (
            f"{shipped.relative_to(ROOT)} differs from its table: run "
            "python docs/_inventories/make_inventories.py")
    with pytest.raises(ValueError, match="listed twice"):
        mod.inventory_bytes("x", "1", [("a", "py:class", "u", "-")] * 2)
