"""Figures: the response (Fig. 3), the errors (Fig. 4), the actuators, the frequency response (Fig. 5).

Every function draws on ``matplotlib.figure.Figure`` objects, never through pyplot's global
state, so importing this module leaves the user's backend alone and the figures can be drawn
in a notebook or a GUI as well as saved. Each takes ``ax=`` (the axes to draw on; by default
a new figure) and ``path=`` (optional: where to save it) and returns the figure.

The time plots mark the run's events, the status bits of ``motionbase._kernels.STATUS_BITS``
as shaded intervals (limits, the governor, faults, stops, parks), and the fault that started a
controlled stop as a vertical line. A step run's time axis is zoomed to the move; an axis
whose curves move less than ``QUIET_SPAN`` is drawn at that span instead of autoscaled onto
its noise; legends sit outside the data.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from motionbase import _kernels
from motionbase.core.axes import POSE_NAMES
from motionbase.core.result import Result
from motionbase.outputs import tables

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

LABELS = (
    ("z", "heave z [mm]", 1e3),
    ("phi", "roll φ [deg]", np.degrees(1.0)),
    ("theta", "pitch θ [deg]", np.degrees(1.0)),
)
QUIET_SPAN = (1.0, 0.1, 0.1)  # mm, deg, deg: an axis moving less is drawn at this span
# the status bits by kind of event: the colour of their shading and the name in the legend
EVENT_KINDS = (
    ("limit", "tab:orange", ("command_limited", "voltage_limited", "current_limited")),
    ("governed", "tab:cyan", ("command_governed",)),
    ("fault", "tab:red", ("sensor_fault", "fk_failed", "saturation_fault", "command_invalid", "governor_infeasible")),
    ("stop", "tab:purple", ("stopping",)),
    ("park", "tab:green", ("parking", "parked")),
)
DRIVE_LIMIT = "drive limit: i_max, v_max, K_a r i_max, v_max i_max"
MAX_SPANS = 60  # shaded intervals per kind at most: closer ones merge (a chattering limit)
PLOT_BUCKETS = 2000  # a drawn line keeps each bucket's smallest and largest sample: under 6,000 points
DPI = 120


def _axes(ax: Any, shape: tuple[int, int], figsize: tuple[float, float], **subplots: Any) -> tuple[Figure, np.ndarray]:
    """The given axes as an array of ``shape``, or a new figure's."""
    from matplotlib.axes import Axes  # matplotlib on first use, not at import
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=figsize, layout="constrained")
        return fig, np.asarray(fig.subplots(*shape, squeeze=False, **subplots))
    axes = np.asarray(ax, dtype=object).reshape(-1)
    if axes.size != shape[0] * shape[1] or not all(isinstance(a, Axes) for a in axes):
        raise ValueError(f"ax: expected {shape[0] * shape[1]} matplotlib Axes ({shape[0]} x {shape[1]}), got {ax!r}")
    figure = axes[0].figure
    figure = getattr(figure, "figure", figure)  # a subfigure's root figure
    return figure, axes.reshape(shape)


def _done(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig


def _time_figure(
    result: Result, ax: Any, shape: tuple[int, int], figsize: tuple[float, float], window: Any, **subplots: Any
) -> tuple[Figure, np.ndarray, tuple[float, float], slice]:
    """A figure of time plots sharing their t axis: its axes, the time window and the rows shown in it."""
    fig, axes = _axes(ax, shape, figsize, sharex=True, **subplots)
    window = time_window(result) if window is None else window
    return fig, axes, window, _visible(result, window)


def _time_figure_done(
    fig: Figure, axes: np.ndarray, window: tuple[float, float], title: str, path: str | Path | None
) -> Figure:
    """The bottom row's t axis set to ``window``, the legend below, the title; saved to ``path``."""
    for a in axes[-1]:
        a.set_xlabel("t [s]")
        a.set_xlim(*window)
    _outside_legend(fig, list(axes.ravel()))
    fig.suptitle(title)
    return _done(fig, path)


def intervals(t: np.ndarray, on: np.ndarray, max_spans: int = MAX_SPANS) -> list[tuple[float, float]]:
    """The time intervals where ``on`` holds, as (start, end); at most ``max_spans``, the closest merged.

    Parameters
    ----------
    t : ndarray
        Times, s, increasing (the end of an interval is the next sample's time).
    on : ndarray of bool
        Whether the event holds at each time.
    max_spans : int
        When there are more intervals, the shortest gaps between them are closed.

    Returns
    -------
    list of (float, float)
    """
    on = np.asarray(on, dtype=bool)
    if not on.any():
        return []
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    period = float(t[1] - t[0]) if len(t) > 1 else 0.0
    times = np.append(np.asarray(t, dtype=np.float64), t[-1] + period)
    spans = [[times[a], times[b]] for a, b in zip(starts, ends)]
    if len(spans) > max_spans:
        gaps = np.array([spans[k + 1][0] - spans[k][1] for k in range(len(spans) - 1)])
        threshold = np.sort(gaps)[len(spans) - max_spans - 1]
        merged = [spans[0]]
        for span, gap in zip(spans[1:], gaps):
            if gap <= threshold:
                merged[-1][1] = span[1]
            else:
                merged.append(span)
        spans = merged
    return [(float(a), float(b)) for a, b in spans]


def events(result: Result) -> list[tuple[str, str, list[str], list[tuple[float, float]]]]:
    """The run's events by kind: (kind, colour, the status bits that occurred, intervals)."""
    status = np.asarray(result.status).astype(np.int64)
    out = []
    for kind, colour, names in EVENT_KINDS:
        bits = [name for name in names if np.any(status & _kernels.STATUS_BITS[name])]
        if bits:
            mask = np.bitwise_or.reduce([_kernels.STATUS_BITS[name] for name in bits])
            out.append((kind, colour, bits, intervals(result.t, (status & mask) != 0)))
    return out


def mark_events(ax: Axes, result: Result, label: bool = True) -> None:
    """Shade the run's events on a time axis, and draw the fault time as a vertical line."""
    for kind, colour, bits, spans in events(result):
        for k, (start, end) in enumerate(spans):
            text = f"{kind}: {', '.join(bits)}" if label and k == 0 else None
            ax.axvspan(start, end, color=colour, alpha=0.15, lw=0, label=text)
    if result.fault:
        text = f"fault at {result.fault['time']:.4g} s" if label else None
        ax.axvline(result.fault["time"], color="tab:red", lw=1.2, ls="-.", label=text)


def time_window(result: Result) -> tuple[float, float]:
    """The time axis's range: the whole run, or for a step run without a fault the move and its settling.

    The step's settling time is ``control.step_info``'s (2 %) of the response to the governed
    command (``motionbase.outputs.tables.step_metrics``); the window shows twice the later of it and the
    command's own, at least 50 ms.
    """
    t = np.asarray(result.t)
    whole = (float(t[0]), float(t[-1]))
    metrics = tables.step_metrics(result) if not result.fault else None
    if metrics is None:
        return whole
    settle = max(metrics["response"]["SettlingTime"], metrics["governed_command"]["SettlingTime"])
    if not math.isfinite(settle):
        return whole
    return whole[0], min(whole[1], whole[0] + max(2.0 * settle, 0.05))


def _quiet(ax: Axes, values: Sequence[np.ndarray], span: float, unit: str) -> None:
    """An axis whose curves move less than ``span``: drawn at ``span``, with their range written."""
    data = np.concatenate([np.ravel(v) for v in values])
    data = data[np.isfinite(data)]
    if data.size == 0:
        return
    low, high = float(data.min()), float(data.max())
    if high - low < span:
        middle = 0.5 * (low + high)
        ax.set_ylim(middle - span / 2, middle + span / 2)
        ax.text(0.01, 0.04, f"quiet: moves {high - low:.2g} {unit}", transform=ax.transAxes, fontsize=7, color="gray")


def _envelope(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``t, y`` thinned to each of PLOT_BUCKETS buckets' smallest and largest samples, in time order.

    At a figure's resolution the line looks the same (its peaks are kept), and an hour's run
    costs what a second's does; the samples past the last whole bucket are kept as they are. A
    NaN does not hide its bucket's extremes (a bucket of NaN only is drawn as a gap).
    """
    n = len(t)
    if n <= 2 * PLOT_BUCKETS:
        return t, y
    size = n // PLOT_BUCKETS
    whole = size * PLOT_BUCKETS
    blocks = np.asarray(y[:whole]).reshape(PLOT_BUCKETS, size)
    missing = np.isnan(blocks)
    low, high = np.where(missing, np.inf, blocks).argmin(axis=1), np.where(missing, -np.inf, blocks).argmax(axis=1)
    start = np.arange(PLOT_BUCKETS)[:, None] * size
    extremes = np.sort(np.column_stack([low, high]) + start, axis=1)
    index = np.concatenate([extremes.ravel(), np.arange(whole, n)])
    return np.asarray(t)[index], np.asarray(y)[index]


def _line(draw: Any, result: Result, values: np.ndarray, shown: slice, *style: Any, **options: Any) -> None:
    """``draw`` (``ax.plot``, ``ax.semilogy``) the visible part of a per-row series, thinned (``_envelope``)."""
    draw(*_envelope(np.asarray(result.t)[shown], np.asarray(values)[shown]), *style, **options)


def _visible(result: Result, window: tuple[float, float]) -> slice:
    t = np.asarray(result.t)
    return slice(int(np.searchsorted(t, window[0])), int(np.searchsorted(t, window[1], side="right")))


def _outside_legend(fig: Figure, axes: Sequence[Axes]) -> None:
    """One legend for the figure, below the axes, of every labelled artist (each label once)."""
    handles: dict[str, Any] = {}
    for ax in axes:
        for handle, text in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(text, handle)
    if handles:
        fig.legend(handles.values(), handles.keys(), loc="outside lower center", ncols=min(4, len(handles)), fontsize=8)


def response_figure(
    result: Result, path: str | Path | None = None, *, ax: Any = None, window: tuple[float, float] | None = None
) -> Figure:
    """Each axis: the command (dashed) and the platform's response, as the paper's Fig. 3.

    Parameters
    ----------
    result : Result
        The run.
    path : str or Path, optional
        Save the figure there (PNG, SVG, PDF: by the suffix).
    ax : sequence of 3 Axes, optional
        Draw on these (z, φ, θ); default: a new figure.
    window : (float, float), optional
        The time axis's range, s; default :func:`time_window`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, grid, window, shown = _time_figure(result, ax, (3, 1), (8, 7.5), window)
    for k, (a, (_, label, scale)) in enumerate(zip(grid[:, 0], LABELS)):
        command, response = scale * result.x_cmd[:, k], scale * result.x[:, k]
        _line(a.plot, result, command, shown, "k--", lw=1.2, label="command (governed)")
        if result.x_raw is not None and not np.array_equal(result.x_raw[:, k], result.x_cmd[:, k]):
            raw = scale * result.x_raw[:, k]
            _line(a.plot, result, raw, shown, ":", color="gray", lw=1.0, label="command as given")
        _line(a.plot, result, response, shown, lw=1.0, label="response")
        mark_events(a, result)
        a.set_ylabel(label)
        a.grid(alpha=0.3)
        _quiet(a, [command[shown], response[shown]], QUIET_SPAN[k], label.split("[")[1].rstrip("]"))
    return _time_figure_done(fig, grid, window, f"{result.scenario.name}: {result.controller}", path)


def error_figure(
    result: Result, path: str | Path | None = None, *, ax: Any = None, window: tuple[float, float] | None = None
) -> Figure:
    """|e| per axis on a log scale, with the paper's 0.1 s settling time, as Fig. 4.

    Parameters
    ----------
    result : Result
        The run.
    path : str or Path, optional
        Save the figure there.
    ax : sequence of 3 Axes, optional
        Draw on these (z, φ, θ); default: a new figure.
    window : (float, float), optional
        The time axis's range, s; default :func:`time_window`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, grid, window, shown = _time_figure(result, ax, (3, 1), (8, 7.5), window)
    e = np.abs(result.error)
    for k, (a, (_, label, scale)) in enumerate(zip(grid[:, 0], LABELS)):
        values = np.maximum(scale * e[:, k], 1e-12)
        _line(a.semilogy, result, values, shown, lw=1.0, label="|e|")
        a.axvline(0.1, color="gray", ls=":", lw=1, label="0.1 s (the paper's settling time)")
        mark_events(a, result)
        a.set_ylabel(f"|e| {label.split(' ', 1)[1]}")
        a.grid(alpha=0.3, which="both")
        peak = float(values[shown].max()) if values[shown].size else 1.0
        top = max(peak, 1e-3 * QUIET_SPAN[k])  # a quiet axis's noise is not blown up to the full height
        a.set_ylim(max(1e-12, 1e-9 * top), 2 * top)  # nine decades below the peak: not the rounding floor
        if peak < top:
            unit = label.split("[")[1].rstrip("]")
            a.text(0.01, 0.04, f"quiet: peak |e| {peak:.2g} {unit}", transform=a.transAxes, fontsize=7, color="gray")
    return _time_figure_done(fig, grid, window, f"tracking error, {result.controller}", path)


SPIKE = 20.0  # a peak this many times the run's usual (99 %) after 0.1 s gets a symlog axis


def actuator_figure(
    result: Result, path: str | Path | None = None, *, ax: Any = None, window: tuple[float, float] | None = None
) -> Figure:
    """Per leg (columns): force, current, voltage and electrical power (rows) against the drive's limits.

    The limits are ``[limits] voltage`` and ``current`` (dashed; none on the paper's drives), the
    force the current limit gives at the screw, K_a r i_max (eq. 7 without the motor's inertia
    and friction), and the power v_max i_max.

    Parameters
    ----------
    result : Result
        The run.
    path : str or Path, optional
        Save the figure there.
    ax : 4 x 3 Axes, optional
        Draw on these (rows force, current, voltage, power; a column per leg); default: a new figure.
    window : (float, float), optional
        The time axis's range, s; default :func:`time_window`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes, window, shown = _time_figure(result, ax, (4, 3), (13, 9), window, sharey="row")
    p = result.params
    v_max, i_max = p.limits.voltage, p.limits.current
    force_max = p.motor.torque_constant * p.motor.screw_ratio * i_max
    power = result.v * result.i
    rows = (
        ("force F [kN]", result.F_a, 1e-3, force_max),
        ("current i [A]", result.i, 1.0, i_max),
        ("voltage v [V]", result.v, 1.0, v_max),
        ("power v·i [kW]", power, 1e-3, v_max * i_max),
    )
    for row, (label, values, scale, limit) in enumerate(rows):
        for leg in range(3):
            a = axes[row, leg]
            _line(a.plot, result, scale * values[:, leg], shown, lw=0.9, color=f"C{leg}", label=f"leg {leg + 1}")
            if math.isfinite(limit):
                for sign in (1, -1):
                    a.axhline(sign * scale * limit, color="k", ls="--", lw=0.9, label=DRIVE_LIMIT)
            mark_events(a, result)
            a.grid(alpha=0.3)
            if row == 0:
                a.set_title(f"leg {leg + 1}")
        axes[row, 0].set_ylabel(label)
        # a start-up spike (the paper's drives: 109 kV, 33 kA) would flatten the rest of the run:
        # a symmetric log axis, linear up to what the run needs after its first 0.1 s
        after = np.abs(scale * values[result.t >= result.t[0] + 0.1])
        peak = float(np.max(np.abs(scale * values))) if values.size else 0.0
        usual = float(np.quantile(after, 0.99)) if after.size else 0.0
        if usual > 0 and peak > SPIKE * usual:
            axes[row, 0].set_yscale("symlog", linthresh=usual)
            axes[row, 0].set_ylabel(f"{label} (symlog)")
    limits = "no drive limits ([limits] inf)" if not math.isfinite(v_max * i_max) else f"{v_max:g} V, {i_max:g} A"
    return _time_figure_done(fig, axes, window, f"actuators, {result.scenario.name}: {limits}", path)


def bode_figure(
    curves: dict,
    filters: list[float],
    path: str | Path | None = None,
    *,
    ax: Any = None,
    hz: bool = False,
    couplings: dict | None = None,
) -> Figure:
    """Gain and phase per axis: model as lines, the nonlinear plant as markers, a colour per filter.

    With ``couplings``, a third row shows the cross-couplings: for each excited axis (column), the
    gains into the two others, the linearization as lines, the measurement as markers.

    Parameters
    ----------
    curves : dict
        (filter_hz, axis, source) -> (omega rad/s, gain dB, phase deg), sources ``model``,
        ``sampled`` and ``simulation`` (``frequency.bode(...).curves``).
    filters : list of float
        The filters drawn, Hz.
    path : str or Path, optional
        Save the figure there.
    ax : 2 x 3 Axes (3 x 3 with ``couplings``), optional
        Draw on these (gain, phase, couplings; z, φ, θ); default: a new figure.
    hz : bool
        The frequency axis in Hz instead of rad/s.
    couplings : dict, optional
        (filter_hz, output, input, source) -> (omega, gain dB, phase deg) for sources ``linear``
        and ``simulation`` (the 3×3 responses of ``frequency.bode(...).mimo``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    rows = 2 if couplings is None else 3
    fig, axes = _axes(ax, (rows, 3), (13, 7 if couplings is None else 10), sharex=True)
    to_axis = 1 / (2 * math.pi) if hz else 1.0
    for col, axis in enumerate(POSE_NAMES):
        for k, f in enumerate(filters):
            colour = f"C{k}"
            w, mag, phase = curves[(f, axis, "model")]
            axes[0, col].semilogx(w * to_axis, mag, color=colour, lw=1.2, label=f"model T(s), {f:g} Hz")
            axes[1, col].semilogx(w * to_axis, phase, color=colour, lw=1.2)
            w, mag, phase = curves[(f, axis, "sampled")]
            axes[0, col].semilogx(w * to_axis, mag, color=colour, lw=0.8, ls="--", label=f"sampled model, {f:g} Hz")
            axes[1, col].semilogx(w * to_axis, phase, color=colour, lw=0.8, ls="--")
            w, mag, phase = curves[(f, axis, "simulation")]
            axes[0, col].semilogx(
                w * to_axis, mag, "o", color=colour, ms=4, mfc="none", label=f"nonlinear plant, {f:g} Hz"
            )
            axes[1, col].semilogx(w * to_axis, phase, "o", color=colour, ms=4, mfc="none")
        axes[0, col].axhline(-3, color="gray", ls=":", lw=1, label="−3 dB")
        axes[0, col].set_title({"z": "z / z_c", "phi": "φ / φ_c", "theta": "θ / θ_c"}[axis])
        axes[rows - 1, col].set_xlabel("f [Hz]" if hz else "ω [rad/s]")
        if couplings is not None:
            _coupling_panel(axes[2, col], couplings, filters, axis, to_axis)
        for a in axes[:, col]:
            a.grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel("gain [dB]")
    axes[1, 0].set_ylabel("phase [deg]")
    if couplings is not None:
        axes[2, 0].set_ylabel("cross-coupling gain [dB]")
    _outside_legend(fig, list(axes.ravel()))
    fig.suptitle("closed-loop frequency response, computed-torque controller")
    return _done(fig, path)


COUPLING_FLOOR = -200.0  # dB: the cross-coupling panels' lowest gain shown
_NAMES = {"z": "z", "phi": "φ", "theta": "θ"}
_UNITS = {"z": "m", "phi": "rad", "theta": "rad"}


def _coupling_panel(ax: Any, couplings: dict, filters: list[float], axis: str, to_axis: float) -> None:
    """The gains from ``axis``'s command into the two other axes: linearization (lines), measurement (markers).

    The first of the other axes (in z, φ, θ order) is drawn solid with squares, the second dashed with
    triangles; gains below ``COUPLING_FLOOR`` dB are rounding (and the decoupled poses' zero), not shown.
    """
    others = [a for a in POSE_NAMES if a != axis]
    lowest = 0.0
    for k, f in enumerate(filters):
        for n, (style, marker, output) in enumerate(zip(("-", "--"), ("s", "^"), others)):
            first = axis == "z" and n == 0  # one legend entry per filter and kind
            key = (f, output, axis, "linear")
            if key in couplings:
                w, mag, _ = couplings[key]
                lowest = min(lowest, float(np.min(mag)))
                label = f"linearized at the pose, {f:g} Hz" if first else None
                ax.semilogx(w * to_axis, mag, color=f"C{k}", lw=1.0, ls=style, label=label)
            key = (f, output, axis, "simulation")
            if key in couplings:
                w, mag, _ = couplings[key]
                lowest = min(lowest, float(np.min(mag)))
                label = f"nonlinear plant, {f:g} Hz" if first else None
                ax.semilogx(w * to_axis, mag, marker, color=f"C{k}", ms=3, mfc="none", label=label)
    ax.set_ylim(bottom=max(lowest, COUPLING_FLOOR) - 5)
    units = [f"{_NAMES[o]} [{_UNITS[o]}/{_UNITS[axis]}]" for o in others]
    ax.set_title(f"from {_NAMES[axis]}_c into {units[0]} (— □), {units[1]} (-- △)", fontsize=9)
    ax.grid(alpha=0.3, which="both")


def workspace_figure(survey: list[dict], path: str | Path | None = None, *, ax: Any = None) -> Figure:
    """Measured bandwidth and peak gain at each operating point, per controller and axis; the linearization's bandwidth.

    Parameters
    ----------
    survey : list of dict
        Rows of ``frequency.workspace_survey``.
    path : str or Path, optional
        Save the figure there.
    ax : 2 Axes, optional
        Draw on these (bandwidth, peak gain); default: a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    points = list(dict.fromkeys(row["point"] for row in survey))
    controllers = list(dict.fromkeys(row["controller"] for row in survey))
    fig, axes = _axes(ax, (2, 1), (10, 7), sharex=True)
    top, bottom = axes[:, 0]
    markers = {"z": "o", "phi": "s", "theta": "^"}
    for k, c in enumerate(controllers):
        for axis, marker in markers.items():
            rows = [r for r in survey if r["controller"] == c and r["axis"] == axis]
            xs = [points.index(r["point"]) for r in rows]
            top.plot(xs, [r["bandwidth"] for r in rows], marker, color=f"C{k}", label=f"{c}, {axis}")
            if rows and "predicted_bandwidth" in rows[0]:
                label = f"{c}, linearized" if axis == "z" else None
                top.plot(xs, [r["predicted_bandwidth"] for r in rows], "_", color=f"C{k}", ms=14, label=label)
            bottom.plot(xs, [r["peak_db"] for r in rows], marker, color=f"C{k}")
    top.set_ylabel("−3 dB bandwidth [rad/s]")
    bottom.set_ylabel("peak gain [dB]")
    bottom.set_xticks(range(len(points)), points, rotation=20)
    for a in (top, bottom):
        a.grid(alpha=0.3)
    _outside_legend(fig, [top, bottom])
    fig.suptitle("measured bandwidth (markers; bars: the linearization's) and peak gain across the workspace")
    return _done(fig, path)
