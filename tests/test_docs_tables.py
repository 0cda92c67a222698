"""The result tables quoted in docs/ are those the code gives now (docs/tables.py, `make docs`)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _generator():
    spec = importlib.util.spec_from_file_location("docs_tables", ROOT / "docs" / "tables.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_check_names_a_stale_table_and_writes_nothing(capsys):
    tables = _generator()
    text = (ROOT / "docs" / "frequency.md").read_text(encoding="utf-8")
    wrong = {("docs/frequency.md", "bode"): "| a table | the code does not give |"}
    assert tables.run(["--check"], generate=lambda: wrong) == 1
    assert "docs/frequency.md: results:bode" in capsys.readouterr().err
    assert (ROOT / "docs" / "frequency.md").read_text(encoding="utf-8") == text
    with pytest.raises(SystemExit, match="no results:nothing markers"):
        tables.stale({("docs/frequency.md", "nothing"): "x"}, write=False)


def test_significant_digits():
    tables = _generator()
    assert [tables.sig(v) for v in (200.0, 10.0, 0.2, 0.004679, 25.69, 2.93e-4)] == [
        "200",
        "10.0",
        "0.200",
        "0.00468",
        "25.7",
        "0.000293",
    ]


@pytest.mark.heavy
@pytest.mark.slow  # reruns every run the docs quote (about 30 s on 2 cores)
def test_docs_tables_are_current():
    tables = _generator()
    stale = tables.stale(tables.tables(), write=False)
    assert not stale, f"stale tables, run `make docs`: {stale}"


@pytest.mark.heavy
@pytest.mark.slow  # SymPy's derivation, about 20 s
def test_matrices_md_is_current():
    report = subprocess.run(
        [sys.executable, "-m", "model.report"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    assert report == (ROOT / "docs" / "matrices.md").read_text(encoding="utf-8"), "run `make docs`"
