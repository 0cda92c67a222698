"""Cueing a flight: the cueing's command, the closed loop on it, and the perceived error (docs/cueing.md).

:func:`cue` runs one of :data:`CUEINGS` — the washout (:mod:`motionbase.studies.washout`),
the model-predictive cueing or the full-preview optimum (:mod:`motionbase.studies.mpc`) — on a
flight, optionally tuned first (:mod:`motionbase.studies.tune`), then the closed loop on its
command, and scores what the pilot feels (:mod:`motionbase.studies.score`), chunk by chunk:
memory stays bounded in the flight's length.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motionbase.core.axes import POSE_NAMES
from motionbase.core.params import Params
from motionbase.core.platform import Plant
from motionbase.core.simulate import Result, release_pages, simulate
from motionbase.studies import mpc, perception
from motionbase.studies.flight import Flight
from motionbase.studies.score import Scorer, TiltFelt
from motionbase.studies.tune import compare, tune
from motionbase.studies.washout import CuedCommand, Washout, command_bounds

# the cueings that run as the flight arrives, its future unknown: a live session's and the OMCT's
REALTIME_CUEINGS = ("washout", "mpc")
CUEINGS = (*REALTIME_CUEINGS, "optimum")  # cue(cueing=...): and the full-preview optimum (the floor)
CHUNK_ROWS = 1 << 14  # the closed loop's recorded rows handled at a time (every period of a short run): 6 MB
FIGURE_POINTS = 4000  # buckets of the figures' min/max envelope (a page's width is about 1,300 pixels)


@dataclass
class CueChunk:
    """Rows of a cued flight at the perception's times, handed on as the cue advances (``cue(on_chunk=...)``)."""

    t: np.ndarray
    command: np.ndarray  # rows [x_c, ẋ_c, ẍ_c] (N, 9) at t
    run: Result | None  # the closed loop's recorded rows of this stretch (every period of a short run)
    vehicle: tuple[np.ndarray, np.ndarray]
    platform: tuple[np.ndarray, np.ndarray]


@dataclass
class CueResult:
    """A cued flight: the command, the closed-loop run, perception and the scores (``summary``).

    ``t``, ``vehicle`` and ``platform`` are None for a cue streamed with ``record_to`` (memory
    bounded in the flight's length: the rows went to ``on_chunk``); ``series`` holds, either
    way, what the figures draw: per name a time vector and columns, thinned to a min/max envelope.
    """

    flight: Flight
    params: Params  # with the [cueing] table used (the tuned one after tune=True)
    command: CuedCommand | mpc.MpcCommand  # the washout's, or the MPC's (or the full-preview optimum's)
    result: Result | None
    t: np.ndarray | None  # times of the perception arrays
    vehicle: tuple[np.ndarray, np.ndarray] | None
    platform: tuple[np.ndarray, np.ndarray] | None
    summary: dict[str, Any]
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


def cue(
    params: Params,
    flight: Flight,
    *,
    tune_washout: bool = False,
    closed_loop: bool = True,
    evaluations: int = 150,
    cueing: str = "washout",
    preview: bool = False,
    mpc_settings: mpc.Settings | None = None,
    record_to: str | os.PathLike[str] | None = None,
    on_chunk: Callable[[CueChunk], None] | None = None,
) -> CueResult:
    """Cue a flight: the cueing's command (the washout's by default), the closed loop on it, and the perceived error.

    Parameters
    ----------
    params : Params
        The platform, with its ``[cueing]`` table (e.g. ``Params.preset("realistic")``).
    flight : Flight
        The vehicle's motion at the pilot (:func:`motionbase.studies.flight.read_csv`,
        :func:`motionbase.studies.flight.from_jsbsim`).
    tune_washout : bool
        First fit the washout to this flight and platform (:func:`tune`), then cue it with the
        default and with the tuned table and keep the tuned one only if no channel is worse
        (:func:`compare`, in ``summary["tuning"]["comparison"]``).
    closed_loop : bool
        Score the platform's motion in the closed loop (controller and complete plant, with
        the preset's drive limits); otherwise the command's own motion.
    evaluations : int
        Largest number of cost evaluations of the tuner.
    cueing : {"washout", "mpc", "optimum"}
        The washout (:class:`Washout`), the model-predictive cueing (:class:`motionbase.studies.mpc.Mpc`)
        or the full-preview optimum (:func:`motionbase.studies.mpc.optimum`, one QP over the
        whole flight: the floor, not a cueing that runs live).
    preview : bool
        For ``cueing="mpc"``: the vehicle's future over the horizon is known (a recorded
        flight); otherwise the last input is held (as in a live session).
    mpc_settings : Settings, optional
        The MPC's weights and solver settings (:class:`motionbase.studies.mpc.Settings`).
    record_to : str or path, optional
        An existing folder: the closed loop's arrays are streamed there (``simulate``'s
        ``record_to``) and the cue keeps no array that grows with the flight's length: its rows
        go to ``on_chunk`` as they are scored, and the result's ``t``, ``vehicle`` and
        ``platform`` are None. Without it they are kept in memory.
    on_chunk : callable, optional
        Called with each :class:`CueChunk` in time order (``outputs.cue_files`` writes them).

    Returns
    -------
    CueResult
        The command (a ``Command``), the run, perception arrays and ``summary``: scores per
        channel, false cues, workspace and drive use.
    """
    if not isinstance(params, Params):
        raise TypeError(f"params: expected motionbase.Params, got {type(params).__name__}")
    if not isinstance(flight, Flight):
        raise TypeError(
            f"flight: expected a motionbase.studies.flight.Flight (flight.read_csv), got {type(flight).__name__}"
        )
    if isinstance(evaluations, bool) or not isinstance(evaluations, int) or evaluations < 1:
        raise ValueError(f"evaluations: must be an integer >= 1, got {evaluations!r}")
    if cueing not in CUEINGS:
        raise ValueError(f"cueing: one of {', '.join(CUEINGS)}, got {cueing!r}")
    if tune_washout and cueing != "washout":
        raise ValueError("tune_washout: only the washout is tuned")
    if tune_washout:
        if on_chunk is not None:
            raise ValueError("on_chunk: not with tune_washout (the default's and the tuned table's cues would mix)")
        tuned, tuning = tune(params, flight, evaluations=evaluations)
        default, candidate = (
            cue(table, flight, closed_loop=closed_loop, record_to=record_to) for table in (params, tuned)
        )
        tuning["comparison"] = compare([default.summary], [candidate.summary])
        chosen = candidate if tuning["comparison"]["accepted"] else default  # never a channel worse
        chosen.summary["tuned"], chosen.summary["tuning"] = chosen is candidate, tuning
        return chosen
    washout = Washout.from_params(params)
    command: CuedCommand | mpc.MpcCommand
    if cueing == "washout":
        command = washout.run(flight)
        grid_rate = command.rate
        grid_points = command.points
    else:
        if cueing == "mpc":
            command = mpc.Mpc.from_params(params, mpc_settings).run(flight, preview=preview)
        else:
            command = mpc.optimum(params, flight, mpc_settings)
        grid_rate = params.cueing.rate_hz
        grid_points = int(np.ceil(flight.duration * grid_rate - 1e-9)) + 1
    result, every, rate, rows = None, 1, grid_rate, grid_points
    if closed_loop:
        # the platform starts on the command's first pose, at rest: the steady state of the first sample
        result = simulate(
            params, command, derivatives="exact", duration=flight.duration, start="on-trajectory", record_to=record_to
        )
        every = result.stride(
            params.simulation.record_hz
        )  # the recorded rows are already at record_hz for a long flight
        rate = result.row_rate / every
        rows = -(-len(result.t) // every)
    bucket = max(1, -(-rows // FIGURE_POINTS))
    step = bucket * max(1, CHUNK_ROWS // every // bucket)  # rows at `rate` per chunk, whole buckets
    g, head = params.gravity, np.array(params.cueing.head_position)
    plant = Plant(params)
    vehicle_perceiver, platform_perceiver = perception.Perceiver(rate, g), perception.Perceiver(rate, g)
    scorer, tilt, envelope, stats = Scorer(), TiltFelt(rate), _Envelope(bucket), _RunStats()
    limited, pose = 0, np.empty((0, 3))
    kept: list[tuple[np.ndarray, ...]] = []
    for first in range(0, rows, step):
        part = None
        if result is not None:
            part = _part(result, slice(first * every, (first + step) * every))
            state = np.hstack([part.x, part.xd, part.i])[::every]
            xdd = plant.rhs(state, part.v[::every])[:, 3:6]  # ẍ from the plant: no finite differences
            t, x, xd = part.t[::every], state[:, :3], state[:, 3:6]
            stats.add(part)
            envelope.add("pose", t, np.hstack([x, part.x_cmd[::every]]))
            envelope.add("legs", t, np.hstack([part.l[::every], part.v[::every], part.i[::every]]))
        else:
            t = np.arange(first, min(first + step, rows)) / rate
        commanded, flags, tilt_rates = _commanded(command, t)
        if result is None:
            x, xd, xdd = commanded[:, :3], commanded[:, 3:6], commanded[:, 6:9]
        vehicle = vehicle_perceiver(*flight.at(t))
        platform = platform_perceiver(*perception.head_motion(x, xd, xdd, head, g))
        scorer.add(vehicle, platform)
        tilt.add(*tilt_rates)
        limited += int(np.sum(flags))
        pose = np.vstack([pose, x.min(axis=0), x.max(axis=0)])
        envelope.add("perception", t, np.hstack([*vehicle, *platform]))
        if on_chunk is not None:
            on_chunk(CueChunk(t, commanded, part, vehicle, platform))
        if record_to is None:
            kept.append((t, *vehicle, *platform))
        if result is not None:
            release_pages(result)  # the rows just read: memory stays bounded in the flight's length
    summary: dict[str, Any] = {
        "flight": flight.name,
        "duration": flight.duration,
        "cueing_method": cueing + (" preview" if cueing == "mpc" and preview else ""),
        "tuned": False,
        "tuning": None,
        "channels": scorer.result(),
        "limited_share": limited / rows,
        "workspace": _workspace_use(params, pose),
        "cueing": dataclasses.asdict(params.cueing),
        "tilt_rotation_above_threshold": tilt.result(),
    }
    if isinstance(command, CuedCommand):
        summary["tilt_bounds"] = dict(zip(("rate", "acceleration"), washout.tilt_bounds()))
        summary["tilt_limits"] = dict(zip(("pitch", "roll"), washout.tilt_limits))
        # bounds of the command on any flight, per axis z, φ, θ (command_bounds), below [safety] by construction
        summary["command_bounds"] = {kind: bound.tolist() for kind, bound in command_bounds(params).items()}
    else:
        summary["tilt_bounds"] = {"rate": command.stats["limits"]["velocity"][1], "acceleration": 0.0}
        summary["tilt_bounds"]["acceleration"] = command.stats["limits"]["acceleration"][1]
        summary["mpc"] = command.stats
    if result is not None:
        run = stats.summary()
        lim = params.limits
        summary["legs"] = run["legs"]
        summary["events"] = run["events"]
        summary["fault"] = result.fault
        summary["drives"] = {
            "peak_voltage": max(leg["peak_voltage"] for leg in run["legs"].values()),
            "peak_current": max(leg["peak_current"] for leg in run["legs"].values()),
            "voltage_limit": lim.voltage,
            "current_limit": lim.current,
            "limited_periods": run["events"]["voltage_limited"]["periods"]
            + run["events"]["current_limited"]["periods"],
        }
        governed = run["events"].get("command_governed", {"periods": 0})["periods"]
        summary["governor"] = {"periods": governed, "share": governed / len(result.t)}
        summary["max_tracking_error"] = run["max_tracking_error"]
    out = CueResult(flight, params, command, result, None, None, None, summary, envelope.result())
    if record_to is None:
        t, *columns = (np.concatenate(parts) for parts in zip(*kept))
        out.t, out.vehicle, out.platform = t, (columns[0], columns[1]), (columns[2], columns[3])
    return out


def _commanded(
    command: CuedCommand | mpc.MpcCommand, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """The command's rows at ``t``, where its limiter acts, and its tilt rates (roll, pitch).

    The MPC's whole rotation is its tilt; the washout's tilt is its tilt channels'.
    """
    if isinstance(command, CuedCommand):
        y = command.channels(t)
        rows, limited = command.limit(y)
        return rows, limited, (y[:, 1, 4], y[:, 1, 3])
    rows = command.command(t)
    return rows, command.limited(t), (rows[:, 4], rows[:, 5])


def _arrays(result: Result) -> list[str]:
    """The names of a run's arrays (one row per recorded period)."""
    return [f.name for f in dataclasses.fields(result) if isinstance(getattr(result, f.name), np.ndarray)]


def _part(result: Result, index: slice | np.ndarray) -> Result:
    """The rows ``index`` of a run, copied out of its arrays (memory maps of a streamed run)."""
    arrays: dict[str, Any] = {name: np.array(getattr(result, name)[index]) for name in _arrays(result)}
    return dataclasses.replace(result, **arrays)


def _joined(parts: list[Result]) -> Result:
    """One run of the rows of ``parts``, in order."""
    arrays: dict[str, Any] = {name: np.concatenate([getattr(p, name) for p in parts]) for name in _arrays(parts[0])}
    return dataclasses.replace(parts[0], **arrays)


class _RunStats:
    """What the cue reports of a run (``Result.summary``'s legs and events, the tracking error), over chunks.

    The legs' numbers are extremes, so ``Result.summary`` of the rows where each chunk's extremes
    lie gives them exactly; the events' periods add up.
    """

    def __init__(self) -> None:
        self.extremes: list[Result] = []
        self.events: dict[str, dict[str, Any]] = {}
        self.period = 0.0
        self.error = np.zeros(3)

    def add(self, part: Result) -> None:
        """The next rows of the run."""
        index = set()
        for values in (part.l, np.abs(part.F_a), np.abs(part.i), np.abs(part.v)):
            index.update(np.argmin(values, axis=0).tolist() + np.argmax(values, axis=0).tolist())
        self.extremes.append(_part(part, np.array(sorted(index))))
        if not self.events and len(part.t) > 1:
            self.period = float(part.t[1] - part.t[0])
        for name, event in part.events().items():
            total = self.events.setdefault(name, {"first": None, "periods": 0, "time": 0.0})
            total["first"] = event["first"] if total["first"] is None else total["first"]
            total["periods"] += event["periods"]
        self.error = np.maximum(self.error, np.abs(part.error).max(axis=0))

    def summary(self) -> dict[str, Any]:
        """The legs, the events and the largest tracking error per axis of the rows added."""
        legs = _joined(self.extremes).summary()["legs"]
        events = {name: {**e, "time": float(e["periods"] * self.period)} for name, e in self.events.items()}
        return {"legs": legs, "events": events, "max_tracking_error": self.error.tolist()}


class _Envelope:
    """Columns thinned for the figures, chunk by chunk: per bucket of rows its smallest and largest value.

    Drawn as a line, the two points per bucket (at its first and last time) trace the envelope
    of every sample, so a peak is never lost (min/max decimation); with buckets of one row the
    columns are kept as they are.
    """

    def __init__(self, bucket: int):
        self.bucket = bucket
        self.parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}

    def add(self, name: str, t: np.ndarray, values: np.ndarray) -> None:
        if self.bucket > 1:
            edges = np.arange(0, len(t), self.bucket)
            ends = np.minimum(edges + self.bucket - 1, len(t) - 1)
            t = np.column_stack([t[edges], t[ends]]).ravel()
            low, high = np.minimum.reduceat(values, edges, axis=0), np.maximum.reduceat(values, edges, axis=0)
            values = np.stack([low, high], axis=1).reshape(-1, values.shape[1])
        self.parts.setdefault(name, []).append((t, values))

    def result(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {
            name: (np.concatenate([t for t, _ in parts]), np.vstack([v for _, v in parts]))
            for name, parts in self.parts.items()
        }


def _workspace_use(params: Params, x: np.ndarray) -> dict[str, Any]:
    """Per axis: the pose's range and the largest share of the workspace's half-range it used."""
    w = params.workspace
    out = {}
    for k, (axis, (low, high)) in enumerate(zip(POSE_NAMES, (w.heave, w.roll, w.pitch))):
        lo, hi = float(x[:, k].min()), float(x[:, k].max())
        out[axis] = {"range": [lo, hi], "used": max(hi / high, lo / low, 0.0)}
    return out
