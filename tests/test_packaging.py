"""Packaging: --version, python -m motionbase, the licence, an sdist whose tests can run, the options' help."""

import argparse
import re
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

import motionbase as mb
from motionbase.apps.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent


def test_version(capsys):
    with pytest.raises(SystemExit) as leaving:
        main(["--version"])
    assert leaving.value.code == 0
    assert capsys.readouterr().out.strip() == f"motionbase {mb.__version__}"


def test_python_m_motionbase(capsys):
    done = subprocess.run([sys.executable, "-m", "motionbase", "--version"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == f"motionbase {mb.__version__}"
    assert main(["simulate"]) == 2  # what __main__ passes to sys.exit
    assert capsys.readouterr().err.startswith("motionbase: error: ")


def test_licence_is_the_one_pyproject_declares():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "Copyright (c) 2026 motionbase developers" in text
    assert 'license = "MIT"' in (ROOT / "pyproject.toml").read_text()


def _local_imports() -> set[str]:
    """Files of the repository that the tests import: tests' helpers, model/, codegen/."""
    needed = set()
    for test in (ROOT / "tests").glob("*.py"):
        for module in re.findall(r"^\s*(?:from|import) ((?:tests|model|codegen)\.\w+)", test.read_text(), re.M):
            needed.add(module.replace(".", "/") + ".py")
    return needed | {"tests/__init__.py", "tests/conftest.py"}


@pytest.mark.heavy
@pytest.mark.slow
def test_sdist_ships_what_the_tests_need(tmp_path):
    pytest.importorskip("build")
    done = subprocess.run(
        [sys.executable, "-m", "build", "--sdist", "--no-isolation", "--outdir", str(tmp_path), str(ROOT)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    (sdist,) = tmp_path.glob("*.tar.gz")
    with tarfile.open(sdist) as archive:
        names = {name.split("/", 1)[1] for name in archive.getnames() if "/" in name}
    needed = _local_imports() | {"LICENSE", "docs/conventions.md", "generated/mb_kernels.c"}
    needed |= {f"model/{p.name}" for p in (ROOT / "model").glob("*.py")}
    needed |= {f"tests/{p.name}" for p in (ROOT / "tests").glob("test_*.py")}
    assert needed <= names, sorted(needed - names)


def _options(command: str) -> list[argparse.Action]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return [a for a in sub.choices[command]._actions if a.option_strings and a.dest != "help"]


UNITS = re.compile(r"\b(s|Hz|m|rad|rad/s|m/s)\b")


@pytest.mark.parametrize("command", ["simulate", "bode"])
def test_every_option_has_help_naming_its_default_and_unit(command):
    for action in _options(command):
        name = action.option_strings[0]
        assert action.help, f"{command} {name}: no help"
        assert "default" in action.help or action.required, f"{command} {name}: no default named"
        if action.type is not None and action.type.__name__ in ("_positive", "_number", "_pose"):
            assert UNITS.search(action.help), f"{command} {name}: no unit in {action.help!r}"
