"""A run as a table: ``timeseries.csv`` written and read, with units.

The columns are the run's own (``core.result.columns``), the same as ``Result.to_dataframe``'s;
the CSV writer (``write_timeseries``) needs no pandas and writes block by block. Units are SI,
angles in radians; the CSV header names each column's unit (``z [m]``), as ``motionbase view``
reads it.

``step_metrics`` gives ``control.step_info``'s rise time, overshoot and settling of a step run.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from motionbase.core.axes import POSE_NAMES
from motionbase.core.result import COLUMNS, CSV_HEADER, STATUS_BITS, Result, columns

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

CSV_BLOCK = 1 << 15  # rows formatted at a time: memory does not grow with the run's length


def write_timeseries(result: Result, path: Path) -> None:
    """Write ``timeseries.csv``: the columns of ``columns`` at ``[simulation] record_hz``.

    The result's rows are at ``settings["record_hz"]`` (every control period for short runs);
    they are thinned to ``[simulation] record_hz`` when faster, and written block by block.

    Parameters
    ----------
    result : Result
        The run.
    path : Path
        The file written (the caller makes the write atomic).
    """
    with open(path, "w", encoding="ascii") as file:
        file.write(CSV_HEADER + "\n")
        append_timeseries(result, file)


def append_timeseries(result: Result, file: TextIO) -> None:
    """Append the rows of ``write_timeseries`` (no header) to an open file: a run written as it arrives.

    A run given in parts (``Result`` of consecutive rows, each starting at a multiple of the
    thinning) writes the same file as the whole run.
    """
    every = result.stride(result.params.simulation.record_hz)
    fmt = ["%d" if unit == "-" else "%.10g" for _, unit in COLUMNS]
    for first in range(0, len(result.t), CSV_BLOCK * every):
        block = columns(result, slice(first, first + CSV_BLOCK * every, every))
        np.savetxt(file, np.column_stack([values for _, _, values in block]), delimiter=",", fmt=fmt)


def read_timeseries(path: str | Path) -> pd.DataFrame:
    """Read a ``timeseries.csv`` into a DataFrame indexed by ``t``, units in ``df.attrs["units"]``.

    Parameters
    ----------
    path : str or Path
        A file written by ``write_timeseries`` (or a header without units: unit ``""``).

    Returns
    -------
    pandas.DataFrame
        Columns named without their unit; the status bits as booleans.
    """
    import pandas as pd

    frame = pd.read_csv(path)
    names, units = [], {}
    for label in frame.columns:
        match = re.fullmatch(r"\s*([^\[\]]+?)\s*(?:\[(.*)\])?\s*", str(label))
        name = match.group(1) if match else str(label)
        names.append(name)
        units[name] = (match.group(2) or "") if match else ""
    frame.columns = pd.Index(names)
    for name in STATUS_BITS:
        if name in frame:
            frame[name] = frame[name].astype(bool)
    frame = frame.set_index("t")
    frame.attrs["units"] = units
    return frame


def step_metrics(result: Result, threshold: float = 0.02) -> dict[str, Any] | None:
    """``control.step_info`` of a step run's stepped axis, or None for other scenarios.

    The controller does not receive the raw step: the governor turns it into a bounded move
    (rate, acceleration and jerk within ``[safety]``, ``docs/safety.md``). The metrics are those
    of the platform's response ``x`` towards the step's value, beside the same metrics of the
    governed command itself, so that what the loop adds can be read apart from the governor.

    Parameters
    ----------
    result : Result
        The run.
    threshold : float
        The settling band, as a fraction of the step (``SettlingTimeThreshold``).

    Returns
    -------
    dict or None
        ``axis``, ``amplitude`` (m or rad), ``response`` and ``governed_command``: each
        ``control.step_info``'s dict (times in s from the step, overshoot in %, values in m or rad).
        None also when the run is too short for the step to rise through 90 %.
    """
    scenario = result.scenario
    if getattr(scenario, "kind", None) != "step":
        return None
    amplitude = np.asarray(scenario.amplitude, dtype=np.float64)  # type: ignore[attr-defined]
    k = int(np.argmax(np.abs(amplitude)))
    if amplitude[k] == 0.0:
        return None
    import control  # python-control (2 s to import) only for a step: not for the paper's run

    t = np.asarray(result.t, dtype=np.float64)
    target = float(amplitude[k] + np.asarray(scenario.offset)[k])  # type: ignore[attr-defined]
    out: dict[str, Any] = {
        "axis": POSE_NAMES[k],
        "amplitude": float(amplitude[k]),
        "threshold": threshold,
        "note": "the response to the governed command (a bounded move, docs/safety.md), not to an ideal step",
    }
    for key, values in (("response", result.x[:, k]), ("governed_command", result.x_cmd[:, k])):
        start = float(values[0])
        try:
            info = control.step_info(
                values - start, timepts=t - t[0], final_output=target - start, SettlingTimeThreshold=threshold
            )
        except IndexError:  # python-control's: the run ended before the output rose through 90 % of the step
            return None
        out[key] = {name: float(value) for name, value in info.items()}
    return out
