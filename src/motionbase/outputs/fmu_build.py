"""An FMU's C: the sources it carries, and its binary, built by linking libmb (docs/fmi.md).

The binary compiles one file, the FMI wrapper ``mb_fmu.c`` (package data, ``motionbase/fmi2/``), with
the compiler and flags libmb was built with, and links it with libmb's archive into one shared
library (:mod:`motionbase.core.libmb`): nothing of libmb is compiled again at export, and the FMU
runs the code ``mb.simulate`` runs. The FMU carries its C sources all the same, as FMI 2.0 asks
(``sources/``, listed in ``modelDescription.xml`` and ``sources/buildDescription.xml``): the
wrapper, and libmb's sources and headers but the live runner's and the MPC's, which no part runs.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Iterable
from importlib import resources
from pathlib import Path

from motionbase.core.libmb import Libmb

WRAPPER = ("mb_fmu.c", "mb_fmi2.h")
# libmb's files no FMU part runs: the live runner (POSIX threads and sockets) and the MPC's QP
NOT_RUN = ("mb_live", "mb_mpc")


class FMUError(ValueError):
    """An FMU cannot be exported: a wrong argument, missing sources or a failing compiler, named in the message."""


def sources(libmb: Libmb) -> dict[str, Path]:
    """The FMU's C files by name: the wrapper, and libmb's sources and headers (but those of NOT_RUN).

    Raises
    ------
    FMUError
        A file missing from the package.
    """
    package = Path(str(resources.files("motionbase")))
    found = {name: package / "fmi2" / name for name in WRAPPER}
    for path in sorted([*libmb.sources.glob("*.c"), *libmb.include.glob("*.h")]):
        if path.stem not in NOT_RUN:
            found[path.name] = path
    missing = sorted(name for name, path in found.items() if not path.is_file())
    if missing or len(found) == len(WRAPPER):
        raise FMUError(
            f"export_fmu: {', '.join(missing) or 'libmb sources'} not found in {package}: the package is incomplete "
            "(build it again: make venv, or pip install)"
        )
    return found


def compiled(names: Iterable[str]) -> list[str]:
    """The C files an importer compiles, of the FMU's ``names``: the wrapper first, then libmb's in order."""
    return [WRAPPER[0], *sorted(name for name in names if name.endswith(".c") and name != WRAPPER[0])]


def link_binary(libmb: Libmb, source_dir: Path, binary: Path) -> None:
    """Compile ``source_dir/mb_fmu.c`` and link it with libmb's archive into the shared library ``binary``.

    The compiler is ``$CC`` if set, else the one that built libmb; the flags are libmb's
    (position-independent, hidden visibility: the binary exports the FMI functions alone, which
    ``mb_fmi2.h`` marks visible). ``-Bsymbolic`` binds the FMU's calls to its own functions.

    Raises
    ------
    FMUError
        No such compiler, or the compiler or the linker failing (its output in the message).
    """
    compiler = shlex.split(os.environ["CC"]) if os.environ.get("CC") else list(libmb.cc)
    if not compiler or shutil.which(compiler[0]) is None:
        raise FMUError(f"export_fmu: no C compiler {' '.join(compiler)!r} (set CC): the binary is linked at export")
    with tempfile.TemporaryDirectory(prefix="motionbase-fmu-build-") as folder:
        wrapper = Path(folder) / "mb_fmu.o"
        steps = {
            "compiling mb_fmu.c": [
                *compiler,
                *libmb.cflags,
                "-I",
                str(source_dir),
                "-c",
                str(source_dir / WRAPPER[0]),
                "-o",
                str(wrapper),
            ],
            "linking": [
                *compiler,
                "-shared",
                "-Wl,-Bsymbolic",
                "-o",
                str(binary),
                str(wrapper),
                str(libmb.archive),
                "-lm",
            ],
        }
        for what, command in steps.items():
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                raise FMUError(f"export_fmu: {' '.join(compiler)} failed {what}:\n{done.stdout}{done.stderr}")
