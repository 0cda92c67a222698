"""Design sweeps and Monte Carlo: many closed-loop runs from one sweep file, on threads or on Dask.

A sweep file (TOML, see ``docs/sweeps.md``) names a base platform, a scenario, what to vary —
a grid over parameter keys, random draws, or both, for the controller and the plant together
or for the plant alone — and which figures of merit to keep. Run ``k`` is defined by the file
alone: its grid point is ``k // samples`` (the grid in file order, last key fastest) and its
draws come from ``numpy.random.default_rng([seed, k])``, so any run can be rerun by itself,
in any order, on any machine, and gives the same bits.

Locally the runs go to threads (the closed loop runs in C without the GIL); with a scheduler
address they go to a Dask cluster in chunks of runs. Either way the table is keyed by the run
index: a chunk that Dask reruns after losing a worker replaces nothing and duplicates nothing.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import hashlib
import json
import math
import os
import re
import sys
import threading
import time
import tomllib
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motionbase.core import files
from motionbase.core.axes import POSE_NAMES, POSE_UNITS
from motionbase.core.params import MAX_FILE_BYTES, ParameterError, Params, preset_names, unit_of
from motionbase.core.platform import WorkspaceError
from motionbase.core.result import STATUS_BITS
from motionbase.core.simulate import simulate
from motionbase.studies.flight import FlightError, read_csv
from motionbase.studies.washout import Washout

MAX_RUNS = 1_000_000  # runs of one sweep at most (grid points times samples): checked before anything is built
CONNECT_TIMEOUT = 5.0  # s to reach a Dask scheduler and finish its handshake
STEP_ONLY = ("axis", "amplitude", "ramp_rate", "frequency")  # scenario keys of a step, ramp or sine: not the paper's
DEFAULT_METRICS = ("z.*", "phi.*", "theta.*", "legs.*", "max_fk_residual", "events.*.time", "fault.time")
SCENARIO_KEYS = {
    "name": str,
    "axis": str,
    "amplitude": float,
    "frequency": float,
    "ramp_rate": float,
    "duration": float,
    "start": str,
    "controller": str,
    "space": str,
    "derivatives": str,
    "park": bool,
    "stop_on_fault": bool,
    "flight": str,
}
SWEEP_KEYS = {"base", "seed", "samples", "metrics", "plot"}
TOP_KEYS = {"sweep", "scenario", "grid", "random", "plant"}
_COMPONENT = re.compile(r"^(?P<key>[a-z_.]+)(?P<index>(\[\d+\]){1,2})$")


class SweepError(ValueError):
    """A sweep file or its outputs are wrong; the message names the file and the key."""


# -- what varies ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Axis:
    """One varied key: grid values, or a distribution to draw from.

    ``key`` is a dotted parameter key, with ``[i]`` for one component of a vector
    (``payload.com_offset[0]``); ``plant`` is true for a change of the plant alone (the
    controller keeps its model). ``mode`` says how a value applies: ``"absolute"``, a
    ``"relative"`` factor of the base value, or an ``"offset"`` added to it.
    """

    key: str
    plant: bool
    mode: str = "absolute"
    values: tuple[float, ...] = ()  # a grid
    distribution: str | None = None  # "uniform" (low, high) or "normal" (mean, std)
    arguments: tuple[float, float] = (0.0, 0.0)
    clip: tuple[float, float] | None = None

    @property
    def column(self) -> str:
        """The table column: the key, prefixed ``plant.`` for plant-only changes."""
        return f"plant.{self.key}" if self.plant else self.key

    def draw(self, rng: np.random.Generator) -> float:
        """One random value (before ``mode`` applies it to the base value)."""
        a, b = self.arguments
        value = float(rng.uniform(a, b) if self.distribution == "uniform" else rng.normal(a, b))
        if self.clip is not None:
            value = float(np.clip(value, *self.clip))
        return value


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: the base platform, the scenario, the grid, the draws and the metrics."""

    base: Params
    scenario: dict[str, Any]
    grid: tuple[Axis, ...] = ()
    random: tuple[Axis, ...] = ()
    seed: int = 0
    samples: int = 1
    metrics: tuple[str, ...] = DEFAULT_METRICS
    plot: tuple[str, ...] = ()
    source: str = "<sweep>"
    metric_names: tuple[str, ...] = field(default=(), compare=False)
    flight: Any = field(default=None, compare=False)  # a cued flight's record (flight.Flight), read once

    @property
    def runs(self) -> int:
        """The number of runs: grid points times samples."""
        return math.prod(len(a.values) for a in self.grid) * self.samples

    @property
    def columns(self) -> tuple[str, ...]:
        """The varied columns of the table, grid first, in file order."""
        return tuple(a.column for a in self.grid + self.random)

    def fingerprint(self) -> str:
        """A hash of everything that defines the runs (not the file's path or the plots)."""
        spec = {
            "base": self.base.to_dict(),
            "scenario": self.scenario,
            "grid": [dataclasses.asdict(a) for a in self.grid],
            "random": [dataclasses.asdict(a) for a in self.random],
            "seed": self.seed,
            "samples": self.samples,
            "metrics": self.metric_names,
            "flight": None if self.flight is None else _digest(self.flight.t, self.flight.f, self.flight.omega),
        }
        return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:16]

    # -- one run -----------------------------------------------------------------------------

    def values(self, run: int) -> dict[str, float]:
        """The parameter values of run ``run`` (relative and offset modes applied), as in its row."""
        if not 0 <= run < self.runs:
            raise IndexError(f"run {run} is outside 0..{self.runs - 1}")
        point, _ = divmod(run, self.samples)
        out: dict[str, float] = {}
        sizes = [len(a.values) for a in self.grid]
        for axis, k in zip(self.grid, _unravel(point, sizes)):
            out[axis.column] = self._absolute(axis, axis.values[k])
        if self.random:
            rng = np.random.default_rng([self.seed, run])
            for axis in self.random:
                out[axis.column] = self._absolute(axis, axis.draw(rng))
        return out

    def _absolute(self, axis: Axis, value: float) -> float:
        """The parameter value a grid value or a draw stands for: relative and offset against the base."""
        if axis.mode == "absolute":
            return value
        key, index = _split(axis.key)
        reference = _element(self.base.get(key), index)
        return reference * value if axis.mode == "relative" else reference + value

    def platforms(self, values: dict[str, float]) -> tuple[Params, Params | None]:
        """The controller's parameters and the plant's (None: the same) for a row's values."""
        axes = {a.column: a for a in self.grid + self.random}
        both = {c: v for c, v in values.items() if c in axes and not axes[c].plant}
        plant = {c: v for c, v in values.items() if c in axes and axes[c].plant}
        params = _apply(self.base, [(axes[c], v) for c, v in both.items()])
        if not plant:
            return params, None
        return params, _apply(params, [(axes[c], v) for c, v in plant.items()])

    def simulate(self, values: dict[str, float]):
        """The closed-loop run of a row's values (a :class:`motionbase.Result`)."""
        params, plant = self.platforms(values)
        return _simulate(self, params, plant)

    def run(self, run: int) -> dict[str, Any]:
        """The row of run ``run``: its index, the seed, the varied values and the figures of merit."""
        values = self.values(run)
        return {"run": run, "seed": self.seed, **values, **self.measure(values)}

    def measure(self, values: dict[str, float]) -> dict[str, Any]:
        """The figures of merit of a row's values; NaN and an ``error`` message if the run is impossible."""
        try:
            merit = figures_of_merit(self.simulate(values).summary())
        except (ParameterError, WorkspaceError, ValueError, ArithmeticError, MemoryError) as error:
            # a run this machine cannot hold (its memory check), or an impossible platform: an error row
            return {**dict.fromkeys(self.metric_names, math.nan), "error": str(error) or type(error).__name__}
        return {**{name: merit[name] for name in self.metric_names}, "error": ""}


def _simulate(sweep: Sweep, params: Params, plant: Params | None, **overrides: Any):
    # the runs keep every core busy: a look-ahead thread per run would only take turns at the GIL
    options = {"look_ahead": False, **sweep.scenario, **overrides}
    name = options.pop("name")
    options.pop("flight", None)
    if sweep.flight is None:
        return simulate(params, name, plant_params=plant, **options)
    command = _cued(params, sweep.flight)
    options.setdefault("duration", command.duration)
    options.setdefault("derivatives", "exact")  # cueing supplies the derivatives: no filter needed
    options.setdefault("start", "on-trajectory")  # on the washout's steady start, as motionbase cue runs it
    return simulate(params, command, plant_params=plant, **options)


_CUED: dict[tuple[Any, ...], Any] = {}  # per process: the washout runs once per distinct [cueing]


def _cued(params: Params, flight: Any) -> Any:
    """The cued command of a flight on this run's platform, reused while the washout's inputs are the same."""
    key = (id(flight), params.cueing, params.workspace, params.gravity, params.control.rate_hz)
    if key not in _CUED:
        if len(_CUED) > 64:
            _CUED.clear()
        _CUED[key] = Washout.from_params(params).run(flight)
    return _CUED[key]


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for array in arrays:
        h.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def _unravel(point: int, sizes: list[int]) -> list[int]:
    out = []
    for size in reversed(sizes):
        point, k = divmod(point, size)
        out.append(k)
    return out[::-1]


def _apply(params: Params, changes: list[tuple[Axis, float]]) -> Params:
    """``params`` with the changes (parameter values; one component of a vector where indexed)."""
    if not changes:
        return params
    updates: dict[str, Any] = {}
    for axis, value in changes:
        key, index = _split(axis.key)
        if not index:
            updates[key] = value
            continue
        array = updates.setdefault(key, _as_lists(params.get(key)))
        for k in index[:-1]:
            array = array[k]
        array[index[-1]] = value
    return params.replace(**updates)


def _split(key: str) -> tuple[str, tuple[int, ...]]:
    """``payload.com_offset[2]`` -> ("payload.com_offset", (2,)); ``a.b[0][1]`` -> ("a.b", (0, 1))."""
    match = _COMPONENT.match(key)
    if not match:
        return key, ()
    return match["key"], tuple(int(k) for k in re.findall(r"\d+", match["index"]))


def _element(value: Any, index: tuple[int, ...]) -> float:
    for k in index:
        value = value[k]
    return float(value)


def _as_lists(value: Any) -> Any:
    """A parameter's value with its tuples (nested: a matrix) as lists, whose elements can be set."""
    return [_as_lists(v) for v in value] if isinstance(value, tuple) else value


def figures_of_merit(summary: dict[str, Any]) -> dict[str, float]:
    """The summary of a run flattened to named numbers (None becomes NaN).

    Per axis ``z.peak_error_after_0.1s`` …, per leg ``leg1.peak_current`` …, the worst leg
    ``legs.peak_current`` (``legs.margin_to_stroke_ends`` is the smallest), ``max_fk_residual``,
    per status bit ``events.saturation_fault.time`` …, ``fault.time`` and ``fault.status`` (the bits that started
    the stop; NaN without a fault), and ``stop.verified``: 1 where a run that had to end parked (after a
    fault, or asked to park) was seen parked, 0 where it was not, NaN where it had not to.
    """

    def number(value: Any) -> float:
        return math.nan if value is None else float(value)

    out: dict[str, float] = {}
    for axis, errors in summary["axes"].items():
        for name, value in errors.items():
            out[f"{axis}.{name}"] = number(value)
    legs = summary["legs"]
    for leg, demands in legs.items():
        for name, value in demands.items():
            if name == "length_range":
                out[f"{leg}.length_min"], out[f"{leg}.length_max"] = map(float, value)
            else:
                out[f"{leg}.{name}"] = number(value)
    for name in ("peak_force", "peak_current", "peak_voltage", "stroke_used"):
        out[f"legs.{name}"] = max(float(d[name]) for d in legs.values())
    out["legs.margin_to_stroke_ends"] = min(float(d["margin_to_stroke_ends"]) for d in legs.values())
    out["max_fk_residual"] = number(summary["max_fk_residual"])
    for name, event in summary["events"].items():
        for what in ("first", "periods", "time"):
            out[f"events.{name}.{what}"] = number(event[what])
    fault = summary["fault"]
    out["fault.time"] = number(fault["time"]) if fault else math.nan
    out["fault.status"] = float(sum(STATUS_BITS[name] for name in fault["status"])) if fault else math.nan
    out["stop.verified"] = float(summary["parked"]) if fault or summary.get("park") else math.nan
    return out


# the figures of merit every sweep keeps, whatever its metrics: a stop not verified parked is the command's exit 3
SAFETY_METRICS = ("fault.time", "fault.status", "stop.verified")


# -- the sweep file ---------------------------------------------------------------------------


def load(path: str | Path) -> Sweep:
    """Read a sweep file; errors name the file and the key."""
    path = Path(path)
    try:
        data = tomllib.loads(files.read_text(path, MAX_FILE_BYTES))  # regular UTF-8 files only
    except OSError as error:
        raise SweepError(f"{path}: cannot read: {error.strerror}") from None
    except tomllib.TOMLDecodeError as error:
        raise SweepError(f"{path}: not valid TOML: {error}") from None
    return from_dict(data, source=str(path), folder=path.parent)


def from_dict(data: dict[str, Any], source: str = "<sweep>", folder: Path | None = None) -> Sweep:
    """Build a sweep from the mapping of a sweep file; a base file is found relative to ``folder``."""
    try:
        return _from_dict(data, folder or Path.cwd(), source)
    except (SweepError, ParameterError, WorkspaceError) as error:
        text = str(error)
        raise SweepError(text if text.startswith(source) else f"{source}: {text}") from None


def _from_dict(data: dict[str, Any], folder: Path, source: str) -> Sweep:
    _unknown("", data, TOP_KEYS)
    head = _table(data, "sweep")
    _unknown("sweep", head, SWEEP_KEYS)
    base = _base(head.get("base", "paper"), folder)
    seed, samples = head.get("seed", 0), head.get("samples", 1)
    for key, value in (("seed", seed), ("samples", samples)):
        if isinstance(value, bool) or not isinstance(value, int) or value < (key == "samples"):
            raise SweepError(f"sweep.{key}: must be an integer >= {int(key == 'samples')}, got {value!r}")
    if samples > MAX_RUNS or seed >= 2**63:
        raise SweepError(f"sweep.{'samples' if samples > MAX_RUNS else 'seed'}: too large (at most {MAX_RUNS} runs)")
    scenario = _scenario(_table(data, "scenario"))
    flight = _flight(scenario, folder)
    plant = _table(data, "plant")
    _unknown("plant", plant, {"grid", "random"})
    grid = [_axis("grid", k, v, base, False) for k, v in _table(data, "grid").items()]
    grid += [_axis("plant.grid", k, v, base, True) for k, v in _table(plant, "grid", "plant.").items()]
    random = [_axis("random", k, v, base, False) for k, v in _table(data, "random").items()]
    random += [_axis("plant.random", k, v, base, True) for k, v in _table(plant, "random", "plant.").items()]
    runs = math.prod(len(a.values) for a in grid) * samples  # exact integers: 10^16 is not refused late
    if runs > MAX_RUNS:
        sizes = " x ".join([str(len(a.values)) for a in grid] + ([f"{samples} samples"] if samples > 1 else []))
        raise SweepError(f"sweep: {sizes} = {runs} runs, more than {MAX_RUNS}; split the sweep")
    if not random and samples > 1:
        raise SweepError(f"sweep.samples: {samples} samples of a sweep without [random] draws would repeat each run")
    columns = [a.column for a in grid + random]
    for column in columns:
        if columns.count(column) > 1:
            raise SweepError(f"{column}: varied twice")
    sweep = Sweep(
        base=base, scenario=scenario, grid=tuple(grid), random=tuple(random), seed=seed, samples=samples, flight=flight
    )
    names = tuple(figures_of_merit(_trial(sweep)).keys())
    metrics = _patterns("sweep.metrics", head.get("metrics", list(DEFAULT_METRICS)), names)
    chosen = tuple(n for n in names if any(fnmatch.fnmatchcase(n, p) for p in metrics))
    plot = _patterns("sweep.plot", head.get("plot", list(chosen[:4])), chosen)
    shown = tuple(dict.fromkeys(n for p in plot for n in chosen if fnmatch.fnmatchcase(n, p)))
    chosen += tuple(n for n in SAFETY_METRICS if n not in chosen)
    return dataclasses.replace(sweep, metrics=tuple(metrics), plot=shown, source=source, metric_names=chosen)


def _table(data: dict[str, Any], name: str, prefix: str = "") -> dict[str, Any]:
    table = data.get(name, {})
    if not isinstance(table, dict):
        raise SweepError(f"{prefix}{name}: must be a table [{prefix}{name}], got {table!r}")
    return table


def _unknown(section: str, table: dict[str, Any], allowed: set[str]) -> None:
    import difflib

    for key in table:
        if key not in allowed:
            match = difflib.get_close_matches(key, sorted(allowed), n=1, cutoff=0.6)
            hint = f" (did you mean {match[0]!r}?)" if match else f"; expected {', '.join(sorted(allowed))}"
            raise SweepError(f"{section + '.' if section else ''}{key}: unknown key{hint}")


def _base(base: Any, folder: Path) -> Params:
    if not isinstance(base, str) or not base:
        raise SweepError(f"sweep.base: must be a preset name or a parameter file, got {base!r}")
    if base in preset_names():
        return Params.preset(base)
    path = Path(base) if Path(base).is_absolute() else folder / base
    if not path.exists() and not base.endswith(".toml"):
        raise SweepError(f"sweep.base: {base!r} is neither a preset ({', '.join(preset_names())}) nor a file")
    return Params.from_toml(path)


def _scenario(table: dict[str, Any]) -> dict[str, Any]:
    _unknown("scenario", table, set(SCENARIO_KEYS))
    out: dict[str, Any] = {"name": "paper"} if "flight" in table else {"name": "paper", "duration": 10.0}
    for key, value in table.items():
        kind = SCENARIO_KEYS[key]
        ok = isinstance(value, bool) if kind is bool else isinstance(value, kind) and not isinstance(value, bool)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value, ok = float(value), True
        if not ok or (kind is float and not math.isfinite(value)):
            raise SweepError(f"scenario.{key}: must be {kind.__name__}, got {value!r}")
        out[key] = value
    if "flight" in out:
        if "name" in table and table["name"] != "cued":
            raise SweepError(f"scenario.name: a flight is cued, name = 'cued' (or none), got {table['name']!r}")
        out["name"] = "cued"
    elif out["name"] == "cued":
        raise SweepError("scenario.flight: missing: a cued scenario needs the flight's CSV file")
    if out["name"] in ("paper", "cued"):
        for key in STEP_ONLY:
            if key in table:
                raise SweepError(f"scenario.{key}: the {out['name']} scenario has none (only step, ramp or sine)")
    return out


def _flight(scenario: dict[str, Any], folder: Path) -> Any:
    """The flight record of a cued scenario, read on the client: workers need no file."""
    if "flight" not in scenario:
        return None
    path = Path(scenario["flight"])
    try:
        return read_csv(path if path.is_absolute() else folder / path)
    except FlightError as error:
        raise SweepError(f"scenario.flight: {error}") from None


def _trial(sweep: Sweep) -> dict[str, Any]:
    """A few control periods of the base run: checks the scenario and names the figures of merit."""
    periods = 4 / sweep.base.control.rate_hz
    try:
        return _simulate(sweep, sweep.base, None, duration=periods).summary()
    except (TypeError, ValueError) as error:
        if isinstance(error, (ParameterError, WorkspaceError)):
            raise
        raise SweepError(f"scenario: {error}") from None


def _axis(section: str, key: Any, spec: Any, base: Params, plant: bool) -> Axis:
    where = f"{section}.{key!r}" if "." in str(key) else f"{section}.{key}"
    name, index = _split(str(key))
    try:
        value = base.get(name)
    except AttributeError:
        import difflib

        keys = [f"{s}.{k}" for s, t in base.to_dict().items() if isinstance(t, dict) for k in t]
        match = difflib.get_close_matches(name, keys, n=1, cutoff=0.6)
        hint = f" (did you mean {match[0]!r}?)" if match else ""
        raise SweepError(f"{where}: unknown parameter key {name!r}{hint}") from None
    shape = np.shape(value)
    if len(index) != len(shape):
        what = {0: "a number", 1: "a vector", 2: "a matrix"}[len(shape)]
        example = name + "[0]" * len(shape)
        hint = f": vary one element, e.g. '{example}'" if shape else ""
        raise SweepError(f"{where}: {name} is {what}{hint}")
    for k, size in zip(index, shape):
        if k >= size:
            raise SweepError(f"{where}: {name} has {size} components, no [{k}]")
    if isinstance(spec, list):
        spec = {"values": spec}
    if not isinstance(spec, dict):
        raise SweepError(f"{where}: expected a list of values or a table, got {spec!r}")
    spec = dict(spec)
    mode = spec.pop("mode", "absolute")
    if mode not in ("absolute", "relative", "offset"):
        raise SweepError(f"{where}.mode: must be 'absolute', 'relative' or 'offset', got {mode!r}")
    clip = spec.pop("clip", None)
    if clip is not None:
        clip = _numbers(f"{where}.clip", clip, 2)
        if not clip[0] < clip[1]:
            raise SweepError(f"{where}.clip: must be [low, high] with low < high, got {list(clip)}")
    if section.endswith("grid"):
        if clip is not None:
            raise SweepError(f"{where}.clip: only random draws are clipped")
        values = _grid_values(where, spec)
        return Axis(key=str(key), plant=plant, mode=mode, values=values)
    _unknown(where, spec, {"uniform", "normal"})
    if len(spec) != 1:
        raise SweepError(f"{where}: give one distribution: uniform = [low, high] or normal = [mean, std]")
    ((distribution, arguments),) = spec.items()
    a, b = _numbers(f"{where}.{distribution}", arguments, 2)
    if distribution == "uniform" and not a < b:
        raise SweepError(f"{where}.uniform: must be [low, high] with low < high, got {[a, b]}")
    if distribution == "normal" and not b >= 0:
        raise SweepError(f"{where}.normal: must be [mean, std] with std >= 0, got {[a, b]}")
    return Axis(key=str(key), plant=plant, mode=mode, distribution=distribution, arguments=(a, b), clip=clip)


def _grid_values(where: str, spec: dict[str, Any]) -> tuple[float, ...]:
    if "values" in spec:
        _unknown(where, spec, {"values"})
        values = spec["values"]
        if not isinstance(values, list) or not values or len(values) > MAX_RUNS:
            raise SweepError(f"{where}: must be a non-empty list of at most {MAX_RUNS} numbers, got {len(values)}")
        return _numbers(where, values, len(values))
    _unknown(where, spec, {"start", "stop", "num", "spacing"})
    for name in ("start", "stop", "num"):
        if name not in spec:
            raise SweepError(f"{where}.{name}: missing (a grid is values = [...] or start, stop, num)")
    start, stop = _numbers(where, [spec["start"], spec["stop"]], 2)
    num, spacing = spec["num"], spec.get("spacing", "linear")
    if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_RUNS:
        raise SweepError(f"{where}.num: must be an integer from 1 to {MAX_RUNS}, got {num!r}")
    if spacing not in ("linear", "log"):
        raise SweepError(f"{where}.spacing: must be 'linear' or 'log', got {spacing!r}")
    if spacing == "log":
        if not (start > 0 and stop > 0):
            raise SweepError(f"{where}: a log grid needs start and stop > 0, got {start}, {stop}")
        return tuple(float(v) for v in np.geomspace(start, stop, num))
    return tuple(float(v) for v in np.linspace(start, stop, num))


def _numbers(where: str, values: Any, count: int) -> tuple[float, ...]:
    if not isinstance(values, list) or len(values) != count:
        raise SweepError(f"{where}: must be a list of {count} numbers, got {values!r}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SweepError(f"{where}: must be finite numbers, got {v!r}")
    return tuple(float(v) for v in values)


def _patterns(where: str, patterns: Any, names: Sequence[str]) -> list[str]:
    if not isinstance(patterns, list) or not all(isinstance(p, str) for p in patterns):
        raise SweepError(f"{where}: must be a list of names or patterns, got {patterns!r}")
    for pattern in patterns:
        if not any(fnmatch.fnmatchcase(n, pattern) for n in names):
            import difflib

            match = difflib.get_close_matches(pattern, list(names), n=1, cutoff=0.6)
            hint = f" (did you mean {match[0]!r}?)" if match else "; see docs/sweeps.md for the names"
            raise SweepError(f"{where}: {pattern!r} matches no figure of merit{hint}")
    return patterns


# -- running ----------------------------------------------------------------------------------


@dataclass
class Outcome:
    """The rows of a sweep, keyed by run index, and how the sweep ran."""

    rows: dict[int, dict[str, Any]]
    wall: float = 0.0  # s, from the first submission to the last result
    busy: float = 0.0  # s, the time spent inside the chunks (all workers)
    slots: int = 1  # threads (local) or worker threads (Dask) that ran the chunks
    tasks: int = 0
    chunk: int = 1
    engine: str = "threads"

    @property
    def overhead(self) -> float:
        """The share of the slots' wall time not spent running chunks: scheduling, transfer, idling."""
        available = self.wall * self.slots
        return 1.0 - self.busy / available if self.tasks and available > 0 else 0.0


def run_chunk(sweep: Sweep, runs: Sequence[int]) -> tuple[list[dict[str, Any]], float]:
    """The rows of ``runs`` and the seconds they took; the task that workers run."""
    start = time.perf_counter()
    rows = [sweep.run(k) for k in runs]
    return rows, time.perf_counter() - start


def seconds_per_run(sweep: Sweep) -> float:
    """A rough cost of one run on one core: 2.7 µs per control period plus the set-up (measured here)."""
    periods = sweep.scenario["duration"] * sweep.base.control.rate_hz * sweep.base.simulation.substeps
    return 2.7e-6 * periods + 3e-3


def chunk_size(runs: int, slots: int, per_run: float, *, target: float = 0.5) -> int:
    """Runs per task: about ``target`` seconds of work, and at least 4 tasks per slot to balance."""
    balanced = max(1, math.ceil(runs / (4 * slots)))
    return max(1, min(balanced, round(target / per_run)))


def execute(
    sweep: Sweep,
    runs: Iterable[int] | None = None,
    *,
    scheduler: Any = None,
    workers: int | None = None,
    chunk: int | None = None,
    progress: bool = True,
    on_chunk: Callable[[list[dict[str, Any]]], None] | None = None,
    resumed: int = 0,
) -> Outcome:
    """Run a sweep's runs (default all) on local threads, or on Dask with ``scheduler``.

    Parameters
    ----------
    sweep : Sweep
        The sweep (``load``).
    runs : iterable of int, optional
        The run indices to do, in the order to submit them; default all.
    scheduler : str or distributed.Client, optional
        ``tcp://HOST:PORT`` of a Dask scheduler, or a connected client; default local threads.
    workers : int, optional
        Local threads (default: all cores); ignored with a scheduler.
    chunk : int, optional
        Runs per task; default from ``chunk_size``.
    progress : bool
        A progress bar on stderr.
    on_chunk : callable, optional
        Called with the rows of each finished chunk, in the order they finish (e.g. to save them).
    resumed : int
        Runs already done (a resumed sweep's): the progress bar counts from there.
    """
    if not isinstance(sweep, Sweep):
        raise TypeError(f"sweep: expected a sweep.Sweep, got {type(sweep).__name__}")
    for name, value in (("workers", workers), ("chunk", chunk)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
    todo = list(range(sweep.runs) if runs is None else runs)
    for run in todo:
        if isinstance(run, bool) or not isinstance(run, (int, np.integer)) or not 0 <= run < sweep.runs:
            raise ValueError(f"runs: {run!r} is not a run of 0..{sweep.runs - 1}")
    if scheduler is None:
        slots = workers or os.cpu_count() or 1
        size = chunk or max(1, min(32, math.ceil(len(todo) / (8 * slots))))
        chunks = [todo[k : k + size] for k in range(0, len(todo), size)]
        outcome = Outcome(rows={}, slots=slots, tasks=len(chunks), chunk=size, engine="threads")
        pool = ThreadPoolExecutor(max_workers=slots)
        try:
            start = time.perf_counter()
            futures = [pool.submit(run_chunk, sweep, c) for c in chunks]
            _collect(as_completed(futures), outcome, len(todo), progress, on_chunk, resumed)
            outcome.wall = time.perf_counter() - start
        finally:  # on Ctrl-C: finish the chunks in flight (their rows are saved), start no other
            pool.shutdown(wait=True, cancel_futures=True)
        return outcome
    return _execute_dask(sweep, todo, scheduler, chunk, progress, on_chunk, resumed)


def _execute_dask(sweep, todo, scheduler, chunk, progress, on_chunk, resumed=0) -> Outcome:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise SweepError("--scheduler needs Dask: pip install 'motionbase[cluster]'") from None
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        slots = max(1, sum(client.nthreads().values()))
        size = chunk or chunk_size(len(todo), slots, seconds_per_run(sweep))
        chunks = [todo[k : k + size] for k in range(0, len(todo), size)]
        outcome = Outcome(rows={}, slots=slots, tasks=len(chunks), chunk=size, engine="dask")
        tag = sweep.fingerprint()
        start = time.perf_counter()
        futures = [client.submit(run_chunk, sweep, c, key=f"motionbase-sweep-{tag}-{c[0]}-{len(c)}") for c in chunks]
        _collect(dask_completed(futures), outcome, len(todo), progress, on_chunk, resumed)
        outcome.wall = time.perf_counter() - start
        for future in futures:
            future.release()
        return outcome
    finally:
        if client is not scheduler:
            client.close()


def _collect(finished: Iterable[Any], outcome: Outcome, total: int, progress: bool, on_chunk, resumed: int = 0) -> None:
    from tqdm import tqdm

    bar = tqdm(total=total + resumed, initial=resumed, disable=not progress, file=sys.stderr, unit="run", desc="sweep")
    with bar:
        for future in finished:
            rows, seconds = future.result()
            outcome.busy += seconds
            for row in rows:
                outcome.rows[row["run"]] = row  # keyed: a rerun chunk replaces itself
            if on_chunk is not None:
                on_chunk(rows)
            bar.update(len(rows))


# -- the table --------------------------------------------------------------------------------


def table(sweep: Sweep, rows: dict[int, dict[str, Any]]):
    """The rows as a pandas DataFrame sorted by run: run, seed, the varied keys, the metrics, error."""
    import pandas as pd

    missing = sorted(set(range(sweep.runs)) - set(rows))
    if missing:
        raise SweepError(f"{len(missing)} runs have no row, e.g. run {missing[0]}")
    ordered = [rows[k] for k in range(sweep.runs)]
    data: dict[str, Any] = {
        "run": np.arange(sweep.runs, dtype=np.int64),
        "seed": np.full(sweep.runs, sweep.seed, dtype=np.int64),
    }
    for column in sweep.columns + sweep.metric_names:
        data[column] = np.array([row[column] for row in ordered], dtype=np.float64)
    data["error"] = pd.array([row["error"] for row in ordered], dtype="string")
    return pd.DataFrame(data)


# SI units of the figures of merit (figures_of_merit), by the end of their name; an axis' errors by its axis
METRIC_UNITS = {
    "peak_force": "N",
    "peak_current": "A",
    "peak_voltage": "V",
    "stroke_used": "-",
    "margin_to_stroke_ends": "m",
    "length_min": "m",
    "length_max": "m",
    "periods": "-",
    "first": "s",
    "time": "s",
    "status": "-",
    "verified": "-",
}
AXIS_UNITS = dict(zip(POSE_NAMES, POSE_UNITS))
UNITLESS = ("run", "seed", "error")  # identifiers and the message: no unit in the CSV's header


def column_unit(name: str) -> str:
    """The SI unit of a table's column: a varied parameter key's (``plant.`` too) or a figure of merit's."""
    head, _, rest = name.partition(".")
    if head in AXIS_UNITS:
        return "-" if rest.endswith("_relative") else AXIS_UNITS[head]
    if name == "max_fk_residual":
        return "m"  # max |l(x̂) − l| of the controller's forward kinematics
    if head in ("events", "fault", "legs", "stop") or head.startswith("leg"):
        return METRIC_UNITS[name.rpartition(".")[2]]
    return unit_of(name.removeprefix("plant."))


# -- batch: perturbed payloads, the first sweep motionbase had -----------------------------------


def payload_batch(
    base: Params,
    runs: int,
    *,
    mass_spread: float,
    com_spread: float,
    duration: float = 1.0,
    start: str = "on-trajectory",
    seed: int = 0,
) -> Sweep:
    """Plants whose payload mass is scaled by N(1, mass_spread) and whose CoM moves by N(0, com_spread) m.

    The mass factor is clipped to 0.5–1.5; the controller keeps the nominal model.
    ``motionbase batch`` is this sweep.
    """
    if runs < 1:
        raise SweepError(f"runs must be >= 1, got {runs}")
    if not (math.isfinite(mass_spread) and math.isfinite(com_spread)) or mass_spread < 0 or com_spread < 0:
        raise SweepError(f"spreads must be finite and >= 0, got {mass_spread}, {com_spread}")
    data = {
        "sweep": {"seed": seed, "samples": runs, "metrics": ["*.peak_error_after_0.1s", "legs.*"]},
        "scenario": {"name": "paper", "duration": duration, "start": start},
        "plant": {
            "random": {
                "payload.mass": {"normal": [1.0, mass_spread], "mode": "relative", "clip": [0.5, 1.5]},
                **{f"payload.com_offset[{k}]": {"normal": [0.0, com_spread], "mode": "offset"} for k in range(3)},
            }
        },
    }
    sweep = from_dict(data, source="batch")
    return dataclasses.replace(sweep, base=base, metric_names=sweep.metric_names)


def connect(address: str) -> Any:
    """A Dask client of the scheduler at ``address``; a clear error where there is none."""
    try:
        from distributed import Client
    except ImportError:
        raise SweepError("--scheduler needs Dask: pip install 'motionbase[cluster]'") from None
    result: dict[str, Any] = {}

    def attempt() -> None:
        try:
            result["client"] = Client(address, timeout=CONNECT_TIMEOUT)
        except BaseException as error:  # noqa: BLE001 - reported below, in the caller's thread
            result["error"] = error

    # the connect and the handshake within CONNECT_TIMEOUT, whatever the server does (one that
    # accepts and says nothing would hold Client() longer than its own timeout)
    thread = threading.Thread(target=attempt, name="motionbase-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT + 0.5)
    if thread.is_alive() or not result:
        raise SweepError(
            f"--scheduler: no Dask scheduler answered at {address!r} "
            f"within {CONNECT_TIMEOUT:g} s (connect and handshake)"
        )
    if "error" in result:
        error = result["error"]
        raise SweepError(
            f"--scheduler: cannot reach a Dask scheduler at {address!r} within {CONNECT_TIMEOUT:g} s: "
            f"{type(error).__name__}: {str(error)[:200]}"
        ) from None
    return result["client"]
