"""libmb on a second architecture: its C tests and the example built for aarch64, run under qemu-user.

The code that protects a person (the governor, the sensor checks, the stop and the park) is tested on
x86-64 by tests/test_libmb.py and test_live.py; here the same C programs are cross-compiled with
Debian's gcc-aarch64-linux-gnu against libmb installed for aarch64 (``make libmb CC=... AR=...``),
and run under ``qemu-aarch64 -L /usr/aarch64-linux-gnu``. ``make test-aarch64`` runs this file;
without the cross compiler or qemu it skips, saying which is missing and how to install both.
AARCH64_CC, AARCH64_AR, QEMU_AARCH64 and AARCH64_SYSROOT override the tools' names.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import motionbase as mb
from motionbase import _kernels
from tests.conftest import write_live_config
from tests.test_libmb_install import check_run, example_copy

ROOT = Path(__file__).resolve().parents[1]
CC = os.environ.get("AARCH64_CC", "aarch64-linux-gnu-gcc")
AR = os.environ.get("AARCH64_AR", "aarch64-linux-gnu-ar")
QEMU = os.environ.get("QEMU_AARCH64", "qemu-aarch64")
SYSROOT = os.environ.get("AARCH64_SYSROOT", "/usr/aarch64-linux-gnu")
MISSING = [tool for tool in (CC, AR, QEMU, "make") if shutil.which(tool) is None]
if not Path(SYSROOT).is_dir():
    MISSING.append(SYSROOT)
pytestmark = [
    pytest.mark.slow,
    pytest.mark.heavy,
    pytest.mark.skipif(
        bool(MISSING),
        reason=f"aarch64 C tests need Debian's gcc-aarch64-linux-gnu and qemu-user "
        f"(apt-get install gcc-aarch64-linux-gnu qemu-user); missing: {', '.join(MISSING)}",
    ),
]
RUN = (QEMU, "-L", SYSROOT)
FLAGS = ["-O2", "-std=c99", "-fno-math-errno", "-Wall", "-Wextra", "-Werror", "-pthread"]
EM_AARCH64 = 183  # ELF e_machine


@pytest.fixture(scope="module")
def prefix(tmp_path_factory) -> Path:
    """libmb built by the cross compiler and installed, as a target's build would."""
    where = tmp_path_factory.mktemp("aarch64")
    make = ["make", "-C", str(ROOT), "libmb", f"PREFIX={where}", f"CC={CC}", f"AR={AR}"]
    done = subprocess.run(make, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "warning:" not in done.stderr, done.stderr[-3000:]  # -Wall -Wextra, clean
    return where


def build(prefix: Path, sources: list[Path], exe: Path, include: list[Path] = ()) -> Path:
    """Cross-compile against the installed libmb, strictly; check the result is an aarch64 ELF."""
    flags = [*FLAGS, *(f"-I{d}" for d in include), f"-I{prefix / 'include/motionbase'}"]
    command = [CC, *flags, *map(str, sources), f"-L{prefix / 'lib'}", "-lmb", "-lm", "-o", str(exe)]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, " ".join(command) + "\n" + done.stderr
    head = exe.read_bytes()[:20]
    assert head[:4] == b"\x7fELF" and int.from_bytes(head[18:20], "little") == EM_AARCH64
    return exe


def test_libmb_c_tests_on_aarch64(prefix, tmp_path):
    """tests/test_libmb.c: every path of the supervisor, on aarch64."""
    exe = build(prefix, [ROOT / "tests/test_libmb.c"], tmp_path / "test_libmb", [ROOT / "tests"])
    vectors = []
    for name in ("paper", "realistic"):
        path = tmp_path / f"{name}.txt"
        np.savetxt(path, mb.Params.preset(name).vector(_kernels.PARAM_LAYOUT), fmt="%.17g")
        vectors.append(str(path))
    run = subprocess.run([*RUN, str(exe), *vectors], capture_output=True, text=True, timeout=1800)
    print(run.stdout)
    assert run.returncode == 0, run.stdout + run.stderr
    last = run.stdout.strip().splitlines()[-1]
    assert last.endswith(" 0 failed") and int(last.split()[0]) > 0, last


def test_live_runner_c_tests_on_aarch64(prefix, tmp_path):
    """tests/test_mb_live.c: the runner's events, park and resume in virtual time, and a real-time run
    checked for what it does but not for its speed (``emulated``: qemu is some 50 times slower)."""
    realistic = mb.Params.preset("realistic")
    config = write_live_config(realistic, tmp_path / "config.txt")
    exe = build(prefix, [ROOT / "tests/test_mb_live.c"], tmp_path / "test_mb_live", [ROOT / "tests"])
    run = subprocess.run([*RUN, str(exe), str(config), "emulated"], capture_output=True, text=True, timeout=1800)
    print(run.stdout)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip().splitlines()[-1].endswith(" 0 failed")


def test_example_on_aarch64(prefix, tmp_path):
    """examples/c from the aarch64 install: parks, verified, on the portable kernels."""
    app = example_copy(tmp_path)
    exe = build(prefix, [app / "supervised_loop.c"], app / "supervised_loop")
    check_run(exe, kernels="baseline", runner=RUN)
