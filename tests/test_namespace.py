"""The public namespace: what the docs use is ``motionbase``'s, listed once, and every dotted name exists.

``motionbase.__all__`` equals the list of docs/architecture.md ("Public names"); the docs' Python
blocks import ``motionbase`` only, never a layer's module path or a private name; and every dotted
``motionbase.…`` name written in README.md and docs/*.md, and every ``mb.…`` (the docs' ``import
motionbase as mb``), resolves to a module or an attribute (src/'s: tests/test_module_paths.py).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import motionbase as mb
from tests.docs_blocks import ALL, ROOT
from tests.test_module_paths import resolves

ARCHITECTURE = ROOT / "docs" / "architecture.md"
LISTED = re.compile(r"^- `(\w+)` — ")
DOTTED = re.compile(r"(?<![\w/.-])(motionbase|mb)((?:\.[A-Za-z_]\w*)+)")  # mb: the docs' `import motionbase as mb`


def public_names(text: str) -> list[str]:
    """The names listed one a line under the heading "Public names", up to the next heading."""
    section = text.split("\n## Public names\n", 1)[1].split("\n## ", 1)[0]
    return [m[1] for line in section.splitlines() if (m := LISTED.match(line))]


def test_the_public_names_listed_are_the_package_all():
    listed = public_names(ARCHITECTURE.read_text(encoding="utf-8"))
    assert len(listed) == len(set(listed)), "a name listed twice"
    assert sorted(listed) == sorted(mb.__all__)
    assert mb.__all__ == sorted(mb.__all__)


def test_every_public_name_is_there():
    assert [name for name in mb.__all__ if not hasattr(mb, name)] == []
    assert not [name for name in mb.__all__ if name.startswith("_")]


def test_the_listing_check_can_fail():
    page = "# x\n\n## Public names\n\n- `simulate` — runs\n- `cue` — cues\n\n## Next\n\n- `bode` — not here\n"
    assert public_names(page) == ["simulate", "cue"]


def layer_imports(code: str) -> list[str]:
    """What a block imports from motionbase that is not the face's: module paths, private names."""
    found = []
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.startswith("motionbase.")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "motionbase":
            if node.module != "motionbase":
                found.append(node.module)
            else:
                found += [f"motionbase.{a.name}" for a in node.names if a.name not in mb.__all__]
    return found + [f"motionbase.{m[1]}" for m in re.finditer(r"\bmb\.(_\w+)", code)]


def test_the_docs_blocks_use_the_public_namespace():
    used = {b.name: layer_imports(b.text) for b in ALL if b.language == "python"}
    assert {name: found for name, found in used.items() if found} == {}


def test_the_namespace_check_can_fail():
    assert layer_imports("from motionbase.outputs import view\nimport motionbase.studies.omct") == [
        "motionbase.outputs",
        "motionbase.studies.omct",
    ]
    assert layer_imports("from motionbase import flight\nimport motionbase as mb\nmb._kernels.PARAM_LAYOUT") == [
        "motionbase.flight",
        "motionbase._kernels",
    ]
    assert layer_imports("import motionbase as mb\nfrom motionbase import simulate\nmb.bode") == []


def dotted_names(text: str) -> set[str]:
    """The dotted ``motionbase.…`` and ``mb.…`` names in a text; a quoted file name (``"motionbase.fmu"``) is none."""
    names = set()
    for m in DOTTED.finditer(text):
        before, after = text[m.start() - 1 : m.start()], text[m.end() : m.end() + 1]
        if not (before in "\"'" and before and after == before):
            names.add("motionbase" + m[2])
    return names


def unresolved(paths: list[Path]) -> dict[str, list[str]]:
    missing: dict[str, list[str]] = {}
    for path in paths:
        for name in sorted(dotted_names(path.read_text(encoding="utf-8"))):
            if not resolves(name):
                missing.setdefault(name, []).append(str(path.relative_to(ROOT)))
    return missing


def test_every_dotted_name_of_the_docs_exists():
    assert unresolved([ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]) == {}


def test_the_dotted_name_check_can_fail():
    assert resolves("motionbase.core.params.Params.preset") and resolves("motionbase.simulate")
    text = 'out = "motionbase.fmu"; see lib/pkgconfig/motionbase.pc, libmb.a and motionbase.core.scenarios.paper.'
    assert dotted_names(text + " mb.Plant.step(") == {"motionbase.core.scenarios.paper", "motionbase.Plant.step"}
