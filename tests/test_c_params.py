"""The parameter vector as C (motionbase.outputs.c_params): exact values, units, and a stale header refused.

``mb_params.h`` must give the kernels the same bits as ``Params.vector`` and must not compile against a
layout other than the one it was written for, nor with a value lost or added; the example's committed
header must be current. The headers are libmb's as the package carries them (the ``libmb`` fixture).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

import motionbase as mb
from motionbase import _kernels
from motionbase.apps.cli import main
from motionbase.outputs.c_params import c_params_header, params_hash, write_c_params

ROOT = Path(__file__).resolve().parents[1]
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]

PRINT = r"""
#include <stdio.h>
#include "mb_params.h"
int main(void) {
    for (int k = 0; k < MB_N_PARAMS; ++k) printf("%a\n", mb_params[k]);
    return 0;
}
"""


def compile_with(libmb, tmp_path: Path, header: str, layout_dir: Path | None = None) -> subprocess.CompletedProcess:
    """Compile PRINT with ``header`` as mb_params.h, against libmb's mb_layout.h (or ``layout_dir``'s)."""
    (tmp_path / "mb_params.h").write_text(header)
    (tmp_path / "print.c").write_text(PRINT)
    layout = layout_dir or libmb.include
    command = [*libmb.cc, *STRICT, f"-I{layout}", str(tmp_path / "print.c"), "-o", str(tmp_path / "print")]
    return subprocess.run(command, capture_output=True, text=True, cwd=tmp_path)


@pytest.mark.parametrize("preset", ["paper", "realistic"])
def test_header_gives_the_kernels_the_same_bits(libmb, tmp_path, preset):
    """Every value, inf included (the paper's drives have no limits), reads back bit for bit."""
    params = mb.Params.preset(preset)
    built = compile_with(libmb, tmp_path, c_params_header(params, f"preset {preset}"))
    assert built.returncode == 0, built.stderr
    run = subprocess.run([str(tmp_path / "print")], capture_output=True, text=True, check=True)
    values = np.array([float.fromhex(line) for line in run.stdout.split()])
    want = params.vector(_kernels.PARAM_LAYOUT)
    assert len(values) == _kernels.N_PARAMS
    assert np.array_equal(values, want)
    if preset == "paper":
        assert np.isinf(want).any()  # the INFINITY path is exercised


def test_a_header_for_another_layout_does_not_compile(libmb, tmp_path):
    header = c_params_header(mb.Params.preset("realistic"))
    fingerprint = f"0x{params_hash(_kernels.PARAM_LAYOUT):08x}UL"
    assert fingerprint in header
    stale = header.replace(f"MB_PARAMS_HEADER_HASH {fingerprint}", "MB_PARAMS_HEADER_HASH 0x12345678UL")
    built = compile_with(libmb, tmp_path, stale)
    assert built.returncode != 0
    assert "written for another parameter layout" in built.stderr
    # and the other way: a layout regenerated with another hash (here, a copy edited) refuses the header
    layout = tmp_path / "layout"
    layout.mkdir()
    text = (libmb.include / "mb_layout.h").read_text()
    assert text.count("#define MB_PARAMS_HASH ") == 1
    (layout / "mb_layout.h").write_text(re.sub(r"#define MB_PARAMS_HASH \S+", "#define MB_PARAMS_HASH 0x1UL", text))
    built = compile_with(libmb, tmp_path, header, layout)
    assert built.returncode != 0 and "written for another parameter layout" in built.stderr


@pytest.mark.parametrize("change", ["a value lost", "a value added"])
def test_a_header_with_a_value_lost_or_added_does_not_compile(libmb, tmp_path, change):
    """80 or 82 values under the right fingerprint (a line deleted or pasted twice by hand) fail at compile time.

    Without the count check they compile: a short array is padded with zeros, and every value after
    the edit would reach the kernels at the wrong offset.
    """
    header = c_params_header(mb.Params.preset("realistic"))
    lines = header.splitlines(keepends=True)
    (row,) = [k for k, line in enumerate(lines) if "/* [40] " in line]
    edited = lines[:row] + lines[row + 1 :] if change == "a value lost" else lines[:row] + [lines[row]] + lines[row:]
    values = sum(1 for line in edited if re.match(r"^    \S+, +/\* \[", line))
    assert values == _kernels.N_PARAMS + (-1 if change == "a value lost" else 1)  # 80 or 82
    built = compile_with(libmb, tmp_path, "".join(edited))
    assert built.returncode != 0 and "mb_params_must_hold_MB_N_PARAMS_values" in built.stderr, built.stderr
    assert compile_with(libmb, tmp_path, header).returncode == 0  # and the header as written compiles


def test_hash_is_the_generated_one():
    """c_params computes the fingerprint as codegen does, from the binding's layout, and it is mb_layout.h's."""
    pytest.importorskip("casadi")  # codegen's contract imports the model factory
    from codegen import contract

    text = (ROOT / "generated/mb_layout.h").read_text()
    (generated,) = re.findall(r"#define MB_PARAMS_HASH 0x([0-9a-f]{8})UL", text)
    assert params_hash(_kernels.PARAM_LAYOUT) == contract.params_hash(_kernels.PARAM_LAYOUT) == int(generated, 16)
    moved = (_kernels.PARAM_LAYOUT[1], _kernels.PARAM_LAYOUT[0], *_kernels.PARAM_LAYOUT[2:])
    assert params_hash(moved) != params_hash(_kernels.PARAM_LAYOUT)


def test_entries_name_their_key_offset_and_unit(tmp_path):
    path = write_c_params(mb.Params.preset("realistic"), tmp_path / "mb_params.h", source="preset realistic")
    text = path.read_text()
    assert "from preset realistic" in text
    assert "static const double mb_params[] = {" in text
    rows = re.findall(r"^    (\S+), +/\* \[(\d+)\] (.*) \*/$", text, flags=re.MULTILINE)
    assert [int(k) for _, k, _ in rows] == list(range(_kernels.N_PARAMS))
    comments = {int(k): comment for _, k, comment in rows}
    assert comments[1] == "MB_P_PAYLOAD_MASS: payload.mass, kg"
    assert comments[3] == "payload.inertia[0][1], kg m^2"
    assert comments[59] == "MB_P_CONTROL_RATE_HZ: control.rate_hz, Hz"
    assert comments[63] == "workspace.heave[1] (high), m"
    assert comments[68] == "MB_P_SAFETY_VELOCITY: safety.velocity[0] (z), m/s"
    assert comments[69] == "safety.velocity[1] (phi), rad/s"
    assert comments[80] == "safety.park_pose[2] (theta), rad"
    # every MB_P_ macro of the generated layout is named at its offset
    macros = dict(re.findall(r"#define (MB_P_\w+) (\d+)", (ROOT / "generated/mb_layout.h").read_text()))
    for name, offset in macros.items():
        assert comments[int(offset)].startswith(f"{name}: "), (name, comments[int(offset)])


def test_example_header_is_current():
    """examples/c/mb_params.h is what c-params writes for the realistic preset today."""
    committed = (ROOT / "examples/c/mb_params.h").read_text()
    assert committed == c_params_header(mb.Params.preset("realistic"), "preset realistic"), (
        "examples/c/mb_params.h is stale: write it again with "
        "motionbase export c-params --preset realistic --out examples/c/mb_params.h"
    )


def test_the_command_line_writes_the_committed_header(tmp_path, capsys):
    out = tmp_path / "mb_params.h"
    assert main(["export", "c-params", "--preset", "realistic", "--out", str(out)]) == 0
    assert out.read_text() == (ROOT / "examples" / "c" / "mb_params.h").read_text()
    assert main(["export", "c-params", "--out", str(tmp_path / "missing" / "mb_params.h")]) == 2
    assert "does not exist" in capsys.readouterr().err
