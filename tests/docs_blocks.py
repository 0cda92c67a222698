"""The code blocks of README.md and docs/*.md, and how each is run or checked (tests/test_docs_blocks.py).

The convention (docs/architecture.md, "Docs that run"):

- ``python`` blocks run in one namespace per page, ``sh`` blocks under ``bash -e`` with this
  interpreter's ``motionbase`` first on ``PATH``; both in one temporary folder per page (holding a
  link to the repository's ``examples/``), so that a block finds the names and files of the page's
  blocks before it.
- ``toml`` blocks are loaded: a sweep file (``[sweep]``) by ``mb.load_sweep``, any other as a
  parameter file by ``mb.Params.from_toml``. ``c`` blocks are compiled (``-fsyntax-only``, C99,
  warnings as errors, libmb's and the generated headers on the include path), ``xml`` blocks
  parsed. Those checks stand alone: they need no earlier block.
- ``<!-- fragment: REASON -->`` on the line before a block's fence: it is not run, and the reason
  says why (it needs a FlightGear sender, a target, an installed libmb, ...). A ``cmake`` block, or
  any language the runner does not know, must be one. Blocks without a language (program output,
  diagrams) and ``mermaid`` are not code.
- ``<!-- slow -->`` on the line before a block's fence: it takes seconds or more. It and every
  later ``python`` or ``sh`` block of its page carry pytest's ``slow`` marker (they may use its
  files), so ``make test-fast`` leaves them out; a block not so marked that takes longer than
  ``FAST_SECONDS`` fails, naming the mark.

``python tests/docs_blocks.py`` prints the count of blocks run, checked and marked fragments.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
import tomllib
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import motionbase as mb

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUN = ("python", "sh")  # blocks that share a page's namespace and folder, in order
CHECKED = ("toml", "c", "xml")  # blocks checked alone
NOT_CODE = ("", "mermaid")  # program output, diagrams
FENCE = re.compile(r"^```([\w+-]*)\s*$")
MARK = re.compile(r"^<!--\s*(fragment|slow)\s*(?::\s*(.*?))?\s*-->$")
FAST_SECONDS = 5.0  # a block not marked slow takes less: well under a second on a quiet machine
SH_TIMEOUT = 1800.0  # s: a block still running then is stuck (a server waiting for packets)
INCLUDES = ("generated", "src/libmb")
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-fsyntax-only")


class DocsError(ValueError):
    """A page's blocks or marks break the convention; the message names the page and the line."""


@dataclass(frozen=True)
class Block:
    """A fenced code block of a page: its language, its opening fence's line, its text, its marks."""

    page: Path
    line: int  # of the opening fence, 1-based
    language: str
    text: str
    fragment: str | None = None  # the reason, for a fragment
    slow: bool = False  # marked slow itself

    @property
    def name(self) -> str:
        return f"{self.page.relative_to(ROOT) if self.page.is_relative_to(ROOT) else self.page.name}:{self.line}"

    @property
    def runs(self) -> bool:
        return self.language in RUN and self.fragment is None


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of a Markdown page, in order, with the mark on the line before each."""
    lines = page.read_text(encoding="utf-8").splitlines()
    found, k = [], 0
    while k < len(lines):
        opening = FENCE.match(lines[k])
        if not opening:
            if MARK.match(lines[k].strip()) and not (k + 1 < len(lines) and FENCE.match(lines[k + 1])):
                raise DocsError(f"{page.name}:{k + 1}: a mark not on the line just before a block's fence")
            k += 1
            continue
        end = next((j for j in range(k + 1, len(lines)) if lines[j].startswith("```")), None)
        if end is None:
            raise DocsError(f"{page.name}:{k + 1}: a block that never closes")
        mark = MARK.match(lines[k - 1].strip()) if k else None
        if mark and mark[1] == "fragment" and not mark[2]:
            raise DocsError(f"{page.name}:{k}: a fragment without its reason (<!-- fragment: why -->)")
        fragment = mark[2] if mark and mark[1] == "fragment" else None
        slow = bool(mark and mark[1] == "slow")
        found.append(Block(page, k + 1, opening[1], "\n".join(lines[k + 1 : end]), fragment, slow))
        k = end + 1
    return found


ALL = [block for page in PAGES for block in blocks(page)]


def misfiled(block: Block) -> str | None:
    """What is wrong with a block's language and mark, or None."""
    if block.fragment is None and block.language not in RUN + CHECKED + NOT_CODE:
        return f"{block.name}: a {block.language} block the runner cannot check: mark it a fragment, with the reason"
    if block.fragment is not None and block.language in NOT_CODE:
        return f"{block.name}: not code, so not a fragment: drop the mark"
    return None


def inherits_slow(block: Block, found: list[Block] = ALL) -> bool:
    """Whether a run block is slow: marked itself, or after a run block of its page that is."""
    return any(b.slow and b.runs for b in found if b.page == block.page and b.line <= block.line)


@dataclass
class Page:
    """A page's run so far: its folder, its namespace, the blocks done and the first that failed."""

    folder: Path
    namespace: dict[str, Any] = field(default_factory=lambda: {"__name__": "__docs__"})
    done: set[int] = field(default_factory=set)
    failed: Block | None = None

    @classmethod
    def in_folder(cls, folder: Path) -> Page:
        (folder / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
        return cls(folder)


def run_python(block: Block, page: Page) -> None:
    code = compile("\n" * block.line + block.text, str(block.page), "exec")  # tracebacks name the page's lines
    cwd = os.getcwd()
    os.chdir(page.folder)
    try:
        exec(code, page.namespace)
    finally:
        os.chdir(cwd)
        if "matplotlib.pyplot" in sys.modules:
            sys.modules["matplotlib.pyplot"].close("all")


def shell_environment() -> dict[str, str]:
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return env


def run_sh(block: Block, page: Page) -> None:
    done = subprocess.run(
        ["bash", "-e", "-c", block.text],
        cwd=page.folder,
        env=shell_environment(),
        capture_output=True,
        text=True,
        timeout=SH_TIMEOUT,
    )
    if done.returncode != 0:
        tail = (done.stdout[-2000:] + "\n" + done.stderr[-3000:]).strip()
        raise AssertionError(f"{block.name}: exit {done.returncode}\n{tail}")


def run_through(block: Block, page: Page, found: list[Block] = ALL) -> float:
    """Run the page's run blocks up to ``block`` that have not run yet, in order; the seconds ``block`` took."""
    seconds = 0.0
    for earlier in [b for b in found if b.page == block.page and b.runs and b.line <= block.line]:
        if earlier.line in page.done:
            continue
        if page.failed is not None:
            raise AssertionError(f"{block.name}: an earlier block of the page failed: {page.failed.name}")
        start = time.perf_counter()
        try:
            (run_python if earlier.language == "python" else run_sh)(earlier, page)
        except BaseException:
            page.failed = earlier
            raise
        seconds = time.perf_counter() - start
        page.done.add(earlier.line)
    return seconds


def check_toml(block: Block, folder: Path) -> None:
    path = folder / "block.toml"
    path.write_text(block.text, encoding="utf-8")
    if "sweep" in tomllib.loads(block.text):
        mb.load_sweep(path)
    else:
        mb.Params.from_toml(path)


def check_c(block: Block, folder: Path) -> None:
    source = folder / "block.c"
    source.write_text(block.text + "\n", encoding="utf-8")
    flags = [f"-I{ROOT / include}" for include in INCLUDES]
    done = subprocess.run(["cc", *CFLAGS, *flags, str(source)], capture_output=True, text=True)
    assert done.returncode == 0, f"{block.name}: does not compile\n{done.stderr[-3000:]}"


def check_xml(block: Block, folder: Path) -> None:
    ElementTree.fromstring(block.text)


CHECKS: dict[str, Callable[[Block, Path], None]] = {"toml": check_toml, "c": check_c, "xml": check_xml}


def counts() -> str:
    """Per page the blocks run, checked and marked fragments; then each fragment's reason."""
    code = [b for b in ALL if b.language not in NOT_CODE]

    def row(name: str, chosen: list[Block]) -> str:
        checked = sum(b.language in CHECKED and b.fragment is None for b in chosen)
        fragments = sum(b.fragment is not None for b in chosen)
        slow = sum(b.runs and inherits_slow(b) for b in chosen)
        return f"{name:<22} {sum(b.runs for b in chosen):>4} {slow:>5} {checked:>8} {fragments:>10}"

    rows = [row(str(page.relative_to(ROOT)), [b for b in code if b.page == page]) for page in PAGES]
    reasons = [f"  {b.name} ({b.language or 'text'}): {b.fragment}" for b in code if b.fragment is not None]
    heading = f"{'page':<22} {'run':>4} {'slow':>5} {'checked':>8} {'fragments':>10}"
    return "\n".join([heading, *rows, row("all", code), "fragments:", *reasons])


if __name__ == "__main__":
    print(counts())
