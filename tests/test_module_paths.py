"""Every dotted ``motionbase.…`` path the code names exists: messages, docstrings and comments follow the modules.

A path is resolved as Python would: the longest importable module, then attributes. A class or
function named through a module that only imports it (``Washout`` through ``studies.cueing``,
its home ``studies.washout``) is stale too; a package's face
(``motionbase.Params``, ``motionbase.apps.live.Settings``) is where users are sent, so it counts.
The sources are read whole (their messages are shown to users); the tests and benchmarks in their
comments and docstrings (their code fails by itself when a path goes stale).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import io
import re
import tokenize
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
PATH = re.compile(r"(?<![\w/.-])motionbase(?:\.[A-Za-z_]\w*)+")
# the copy of src/libmb and generated/ that setup.py stages into the package (not in git)
STAGED = (ROOT / "src" / "motionbase" / "libmb",)
FILE_SUFFIXES = ("fmu", "pc", "toml", "json", "csv", "h", "c")  # "motionbase.fmu": a file's name, not a path


def resolves(path: str) -> bool:
    """Whether ``path`` names a module, or an attribute of one defined there (or a package's face)."""
    parts = path.split(".")
    if parts[-1] in FILE_SUFFIXES:
        return True
    for k in range(len(parts), 0, -1):
        try:
            found: Any = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for name in parts[k:]:
            if not hasattr(found, name):
                return False
            owner, found = found, getattr(found, name)
            imported = (inspect.isclass(found) or inspect.isfunction(found)) and found.__module__ != owner.__name__
            if inspect.ismodule(owner) and not hasattr(owner, "__path__") and imported:
                return False
        return True
    return False


def remarks(text: str) -> list[tuple[int, str]]:
    """A Python file's comments and docstrings (any statement that is a string alone), with their lines."""
    found = [
        (token.start[0], token.string)
        for token in tokenize.generate_tokens(io.StringIO(text).readline)
        if token.type == tokenize.COMMENT
    ]
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            found.append((node.lineno, node.value.value))
    return found


def sources() -> list[Path]:
    """The files whose paths are checked: src/ whole, the tests and benchmarks' remarks."""
    files = [p for p in (ROOT / "src").rglob("*") if p.suffix in (".py", ".pyi", ".c", ".h")]
    files += sorted((ROOT / "tests").glob("*.py")) + sorted((ROOT / "benchmarks").glob("*.py"))
    return [p for p in sorted(files) if not any(d in p.parents for d in STAGED)]


def stale(path: Path) -> list[str]:
    """``file:line: path`` for each path in ``path`` that does not resolve."""
    text = path.read_text(encoding="utf-8")
    whole = path.is_relative_to(ROOT / "src") or path.suffix != ".py"
    pieces = [(1, text)] if whole else remarks(text)
    out = []
    for first, piece in pieces:
        for offset, line in enumerate(piece.splitlines()):
            where = f"{path.relative_to(ROOT)}:{first + offset}"
            out += [f"{where}: {ref}" for ref in PATH.findall(line) if not resolves(ref)]
    return out


def test_every_dotted_module_path_exists():
    assert [line for path in sources() for line in stale(path)] == []


@pytest.mark.parametrize(
    "path, exists",
    [
        ("motionbase.studies.washout.Washout", True),
        ("motionbase.Params", True),  # the package's face
        ("motionbase.apps.live.Settings", True),
        ("motionbase.studies.cueing.Washout", False),  # imported there, defined in washout
        ("motionbase.flight.Flight", False),  # before the layers
        ("motionbase.simulate.Result", False),  # motionbase.simulate is a function
    ],
)
def test_the_check_can_fail(path, exists):
    assert resolves(path) is exists


def test_remarks_are_comments_and_docstrings_only():
    text = '"""motionbase.a"""\nx = "motionbase.b"  # motionbase.c\n'
    assert sorted(piece for _, piece in remarks(text)) == ["# motionbase.c", "motionbase.a"]
