"""What the view draws of a run (:class:`Run`): read from a run folder (:func:`load_run`) or a ``Result``."""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from motionbase.core import files, records
from motionbase.core.axes import POSE_NAMES
from motionbase.core.params import Params
from motionbase.core.records import RecordError
from motionbase.core.result import Result

if TYPE_CHECKING:
    pass


MAX_ROWS = 100_000  # rows of a time series kept at most while reading (each status change is kept too)
READ_CHUNK = 20_000  # rows parsed at a time


class ViewError(RecordError):
    """A run folder that cannot be drawn; the message names the file."""


@dataclass
class Run:
    """What the view draws: one run's time series, its platform and its events.

    Attributes
    ----------
    t : ndarray (N,)
        Times, s.
    x, x_cmd : ndarray (N, 3)
        Pose and command ``[z, φ, θ]`` (m, rad); ``x_cmd`` may be None.
    l : ndarray (N, 3)
        Leg lengths, m.
    params : Params
        The platform the run used.
    status : ndarray (N,) of int, optional
        The controller's status bits per sample (``motionbase.core.result.STATUS_BITS``), when recorded.
    events : dict
        ``summary.json``'s ``events``: per status bit its first time and total time.
    fault : dict, optional
        ``summary.json``'s ``fault``: time, status names and the controlled stop's duration.
    name : str
        The title of the page.
    """

    t: np.ndarray
    x: np.ndarray
    x_cmd: np.ndarray | None
    l: np.ndarray
    params: Params
    status: np.ndarray | None = None
    events: dict[str, Any] = field(default_factory=dict)
    fault: dict[str, Any] | None = None
    name: str = "run"


# -- reading runs ------------------------------------------------------------------------------


def load_run(folder: str | Path, params: Params | None = None) -> Run:
    """Read a run folder written by ``simulate``, ``cue``, ``live`` or ``replay``.

    Parameters
    ----------
    folder : str or Path
        Holds ``timeseries.csv`` and ``params.toml`` (and ``summary.json``, optional).
    params : Params, optional
        The platform, for folders written before runs recorded ``params.toml``.

    Raises
    ------
    ViewError
        A file is missing or malformed; the message names it.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ViewError(f"{folder}: not a run folder (no such directory)")
    if params is None:
        path = folder / "params.toml"
        if not path.is_file():
            raise ViewError(f"{path}: missing (the run's parameters; give the platform with --params)")
        params = Params.from_toml(path)
    columns = _read_timeseries(folder / "timeseries.csv")
    summary: dict[str, Any] = {}
    path = folder / "summary.json"
    if path.is_file():
        summary = records.read_object(path, ViewError)
    name = records.field(summary, "scenario", "str", path, ViewError, optional=True, high=500) or folder.resolve().name
    controller = records.field(summary, "controller", "str", path, ViewError, optional=True, high=500)
    if controller:
        name = f"{name}, {controller}"
    fault = records.field(summary, "fault", "dict", path, ViewError, optional=True)
    if fault is not None:
        records.field(fault, "time", "number", path, ViewError, prefix="fault.", optional=True)
        records.field(fault, "status", "list", path, ViewError, prefix="fault.", optional=True)
    cmd = ("z_cmd", "phi_cmd", "theta_cmd")
    return Run(
        t=columns["t"],
        x=np.column_stack([columns[k] for k in POSE_NAMES]),
        x_cmd=np.column_stack([columns[k] for k in cmd]) if all(k in columns for k in cmd) else None,
        l=np.column_stack([columns[k] for k in ("l1", "l2", "l3")]),
        params=params,
        status=columns["status"].astype(np.int64) if "status" in columns else None,
        events=_checked_events(summary.get("events") or {}, path),
        fault=fault,
        name=str(name),
    )


DRAWN = ("t", "z", "phi", "theta", "l1", "l2", "l3", "z_cmd", "phi_cmd", "theta_cmd", "status")


def _read_timeseries(path: Path, max_rows: int = MAX_ROWS) -> dict[str, np.ndarray]:
    """The columns of a time series by name; a unit after the name (``z [m]``) is ignored.

    Read :data:`READ_CHUNK` rows at a time and decimated while reading: a long run keeps every
    k-th row (k from its time step, so that at most ``max_rows`` remain) and every row where the
    status bits change, so the view's memory does not grow with the run. A NaN or inf in a
    drawn column is refused, naming the column and the row.
    """
    try:
        with files.open_regular(path, encoding="utf-8") as file:  # a FIFO or device is refused
            header = file.readline()
            names = [m.group(0) if (m := re.match(r"\s*([A-Za-z_]\w*)", name)) else "" for name in header.split(",")]
            names = [name.strip() for name in names]
            for name in ("t", "z", "phi", "theta", "l1", "l2", "l3"):
                if name not in names:
                    raise ViewError(f"{path}: missing column {name!r} (header: {header.strip()[:200]})")
            drawn = [k for k, name in enumerate(names) if name in DRAWN]
            stride = max(1, math.ceil(_count_lines(path) / max_rows))
            kept: list[np.ndarray] = []
            first_row, last_status, last_t, tail = 0, None, -math.inf, None
            status_at = names.index("status") if "status" in names else None
            while True:
                lines = list(itertools.islice(file, READ_CHUNK))
                if not lines:
                    break
                table = np.loadtxt(lines, delimiter=",", ndmin=2)
                if table.shape[0] == 0:
                    continue
                if table.shape[1] != len(names):
                    raise ViewError(f"{path}: {table.shape[1]} columns under a header of {len(names)}")
                bad = ~np.isfinite(table[:, drawn])
                if bad.any():
                    row, col = np.argwhere(bad)[0]
                    raise ViewError(
                        f"{path}: row {first_row + row + 1}: column {names[drawn[col]]!r} is "
                        f"{table[row, drawn[col]]} (a run's values are finite)"
                    )
                t = table[:, names.index("t")]
                if np.any(np.diff(t) <= 0) or t[0] <= last_t:
                    raise ViewError(f"{path}: column 't' must be finite and increasing")
                last_t = float(t[-1])
                keep = (np.arange(first_row, first_row + len(table)) % stride) == 0
                if status_at is not None and stride > 1:  # every change of the status bits
                    status = table[:, status_at]
                    before = np.concatenate([[status[0] if last_status is None else last_status], status[:-1]])
                    keep |= status != before
                    last_status = status[-1]
                kept.append(table[keep])
                tail = None if keep[-1] else table[-1:]
                first_row += len(table)
    except OSError as error:
        raise ViewError(f"{path}: cannot read: {error.strerror}") from None
    except ValueError as error:
        if isinstance(error, ViewError):
            raise
        raise ViewError(f"{path}: not a numeric CSV table: {str(error)[:200]}") from None
    if not kept:
        raise ViewError(f"{path}: no rows")
    whole = np.concatenate(kept + ([tail] if tail is not None else []))  # the last row always
    if len(whole) == 0:
        raise ViewError(f"{path}: no rows")
    return {name: whole[:, k] for k, name in enumerate(names) if name}


def _count_lines(path: Path) -> int:
    with files.open_regular(path, "rb") as file:
        return sum(block.count(b"\n") for block in iter(lambda: file.read(1 << 20), b""))


def _checked_events(events: Any, path: Path) -> dict[str, Any]:
    if not isinstance(events, dict) or not all(isinstance(e, dict) for e in events.values()):
        raise ViewError(f"{path}: 'events' must map names to {{first, periods, time}}")
    for name, event in events.items():
        for key in ("first", "time"):
            records.field(event, key, "number", path, ViewError, prefix=f"events.{name}.", optional=True)
    return events


def from_result(result: Result) -> Run:
    """The run of a :class:`motionbase.Result`, as the view draws it."""
    return Run(
        t=result.t,
        x=result.x,
        x_cmd=result.x_cmd,
        l=result.l,
        params=result.params,
        status=np.asarray(result.status).astype(np.int64),
        events=result.events(),
        fault=result.fault,
        name=f"{result.scenario.name}, {result.controller}",
    )
