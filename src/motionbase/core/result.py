"""One simulated run: its arrays (``Result``), the sensor faults a run may be given, its table of columns.

``Result`` is what :func:`motionbase.core.simulate.simulate` returns; ``columns`` names each
recorded quantity with its unit, in the order of ``timeseries.csv`` (``outputs.tables``) and of
``Result.to_dataframe``: the pose, the command the controller received (the governed one), the
leg lengths, forces, currents and voltages, the pose rates, the status word and each status bit
decoded (``motionbase._kernels.STATUS_BITS``). Units are SI, angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from motionbase import _kernels
from motionbase.core.axes import POSE_NAMES, POSE_UNITS
from motionbase.core.params import Params
from motionbase.core.scenarios import Command

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

STATUS_BITS: dict[str, int] = dict(_kernels.STATUS_BITS)
RATE_UNITS = ("m/s", "rad/s", "rad/s")
# (name, unit) of every column, in order; ``columns`` gives their values
COLUMNS: tuple[tuple[str, str], ...] = (
    ("t", "s"),
    *zip(POSE_NAMES, POSE_UNITS),
    *((f"{name}_cmd", unit) for name, unit in zip(POSE_NAMES, POSE_UNITS)),
    *((f"{symbol}{k}", unit) for symbol, unit in (("l", "m"), ("F", "N"), ("i", "A"), ("v", "V")) for k in (1, 2, 3)),
    *((f"{name}d", unit) for name, unit in zip(POSE_NAMES, RATE_UNITS)),
    ("status", "-"),
    *((name, "-") for name in STATUS_BITS),
)
CSV_HEADER = ",".join(f"{name} [{unit}]" for name, unit in COLUMNS)


def columns(result: Result, rows: slice = slice(None)) -> list[tuple[str, str, np.ndarray]]:
    """The run's columns as ``(name, unit, values)``, one row per recorded period.

    Parameters
    ----------
    result : Result
        A run of ``motionbase.simulate``.
    rows : slice
        The rows wanted; default all.

    Returns
    -------
    list of (str, str, ndarray)
        ``t``; the pose ``z, phi, theta``; the governed command ``z_cmd, phi_cmd, theta_cmd``;
        the leg lengths ``l1..l3``, actuator forces ``F1..F3``, currents ``i1..i3`` and voltages
        ``v1..v3``; the pose rates ``zd, phid, thetad``; the status word ``status`` and one 0/1
        column per status bit, named as in ``STATUS_BITS``.
    """
    out: list[tuple[str, str, np.ndarray]] = [("t", "s", np.asarray(result.t[rows], dtype=np.float64))]
    out += [(name, unit, result.x[rows, k]) for k, (name, unit) in enumerate(zip(POSE_NAMES, POSE_UNITS))]
    out += [(f"{name}_cmd", unit, result.x_cmd[rows, k]) for k, (name, unit) in enumerate(zip(POSE_NAMES, POSE_UNITS))]
    legs = (("l", "m", result.l), ("F", "N", result.F_a), ("i", "A", result.i), ("v", "V", result.v))
    for symbol, unit, values in legs:
        out += [(f"{symbol}{k + 1}", unit, values[rows, k]) for k in range(3)]
    out += [(f"{name}d", unit, result.xd[rows, k]) for k, (name, unit) in enumerate(zip(POSE_NAMES, RATE_UNITS))]
    status = np.asarray(result.status[rows]).astype(np.int64)
    out.append(("status", "-", status))
    out += [(name, "-", ((status & bit) != 0).astype(np.int64)) for name, bit in STATUS_BITS.items()]
    assert [(name, unit) for name, unit, _ in out] == list(COLUMNS)
    return out


@dataclass
class Result:
    """Arrays of one simulated run, one row per control period (SI units, radians)."""

    t: np.ndarray
    x: np.ndarray  # plant pose [z, φ, θ]
    xd: np.ndarray
    x_cmd: np.ndarray
    l: np.ndarray  # leg lengths
    ld: np.ndarray
    F_a: np.ndarray  # actuator force at the screws (eq. 7)
    i: np.ndarray  # motor currents
    v: np.ndarray  # motor voltages
    x_hat: np.ndarray  # the controller's forward kinematics
    fk_residual: np.ndarray
    status: np.ndarray  # the controller's status bits per period (STATUS_BITS)
    params: Params
    scenario: Command
    controller: str
    settings: dict[str, Any] = field(default_factory=dict)
    command: np.ndarray | None = None  # the governed command [x_c, ẋ_c, ẍ_c] (N, 9) the controller received
    x_raw: np.ndarray | None = None  # the raw command's pose, before the governor
    fault: dict[str, Any] | None = None  # the fault that started a controlled stop, if any

    def __repr__(self) -> str:
        """One line: the scenario, the controller, the rows and the time span (not every array)."""
        span = f"{self.t[0]:g} to {self.t[-1]:g} s" if len(self.t) else "empty"
        fault = f", fault at {self.fault.get('time', '?')} s" if self.fault else ""
        return (
            f"Result({getattr(self.scenario, 'name', self.scenario)!s}, {self.controller}, {len(self.t)} rows, "
            f"{span}{fault})"
        )

    @property
    def row_rate(self) -> float:
        """The rate of the recorded rows, Hz: every control period, or ``record_hz``."""
        return float(self.settings.get("record_hz", self.params.control.rate_hz))

    def stride(self, hz: float) -> int:
        """Rows per sample that thin the recorded rows to about ``hz`` (1 when they are no faster)."""
        return max(1, int(round(self.row_rate / hz)))

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = x_c − x."""
        return self.x_cmd - self.x

    def to_dataframe(self, unit_labels: bool = False) -> pd.DataFrame:
        """The run as a pandas DataFrame indexed by time ``t`` [s].

        Parameters
        ----------
        unit_labels : bool
            Name the columns with their unit (``"z [m]"``, as the CSV) instead of ``"z"``.

        Returns
        -------
        pandas.DataFrame
            The columns of ``columns`` (the status bits as booleans, ``status`` as an integer);
            ``df.attrs["units"]`` maps each column to its unit.
        """
        import pandas as pd

        cols = columns(self)
        (_, _, t), rest = cols[0], cols[1:]
        data: dict[str, Any] = {}
        units: dict[str, str] = {}
        for name, unit, values in rest:
            label = f"{name} [{unit}]" if unit_labels else name
            data[label] = values.astype(bool) if name in STATUS_BITS else values
            units[label] = unit
        frame = pd.DataFrame(data, index=pd.Index(t, name="t [s]" if unit_labels else "t"))
        frame.attrs["units"] = {"t": "s", **units}
        return frame

    def summary(self) -> dict[str, Any]:
        """Errors per axis and actuator demands per leg (see ``docs/simulation.md``)."""
        e = np.abs(self.error)
        at = {s: int(np.searchsorted(self.t, s - 1e-12)) for s in (0.1, 0.3)}
        axes = {}
        for k, axis in enumerate(POSE_NAMES):
            after = {s: e[at[s] :, k] for s in at}
            axes[axis] = {
                "initial_error": float(e[0, k]),
                "error_at_0.1s": float(e[at[0.1], k]) if at[0.1] < len(e) else None,
                # relative to e(0) only where e(0) is a real initial error: a step from rest starts at ~0
                "error_at_0.1s_relative": float(e[at[0.1], k] / e[0, k])
                if e[0, k] > 1e-3 * e[:, k].max() and e[0, k] > 1e-9 and at[0.1] < len(e)
                else None,
                "peak_error_after_0.1s": float(after[0.1].max()) if after[0.1].size else None,
                "peak_error_after_0.3s": float(after[0.3].max()) if after[0.3].size else None,
                "rms_error_after_0.3s": float(np.sqrt(np.mean(after[0.3] ** 2))) if after[0.3].size else None,
            }
        g = self.params.geometry
        legs = {}
        for k in range(3):
            low, high = float(self.l[:, k].min()), float(self.l[:, k].max())
            legs[f"leg{k + 1}"] = {
                "peak_force": float(np.abs(self.F_a[:, k]).max()),
                "peak_current": float(np.abs(self.i[:, k]).max()),
                "peak_voltage": float(np.abs(self.v[:, k]).max()),
                "length_range": [low, high],
                "stroke_used": (high - low) / (g.leg_length_max - g.leg_length_min),
                "margin_to_stroke_ends": min(low - g.leg_length_min, g.leg_length_max - high),
            }
        return {
            "scenario": self.scenario.name,
            "controller": self.controller,
            **self.settings,
            "duration": float(self.t[-1] + self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0,
            "axes": axes,
            "legs": legs,
            "max_fk_residual": float(self.fk_residual.max()),
            "events": self.events(),
            "fault": self.fault,
        }

    def events(self) -> dict[str, dict[str, Any]]:
        """Per status bit: first time, number of periods and total time it was set."""
        period = float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0
        out = {}
        for name, bit in STATUS_BITS.items():
            on = (self.status.astype(np.int64) & bit) != 0
            out[name] = {
                "first": float(self.t[np.argmax(on)]) if on.any() else None,
                "periods": int(on.sum()),
                "time": float(on.sum() * period),
            }
        return out


@dataclass(frozen=True)
class SensorFault:
    """A fault of one leg's sensors from ``start`` for ``duration`` seconds.

    ``value`` is added to the length (NaN: the reading is lost); ``rate`` to the rate.
    """

    leg: int
    start: float
    duration: float
    value: float = float("nan")
    rate: float = 0.0

    def add_to(self, faults: np.ndarray, rate_hz: float) -> None:
        """Add this fault to the (N, 6) array of sensor offsets."""
        if self.leg not in (1, 2, 3):
            raise ValueError(f"SensorFault.leg must be 1, 2 or 3, got {self.leg}")
        if not (np.isfinite(self.start) and np.isfinite(self.duration)) or self.duration <= 0:
            raise ValueError(f"SensorFault start and duration must be finite, duration > 0: {self}")
        end = len(faults) / rate_hz
        if not 0 <= self.start < end:
            raise ValueError(f"SensorFault on leg {self.leg} starts at {self.start} s, outside the run [0, {end:g}) s")
        first, last = int(round(self.start * rate_hz)), int(round((self.start + self.duration) * rate_hz))
        faults[first:last, self.leg - 1] += self.value
        faults[first:last, self.leg + 2] += self.rate


def decode(status: int) -> list[str]:
    """The names of the bits set in a controller status."""
    return [name for name, bit in STATUS_BITS.items() if status & bit]
