"""Every code block of README.md and docs/*.md runs, page by page and in order, or says why not.

The runner and its convention are in tests/docs_blocks.py (and docs/architecture.md, "Docs that
run"). A block's test first runs the page's earlier blocks that have not run in this session (those
deselected, or a test chosen alone with ``-k``), so any block can be run by itself.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import motionbase as mb
from tests.docs_blocks import (
    ALL,
    CHECKED,
    CHECKS,
    FAST_SECONDS,
    ROOT,
    Block,
    DocsError,
    Page,
    blocks,
    check_c,
    check_toml,
    inherits_slow,
    misfiled,
    run_python,
    run_sh,
    run_through,
)


@pytest.fixture(scope="session")
def pages(tmp_path_factory) -> dict[Path, Page]:
    return {}


def test_every_block_runs_is_checked_or_is_a_fragment():
    assert [problem for b in ALL if (problem := misfiled(b))] == []


def _marks(block: Block) -> list[pytest.MarkDecorator]:
    """A page's blocks on one pytest-xdist worker (they share its namespace and folder, in order); slow ones marked."""
    return [pytest.mark.xdist_group(block.page.name), *([pytest.mark.slow] if inherits_slow(block) else [])]


@pytest.mark.parametrize("block", [pytest.param(b, id=b.name, marks=_marks(b)) for b in ALL if b.runs])
def test_block_runs(block: Block, pages, tmp_path_factory):
    if block.page not in pages:
        pages[block.page] = Page.in_folder(tmp_path_factory.mktemp(block.page.stem))
    seconds = run_through(block, pages[block.page])
    if not inherits_slow(block):
        assert seconds < FAST_SECONDS, f"{block.name} took {seconds:.1f} s: mark it <!-- slow -->"


@pytest.mark.parametrize(
    "block", [pytest.param(b, id=b.name) for b in ALL if b.language in CHECKED and b.fragment is None]
)
def test_block_checks(block: Block, tmp_path):
    CHECKS[block.language](block, tmp_path)


# -- the runner can fail ----------------------------------------------------------------------------


def page_with(tmp_path: Path, text: str) -> Path:
    page = tmp_path / "page.md"
    page.write_text(text, encoding="utf-8")
    return page


def test_a_fragment_needs_its_reason_and_a_mark_its_block(tmp_path):
    with pytest.raises(DocsError, match="without its reason"):
        blocks(page_with(tmp_path, "<!-- fragment -->\n```python\n1\n```\n"))
    with pytest.raises(DocsError, match="not on the line just before"):
        blocks(page_with(tmp_path, "<!-- slow -->\n\n```python\n1\n```\n"))
    with pytest.raises(DocsError, match="never closes"):
        blocks(page_with(tmp_path, "```sh\ntrue\n"))
    (fragment,) = blocks(page_with(tmp_path, "<!-- fragment: needs a target -->\n```c\nnot C\n```\n"))
    assert (fragment.fragment, fragment.language, fragment.runs) == ("needs a target", "c", False)
    assert "cannot check" in misfiled(blocks(page_with(tmp_path, "```cmake\nproject(x)\n```\n"))[0])
    assert "not a fragment" in misfiled(blocks(page_with(tmp_path, "<!-- fragment: output -->\n```\n1\n```\n"))[0])


def test_a_failing_block_fails_names_its_line_and_stops_its_page(tmp_path):
    text = "# a page\n\n```python\nx = 1\n```\n\n```python\nassert x == 2\n```\n\n```sh\ntrue\n```\n"
    found = blocks(page_with(tmp_path, text))
    page = Page(tmp_path)
    with pytest.raises(AssertionError) as error:
        run_through(found[1], page, found)
    assert page.done == {3} and page.failed == found[1]
    assert any(entry.lineno + 1 == 8 for entry in error.traceback)  # the page's line of the assert
    with pytest.raises(AssertionError, match="an earlier block of the page failed: page.md:7"):
        run_through(found[2], page, found)
    with pytest.raises(AssertionError, match="page.md:1: exit 1"):
        run_sh(Block(tmp_path / "page.md", 1, "sh", "false\ntrue"), Page(tmp_path))  # bash -e: any line


def test_a_block_finds_motionbase_and_the_earlier_blocks_files_and_names(tmp_path):
    page = Page.in_folder(tmp_path)
    run_sh(Block(tmp_path / "page.md", 1, "sh", "motionbase --version > version.txt"), page)
    run_python(Block(tmp_path / "page.md", 5, "python", "version = open('version.txt').read().split()[-1]"), page)
    assert page.namespace["version"] == mb.__version__
    run_sh(Block(tmp_path / "page.md", 9, "sh", "test -f examples/sweeps/payload.toml"), page)


def test_a_bad_parameter_file_sweep_file_or_c_block_fails(tmp_path):
    with pytest.raises(mb.ParameterError, match="mass"):
        check_toml(Block(tmp_path / "p.md", 1, "toml", 'extends = "paper"\n[payload]\nmass = -1.0\n'), tmp_path)
    with pytest.raises(mb.SweepError, match="nothing"):
        check_toml(Block(tmp_path / "p.md", 1, "toml", '[sweep]\nbase = "paper"\nnothing = 1\n'), tmp_path)
    with pytest.raises(AssertionError, match="does not compile"):
        check_c(Block(ROOT / "p.md", 1, "c", "int f(void) { return x; }"), tmp_path)
    check_c(Block(ROOT / "p.md", 1, "c", '#include "mb_runtime.h"\nint f(void) { return MB_OK; }'), tmp_path)


def test_slow_runs_on_to_the_page_end():
    found = [Block(ROOT / "page.md", n, "python", "", None, n == 2) for n in (1, 2, 3)]
    assert [inherits_slow(b, found) for b in found] == [False, True, True]
