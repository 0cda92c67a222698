"""Build the compiled kernels: generated/ (CasADi C) plus the hand-written binding.

The wheel also carries the generated C sources (``motionbase/generated/``), for
deploying the controller on a real-time target without motionbase (docs/c-interface.md).
"""

from concurrent.futures import ThreadPoolExecutor
from os import cpu_count
from pathlib import Path

import numpy
from setuptools import Extension, setup
from setuptools.command.build_clib import build_clib
from setuptools.command.build_py import build_py

GENERATED = Path("generated")
CFLAGS = ["-O3", "-std=c99", "-fno-math-errno", "-fvisibility=hidden"]
# libmb and the kernels, compiled once into a static library that _kernels and _live both link;
# mb_kernels_v3.c compiles the kernels again for CPUs with AVX2 and FMA, chosen at load
# (mb_runtime.h), so the build stays portable: no -march=native
RUNTIME, KERNELS, KERNELS_V3 = "src/libmb/mb_runtime.c", "generated/mb_kernels.c", "src/libmb/mb_kernels_v3.c"
MOTION = "src/libmb/mb_motion.c"  # the motion laws the runtime, the live runner, the MPC and the binding share
LIBMB = {
    "sources": [RUNTIME, KERNELS, KERNELS_V3, MOTION],
    "include_dirs": ["generated", "src/libmb"],
    "cflags": CFLAGS,
}


class BuildLibmb(build_clib):
    """libmb as one static library, as the Makefile's ``libmb`` builds it, its sources compiled side by side.

    The runtime and the x86-64-v3 kernels go into one member (a partial link): the runtime refers
    to those weakly, and a weak reference does not pull a member out of an archive.
    """

    def build_libraries(self, libraries):
        ((name, info),) = libraries

        def compile_one(source):
            (obj,) = self.compiler.compile(
                [source], output_dir=self.build_temp, include_dirs=info["include_dirs"], extra_postargs=info["cflags"]
            )
            return obj

        with ThreadPoolExecutor(min(3, cpu_count() or 1)) as pool:
            runtime, kernels, kernels_v3, *others = pool.map(compile_one, info["sources"])
        loop = str(Path(self.build_temp) / "mb_loop.o")
        self.compiler.spawn([self.compiler.compiler_so[0], "-r", "-nostdlib", runtime, kernels_v3, "-o", loop])
        self.compiler.create_static_lib([loop, kernels, *others], name, output_dir=self.build_clib)


class BuildWithSources(build_py):
    """Copy generated/*.c, *.h and libmb's C sources into the package (``motionbase export fmu`` builds from them)."""

    def run(self):
        super().run()
        for folder, name in ((GENERATED, "generated"), (Path("src/libmb"), "libmb")):
            target = Path(self.build_lib) / "motionbase" / name
            target.mkdir(parents=True, exist_ok=True)
            for source in sorted(folder.glob("*.[ch]")):
                self.copy_file(str(source), str(target / source.name))


setup(
    cmdclass={"build_py": BuildWithSources, "build_clib": BuildLibmb},
    libraries=[("mb", LIBMB)],
    ext_modules=[
        Extension(
            "motionbase._kernels",
            sources=["src/motionbase/_kernels.c"],
            include_dirs=["generated", "src/libmb", numpy.get_include()],
            libraries=["mb"],
            extra_compile_args=CFLAGS,
        ),
        Extension(  # the live runner (docs/live.md): a real-time thread over libmb
            "motionbase._live",
            sources=["src/motionbase/_live.c", "src/libmb/mb_live.c"],
            include_dirs=["generated", "src/libmb"],
            libraries=["mb"],
            extra_compile_args=[*CFLAGS, "-pthread"],
            extra_link_args=["-pthread"],
        ),
        Extension(  # the model-predictive cueing's QP solver (docs/cueing.md): ADMM on a condensed QP, C99
            "motionbase._mpc",
            sources=["src/motionbase/_mpc.c", "src/libmb/mb_mpc.c"],
            include_dirs=["src/libmb", numpy.get_include()],
            libraries=["mb"],  # mb_motion's laws
            extra_compile_args=CFLAGS,
        ),
    ],
)
