"""Moves motionbase plans itself in Python: the unpark of a parked run.

(The stop after a fault and the park are the C runtime's own: src/libmb/, docs/safety.md.)

Each is a quintic per axis between two states (position, rate, acceleration), so position,
rate and acceleration are continuous and the jerk is bounded; its duration is the shortest
that keeps |ẋ|, |ẍ| and the jerk within ``params.safety`` on every axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionbase.core.params import Params

PEAK_POINTS = 201  # points at which a move's peaks are checked


@dataclass(frozen=True)
class Move:
    """x(t) from ``start`` to ``end`` (each [x, ẋ, ẍ], rows of 3) over ``duration``, from ``t0``."""

    start: np.ndarray
    end: np.ndarray
    duration: float
    t0: float = 0.0
    name: str = "move"

    def _coefficients(self) -> np.ndarray:
        """Per axis, c0..c5 of x(s) = Σ c_k s^k in the time s = t − t0 (the quintic's boundary conditions)."""
        T = self.duration
        (x0, v0, a0), (x1, v1, a1) = self.start, self.end
        h = x1 - x0 - v0 * T - a0 * T**2 / 2
        dv = v1 - v0 - a0 * T
        da = a1 - a0
        c3 = (10 * h - 4 * dv * T + da * T**2 / 2) / T**3
        c4 = (-15 * h + 7 * dv * T - da * T**2) / T**4
        c5 = (6 * h - 3 * dv * T + da * T**2 / 2) / T**5
        return np.array([x0, v0, a0 / 2, c3, c4, c5])

    def command(self, t: np.ndarray) -> np.ndarray:
        """Rows [x, ẋ, ẍ] at the times ``t``; the end state is held after the move."""
        s = np.clip(np.asarray(t, dtype=np.float64) - self.t0, 0.0, self.duration)[:, None]
        c = self._coefficients()
        x = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
        xd = c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))
        xdd = 2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))
        rows = np.hstack([x, xd, xdd])
        after = np.asarray(t) > self.t0 + self.duration  # hold the end: its rate carries on linearly
        if np.any(after):
            dt = (np.asarray(t)[after] - self.t0 - self.duration)[:, None]
            x1, v1, a1 = self.end
            rows[after] = np.hstack([x1 + v1 * dt + a1 * dt**2 / 2, v1 + a1 * dt, np.broadcast_to(a1, (len(dt), 3))])
        return rows

    def peaks(self) -> np.ndarray:
        """Largest |ẋ|, |ẍ| and jerk per axis over the move, rows (3, 3)."""
        s = np.linspace(0.0, self.duration, PEAK_POINTS)[:, None]
        c = self._coefficients()
        xd = c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))
        xdd = 2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))
        jerk = 6 * c[3] + s * (24 * c[4] + s * 60 * c[5])
        return np.array([np.abs(xd).max(0), np.abs(xdd).max(0), np.abs(jerk).max(0)])


def limits_of(params: Params) -> np.ndarray:
    """Rows [velocity, acceleration, jerk] per axis from ``params.safety``."""
    s = params.safety
    return np.array([s.velocity, s.acceleration, s.jerk])


def within(move: Move, limits: np.ndarray) -> bool:
    """Whether the move's peaks keep to ``limits`` (1e-9 slack for rounding)."""
    return bool(np.all(move.peaks() <= limits * (1 + 1e-9)))


def plan(start, end, params: Params, *, t0: float = 0.0, name: str = "move", limits: np.ndarray | None = None) -> Move:
    """The shortest quintic from ``start`` to ``end`` (rows [x, ẋ, ẍ]) within ``params.safety``."""
    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    limits = limits_of(params) if limits is None else limits
    for label, state in (("start", start), ("end", end)):
        for k, what in enumerate(("velocity", "acceleration")):
            if np.any(np.abs(state[k + 1]) > limits[k]):
                raise ValueError(
                    f"the move's {label} has {what} {np.round(state[k + 1], 4).tolist()}, beyond "
                    f"safety.{what} = {limits[k].tolist()}"
                )
    distance = np.abs(end[0] - start[0])
    # a rest-to-rest quintic peaks at 1.875 D/T, 5.77 D/T², 60 D/T³: the first guess
    duration = max(
        1e-3,
        float(np.max(1.875 * distance / limits[0])),
        float(np.max(np.sqrt(5.7735 * distance / limits[1]))),
        float(np.max(np.cbrt(60 * distance / limits[2]))),
    )
    for _ in range(200):
        if within(Move(start, end, duration, t0, name), limits):
            low, high = duration / 1.2, duration  # bisect to 1 % between infeasible and feasible
            while high - low > 0.01 * high:
                mid = (low + high) / 2
                low, high = (low, mid) if within(Move(start, end, mid, t0, name), limits) else (mid, high)
            return Move(start, end, high, t0, name)
        duration *= 1.2
    raise ValueError(f"no move from {start[0].tolist()} to {end[0].tolist()} keeps to the safety limits")


def at_rest(x) -> np.ndarray:
    """The state [x, 0, 0] (rows of 3)."""
    return np.array([np.asarray(x, dtype=np.float64), np.zeros(3), np.zeros(3)])


@dataclass(frozen=True)
class Sequence:
    """Commands one after another: each from its start time on (times in the sequence's clock)."""

    parts: tuple
    starts: tuple[float, ...]
    name: str

    def command(self, t: np.ndarray) -> np.ndarray:
        """Rows [x_c, ẋ_c, ẍ_c]: each part's rows from its start time on."""
        t = np.asarray(t, dtype=np.float64)
        rows = self.parts[0].command(t - self.starts[0])
        for part, start in zip(self.parts[1:], self.starts[1:]):
            later = t >= start
            if np.any(later):
                rows[later] = part.command(t[later] - start)
        return rows
