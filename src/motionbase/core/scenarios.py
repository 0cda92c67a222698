"""Commands for the platform: the paper's trajectory (eq. 14), steps, ramps and sines per axis.

A scenario gives, at the control instants t, the command x_c and its exact derivatives
ẋ_c, ẍ_c as one (N, 9) array; the controller uses the derivatives only when told to
(``derivatives="exact"``), otherwise it filters x_c as the paper does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from motionbase.core.axes import POSE_NAMES
from motionbase.core.params import Params

SCENARIOS = ("paper", "step", "ramp", "sine")


class Command(Protocol):
    """Anything that gives the command rows [x_c, ẋ_c, ẍ_c] at given times."""

    @property
    def name(self) -> str:
        """A short name for summaries and figures."""
        ...

    def command(self, t: np.ndarray) -> np.ndarray:
        """Rows [x_c, ẋ_c, ẍ_c] (N, 9) at the times ``t`` (N,)."""
        ...


@dataclass(frozen=True)
class Tabulated:
    """A command sampled at the control rate: row k holds [x_c, ẋ_c, ẍ_c] at t = k / rate.

    Before t = 0 (the derivative filters' state one period earlier) the first row is
    extrapolated back along its rate.
    """

    name: str
    rows: np.ndarray
    rate: float

    def command(self, t: np.ndarray) -> np.ndarray:
        """Rows at the times ``t``: the nearest sample, held after the last."""
        t = np.asarray(t, dtype=np.float64)
        index = np.clip(np.round(t * self.rate).astype(int), 0, len(self.rows) - 1)
        rows = self.rows[index].copy()
        before = t < 0
        rows[before, :3] += rows[before, 3:6] * t[before, None]
        return rows


@dataclass(frozen=True)
class Scenario:
    """A command x_c(t) = offset + Σ amplitude_k sin(ω_k t + phase_k), or a step or ramp on one axis."""

    name: str
    kind: str  # "sines", "step" or "ramp"
    amplitude: tuple[float, float, float]
    frequency: tuple[float, float, float] = (0.0, 0.0, 0.0)
    phase: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ramp_rate: float = 0.0

    def command(self, t: np.ndarray) -> np.ndarray:
        """Rows [x_c, ẋ_c, ẍ_c] at the times ``t`` (N,)."""
        A, w, ph, x0 = (np.array(v) for v in (self.amplitude, self.frequency, self.phase, self.offset))
        if self.kind == "sines":  # eq. 14, an axis per row: NumPy's loops then run along the time
            arg = np.multiply.outer(w, np.asarray(t, dtype=np.float64))
            arg += ph[:, None]
            sine, cosine = np.sin(arg), np.cos(arg)
            rows = np.empty((9, arg.shape[1]))
            np.multiply(sine, A[:, None], out=rows[0:3])
            rows[0:3] += x0[:, None]
            np.multiply(cosine, (A * w)[:, None], out=rows[3:6])
            np.multiply(sine, (-A * w**2)[:, None], out=rows[6:9])
            return np.ascontiguousarray(rows.T)
        t = np.asarray(t, dtype=np.float64)[:, None]
        if self.kind == "step":  # from neutral at t < 0 to the amplitude
            x, xd, xdd = x0 + A * (t >= 0), 0 * t * A, 0 * t * A
        else:  # ramp at ramp_rate towards the amplitude, then hold
            direction = np.sign(A)
            duration = np.abs(A) / self.ramp_rate
            moving = t < duration
            x = x0 + np.where(moving, direction * self.ramp_rate * t, A)
            xd, xdd = np.where(moving, direction * self.ramp_rate, 0.0), 0 * t * A
        return np.hstack([x, xd, xdd])


def paper(params: Params) -> Scenario:
    """Eq. 14 with the values of section 4 (``[trajectory]`` of the preset)."""
    tr = params.trajectory
    return Scenario(
        name="paper",
        kind="sines",
        amplitude=(tr.heave_amplitude, tr.roll_amplitude, tr.pitch_amplitude),
        frequency=(tr.heave_frequency, tr.attitude_frequency, tr.attitude_frequency),
        phase=tr.phases,
        offset=(tr.heave_offset, 0.0, 0.0),
    )


DEFAULT_AMPLITUDE = {"z": 0.1, "phi": np.radians(10.0), "theta": np.radians(10.0)}
MAX_AMPLITUDE = 100.0  # m or rad: a command this large is a typo (the governor bounds any smaller one)
MAX_FREQUENCY = 1e5  # rad/s: 16 kHz, above any control rate


def make(
    name: str,
    params: Params,
    *,
    axis: str = "z",
    amplitude: float | None = None,
    frequency: float = 1.0,
    ramp_rate: float | None = None,
) -> Scenario:
    """A scenario by name: ``paper``, or ``step``, ``ramp``, ``sine`` on one ``axis``.

    Parameters
    ----------
    name : str
        One of ``SCENARIOS``.
    params : Params
        The platform (the paper scenario reads its ``[trajectory]``).
    axis : str
        ``z``, ``phi`` or ``theta`` for the single-axis scenarios.
    amplitude : float, optional
        m or rad; default 0.1 m or 10°.
    frequency : float
        rad/s, for ``sine``.
    ramp_rate : float, optional
        m/s or rad/s, for ``ramp``; default: the amplitude in 1 s.
    """
    if name == "paper":
        return paper(params)
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    if axis not in POSE_NAMES:
        raise ValueError(f"unknown axis {axis!r}; choose one of {', '.join(POSE_NAMES)}")
    amp = DEFAULT_AMPLITUDE[axis] if amplitude is None else float(amplitude)
    if not np.isfinite(amp) or not np.isfinite(frequency) or frequency < 0:
        raise ValueError(f"amplitude and frequency must be finite (frequency >= 0), got {amplitude}, {frequency}")
    # beyond these no platform moves, and the command's derivatives (A w, A w^2) overflow
    if abs(amp) > MAX_AMPLITUDE:
        raise ValueError(f"amplitude: at most {MAX_AMPLITUDE:g} (m or rad), got {amp:g}")
    if frequency > MAX_FREQUENCY:
        raise ValueError(f"frequency: at most {MAX_FREQUENCY:g} rad/s, got {frequency:g}")
    vector = (amp if axis == "z" else 0.0, amp if axis == "phi" else 0.0, amp if axis == "theta" else 0.0)
    if name == "sine":
        return Scenario(name=f"sine-{axis}", kind="sines", amplitude=vector, frequency=(frequency,) * 3)
    if name == "step":
        return Scenario(name=f"step-{axis}", kind="step", amplitude=vector)
    rate = abs(amp) if ramp_rate is None else float(ramp_rate)
    if not rate > 0 or not np.isfinite(rate):
        raise ValueError(f"ramp_rate must be finite and > 0, got {ramp_rate}")
    return Scenario(name=f"ramp-{axis}", kind="ramp", amplitude=vector, ramp_rate=rate)
