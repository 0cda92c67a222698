"""Every file or folder of the repository that README.md and docs/*.md name exists: the docs follow the files.

A path is a word with a slash whose first folder is one of the repository's (``src/libmb/mb_runtime.h``,
``tests/test_fmu.py``, ``examples/c/``), one of the package's layers, named as the docs do from
``src/motionbase/`` (``studies/washout.py``, ``apps/live/``), or the package itself from ``src/``
(``motionbase/outputs/fmu_build.py``). ``{c,h}`` stands for each of its names, ``*`` and a
``<placeholder>`` for any name (at least one file must match). A file named alone in backticks
(``mb_fmu.c``, ``bench_live.py``) is a source file somewhere in the repository. A relative link
(``[fmi](fmi.md#time)``) is a file beside its page. A test named with its file
(``tests/test_view.py::test_drawn_legs_are_the_recorded_legs``) is defined there. Other words with
slashes are no path of ours: units (``m/s``), a run's outputs (``takeoff/flight.csv``), an install
prefix (``lib/libmb.a``), JSBSim's scripts (``scripts/c1723.xml``). Where a sentence names another
project's path that looks like ours, it is listed in ``FOREIGN`` with the reason.
"""

from __future__ import annotations

import functools
import itertools
import os
import re
from pathlib import Path

import pytest

from tests.docs_blocks import PAGES, ROOT

# first folder -> where the docs' paths starting with it are
REPOSITORY = ("model", "codegen", "generated", "src", "tests", "benchmarks", "examples", "docs", ".ci")
LAYERS = ("core", "studies", "outputs", "apps", "presets", "fmi2")  # src/motionbase/'s
BASES = {**dict.fromkeys(REPOSITORY, ROOT), **dict.fromkeys(LAYERS, ROOT / "src" / "motionbase")}
BASES["motionbase"] = ROOT / "src"
SOURCE_SUFFIXES = (".py", ".pyi", ".c", ".h")
# paths the docs name that are another project's, not ours, with the reason
FOREIGN = {
    "src/Network/net_fdm.hxx": "FlightGear's source tree (docs/live.md: its FGNetFDM)",
    "model/FMU": "a block's path in a Simulink model (docs/fmi.md: fmudialog.createBusType)",
    "mb_fmu3.c": "the FMI 3.0 wrapper docs/fmi.md says is not written",
}
SKIPPED = ("build", ".venv", ".git", "__pycache__")  # no file of the repository's is there
WORD = re.compile(r"(?<![\w./<>{}*$:-])(?:-I)?((?:\.?[\w.<>*{},-]+/)+[\w.<>*{},-]*)")
NAMED = re.compile(r"`([\w.-]+(?:" + "|".join(re.escape(s) for s in SOURCE_SUFFIXES) + r"))`")
LINK = re.compile(r"\]\(([^)\s]+)\)")
TEST = re.compile(r"(tests/[\w/]+\.py)::(\w+)")


def expanded(path: str) -> list[str]:
    """``path`` with each ``{a,b}`` expanded, in order; a ``<placeholder>`` becomes ``*``."""
    path = re.sub(r"<[^<>/]+>", "*", path)
    pieces = re.split(r"\{([^{}]*)\}", path)
    choices = [[piece] if k % 2 == 0 else piece.split(",") for k, piece in enumerate(pieces)]
    return ["".join(chosen) for chosen in itertools.product(*choices)]


def exists(path: Path) -> bool:
    """Whether ``path`` (maybe a glob) names at least one file or folder."""
    if "*" not in str(path):
        return path.exists()
    return next(ROOT.glob(str(path.relative_to(ROOT))), None) is not None


def repository_paths(text: str) -> list[str]:
    """The paths of the repository ``text`` names (see the module's docstring), in order."""
    found = []
    for m in WORD.finditer(text):
        path = m[1].rstrip(".,")
        if path.split("/", 1)[0] in BASES and "//" not in path:
            found.append(path)
    return found


def missing_in(page: Path, text: str, sources: frozenset[str]) -> list[str]:
    """``page:line: path`` for each path in ``text`` (the page's) that names nothing of the repository's."""
    out = []
    for number, line in enumerate(text.splitlines(), 1):
        where = f"{page.relative_to(ROOT)}:{number}"
        for path in repository_paths(line):
            if path in FOREIGN:
                continue
            base = BASES[path.split("/", 1)[0]]
            if not all(exists(base / one) for one in expanded(path)):
                out.append(f"{where}: {path}")
        for name in NAMED.findall(line):
            if name not in sources and name not in FOREIGN:
                out.append(f"{where}: {name}")
        for file, name in TEST.findall(line):
            if (ROOT / file).is_file() and not re.search(rf"^def {name}\(", (ROOT / file).read_text(), re.M):
                out.append(f"{where}: {file}::{name}")
        for target in LINK.findall(line):
            target = target.split("#", 1)[0]
            if target and "://" not in target and not target.startswith("mailto:"):
                if not (page.parent / target).exists():
                    out.append(f"{where}: {target}")
    return out


@functools.cache
def source_names() -> frozenset[str]:
    """The names of the repository's source files (and of what the build stages into the package)."""
    names = set()
    for _, subfolders, files in os.walk(ROOT):
        subfolders[:] = [name for name in subfolders if name not in SKIPPED]
        names.update(name for name in files if name.endswith(SOURCE_SUFFIXES))
    return frozenset(names)


def test_every_path_the_docs_name_exists():
    sources = source_names()
    assert [line for page in PAGES for line in missing_in(page, page.read_text(encoding="utf-8"), sources)] == []


def test_the_foreign_paths_are_named_and_not_ours():
    """Each exception is still in the docs (else it goes), and names nothing of the repository's."""
    text = "\n".join(page.read_text(encoding="utf-8") for page in PAGES)
    assert [path for path in FOREIGN if path not in text] == []
    assert [path for path in FOREIGN if (ROOT / path).exists() or path in source_names()] == []


@pytest.mark.parametrize(
    "text, missing",
    [
        ("the washout is in `studies/washout.py`", []),
        ("the washout is in `studies/wash.py`", ["studies/wash.py"]),  # made up
        ("`apps/live.py`: the session", ["apps/live.py"]),  # a module that became a package
        ("`apps/live/` and `outputs/view/`", []),
        ("`src/libmb/mb_runtime.{c,h}` and `src/libmb/mb_motion.{c,x}`", ["src/libmb/mb_motion.{c,x}"]),
        ("`src/libmb/*.c`, `tests/*.nothing`", ["tests/*.nothing"]),
        ("`apps/cli/<command>.py`", []),
        ("`cc -Isrc/libmb -Isrc/nowhere`", ["src/nowhere"]),
        ("from `motionbase/outputs/fmu_build.py`", []),
        ("`bench_live.py` and `bench_nothing.py`", ["bench_nothing.py"]),
        ("`tests/test_fmu.py::test_fmu_states_restore_and_serialize`", []),
        ("`tests/test_fmu.py::test_fmu_states_never_restore`", ["tests/test_fmu.py::test_fmu_states_never_restore"]),
        ("[fmi](fmi.md#time), [none](none.md), [web](https://fmi-standard.org/)", ["none.md"]),
        ("`scripts/c1723.xml`, 2 m/s², `takeoff/flight.csv`, `lib/libmb.a`, `src/Network/net_fdm.hxx`", []),
    ],
)
def test_the_path_check_can_fail(text, missing):
    page = ROOT / "docs" / "page.md"
    found = [line.split(": ", 1)[1] for line in missing_in(page, text, source_names())]
    assert found == missing
