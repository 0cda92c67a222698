"""A platform's parameter vector as a C header, for libmb on a target without Python.

``motionbase export c-params`` writes ``mb_params.h``: ``static const double mb_params[]`` in the
order of the generated layout (``generated/mb_layout.h``), each entry commented with its offset
macro, its key and its unit, a check of the layout's fingerprint ``MB_PARAMS_HASH`` and one of the
number of values, so that a header written for another layout, or edited to one value more or
less, fails to compile instead of feeding the kernels a shifted vector (docs/c-interface.md).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

from motionbase import _kernels
from motionbase.core.axes import POSE_NAMES
from motionbase.core.params import Params, unit_of
from motionbase.outputs.staging import write_atomic

# the angular axes of a per-axis safety vector (z, phi, theta) take the second of its two units


def params_hash(layout: tuple[tuple[str, int, int], ...]) -> int:
    """The layout's fingerprint, as ``codegen/contract.py`` computes ``MB_PARAMS_HASH``.

    Parameters
    ----------
    layout : tuple of (str, int, int)
        (key, rows, columns) per entry, as ``_kernels.PARAM_LAYOUT`` holds them.

    Returns
    -------
    int
        The first 32 bits of SHA-256 over one line ``key rows cols`` per entry.
    """
    text = "".join(f"{key} {rows} {cols}\n" for key, rows, cols in layout)
    return int(hashlib.sha256(text.encode("ascii")).hexdigest()[:8], 16)


def _literal(value: float) -> str:
    """A double as C: the shortest decimal that reads back to the same bits, or INFINITY."""
    if math.isnan(value):
        raise ValueError("a NaN parameter: Params refuses them, and so do the kernels")
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    return repr(float(value))


def _entries(params: Params) -> list[tuple[str, str, str]]:
    """(value, where, unit) per element of the vector: ``where`` is e.g. ``payload.inertia[0][1]``."""
    vector = params.vector(_kernels.PARAM_LAYOUT)
    if len(vector) != _kernels.N_PARAMS:
        raise ValueError(f"the vector has {len(vector)} values, the layout {_kernels.N_PARAMS}")
    out: list[tuple[str, str, str]] = []
    offset = 0
    for key, rows, cols in _kernels.PARAM_LAYOUT:
        unit = unit_of(key)
        units = unit.split(", ")
        for k in range(rows * cols):
            if rows * cols == 1:
                where, this = key, unit
            elif cols == 1:
                where = f"{key}[{k}]"
                # "m/s, rad/s" over z, phi, theta: the first for heave, the second for the angles
                this = units[min(k, 1)] if len(units) == 2 and rows == len(POSE_NAMES) else unit
                if len(units) == 2 and rows == len(POSE_NAMES):
                    where += f" ({POSE_NAMES[k]})"
                elif rows == 2:
                    where += " (low)" if k == 0 else " (high)"
            else:
                where, this = f"{key}[{k // cols}][{k % cols}]", unit
            out.append((_literal(vector[offset + k]), where, this))
        offset += rows * cols
    return out


def c_params_header(params: Params, source: str = "") -> str:
    """The text of ``mb_params.h`` for ``params``.

    Parameters
    ----------
    params : Params
        The platform, e.g. ``Params.preset("realistic")`` or ``Params.from_toml(path)``.
    source : str, optional
        Where the parameters came from (``preset realistic``, a file name): named in the header's
        first comment.

    Returns
    -------
    str
        A C99 header defining ``static const double mb_params[]``; it includes ``mb_layout.h`` and
        stops the build with ``#error`` when that layout's ``MB_PARAMS_HASH`` or ``MB_N_PARAMS`` is
        not the one it was written for, and with a negative array size when the array does not
        hold ``MB_N_PARAMS`` values (a line lost or added by hand).
    """
    fingerprint = params_hash(_kernels.PARAM_LAYOUT)
    entries = _entries(params)
    origin = f" from {source}" if source else ""
    origin = origin.replace("*/", "* /").replace("\n", " ")
    names = {offset: key for key, offset in _offsets().items()}
    width = max(len(value) for value, _, _ in entries) + 1
    lines = [
        "/* A motionbase platform's parameter vector, for libmb (docs/c-interface.md).",
        f" * Written by motionbase export c-params{origin}. Do not edit: write it again.",
        " *",
        ' *   #include "mb_params.h"   (after mb_runtime.h, or alone: it includes mb_layout.h)',
        " *   mb_loop_init(&loop, mb_params, MB_CONTROLLER_OPERATIONAL, 1, MB_STATUS_FAULTS, l, ld, NULL, 0);",
        " *",
        " * SI units, angles in radians, matrices row by row, in the order of mb_layout.h's",
        " * mb_param_layout. Against a layout other than the one it was written for, it does not compile. */",
        "#ifndef MB_PARAMS_H",
        "#define MB_PARAMS_H",
        "",
    ]
    if any("INFINITY" in value for value, _, _ in entries):
        lines += ["#include <math.h> /* INFINITY: a limit of none */", ""]
    lines += [
        '#include "mb_layout.h"',
        "",
        f"#define MB_PARAMS_HEADER_HASH 0x{fingerprint:08x}UL",
        "#if !defined(MB_PARAMS_HASH) || MB_PARAMS_HASH != MB_PARAMS_HEADER_HASH || "
        f"MB_N_PARAMS != {_kernels.N_PARAMS}",
        '#error "mb_params.h was written for another parameter layout than this mb_layout.h: '
        'write it again (motionbase export c-params)"',
        "#endif",
        "",
        "static const double mb_params[] = {",
    ]
    for offset, (value, where, unit) in enumerate(entries):
        name = f"MB_P_{names[offset]}: " if offset in names else ""
        lines.append(f"    {value + ',':<{width}} /* [{offset}] {name}{where}, {unit} */")
    lines += [
        "};",
        "",
        "/* as many values as the layout has: a value lost or added while editing stops the build here instead",
        " * of shifting the vector (C99 has no static assertion: an array of negative size is the error) */",
        "typedef char mb_params_must_hold_MB_N_PARAMS_values"
        "[sizeof mb_params / sizeof mb_params[0] == MB_N_PARAMS ? 1 : -1];",
        "",
        "#endif /* MB_PARAMS_H */",
        "",
    ]
    return "\n".join(lines)


def _offsets() -> dict[str, int]:
    """The ``MB_P_<KEY>`` macros of ``mb_layout.h``: the key's C name and its offset in the vector."""
    out, offset = {}, 0
    for key, rows, cols in _kernels.PARAM_LAYOUT:
        out[key.replace(".", "_").upper()] = offset
        offset += rows * cols
    return out


def write_c_params(params: Params, out: str | Path, source: str = "") -> Path:
    """Write ``mb_params.h`` (:func:`c_params_header`) to ``out``; the CLI's ``export c-params``.

    Parameters
    ----------
    params : Params
        The platform.
    out : str or Path
        The header to write (its folder must exist), whole or not at all.
    source : str, optional
        Where the parameters came from, named in the header (``preset realistic``, a file name).

    Returns
    -------
    Path
        ``out``.
    """
    path = Path(out)
    write_atomic(path, c_params_header(params, source))
    return path
