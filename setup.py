"""Build the compiled kernels: generated/ (CasADi C) plus the hand-written binding."""

import numpy
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "motionbase._kernels",
            sources=["src/motionbase/_kernels.c", "generated/mb_kernels.c"],
            include_dirs=["generated", numpy.get_include()],
            extra_compile_args=["-O2", "-std=c99"],  # portable: no -march=native
        )
    ]
)
