"""libmb installed as a C library (`make libmb PREFIX=DIR`), and the example built from it alone.

The example is copied out of the repository with its ``mb_params.h`` and compiled with nothing but
``pkg-config --cflags --libs motionbase`` (and, where CMake is present, ``find_package``): no include
path into the tree, no Python at its build or run time. It must park, verified, and say which build
of the kernels ran (on an x86-64 CPU with AVX2 and FMA the archive must still dispatch to the
x86-64-v3 one, as the Python extension does). `make libmb` with the package's configuration
installs the package's archive without compiling anything; every PREFIX is one path, installed
there or refused; a C++ program links the installed headers and archive.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

from motionbase import _kernels
from motionbase.core.libmb import Libmb

ROOT = Path(__file__).resolve().parents[1]
COMPILER = shutil.which("cc") or shutil.which("gcc")
MAKE = shutil.which("make")
PKG_CONFIG = shutil.which("pkg-config")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(COMPILER is None or MAKE is None, reason="needs a C compiler and make"),
]
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
HEADERS = ("mb_runtime.h", "mb_live.h", "mb_motion.h", "mb_mpc.h", "mb_tanh.h", "mb_kernels.h", "mb_layout.h")


def configuration(libmb: Libmb) -> list[str]:
    """make's variables of the configuration the package was built with: the same folder of objects."""
    return [f"CC={shlex.join(libmb.cc)}", f"AR={libmb.ar}", f"LIBMB_CFLAGS={libmb.libmb_cflags}"]


def make_libmb(libmb: Libmb, prefix: str | Path, *more: str) -> subprocess.CompletedProcess:
    """`make libmb PREFIX=prefix` in the package's configuration (or with ``more`` in its place)."""
    command = [MAKE, "-C", str(ROOT), "libmb", *configuration(libmb), f"PREFIX={prefix}", *more]
    return subprocess.run(command, capture_output=True, text=True)


@pytest.fixture(scope="module")
def prefix(libmb, tmp_path_factory) -> Path:
    """libmb installed into a fresh prefix, by the make target a user runs."""
    where = tmp_path_factory.mktemp("prefix")
    done = make_libmb(libmb, where)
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
    assert f"Version: {VERSION}" in pc and "prefix=${pcfiledir}/../.." in pc  # relocatable: no path in it
    assert (prefix / "lib/cmake/motionbase/motionbaseConfig.cmake").is_file()
    assert f'"{VERSION}"' in (prefix / "lib/cmake/motionbase/motionbaseConfigVersion.cmake").read_text()
    # every symbol libmb.a defines is libmb's own: mb_...
    nm = shutil.which("nm")
    if nm is not None:
        command = [nm, "-g", "--defined-only", str(prefix / "lib/libmb.a")]
        listed = subprocess.run(command, capture_output=True, text=True, check=True)
        symbols = [line.split()[-1] for line in listed.stdout.splitlines() if len(line.split()) == 3]
        assert symbols and all(s.startswith("mb_") for s in symbols), [s for s in symbols if not s.startswith("mb_")]
        assert {"mb_loop_step", "mb_live_start", "mb_mpc_solve", "mb_mpc_step"} <= set(symbols)


def test_make_libmb_installs_the_package_build_without_compiling(libmb, prefix):
    """The package's configuration names the Makefile's folder of objects, and it is up to date: the
    installed archive is the package's, byte for byte, and make would compile nothing (a dry run)."""
    info = subprocess.run(
        [MAKE, "-s", "-C", str(ROOT), "--no-print-directory", "libmb-info", *configuration(libmb)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    folder = ROOT / re.search(r"^folder=(.*)$", info, re.M).group(1)
    if not (folder / "libmb.a").is_file():
        pytest.skip(f"the package was not built from this checkout ({folder} is absent)")
    assert folder.name == libmb.configuration
    assert (prefix / "lib/libmb.a").read_bytes() == libmb.archive.read_bytes()
    dry = make_libmb(libmb, prefix, "-n")
    assert dry.returncode == 0 and " -c " not in dry.stdout and " -r " not in dry.stdout, dry.stdout


def test_another_libmb_cflags_builds_into_another_folder(libmb, tmp_path):
    """LIBMB_CFLAGS changed: every source compiled anew, in its own folder, never the old objects;
    -ffast-math, which the kernels refuse (#error), stops the build and installs nothing."""
    fast = make_libmb(libmb, tmp_path / "fast", "LIBMB_CFLAGS=-O0 -ffast-math", "-n")
    folders = set(re.findall(r"-o (build/libmb/[^/]+)/", fast.stdout))
    assert len(folders) == 1 and folders != {f"build/libmb/{libmb.configuration}"}, fast.stdout
    (folder,) = folders
    compiled = set(re.findall(r" -c (\S+\.c) ", fast.stdout))
    assert compiled == {"generated/mb_kernels.c", *(f"src/libmb/{p.name}" for p in (ROOT / "src/libmb").glob("*.c"))}
    try:
        done = make_libmb(libmb, tmp_path / "fast", "LIBMB_CFLAGS=-O0 -ffast-math")
        assert done.returncode != 0 and "needs IEEE NaN and inf" in done.stderr, done.stderr[-2000:]
        assert not (tmp_path / "fast").exists()
    finally:
        shutil.rmtree(ROOT / folder, ignore_errors=True)


# every character a shell, make or pkg-config gives a meaning; the prefix is one folder all the same
AWKWARD = {
    "space": "two words",
    "semicolon": "x;touch INJECTED;",
    "ampersand": "a&b",
    "pipe": "a|b",
    "dollar": "a$5b$(HOME)",
    "hash": "a#b",
    "non-ASCII": "Vérin ü",
    "option": "-rf",
}

PROGRAM = r"""
#include <stdio.h>
#include "mb_runtime.h"
int main(void) { printf("%s\n", mb_kernels_build()); return 0; }
"""


@pytest.mark.skipif(PKG_CONFIG is None, reason="needs pkg-config")
@pytest.mark.parametrize("name", AWKWARD)
def test_every_prefix_is_one_folder_that_pkg_config_reads(libmb, tmp_path, name):
    where = tmp_path / "p" / AWKWARD[name]
    where.parent.mkdir()
    done = make_libmb(libmb, where)
    assert done.returncode == 0, done.stderr[-2000:]
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == [AWKWARD[name]]  # one folder, nothing beside
    assert not (ROOT / "INJECTED").exists() and not (tmp_path / "INJECTED").exists()
    assert (where / "lib/libmb.a").is_file() and (where / "include/motionbase/mb_runtime.h").is_file()
    # pkg-config's output, as a shell would read it (`eval`): its escapes undone, byte for byte
    env = {**os.environ, "PKG_CONFIG_PATH": str(where / "lib/pkgconfig")}
    printed = subprocess.run([PKG_CONFIG, "--cflags", "--libs", "motionbase"], capture_output=True, env=env)
    assert printed.returncode == 0 and printed.stdout.strip(), printed.stderr
    flags = [os.fsdecode(w.encode("latin-1")) for w in shlex.split(printed.stdout.decode("latin-1"))]
    (include,) = [f[2:] for f in flags if f.startswith("-I")]
    assert Path(include).resolve() == (where / "include/motionbase").resolve()
    (tmp_path / "app.c").write_text(PROGRAM)
    exe = tmp_path / "app"
    built = subprocess.run([COMPILER, "-std=c99", str(tmp_path / "app.c"), *flags, "-o", str(exe)], capture_output=True)
    assert built.returncode == 0, built.stderr
    ran = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    assert ran.stdout.strip() == _kernels.KERNEL_BUILD


@pytest.mark.parametrize("name", ["a'b", 'a"b', "a\\b"])
def test_a_prefix_pkg_config_cannot_carry_is_refused(libmb, tmp_path, name):
    where = tmp_path / name
    done = make_libmb(libmb, where)
    assert done.returncode != 0
    (line,) = [line for line in done.stderr.splitlines() if line.startswith("make libmb:")]
    assert "PREFIX" in line and "quote, a backslash" in line, done.stderr
    assert not where.exists()


def test_a_folder_where_the_archive_goes_is_an_error(libmb, tmp_path):
    (tmp_path / "lib/libmb.a").mkdir(parents=True)
    done = make_libmb(libmb, tmp_path)
    assert done.returncode != 0 and f"{tmp_path}/lib/libmb.a is a folder" in done.stderr, done.stderr
    assert list((tmp_path / "lib/libmb.a").iterdir()) == []  # nothing installed into it
    assert not (tmp_path / "include").exists()  # nor anything else


CXX_PROGRAM = r"""
#include <cstdio>

@INCLUDES@
typedef void (*any_function)(void); // the type any function pointer casts to without a warning
any_function linked[] = {           // their addresses, kept: the linker must find each, with C linkage
    reinterpret_cast<any_function>(&mb_loop_init), reinterpret_cast<any_function>(&mb_loop_step),
    reinterpret_cast<any_function>(&mb_run),       reinterpret_cast<any_function>(&mb_controller_step),
    reinterpret_cast<any_function>(&mb_live_init), reinterpret_cast<any_function>(&mb_live_start),
    reinterpret_cast<any_function>(&mb_mpc_solve), reinterpret_cast<any_function>(&mb_mpc_step),
};

int main() {
    std::printf("%s %d %s %.17g\n", mb_kernels_build(), MB_N_PARAMS, mb_param_layout[0].key, mb_tanh(0.5));
    return 0;
}
"""


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_a_cpp_program_links_the_installed_library(prefix, tmp_path):
    """Every installed header declares C linkage for C++ (extern "C"): a C++ program calls libmb."""
    headers = sorted(p.name for p in (prefix / "include/motionbase").glob("*.h"))
    assert set(HEADERS) <= set(headers)
    includes = "".join(f'#include "{name}"\n' for name in headers)  # every installed header
    (tmp_path / "app.cpp").write_text(CXX_PROGRAM.replace("@INCLUDES@", includes))
    exe = tmp_path / "app"
    command = [shutil.which("g++"), "-std=c++11", "-Wall", "-Wextra", "-Werror", str(tmp_path / "app.cpp")]
    command += [f"-I{prefix / 'include/motionbase'}", f"-L{prefix / 'lib'}", "-lmb", "-lm", "-pthread", "-o", str(exe)]
    built = subprocess.run(command, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr[-3000:]
    build, count, key, tanh = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert (build, int(count), key) == (_kernels.KERNEL_BUILD, _kernels.N_PARAMS, "gravity")
    assert float(tanh) == pytest.approx(0.46211715726000974, rel=1e-15)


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
