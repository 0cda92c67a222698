"""Build the bindings against libmb, which the Makefile builds: one build of the C library.

``make libmb-archive`` compiles libmb (the runtime, the live runner, the MPC's QP, the generated
kernels and their x86-64-v3 build) once per compiler and flags into one position-independent
archive (docs/c-interface.md); ``_kernels``, ``_live`` and ``_mpc`` compile only their own binding
and link that archive. The package carries the archive, its headers, its C sources and the
configuration that built them in ``motionbase/libmb/`` (motionbase.core.libmb): ``motionbase
export fmu`` links the archive, and ships the sources in the FMU. CC and LIBMB_CFLAGS in the
environment choose libmb's configuration, as for ``make libmb``.
"""

import shutil
import subprocess
from os import cpu_count
from pathlib import Path

import numpy
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent
CFLAGS = ["-O3", "-std=c99", "-fno-math-errno", "-fvisibility=hidden"]  # the bindings' own C
BUILD_KEYS = ("configuration", "cc", "ar", "libmb_cflags", "cflags", "libs", "target")  # build.txt's lines


def libmb_info() -> dict[str, str]:
    """The Makefile's libmb configuration (``make libmb-info``): its folder, compiler, flags, headers, sources."""
    printed = subprocess.run(
        ["make", "-s", "-C", str(ROOT), "--no-print-directory", "libmb-info"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return dict(line.split("=", 1) for line in printed.splitlines() if "=" in line)


def stage_libmb(info: dict[str, str], folder: Path) -> None:
    """Copy libmb's archive, headers and sources into the package's ``libmb/`` and write its build.txt.

    ``copy2`` keeps the archive's time, so that a build with nothing changed links nothing again.
    """
    if folder.exists():
        shutil.rmtree(folder)
    (folder / "include").mkdir(parents=True)
    (folder / "src").mkdir()
    shutil.copy2(ROOT / info["folder"] / "libmb.a", folder / "libmb.a")
    for header in info["headers"].split():
        shutil.copy2(ROOT / header, folder / "include")
    for source in info["sources"].split():
        shutil.copy2(ROOT / source, folder / "src")
    lines = [f"{key}={info[key]}" for key in BUILD_KEYS]
    (folder / "build.txt").write_text(
        "# libmb as the Makefile built it for this package (setup.py)\n" + "\n".join(lines) + "\n"
    )


class BuildAgainstLibmb(build_ext):
    """Have the Makefile build libmb, copy it into the package, then build the bindings linking it."""

    def run(self):
        """``make libmb-archive``, the archive and its files into the package, then the bindings."""
        if shutil.which("make") is None:
            raise SystemExit("setup.py: libmb is built by its Makefile, and there is no make here: install GNU make")
        subprocess.run(["make", "-C", str(ROOT), f"-j{min(4, cpu_count() or 1)}", "libmb-archive"], check=True)
        if self.inplace:  # an editable install: the package is the source folder
            package = Path(self.get_finalized_command("build_py").get_package_dir("motionbase"))
        else:
            package = Path(self.build_lib) / "motionbase"
        folder = package / "libmb"
        archive = folder / "libmb.a"
        before = archive.stat().st_mtime_ns if archive.exists() else None
        info = libmb_info()
        stage_libmb(info, folder)
        # distutils relinks a binding when its own sources change; here also when the archive did
        self.force = self.force or archive.stat().st_mtime_ns != before
        for extension in self.extensions:
            extension.include_dirs.insert(0, str(folder / "include"))
            extension.extra_objects = [str(archive)]
            extension.extra_link_args += info["libs"].split()
        super().run()


setup(
    cmdclass={"build_ext": BuildAgainstLibmb},
    ext_modules=[
        Extension(
            "motionbase._kernels",
            sources=["src/motionbase/_kernels.c"],
            include_dirs=[numpy.get_include()],
            extra_compile_args=CFLAGS,
        ),
        Extension(  # the live runner (docs/live.md): a real-time thread over libmb
            "motionbase._live", sources=["src/motionbase/_live.c"], extra_compile_args=[*CFLAGS, "-pthread"]
        ),
        Extension(  # the model-predictive cueing's QP solver and step (docs/cueing.md)
            "motionbase._mpc",
            sources=["src/motionbase/_mpc.c"],
            include_dirs=[numpy.get_include()],
            extra_compile_args=CFLAGS,
        ),
    ],
)
