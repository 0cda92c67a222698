"""Hostile and careless input: the checks and messages that turn every failure into one clear line.

The command line maps every expected failure to one line naming the file, option or key
(:func:`describe`); results are written as strict JSON (:func:`strict_json`);
:func:`check_simulate_arguments` checks the arguments of :func:`motionbase.simulate` before any
work, each error naming the argument.
"""

from __future__ import annotations

import json
import math
import numbers
import re
from collections.abc import Iterable
from typing import Any

import numpy as np

from motionbase.core.axes import POSE_NAMES
from motionbase.core.params import Params, _short
from motionbase.core.result import SensorFault
from motionbase.core.scenarios import SCENARIOS

MAX_MESSAGE = 400  # characters of one error line
MAX_PERIODS = 2**53  # control periods a run may have: beyond, times are no longer exact in float64

# a token that is a negative number (or a list of numbers starting with one), not an option:
# "-0.01", "-1e-3", "-inf", "-0.1,0,0"
NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d|inf\b|nan\b)", re.IGNORECASE)


def one_line(text: str) -> str:
    """``text`` on one line of at most ``MAX_MESSAGE`` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 3] + "..."


def describe(error: BaseException, context: str) -> str:
    """One line for an error of a kind the commands do not raise on purpose; ``context`` names the input.

    Parameters
    ----------
    error : BaseException
        The error.
    context : str
        The command and the inputs that set the run's size, e.g. ``"simulate --duration 1e6"``.
    """
    if isinstance(error, MemoryError):
        return f"{context}: not enough memory for this run; make it smaller"
    if isinstance(error, RecursionError):
        return f"{context}: input nested too deep"
    if isinstance(error, FloatingPointError):
        cause = error or "a floating-point error"
        return f"{context}: {cause} (the platform's parameters or the run's options are out of range)"
    if isinstance(error, OverflowError):
        return f"{context}: a number too large: {error}"
    if isinstance(error, LookupError):
        return f"{context}: {type(error).__name__}: {error}"
    if isinstance(error, OSError):
        where = f"{error.filename}: " if error.filename else ""
        return f"{context}: {where}{error.strerror or error}"
    return f"{context}: {error}"


def strict_json(data: Any) -> str:
    """``data`` as strict JSON: a non-finite number becomes null and its key is listed in ``non_finite``.

    ``json.dumps`` would write ``Infinity`` and ``NaN``, which are not JSON.
    """
    found: list[str] = []

    def clean(value: Any, key: str) -> Any:
        if isinstance(value, dict):
            return {k: clean(v, f"{key}.{k}" if key else str(k)) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v, f"{key}[{i}]") for i, v in enumerate(value)]
        if isinstance(value, float) and not math.isfinite(value):
            found.append(f"{key} = {value}")
            return None
        return value

    cleaned = clean(data, "")
    if found and isinstance(cleaned, dict):
        cleaned["non_finite"] = found
    return json.dumps(cleaned, indent=2, allow_nan=False) + "\n"


def _real(name: str, value: Any, *, positive: bool = False, optional: bool = False) -> None:
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"simulate: {name} must be a number, got {type(value).__name__} {_short(value)}")
    if not math.isfinite(value) or (positive and not float(value) > 0):
        raise ValueError(f"simulate: {name} must be a finite number{' > 0' if positive else ''}, got {value!r}")


def check_simulate_arguments(
    params: Any,
    scenario: Any = "paper",
    *,
    duration: Any = 10.0,
    rate_hz: Any = None,
    filter_hz: Any = None,
    substeps: Any = None,
    record_hz: Any = None,
    sensor_faults: Any = None,
    park: bool = False,
    plant_params: Any = None,
) -> None:
    """Check the arguments of :func:`motionbase.simulate` before any work; errors name the argument.

    Parameters
    ----------
    params : Params
        Must be a ``Params`` (a preset's name is not).
    scenario : str or Command
        A name of ``scenarios.SCENARIOS`` or an object with ``name`` and ``command(t)``.
    duration, rate_hz, filter_hz, record_hz : float
        Finite numbers > 0 (all but ``duration`` may be None).
    substeps : int, optional
        An integer >= 1.
    sensor_faults : list of SensorFault, optional
        Each a ``SensorFault`` with a finite start inside the run (when not ``park``: the run
        is then longer than ``duration``) and a finite duration > 0.
    park : bool
        Whether the run unparks first (it starts later than ``duration`` suggests).
    plant_params : Params, optional
        Must be a ``Params`` when given.

    Raises
    ------
    TypeError
        An argument of the wrong type.
    ValueError
        An argument out of range.
    """
    if not isinstance(params, Params):
        hint = f" (Params.preset({params!r}) reads a preset)" if isinstance(params, str) else ""
        raise TypeError(f"simulate: params must be a motionbase.Params, got {type(params).__name__}{hint}")
    if plant_params is not None and not isinstance(plant_params, Params):
        raise TypeError(f"simulate: plant_params must be a motionbase.Params, got {type(plant_params).__name__}")
    if isinstance(scenario, str):
        if scenario not in SCENARIOS:
            raise ValueError(f"simulate: unknown scenario {_short(scenario)}; choose one of {', '.join(SCENARIOS)}")
    elif not (callable(getattr(scenario, "command", None)) and isinstance(getattr(scenario, "name", None), str)):
        raise TypeError(
            f"simulate: scenario must be a name ({', '.join(SCENARIOS)}) or a Command with .name and "
            f".command(t), got {type(scenario).__name__} {_short(scenario)}"
        )
    _real("duration", duration, positive=True)
    _real("rate_hz", rate_hz, positive=True, optional=True)
    _real("filter_hz", filter_hz, positive=True, optional=True)
    _real("record_hz", record_hz, positive=True, optional=True)
    if substeps is not None and (isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral)):
        raise TypeError(f"simulate: substeps must be an integer, got {type(substeps).__name__} {_short(substeps)}")
    rate = params.control.rate_hz if rate_hz is None else float(rate_hz)
    periods = float(duration) * rate
    if not periods < MAX_PERIODS:
        raise ValueError(
            f"simulate: duration {duration!r} s at {rate:g} Hz is {periods:.3g} control periods, "
            f"more than {MAX_PERIODS:.3g}"
        )
    if sensor_faults is None:
        return
    if isinstance(sensor_faults, (str, bytes)) or not isinstance(sensor_faults, Iterable):
        raise TypeError(f"simulate: sensor_faults must be a list of SensorFault, got {type(sensor_faults).__name__}")
    for k, fault in enumerate(sensor_faults):
        name = f"sensor_faults[{k}]"
        if not isinstance(fault, SensorFault):
            raise TypeError(
                f"simulate: {name} must be a SensorFault(leg, start, duration[, value, rate]), "
                f"got {type(fault).__name__} {_short(fault)}"
            )
        if isinstance(fault.leg, bool) or fault.leg not in (1, 2, 3):
            raise ValueError(f"simulate: {name}.leg must be 1, 2 or 3, got {_short(fault.leg)}")
        for field, positive in (("start", False), ("duration", True)):
            _real(f"{name}.{field}", getattr(fault, field), positive=positive)
        for field in ("value", "rate"):  # an offset added to the reading, or NaN: the reading is lost
            offset = getattr(fault, field)
            if isinstance(offset, bool) or not isinstance(offset, numbers.Real) or math.isinf(offset):
                raise ValueError(
                    f"simulate: {name}.{field} must be a finite number or NaN (lost), got {_short(offset)}"
                )
        if fault.start < 0 or (not park and fault.start >= duration):
            raise ValueError(
                f"simulate: {name} starts at {fault.start:g} s, outside the run [0, {float(duration):g}) s"
            )


def check_pose(params: Params, at, name: str = "at") -> None:
    """An operating point must lie in the declared ``[workspace]``: outside it no result is a result.

    Raises
    ------
    ValueError
        Naming ``name``, the axis and the workspace's range.
    """
    pose = np.asarray(at, dtype=np.float64)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"{name}: must be three finite numbers z, phi, theta, got {at!r}")
    w = params.workspace
    for axis, value, (low, high) in zip(POSE_NAMES, pose, (w.heave, w.roll, w.pitch)):
        if not low <= value <= high:
            raise ValueError(
                f"{name}: {axis} = {value:g} is outside the declared workspace [{low:g}, {high:g}] ([workspace])"
            )
