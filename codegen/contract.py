"""What C and Python must agree on, defined once: status bits, modes, kernels, offsets, the parameter check.

``make codegen`` writes all of it into ``generated/mb_layout.h`` (for the kernels, the C
runtime ``src/libmb/`` and the binding) and ``src/motionbase/_kernels.pyi`` (for mypy);
the binding exports the same tables to Python, so no number here is typed twice. The
parameter check's kinds, bounds and thresholds are those of ``motionbase.core.params``, read
from its field specifications: libmb checks a vector as ``Params`` does, with the same code.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable

from model.factory import (
    CONTROLLER_STATE_LAYOUT,
    INFO_LAYOUT,
    STATUS_COMMAND_LIMITED,
    STATUS_CURRENT_LIMITED,
    STATUS_FK_FAILED,
    STATUS_VOLTAGE_LIMITED,
)
from motionbase.core import params as platform

# (name, bit, meaning): the controller kernel's bits, then the supervised loop's (src/libmb/)
STATUS_BITS: tuple[tuple[str, int, str], ...] = (
    ("command_limited", STATUS_COMMAND_LIMITED, "the controller clamped its command to the workspace (a backstop)"),
    ("fk_failed", STATUS_FK_FAILED, "readings outside the strokes, or no pose found: motors shorted this period"),
    ("voltage_limited", STATUS_VOLTAGE_LIMITED, "a voltage clipped at limits.voltage"),
    ("current_limited", STATUS_CURRENT_LIMITED, "a current command clipped at limits.current"),
    ("sensor_fault", 16, "a reading lost or implausible, replaced by the command's leg plus the last tracking error"),
    ("saturation_fault", 32, "the drives saturated for longer than safety.saturation_time"),
    ("command_governed", 64, "the governor changed the command to keep it inside the workspace and [safety]"),
    ("command_invalid", 128, "a non-finite command, replaced by the last finite one"),
    ("stopping", 256, "a controlled stop: the governed command brakes to rest"),
    ("parking", 512, "moving to safety.park_pose (or holding where it stopped) and settling there"),
    ("parked", 1024, "at rest after a stop, verified on trusted readings inside the workspace"),
    ("governor_infeasible", 2048, "no jerk kept the governed state viable (never expected: a bug if seen)"),
)
# the statuses that start a controlled stop when the loop is told to stop on faults
FAULT_BITS = ("sensor_fault", "fk_failed", "saturation_fault")

# the supervisor's modes (mb_loop.mode)
MODES = ("run", "stopping", "parking", "parked")

# (name, meaning): what libmb's parameter check (mb_params_check, mb_param_entry_check) reports;
# the first is no problem. An entry's own checks, then the checks across keys, in the order they run.
PARAM_PROBLEMS: tuple[tuple[str, str], ...] = (
    ("ok", "the vector is a platform's"),
    ("not_finite", "a NaN, or an infinity where its kind has none for 'no limit'"),
    ("not_positive", "a value that must be > 0 is not"),
    ("negative", "a value that must be >= 0 is negative"),
    ("too_large", "a value beyond MB_PARAM_MAX_MAGNITUDE in magnitude (SI units)"),
    ("too_small", "a positive value below its kind's least (SI units)"),
    ("range_order", "a range [low, high] without low < 0 < high"),
    ("not_symmetric", "an inertia that is not symmetric"),
    ("not_positive_definite", "an inertia that is not positive definite"),
    ("not_rigid", "an inertia whose largest principal moment exceeds the sum of the other two: no body has it"),
    ("stroke_order", "geometry.leg_length_min not below geometry.leg_length_max"),
    ("shared_joint", "two legs' joints closer than MB_PARAM_MIN_JOINT_DISTANCE"),
    ("neutral_outside_stroke", "a leg's length at neutral outside its stroke"),
    ("singular_at_neutral", "J = dl/dx singular at neutral"),
    ("workspace_outside_stroke", "a pose of the declared workspace beyond the legs' strokes"),
    ("ill_conditioned", "J ill-conditioned at a pose of the declared workspace"),
    ("joints_too_close", "J, rotations as arcs at the mean leg length, ill-conditioned: joints too close together"),
    ("park_outside_workspace", "safety.park_pose outside the declared workspace"),
    ("natural_frequency_too_high", "control.natural_frequency above its share of the control rate's Nyquist frequency"),
    ("filter_too_high", "control.filter_hz above its share of control.rate_hz"),
)
# a kind's sign and structure as mb_param_kind holds them (their index)
SIGNS = ("", "> 0", ">= 0")
STRUCTURES = ("", "range", "inertia")
# the thresholds of the parameter check, as MB_PARAM_<NAME>
CHECK_CONSTANTS = (
    "MAX_MAGNITUDE",
    "MIN_POSITIVE",
    "MAX_COUNT",
    "INERTIA_TOLERANCE",
    "MIN_JOINT_DISTANCE",
    "NEUTRAL_CONDITION",
    "WORKSPACE_CONDITION",
    "SCALED_CONDITION",
    "WORKSPACE_GRID",
    "NYQUIST_SHARE",
    "FILTER_SHARE",
)


def param_kinds() -> list[tuple[str, platform.Kind]]:
    """The kinds libmb checks (those of the kernels' vector's values), in the order of ``mb_param_kinds``."""
    return [(name, kind) for name, kind in platform.KINDS.items() if kind.numeric]


def check_constant(name: str) -> float | int:
    """A threshold of the parameter check (:data:`CHECK_CONSTANTS`), as ``motionbase.core.params`` defines it."""
    return getattr(platform, name)  # type: ignore[no-any-return]


def kind_of(key: str) -> str:
    """The kind of a parameter key, from its field's specification in ``motionbase.core.params``."""
    return platform.kind_of(key)


# the kernels whose outputs may be non-finite by design (they report failure themselves)
REPORTS_OWN_FAILURE = ("forward_kinematics",)


def offsets(layout: tuple[tuple[str, int], ...]) -> list[tuple[str, int, int]]:
    """(name, offset, size) of each named part of a flat vector."""
    out, offset = [], 0
    for name, size in layout:
        out.append((name, offset, size))
        offset += size
    return out


CONTROLLER_STATE_OFFSETS = offsets(CONTROLLER_STATE_LAYOUT)
INFO_OFFSETS = offsets(INFO_LAYOUT)


def params_hash(layout: Iterable[tuple[str, int, int]]) -> int:
    """The parameter layout's fingerprint: 32 bits of SHA-256 over one line ``key rows cols`` per entry.

    ``mb_layout.h`` defines it as ``MB_PARAMS_HASH``; a parameter vector written as C
    (``motionbase.c_params``) computes it the same way from ``_kernels.PARAM_LAYOUT`` and refuses to
    compile against a layout with another order, key or size.
    """
    text = "".join(f"{key} {rows} {cols}\n" for key, rows, cols in layout)
    return int(hashlib.sha256(text.encode("ascii")).hexdigest()[:8], 16)


def c_name(key: str) -> str:
    """A TOML key as a C identifier suffix: ``control.rate_hz`` -> ``CONTROL_RATE_HZ``."""
    return key.replace(".", "_").upper()


def signature(name: str, inputs: list[str], outputs: list[str]) -> str:
    """A kernel method's one-line documentation: ``leg_lengths(x, out=None) -> l``."""
    result = outputs[0] if len(outputs) == 1 else f"({', '.join(outputs)})"
    return f"{name}({', '.join(inputs)}, out=None) -> {result}"


def stub(kernels: list[tuple[str, list[str], list[str]]]) -> str:
    """The binding's type stubs: ``kernels`` lists (name, input names, output names)."""
    lines = [
        '"""Type stubs of the binding src/motionbase/_kernels.c.',
        "",
        "Generated by codegen/generate.py from codegen/contract.py. Do not edit: run `make codegen`.",
        '"""',
        "",
        "from typing import Any",
        "",
        "import numpy as np",
        "",
        "PARAM_LAYOUT: tuple[tuple[str, int, int], ...]",
        "SIGNATURES: dict[str, tuple[list[tuple[str, int, int]], list[tuple[str, int, int]]]]",
        "STATUS_BITS: dict[str, int]",
        "MODES: tuple[str, ...]",
        "CONTROLLER_STATE_OFFSETS: dict[str, tuple[int, int]]",
        "INFO_OFFSETS: dict[str, tuple[int, int]]",
        "RECORD_WIDTHS: dict[str, int]",
        "N_PARAMS: int",
        "STATE_SIZE: int",
        "CONTROLLER_STATE_SIZE: int",
        "INFO_SIZE: int",
        "FK_TOLERANCE: float",
        "STATUS_FAULTS: int",
        "KERNEL_BUILD: str",
        "PARAM_PROBLEMS: tuple[str, ...]",
        "PARAM_KINDS: tuple[str, ...]",
    ]
    lines += [f"STATUS_{name.upper()}: int" for name, _, _ in STATUS_BITS]
    lines += ["", "# the motion laws of src/libmb/mb_motion.h, NumPy ufuncs"]
    lines += [f"{law}: np.ufunc" for law in ("soft_limit", "soft_limit_motion", "constant_jerk", "ramp")]
    lines += [
        "",
        "def check_entry(kind: str, values: Any) -> tuple[str, int, tuple[float, ...]] | None: ...",
        "def check_params(p: Any) -> tuple[str, str, int, tuple[float, ...], str] | None: ...",
    ]
    lines += ["", "class Model:", "    p: np.ndarray", "    def __init__(self, p: Any) -> None: ..."]
    for name, inputs, outputs in kernels:
        args = ", ".join(f"{arg}: Any" for arg in inputs)
        result = "np.ndarray" if len(outputs) == 1 else f"tuple[{', '.join(['np.ndarray'] * len(outputs))}]"
        lines.append(f"    def {name}(self, {args}, out: Any = None) -> {result}: ...")
    lines += [
        "",
        "class Run:",
        "    period: int",
        "    mode: int",
        "    status: int",
        "    fault: int",
        "    fault_period: int",
        "    parked_period: int",
        "    stop_trusted: bool",
        "    def __init__(",
        "        self,",
        "        model: Model,",
        "        controller: str,",
        "        state: Any,",
        "        governor: Any,",
        "        use_filter: bool,",
        "        substeps: int,",
        "        plant: Model | None = None,",
        "        stop_mask: int = 0,",
        "        on_trajectory: bool = False,",
        "        hold_after_stop: bool = False,",
        "        ungoverned: bool = False,",
        "    ) -> None: ...",
        "    def advance(",
        "        self,",
        "        commands: Any,",
        "        into: dict[str, np.ndarray],",
        "        periods: int | None = None,",
        "        sensor_faults: Any = None,",
        "        park_at: int = -1,",
        "        every: int = 1,",
        "        until_settled: bool = False,",
        "        row: int = 0,",
        "    ) -> dict[str, int]: ...",
        "",
        "class Loop:",
        "    state: np.ndarray",
        "    info: np.ndarray",
        "    command: np.ndarray",
        "    status: int",
        "    mode: int",
        "    fault: int",
        "    fault_period: int",
        "    parked_period: int",
        "    stop_trusted: bool",
        "    period: int",
        "    def __init__(",
        "        self,",
        "        model: Model,",
        "        controller: str,",
        "        l: Any,",
        "        ld: Any,",
        "        command: Any = None,",
        "        use_filter: bool = True,",
        "        stop_mask: int = ...,",
        "        on_trajectory: bool = False,",
        "        hold_after_stop: bool = False,",
        "    ) -> None: ...",
        "    def step(self, l: Any, ld: Any, command: Any, out: np.ndarray | None = None) -> np.ndarray: ...",
        "    def park(self) -> None: ...",
        "",
    ]
    return "\n".join(lines)
