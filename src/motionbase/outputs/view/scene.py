"""The view's figure: the platform in 3D beside its pose and leg plots, animated, its events marked (:func:`figure`).

The project's frames have z down (docs/conventions.md); the view draws with z up for the eye, by
the half turn about x: drawn (X, Y, Z) = (x, −y, −z), i.e. forward, left, up. It is a
rotation, so the view is not mirrored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from motionbase.core.params import Params
from motionbase.core.result import STATUS_BITS, Result

if TYPE_CHECKING:
    import plotly.graph_objects as go


from motionbase.outputs.view.reader import Run, from_result

FPS = 30.0  # frames per second of run time: what a browser plays in real time
SLOW = 4.0  # the slow-motion button plays this many times slower than real time
HEAD = (0.0, 0.0, -1.2)  # m, deck axes from p: chosen, a seated pilot's head 1.2 m above p
MAX_FRAMES = 3600  # animated frames at most: a longer run is animated at a lower rate
PLOT_POINTS = 600  # buckets of the time plots (about one a pixel); each keeps its minimum and maximum
MARK_KINDS = {  # how status bits and events are marked on the time axes; any other name is a limit
    "fault": ("fk_failed", "sensor_fault", "saturation_fault", "command_invalid", "fault"),
    "stop": ("stopping", "parking", "parked", "drives_off", "controlled_stop"),
}
MARK_COLOURS = {"fault": "#d62728", "stop": "#9467bd", "limit": "#ff7f0e"}
MAPPING = "drawn with z up: X = x (forward), Y = −y (left), Z = −z (up); the project's frames have z down"
SCISSOR_RADIUS = 0.12  # m: the scissors' inner pivots, on the pneumatic column (schematic)
DECK_POINTS = 16  # the deck trace: the joints' triangle, p to each joint, p to the head (NaN gaps)
COLORSCALE = [[0.0, "#d62728"], [0.25, "#ff7f0e"], [0.5, "#bcbd22"], [1.0, "#2ca02c"]]


# -- geometry ----------------------------------------------------------------------------------


def rotation(phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """R = Ry(θ) Rx(φ) (docs/model.md) for arrays of angles: shape (N, 3, 3)."""
    cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    zero = np.zeros_like(phi)
    rows = [[ct, sp * st, cp * st], [zero, cp, -sp], [-st, sp * ct, cp * ct]]
    return np.stack([np.stack(row, -1) for row in rows], -2)


def deck_points(params: Params, x: np.ndarray, head: tuple[float, float, float] = HEAD) -> dict[str, np.ndarray]:
    """Points of the moving platform at the poses ``x`` (N, 3), in the project's frame (z down).

    Returns
    -------
    dict
        ``pivot`` p (N, 3), ``joints`` u_i = p + R a_i (N, 3, 3) and ``head`` (N, 3).
    """
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    R = rotation(x[:, 1], x[:, 2])
    pivot = np.zeros((len(x), 3))
    pivot[:, 2] = x[:, 0]  # p moves on the scissors' vertical line
    a = np.array(params.geometry.platform_joints)
    joints = pivot[:, None, :] + np.einsum("nij,kj->nki", R, a)
    return {"pivot": pivot, "joints": joints, "head": pivot + R @ np.asarray(head, dtype=np.float64)}


def drawn(points: np.ndarray) -> np.ndarray:
    """The project's frame (z down) to the drawing's (z up): (x, y, z) -> (x, −y, −z)."""
    return np.asarray(points) * np.array([1.0, -1.0, -1.0])


def stroke_margin(params: Params, l: np.ndarray) -> np.ndarray:
    """Distance of each leg to its nearer stroke end, as a share of half the stroke (0 at an end, 1 mid)."""
    g = params.geometry
    half = (g.leg_length_max - g.leg_length_min) / 2
    return np.clip(np.minimum(l - g.leg_length_min, g.leg_length_max - l) / half, 0.0, 1.0)


# -- events and frames -------------------------------------------------------------------------


@dataclass(frozen=True)
class Mark:
    """One event on the time axis: an instant (``end`` None) or an interval.

    ``kind`` is ``"fault"``, ``"stop"`` or ``"limit"`` (see :data:`MARK_KINDS`).
    """

    name: str
    start: float
    end: float | None
    kind: str
    text: str


def kind_of(name: str) -> str:
    """``"fault"``, ``"stop"`` or ``"limit"``: how the view marks a status bit or event."""
    for kind, names in MARK_KINDS.items():
        if name in names:
            return kind
    return "limit"


def marks(run: Run, min_gap: float = 0.0) -> list[Mark]:
    """Faults, limits and stops of a run, for the time axes.

    From the ``status`` column when there is one: every interval a bit was set (intervals
    closer than ``min_gap`` merged). Then the summary's events the column does not show (it
    has none, or its samples missed a short one): the stop phases (stopping, parking, ...) are
    contiguous, so each is the interval from its first time for its total time; any other
    event is marked at its first time. The summary's ``fault`` is marked at its time, with its
    controlled stop when the summary gives its duration.
    """
    out: list[Mark] = []
    if run.status is not None:
        for name, bit in STATUS_BITS.items():
            on = (run.status & bit) != 0
            for start, end in _intervals(run.t, on, min_gap):
                label = name.replace("_", " ")
                out.append(Mark(name, start, end, kind_of(name), f"{label} {start:.3f}–{end:.3f} s"))
    # the summary counts every control period; a recorded column may have missed a short event
    seen = {m.name for m in out}
    for name, event in run.events.items():
        if name in seen or not event.get("periods") or event.get("first") is None:
            continue
        first, total = float(event["first"]), float(event.get("time") or 0.0)
        label = name.replace("_", " ")
        if kind_of(name) == "stop":
            out.append(Mark(name, first, first + total, "stop", f"{label} {first:.3f}–{first + total:.3f} s"))
        else:
            text = f"{label}: from {first:.3f} s, {total:.4g} s in all"
            out.append(Mark(name, first, None, kind_of(name), text))
    if run.fault and run.fault.get("time") is not None:
        time, stop = float(run.fault["time"]), run.fault.get("stop_duration")
        status = ", ".join(run.fault.get("status") or [])
        if stop:
            text = f"fault at {time:.3f} s ({status}): controlled stop in {float(stop):.3f} s"
            out.append(Mark("fault", time, time + float(stop), "fault", text))
        else:
            out.append(Mark("fault", time, None, "fault", f"fault at {time:.3f} s ({status})"))
    return out


def _intervals(t: np.ndarray, on: np.ndarray, min_gap: float) -> list[tuple[float, float]]:
    """The [start, end] times of the runs of True in ``on``; gaps shorter than ``min_gap`` closed."""
    if not on.any():
        return []
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    merged: list[list[float]] = []
    for s, e in zip(t[starts], t[ends]):
        if merged and s - merged[-1][1] < min_gap:
            merged[-1][1] = float(e)
        else:
            merged.append([float(s), float(e)])
    return [(s, e) for s, e in merged]


def frame_indices(t: np.ndarray, fps: float = FPS, events: list[float] | None = None) -> np.ndarray:
    """Samples to animate: one every 1/fps s of run time, the last one, and the sample at each event.

    Parameters
    ----------
    t : ndarray (N,)
        Increasing sample times, s.
    fps : float
        Frames per second of run time.
    events : list of float, optional
        Times that must have a frame of their own (the nearest sample at or after each).
    """
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps}")
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or len(t) == 0:
        raise ValueError(f"t: expected a non-empty 1-D array of times, got shape {t.shape}")
    grid = np.arange(t[0], t[-1] + 0.5 / fps, 1.0 / fps)
    nearest = np.clip(np.searchsorted(t, grid - 0.5 * _step(t)), 0, len(t) - 1)
    at = [np.clip(np.searchsorted(t, e - 1e-9), 0, len(t) - 1) for e in events or [] if t[0] <= e <= t[-1]]
    return np.unique(np.concatenate([nearest, [len(t) - 1], np.array(at, dtype=np.int64)]).astype(np.int64))


def _step(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if len(t) > 1 else 0.0


def _envelope(t: np.ndarray, y: np.ndarray, buckets: int = PLOT_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most 2·buckets points of (t, y) keeping each bucket's minimum and maximum: peaks survive."""
    n = len(t)
    if n <= 2 * buckets:
        return t, y
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    keep = [0, n - 1]
    for lo, hi in zip(edges[:-1], edges[1:]):
        chunk = y[lo:hi]
        keep += [lo + int(np.argmin(chunk)), lo + int(np.argmax(chunk))]
    index = np.unique(keep)
    return t[index], y[index]


# -- the figure --------------------------------------------------------------------------------


def figure(
    run: Run | Result, *, fps: float = FPS, slow: float = SLOW, head: tuple[float, float, float] | None = None
) -> go.Figure:
    """The animated figure of a run: the platform in 3D, the pose and leg plots with a cursor.

    Parameters
    ----------
    run : Run or Result
        From :func:`load_run`, or a run of ``motionbase.simulate`` (:func:`from_result`).
    fps : float
        Frames per second of run time (default 30): the real-time button plays them at that rate.
    slow : float
        The slow-motion button plays this many times slower than real time (default 4).
    head : (3,) floats, optional
        The pilot's head in deck axes from p, m: default the parameters' ``cueing.head_position``
        when they have one, else ``HEAD``.

    Returns
    -------
    plotly.graph_objects.Figure
        With one frame per animated sample, a time slider and play/pause buttons.
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    if isinstance(run, Result):
        run = from_result(run)
    for name, value in (("fps", fps), ("slow", slow)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise TypeError(f"{name}: expected a number, got {type(value).__name__}")
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number, got {value}")
    duration = float(run.t[-1] - run.t[0])
    if duration * fps > MAX_FRAMES:  # a long run: fewer frames, still played in real time
        fps = MAX_FRAMES / duration
    event_marks = marks(run, min_gap=1.0 / fps)
    event_times = [m.start for m in event_marks] + [m.end for m in event_marks if m.end is not None]
    index = frame_indices(run.t, fps, event_times)
    if head is None:
        head = _head(run.params)
    scene = _Scene(run, index, (float(head[0]), float(head[1]), float(head[2])))
    t = run.t[index]

    fig = make_subplots(
        rows=3,
        cols=2,
        column_widths=[0.56, 0.44],
        specs=[[{"type": "scene", "rowspan": 3}, {"type": "xy"}], [None, {"type": "xy"}], [None, {"type": "xy"}]],
        shared_xaxes=True,
        vertical_spacing=0.07,
        horizontal_spacing=0.07,
        subplot_titles=("", "heave z (mm)", "roll φ, pitch θ (deg)", "leg lengths l (m)"),
    )
    for trace in scene.static():
        fig.add_trace(trace, row=1, col=1)
    animated = []
    for style, coordinates in zip(scene.styles(), scene.coordinates(0)):
        fig.add_trace(style.update(coordinates), row=1, col=1)
        animated.append(len(fig.data) - 1)
    ranges = _time_plots(fig, run)

    def cursors(k: int) -> list[dict[str, Any]]:
        return [{"type": "scatter", "x": [float(t[k])] * 2, "y": list(span)} for span in ranges]

    for row, cursor in enumerate(cursors(0), start=1):
        line = {"color": "black", "width": 1.5}
        fig.add_trace(go.Scatter(mode="lines", line=line, name="now", hoverinfo="skip", showlegend=False, **cursor),
                      row=row, col=2)  # fmt: skip
        animated.append(len(fig.data) - 1)
    _add_marks(fig, event_marks, float(run.t[-1]))

    # frames carry only what changes: coordinates, the legs' colours, the cursors
    fig.frames = [  # plain mappings: plotly validates them once, here
        {"name": str(k), "data": scene.coordinates(k) + cursors(k), "traces": animated} for k in range(len(t))
    ]
    labels = _frame_labels(t, event_marks)
    step = 1000.0 / fps
    play = {"frame": {"duration": step, "redraw": True}, "transition": {"duration": 0}, "fromcurrent": True}
    slowed = {**play, "frame": {"duration": step * slow, "redraw": True}}
    pause = {"frame": {"duration": 0, "redraw": False}, "mode": "immediate", "transition": {"duration": 0}}
    seek = {"mode": "immediate", "frame": {"duration": 0, "redraw": True}, "transition": {"duration": 0}}
    fig.update_layout(
        autosize=True,
        title={"text": f"motionbase · {run.name}<br><sup>{MAPPING}</sup>", "x": 0.01, "y": 0.97},
        margin={"l": 10, "r": 20, "t": 95, "b": 20},
        legend={"orientation": "h", "x": 0.58, "y": 1.03, "yanchor": "bottom", "font": {"size": 11}},
        scene=scene.layout(),
        updatemenus=[
            {
                "type": "buttons",
                "direction": "left",
                "x": 0.0,
                "y": 0.0,
                "xanchor": "left",
                "yanchor": "top",
                "pad": {"t": 10, "r": 10},
                "showactive": False,
                "buttons": [
                    {"label": "▶ real time", "method": "animate", "args": [None, play]},
                    {"label": f"▶ 1/{slow:g} speed", "method": "animate", "args": [None, slowed]},
                    {"label": "❚❚ pause", "method": "animate", "args": [[None], pause]},
                ],
            }
        ],
        sliders=[
            {
                "active": 0,
                "x": 0.22,
                "len": 0.78,
                "y": 0.0,
                "yanchor": "top",
                "pad": {"t": 10, "b": 5},
                "currentvalue": {"prefix": "t = ", "font": {"size": 13, "color": "#2a3f5f"}, "xanchor": "left"},
                "font": {"color": "rgba(0, 0, 0, 0)"},  # a label per frame would be unreadable
                "ticklen": 0,
                "minorticklen": 0,
                "steps": [{"label": labels[k], "method": "animate", "args": [[str(k)], seek]} for k in range(len(t))],
            }
        ],
        meta={"frame_times": [round(float(v), 6) for v in t], "mapping": MAPPING},
    )
    return fig


class _Scene:
    """The 3D drawing of a run at its animated samples: static parts, styles, per-frame coordinates."""

    def __init__(self, run: Run, index: np.ndarray, head: tuple[float, float, float]):
        params, g = run.params, run.params.geometry
        self.x, self.l = run.x[index], run.l[index]
        self.deck = deck_points(params, self.x, head)
        self.base = np.array(g.base_joints)
        self.strokes = g.leg_length_min, g.leg_length_max
        self.floor = float(self.base[:, 2].max())
        lowest = max(float(run.x[:, 0].max()), params.workspace.heave[1])  # z down: the lowest p
        highest = min(float(run.x[:, 0].min()), params.workspace.heave[0])
        self.column_top = lowest + 0.5 * (self.floor - lowest)  # the pneumatic cylinder stays below p
        # the scissors hold the slider at the deck joints' level; bars still slanted at the highest p
        self.collar = max(float(np.mean(np.array(g.platform_joints)[:, 2])), 0.0)
        self.bar = 1.05 * (self.floor - highest - self.collar) / 2
        self.margin = stroke_margin(params, self.l)

    def static(self) -> list[Any]:
        """The base, its joints and the pneumatic cylinder."""
        import plotly.graph_objects as go

        floor = drawn(self.base)
        cylinder = drawn(np.array([[0.0, 0.0, self.floor], [0.0, 0.0, self.column_top]]))
        return [
            go.Mesh3d(**_xyz(floor), i=[0], j=[1], k=[2], color="#bbbbbb", opacity=0.35, name="base",
                      hoverinfo="name", showlegend=False),
            go.Scatter3d(**_xyz(floor), mode="markers+text", marker={"size": 5, "color": "#333333"},
                         text=[f"b{k + 1}" for k in range(3)], textposition="bottom center", name="base joints",
                         showlegend=False),
            go.Scatter3d(**_xyz(cylinder), mode="lines", line={"width": 18, "color": "#7f7f9f"},
                         name="pneumatic cylinder", showlegend=False),
        ]  # fmt: skip

    def styles(self) -> list[Any]:
        """The animated traces without their coordinates, in the order of :meth:`coordinates`."""
        import plotly.graph_objects as go

        def line(name: str, **style: Any) -> Any:
            return go.Scatter3d(mode="lines", line=style, name=name, hoverinfo="skip", showlegend=False)

        colour = {"colorscale": COLORSCALE, "cmin": 0.0, "cmax": 1.0}
        return [
            line("leg cylinders", width=16, showscale=True, colorbar=_colorbar(), **colour),
            line("leg rods", width=8, **colour),
            line("pneumatic rod", width=9, color="#b0b0c8"),
            line("scissors", width=4, color="#8c564b"),
            go.Mesh3d(i=[0], j=[1], k=[2], color="#4a78c2", opacity=0.55, name="deck", hoverinfo="skip"),
            # the deck's frame from p to the joints, and the pilot's head on a post from p
            go.Scatter3d(mode="lines+markers+text", line={"width": 5, "color": "#1f3b73"},
                         marker={"size": [3] * (DECK_POINTS - 1) + [10], "color": ["#1f3b73"] * (DECK_POINTS - 1)
                                 + ["#e377c2"]},
                         text=[""] * (DECK_POINTS - 1) + ["head"], textposition="top center", name="deck",
                         hoverinfo="skip", showlegend=False),
        ]  # fmt: skip

    def coordinates(self, k: int) -> list[dict[str, Any]]:
        """What changes from frame to frame, per animated trace: points (drawn frame), legs' colours."""
        u, p, h = self.deck["joints"][k], self.deck["pivot"][k], self.deck["head"][k]
        gap = [np.nan] * 3
        cylinders, colour = _leg_segments(self.base, u, self.l[k], *self.strokes, "cylinder", self.margin[k])
        rods, _ = _leg_segments(self.base, u, self.l[k], *self.strokes, "rod", self.margin[k])
        colours = {"color": _json_list(np.round(colour, 3))}
        lines: list[dict[str, Any]] = [
            {**_xyz(cylinders), "line": colours},
            {**_xyz(rods), "line": colours},
            _xyz(drawn(np.array([[0.0, 0.0, self.column_top], p]))),
            _xyz(self.scissors(k)),
            {**_xyz(drawn(u)), "type": "mesh3d"},
            _xyz(drawn(np.array([u[0], u[1], u[2], u[0], gap, p, u[0], gap, p, u[1], gap, p, u[2], gap, p, h]))),
        ]
        return [{"type": "scatter3d", **trace} for trace in lines]

    def scissors(self, k: int) -> np.ndarray:
        """The scissors at frame ``k``, drawn frame."""
        return drawn(_scissor_points(self.base, self.floor, float(self.x[k, 0]) + self.collar, self.bar))

    def layout(self) -> dict[str, Any]:
        """Fixed axes around everything drawn, equal scales, looking from the front right."""
        lowest = int(np.argmax(self.x[:, 0]))  # z down: the scissors are widest at the lowest p
        points = np.concatenate(
            [
                drawn(self.base),
                drawn(self.deck["joints"].reshape(-1, 3)),
                drawn(self.deck["head"]),
                self.scissors(lowest),
                drawn(np.array([[0.0, 0.0, self.floor]])),
            ]
        )
        return _scene(points)


def _xyz(points: np.ndarray) -> dict[str, list[float | None]]:
    """Points (N, 3) as plotly's x, y, z to 0.1 mm, NaN (a gap in a line) as null.

    Short lists, not arrays: plotly validates a list of a few numbers much faster than an
    array, and frames hold thousands of them.
    """
    rounded = np.round(np.asarray(points, dtype=np.float64), 4)
    return {axis: _json_list(rounded[:, k]) for k, axis in enumerate("xyz")}


def _json_list(values: np.ndarray) -> list[float | None]:
    """The values as a list, NaN as None: null in plotly's JSON, a gap in a line."""
    return [None if math.isnan(v) else v for v in values.tolist()]


def _time_plots(fig: Any, run: Run) -> list[tuple[float, float]]:
    """Heave, roll and pitch (with their commands) and the leg lengths against their strokes.

    Returns the fixed y ranges of the three plots, which the cursors span.
    """
    import plotly.graph_objects as go

    g = run.params.geometry
    scale = [1e3, math.degrees(1.0), math.degrees(1.0)]
    colours = ["#1f77b4", "#d62728", "#2ca02c"]
    names = ["z", "φ", "θ"]
    ranges = []

    def curve(y: np.ndarray, row: int, **style: Any) -> np.ndarray:
        tt, yy = _envelope(run.t, y)
        fig.add_trace(go.Scatter(x=tt.astype(np.float32), y=yy.astype(np.float32), mode="lines", **style),
                      row=row, col=2)  # fmt: skip
        return yy

    for row, axes in ((1, [0]), (2, [1, 2])):
        values = []
        for a in axes:
            for series, dash, label in ((run.x, "solid", ""), (run.x_cmd, "dash", " command")):
                if series is not None:
                    line = {"color": colours[a], "dash": dash, "width": 1.5 if dash == "solid" else 1.0}
                    values.append(curve(series[:, a] * scale[a], row, line=line, name=f"{names[a]}{label}"))
        ranges.append(_padded(np.concatenate(values)))
    for k in range(3):
        curve(run.l[:, k], 3, line={"color": colours[k], "width": 1.5}, name=f"l{k + 1}")
    for end, label in ((g.leg_length_min, "l_min"), (g.leg_length_max, "l_max")):
        fig.add_trace(
            go.Scatter(x=[run.t[0], run.t[-1]], y=[end, end], mode="lines", line={"color": "#999999", "dash": "dot"},
                       name=label, hoverinfo="name", showlegend=False),
            row=3, col=2,
        )  # fmt: skip
    ranges.append(_padded(np.concatenate([run.l.ravel(), [g.leg_length_min, g.leg_length_max]])))
    for row, span in enumerate(ranges, start=1):
        fig.update_yaxes(range=list(span), row=row, col=2)
    fig.update_xaxes(range=[float(run.t[0]), float(run.t[-1])], col=2)
    fig.update_xaxes(title_text="t (s)", row=3, col=2)
    return ranges


def _head(params: Params) -> tuple[float, float, float]:
    cueing = getattr(params, "cueing", None)
    position = getattr(cueing, "head_position", None)
    return HEAD if position is None else tuple(float(v) for v in position)  # type: ignore[return-value]


def _leg_segments(
    base: np.ndarray, joints: np.ndarray, l: np.ndarray, l_min: float, l_max: float, part: str, margin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Cylinder (from b_i) or rod (to u_i) of each leg, NaN-separated, and a colour value per point.

    Schematic lengths: the cylinder is 95 % of the retracted length, the rod the stroke plus
    10 % of the retracted length, so the rod always shows and never leaves the cylinder.
    """
    stroke = l_max - l_min
    points, colour = [], []
    for i in range(3):
        n = (joints[i] - base[i]) / l[i]
        if part == "cylinder":
            ends = [base[i], base[i] + 0.95 * l_min * n]
        else:
            ends = [joints[i] - min(stroke + 0.1 * l_min, 0.95 * l_min) * n, joints[i]]
        points += [*drawn(np.array(ends)), [np.nan] * 3]
        colour += [margin[i], margin[i], margin[i]]
    return np.array(points[:-1]), np.array(colour[:-1])


def _scissor_points(base: np.ndarray, floor: float, z: float, bar: float) -> np.ndarray:
    """Three scissors of two stages between the floor and the slider at p (z down), schematic.

    Each stands in a vertical plane half-way between two legs' azimuths; its bars have the
    length ``bar``, so the scissors open as p rises.
    """
    azimuths = np.sort(np.arctan2(base[:, 1], base[:, 0]))
    between = (azimuths + np.roll(azimuths, -1)) / 2
    between[-1] += np.pi  # the pair that wraps around ±π
    height = (floor - z) / 2  # one stage
    width = math.sqrt(max(bar**2 - height**2, 0.0))
    points: list[Any] = []
    for angle in between:
        radial = np.array([math.cos(angle), math.sin(angle), 0.0])

        def at(r: float, depth: float, radial: np.ndarray = radial) -> np.ndarray:
            return r * radial + np.array([0.0, 0.0, depth])

        inner, outer = SCISSOR_RADIUS, SCISSOR_RADIUS + width
        for stage in range(2):
            low, high = floor - stage * height, floor - (stage + 1) * height
            points += [at(inner, low), at(outer, high), [np.nan] * 3, at(outer, low), at(inner, high), [np.nan] * 3]
        points += [at(0.0, z), at(inner, z), [np.nan] * 3]  # the slider's arm
    return np.array(points[:-1], dtype=np.float64)


def _scene(points: np.ndarray) -> dict[str, Any]:
    """Fixed axes around everything drawn, equal scales, looking from the front right."""
    points = points[np.all(np.isfinite(points), axis=1)]
    low, high = points.min(axis=0) - 0.25, points.max(axis=0) + 0.25
    span = high - low
    titles = ["x forward (m)", "−y left (m)", "−z up (m)"]
    axes = {
        name: {"range": [float(lo), float(hi)], "title": {"text": title}, "backgroundcolor": "#f4f4f8"}
        for name, lo, hi, title in zip(("xaxis", "yaxis", "zaxis"), low, high, titles)
    }
    ratio = span / span.max()
    return {
        **axes,
        "aspectmode": "manual",
        "aspectratio": {"x": float(ratio[0]), "y": float(ratio[1]), "z": float(ratio[2])},
        "camera": {"eye": {"x": 0.3, "y": -1.45, "z": 0.4}, "center": {"x": 0.0, "y": 0.0, "z": -0.05}},
        "domain": {"x": [0.0, 0.54], "y": [0.06, 1.0]},
    }


def _colorbar() -> dict[str, Any]:
    return {
        "title": {"text": "stroke margin", "side": "top"},
        "tickvals": [0, 0.5, 1],
        "ticktext": ["at an end", "half", "mid-stroke"],
        "len": 0.3,
        "x": 0.0,
        "y": 0.75,
        "thickness": 12,
    }


def _padded(values: np.ndarray) -> tuple[float, float]:
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
    return lo - pad, hi + pad


def _add_marks(fig: Any, event_marks: list[Mark], t_end: float) -> None:
    """Events on the three time axes: intervals shaded, instants as lines; each name once on the top plot."""
    named: set[str] = set()
    for m in event_marks:
        colour = MARK_COLOURS[m.kind]
        for row in (1, 2, 3):
            if m.end is not None and m.end > m.start:
                fig.add_vrect(x0=m.start, x1=min(m.end, t_end), fillcolor=colour, opacity=0.15, line_width=0,
                              row=row, col=2)  # fmt: skip
            else:
                fig.add_vline(x=m.start, line={"color": colour, "width": 1, "dash": "dash"}, row=row, col=2)
        if m.name not in named:
            named.add(m.name)
            fig.add_annotation(
                x=m.start, y=1.0 - (0.12 * (len(named) - 1)) % 0.6, xref="x", yref="y domain",
                text=m.name.replace("_", " "), hovertext=m.text, showarrow=False, xanchor="left", yanchor="top",
                font={"size": 10, "color": colour},
            )  # fmt: skip


def _frame_labels(t: np.ndarray, event_marks: list[Mark]) -> list[str]:
    """The slider's label of each frame: its time, and the events that start there."""
    labels = [f"{v:.3f} s" for v in t]
    for m in event_marks:
        k = int(np.clip(np.searchsorted(t, m.start - 1e-9), 0, len(t) - 1))
        labels[k] += f" · {m.name.replace('_', ' ')}"
    return labels
