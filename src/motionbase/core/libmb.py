"""libmb as this package was built with it: the archive, its headers and C sources, and their configuration.

The Makefile is libmb's one build (docs/c-interface.md): ``make libmb-archive`` compiles each C
source once per configuration (compiler and flags) into one position-independent archive. setup.py
has it built, links the bindings to it, and copies into the package's ``libmb/`` folder the archive
(``libmb.a``), its headers (``include/``), its C sources (``src/``) and the configuration
(``build.txt``: the compiler, its flags, the libraries a program links). Whatever links libmb from
Python links that archive: ``motionbase export fmu`` (:mod:`motionbase.outputs.fmu_build`), the
benchmarks and the C tests.
"""

from __future__ import annotations

import shlex
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path


@dataclass(frozen=True)
class Libmb:
    """libmb built once: where its archive, headers and sources are, and the configuration that built them."""

    folder: Path
    configuration: str  # the Makefile's folder of objects: the compiler's target and a checksum of compiler and flags
    cc: tuple[str, ...]  # the compiler (CC), as words
    ar: str  # the archiver (AR)
    libmb_cflags: str  # LIBMB_CFLAGS, as given to make
    cflags: tuple[str, ...]  # every flag the sources were compiled with, LIBMB_CFLAGS among them
    libs: tuple[str, ...]  # what a program that links the archive links too
    target: str  # the compiler's target triple

    @property
    def archive(self) -> Path:
        """``libmb.a``: the runtime, the live runner, the MPC and the kernels (both builds on x86-64 with GCC)."""
        return self.folder / "libmb.a"

    @property
    def include(self) -> Path:
        """The folder of libmb's headers, those ``make libmb`` installs."""
        return self.folder / "include"

    @property
    def sources(self) -> Path:
        """The folder of libmb's C sources, the archive's (an FMU ships those it links)."""
        return self.folder / "src"

    @classmethod
    def load(cls, folder: str | Path) -> Libmb:
        """Read the libmb staged in ``folder``: the package's ``libmb/``, or another build's (``make sanitize``'s).

        Raises
        ------
        FileNotFoundError
            No ``build.txt`` or ``libmb.a`` there: the package was not built by its setup.py.
        """
        where = Path(folder)
        described = where / "build.txt"
        if not described.is_file() or not (where / "libmb.a").is_file():
            raise FileNotFoundError(
                f"libmb is not in {where} (no build.txt or libmb.a): build the package again "
                "(`make venv`, or pip install of the checkout or the sdist), which builds libmb with the Makefile"
            )
        lines = described.read_text(encoding="utf-8").splitlines()
        entries = dict(line.split("=", 1) for line in lines if "=" in line and not line.startswith("#"))
        return cls(
            folder=where,
            configuration=entries["configuration"],
            cc=tuple(shlex.split(entries["cc"])),
            ar=entries["ar"],
            libmb_cflags=entries["libmb_cflags"],
            cflags=tuple(shlex.split(entries["cflags"])),
            libs=tuple(shlex.split(entries["libs"])),
            target=entries["target"],
        )

    def program(self, sources: Iterable[str | Path], out: str | Path, flags: Iterable[str] = ()) -> list[str]:
        """The command that compiles the C ``sources`` into the program ``out``, linking the archive.

        With the archive's compiler and flags (a sanitizer's too, in such a configuration) and its
        headers; ``flags`` come after them (``-Werror``, ``-I`` of the program's own headers).
        """
        return [
            *self.cc,
            *self.cflags,
            *flags,
            f"-I{self.include}",
            *map(str, sources),
            str(self.archive),
            *self.libs,
            "-o",
            str(out),
        ]


def packaged() -> Libmb:
    """The libmb this package carries (setup.py had the Makefile build it and copied it in)."""
    return Libmb.load(Path(str(resources.files("motionbase"))) / "libmb")
