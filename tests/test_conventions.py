"""docs/conventions.md is the project's contract: citations of it resolve, and numbers quoted in the presets hold."""

import re
import subprocess
from pathlib import Path

import numpy as np

import motionbase as mb

ROOT = Path(__file__).resolve().parent.parent
CONVENTIONS = ROOT / "docs" / "conventions.md"


def _tracked_text_files() -> dict[str, str]:
    try:
        names = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):  # an sdist: no git, read the folders
        names = "\n".join(str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file())
    files = {}
    for name in names.split():
        if name.startswith(("generated/", ".venv/")) or not name.endswith((".py", ".c", ".h", ".md", ".toml", ".pyi")):
            continue
        path = ROOT / name
        if path.is_file():
            files[name] = path.read_text(encoding="utf-8", errors="replace")
    return files


def _sections() -> set[str]:
    return set(re.findall(r"^## (\d+)\. ", CONVENTIONS.read_text(encoding="utf-8"), flags=re.MULTILINE))


def _errata() -> set[int]:
    text = CONVENTIONS.read_text(encoding="utf-8")
    errata = text[text.index("## 4. ") : text.index("## 5. ")]
    return {int(n) for n in re.findall(r"^(\d+)\. ", errata, flags=re.MULTILINE)}


def test_no_citation_of_a_file_outside_the_repository():
    citing = {name for name, text in _tracked_text_files().items() if re.search(r"SPEC(\.md)? ?§|SPEC\.md", text)}
    assert not citing, sorted(citing)


def test_citations_of_the_conventions_name_existing_sections():
    sections = _sections()
    assert sections == {str(n) for n in range(1, 10)}
    cited = 0
    for name, text in _tracked_text_files().items():
        for first, last in re.findall(r"conventions\.md §(\d+)(?:-(\d+))?", text):
            cited += 1
            assert first in sections and (not last or last in sections), f"{name}: §{first}"
    assert cited >= 15


def test_cited_errata_are_in_the_list():
    errata = _errata()
    assert errata == set(range(1, max(errata) + 1))
    for name, text in _tracked_text_files().items():
        for number in re.findall(r"errat(?:um|a) (\d+)", text):
            assert int(number) in errata, f"{name}: erratum {number}"


def test_preset_comments_quote_the_kernels(params):
    """The realistic preset's leg speed and the control rate's ratio to the electrical pole, recomputed."""
    result = mb.simulate(params, "paper")
    on_trajectory = result.t > 0.3  # after the initial error has settled
    peak = float(np.abs(result.ld[on_trajectory]).max())
    rpm = peak * params.motor.screw_ratio * 60 / (2 * np.pi)
    realistic = (ROOT / "src/motionbase/presets/realistic.toml").read_text()
    speed, quoted_rpm = re.search(r"peak at ([\d.]+) m/s, ([\d,]+) rpm", realistic).groups()
    assert float(speed) == round(peak, 2)
    assert abs(int(quoted_rpm.replace(",", "")) - rpm) < 0.01 * rpm
    pole_hz = params.motor.resistance / params.motor.inductance / (2 * np.pi)
    for name in ("paper", "realistic"):
        text = (ROOT / f"src/motionbase/presets/{name}.toml").read_text()
        ratio, hz = re.search(r"rate_hz = .*# chosen: (\d+)x the electrical pole .*\((\d+) Hz\)", text).groups()
        assert int(ratio) == round(params.control.rate_hz / pole_hz)
        assert int(hz) == round(pole_hz)
