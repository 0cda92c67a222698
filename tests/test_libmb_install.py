"""libmb installed as a C library (`make libmb PREFIX=DIR`), and the example built from it alone.

The example is copied out of the repository with its ``mb_params.h`` and compiled with nothing but
``pkg-config --cflags --libs motionbase`` (and, where CMake is present, ``find_package``): no include
path into the tree, no Python at its build or run time. It must park, verified, and say which build
of the kernels ran (on an x86-64 CPU with AVX2 and FMA the archive must still dispatch to the
x86-64-v3 one, as the Python extension does).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

from motionbase import _kernels

ROOT = Path(__file__).resolve().parents[1]
COMPILER = shutil.which("cc") or shutil.which("gcc")
MAKE = shutil.which("make")
PKG_CONFIG = shutil.which("pkg-config")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(COMPILER is None or MAKE is None, reason="needs a C compiler and make"),
]
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
HEADERS = ("mb_runtime.h", "mb_live.h", "mb_motion.h", "mb_tanh.h", "mb_kernels.h", "mb_layout.h")


@pytest.fixture(scope="module")
def prefix(tmp_path_factory) -> Path:
    """libmb installed into a fresh prefix, by the make target a user runs."""
    where = tmp_path_factory.mktemp("prefix")
    done = subprocess.run([MAKE, "-C", str(ROOT), "libmb", f"PREFIX={where}"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "warning:" not in done.stderr, done.stderr[-3000:]  # -Wall -Wextra, clean
    return where


def example_copy(tmp_path: Path) -> Path:
    """examples/c's program and header alone, outside the repository."""
    folder = tmp_path / "app"
    folder.mkdir()
    for name in ("supervised_loop.c", "mb_params.h", "CMakeLists.txt"):
        shutil.copy(ROOT / "examples/c" / name, folder / name)
    return folder


def check_run(exe: Path, kernels: str = _kernels.KERNEL_BUILD, runner: tuple[str, ...] = ()) -> str:
    """Run the example (under ``runner``, e.g. qemu) and check what it reports; its output."""
    run = subprocess.run([*runner, str(exe)], capture_output=True, text=True, timeout=600)
    print(run.stdout)
    assert run.returncode == 0, run.stdout + run.stderr
    out = run.stdout
    assert out.strip().splitlines()[-1] == "PARK VERIFIED"
    (build,) = re.findall(r"kernels (\S+),", out)
    assert build == kernels  # natively, the archive dispatches as the extension does
    park = re.search(r"mode (\d+), fault (\d+), trusted (\d+)", out)
    assert park is not None and park.groups() == (str(_kernels.MODES.index("parked")), "0", "1")
    tracking = [float(v) for v in re.search(r"max \|x - x_governed\| (\S+) mm, (\S+) mrad, (\S+) mrad", out).groups()]
    assert max(tracking) < 1.0  # below a millimetre and a milliradian, 10 % heavier than the model
    timing = re.search(r"mb_loop_step mean (\d+) ns, median (\d+) ns, p99 (\d+) ns, max (\d+) ns", out)
    mean, median, p99, worst = (int(v) for v in timing.groups())
    assert 0 < median <= p99 <= worst and mean > 0
    return out


def test_install_layout(prefix):
    assert (prefix / "lib/libmb.a").is_file()
    for name in HEADERS:
        assert (prefix / "include/motionbase" / name).is_file(), name
    pc = (prefix / "lib/pkgconfig/motionbase.pc").read_text()
    assert f"Version: {VERSION}" in pc and f"prefix={prefix}" in pc
    assert (prefix / "lib/cmake/motionbase/motionbaseConfig.cmake").is_file()
    assert f'"{VERSION}"' in (prefix / "lib/cmake/motionbase/motionbaseConfigVersion.cmake").read_text()
    # every symbol libmb.a defines is libmb's own: mb_...
    nm = shutil.which("nm")
    if nm is not None:
        command = [nm, "-g", "--defined-only", str(prefix / "lib/libmb.a")]
        listed = subprocess.run(command, capture_output=True, text=True, check=True)
        symbols = [line.split()[-1] for line in listed.stdout.splitlines() if len(line.split()) == 3]
        assert symbols and all(s.startswith("mb_") for s in symbols), [s for s in symbols if not s.startswith("mb_")]


@pytest.mark.skipif(PKG_CONFIG is None, reason="needs pkg-config")
def test_example_builds_from_the_installed_library_with_pkg_config_alone(prefix, tmp_path):
    env = {**os.environ, "PKG_CONFIG_PATH": str(prefix / "lib/pkgconfig")}
    version = subprocess.run([PKG_CONFIG, "--modversion", "motionbase"], capture_output=True, text=True, env=env)
    assert version.stdout.strip() == VERSION, version.stderr
    flags = subprocess.run(
        [PKG_CONFIG, "--cflags", "--libs", "motionbase"], capture_output=True, text=True, env=env, check=True
    ).stdout.split()
    app = example_copy(tmp_path)
    exe = app / "supervised_loop"
    strict = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror"]
    build = [COMPILER, *strict, str(app / "supervised_loop.c"), *flags, "-o", str(exe)]
    built = subprocess.run(build, capture_output=True, text=True, cwd=app)
    assert built.returncode == 0, " ".join(build) + "\n" + built.stderr
    check_run(exe)


def test_examples_makefile_without_pkg_config(prefix, tmp_path):
    """examples/c/Makefile with PREFIX: the same program, the flags written out."""
    app = example_copy(tmp_path)
    shutil.copy(ROOT / "examples/c/Makefile", app / "Makefile")
    built = subprocess.run([MAKE, "-C", str(app), f"PREFIX={prefix}"], capture_output=True, text=True)
    assert built.returncode == 0, built.stdout + built.stderr
    check_run(app / "supervised_loop")


@pytest.mark.skipif(shutil.which("cmake") is None, reason="needs CMake")
def test_example_builds_with_the_cmake_package(prefix, tmp_path):
    app = example_copy(tmp_path)
    build = tmp_path / "cmake-build"
    configure = [shutil.which("cmake"), "-S", str(app), "-B", str(build), f"-DCMAKE_PREFIX_PATH={prefix}"]
    for step in (configure, [shutil.which("cmake"), "--build", str(build)]):
        done = subprocess.run(step, capture_output=True, text=True, timeout=300)
        if done.returncode != 0 and "CMAKE_MAKE_PROGRAM" in done.stdout + done.stderr:
            pytest.skip("CMake has no build tool here")
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    check_run(build / "supervised_loop")
