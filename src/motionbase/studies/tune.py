"""The washout tuned to flights and a platform: a search over its scales, limits and breaks on the command alone.

:func:`tune` minimises :func:`objective` (the felt error relative to a fixed base's, with
penalties near the drives' and ``[safety]``'s limits) by Nelder–Mead, never a channel worse than
the default table's; :func:`compare` checks that in the closed loop (docs/cueing.md).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from motionbase.core.params import ParameterError, Params
from motionbase.core.platform import Platform
from motionbase.studies.flight import Flight
from motionbase.studies.score import CUED_CHANNELS, platform_perception, score, vehicle_perception
from motionbase.studies.washout import Washout

TUNED = (
    "heave_scale",
    "heave_limit",
    "heave_break",
    # not the rotation channel's keys: they are set against the OMCT's rotational target (docs/cueing.md,
    # "The rotation channel"), which is not in the tuner's cost, and on a flight whose rotation is not felt
    # the tuner undoes them
    "tilt_scale",
    "tilt_break",
    "tilt_max",
)
SEARCH_RATE_HZ = 200.0  # the tuner's grid for the filters (the result is filtered at [cueing] rate_hz)
DRIVE_MARGIN = 0.8  # the tuner keeps the inverse-dynamics voltage and current under 80 % of the limits
SAFETY_MARGIN = 0.9  # and the command's rate, acceleration and jerk under 90 % of [safety]


def evaluate_command(
    params: Params,
    flight: Flight,
    washout: Washout | None = None,
    vehicle: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, Any]:
    """Scores of the command alone (no closed loop) on the filters' grid: what the tuner minimises.

    ``vehicle`` is the vehicle's perception on that grid, when it is already known (the tuner
    computes it once, from the input at the full ``[cueing] rate_hz``).
    """
    washout = Washout.from_params(params) if washout is None else washout
    command = washout.run(flight)
    rate = command.rate
    t = np.arange(command.points) / rate
    rows, limited = command.command_and_limited(t)
    x, xd, xdd = rows[:, :3], rows[:, 3:6], rows[:, 6:9]
    if vehicle is None:
        vehicle = vehicle_perception(params, flight, t, rate)
    scores = score(vehicle, platform_perception(params, x, xd, xdd, rate), rate)
    i, v = Platform(params).motor_inverse_dynamics(x, xd, xdd)
    jerk = np.diff(xdd, axis=0) * rate  # only to compare with [safety] jerk, not part of the command
    bounds = np.array([params.safety.velocity, params.safety.acceleration, params.safety.jerk])
    peaks = np.array([np.max(np.abs(xd), axis=0), np.max(np.abs(xdd), axis=0), np.max(np.abs(jerk), axis=0)])
    return {
        "channels": scores,
        "peak_voltage": float(np.max(np.abs(v))),
        "peak_current": float(np.max(np.abs(i))),
        "limited_share": float(np.mean(limited)),
        "safety_use": (peaks / bounds).max(axis=1).tolist(),  # velocity, acceleration, jerk: largest over axes
    }


def objective(evaluation: dict[str, Any], params: Params) -> float:
    """The tuner's cost: Σ (perceived error / fixed base's)² over the cued channels, plus penalties.

    The penalties grow with the drives' peak voltage and current beyond 80 % of their limits
    (inverse dynamics of the command), with the command's rate, acceleration and jerk beyond
    90 % of ``[safety]`` (where the runtime's governor would take over) and with the share of time the
    workspace limiter acts.
    """
    # the governor's bounds, with a margin: it starts bounding a command that approaches them
    cost = 100.0 * sum(max(0.0, use / SAFETY_MARGIN - 1.0) ** 2 for use in evaluation["safety_use"])
    for name in CUED_CHANNELS:
        ch = evaluation["channels"][name]
        cost += (ch["rms_error_platform"] / max(ch["rms_error_fixed_base"], 0.1 * ch["threshold"])) ** 2
    lim = params.limits
    for peak, limit in ((evaluation["peak_voltage"], lim.voltage), (evaluation["peak_current"], lim.current)):
        if np.isfinite(limit):
            cost += 100.0 * max(0.0, peak / (DRIVE_MARGIN * limit) - 1.0) ** 2
    return cost + 10.0 * evaluation["limited_share"]


def _with_cueing(params: Params, **changes: Any) -> Params:
    """A copy of ``params`` with values of its ``[cueing]`` table changed (validated)."""
    return dataclasses.replace(params, cueing=dataclasses.replace(params.cueing, **changes))


def tune(
    params: Params,
    flights: Flight | Sequence[Flight],
    *,
    evaluations: int = 150,
    progress: Callable[[int, int, float], None] | None = None,
) -> tuple[Params, dict[str, Any]]:
    """Scales, limits and break frequencies that minimise :func:`objective` summed over ``flights``, from the preset's.

    Nelder–Mead (SciPy) on the logarithms of ``TUNED``, bounded to a factor 4 around the
    start (scales at most 1), on the command alone; a candidate that breaks a bound of
    :meth:`Washout.from_params` (the tilt's rate and acceleration thresholds, ``[safety]``,
    the usable tilt) costs 10⁶ per flight; the search filters on a grid of
    ``SEARCH_RATE_HZ``. Each flight's objective is its channels' felt error relative to its
    own fixed base, so a flight counts by how well it is cued, not by how strong its motion is.
    A channel felt worse than with the default table on any flight adds a penalty
    (:func:`_worse_than`). ``progress(done, total, best)`` is called after each evaluation. Returns the tuned
    parameters and a record of the search; ``on_bound`` names the parameters that end on a
    bound of the search (it would have gone further).
    """
    from scipy import optimize

    flights = [flights] if isinstance(flights, Flight) else list(flights)
    if not flights or not all(isinstance(f, Flight) for f in flights):
        raise TypeError("flights: expected a motionbase.studies.flight.Flight or a non-empty list of them")
    start = np.array([getattr(params.cueing, name) for name in TUNED], dtype=np.float64)
    start = np.maximum(start, 1e-3)
    low, high = np.log(start / 4), np.log(start * 4)
    for k, name in enumerate(TUNED):
        if name.endswith("_scale"):
            high[k] = min(high[k], 0.0)
    low, high = np.minimum(low, np.log(start)), np.maximum(high, np.log(start))

    def candidate(z: np.ndarray, **extra: float) -> Params:
        values = np.exp(np.clip(z, low, high))
        return _with_cueing(params, **{name: float(v) for name, v in zip(TUNED, values)}, **extra)

    # the search filters on a coarser grid; the input pre-filter (5 Hz) leaves nothing above it
    search_rate = min(params.cueing.rate_hz, SEARCH_RATE_HZ)
    every = int(round(params.cueing.rate_hz / search_rate))
    vehicles = []
    for flight in flights:
        steps = int(np.ceil(flight.duration * search_rate - 1e-9)) + 1  # the search grid's points
        fine = np.arange(every * (steps - 1) + 1) / params.cueing.rate_hz
        # the vehicle's perception from the input at the full rate, sampled on the search grid
        f_hat, omega_hat = vehicle_perception(params, flight, fine, params.cueing.rate_hz)
        vehicles.append((f_hat[::every], omega_hat[::every]))
    done, best = 0, np.inf
    default = candidate(np.log(start), rate_hz=search_rate)
    baselines = [evaluate_command(default, flight, vehicle=vehicle) for flight, vehicle in zip(flights, vehicles)]

    def cost(z: np.ndarray) -> float:
        nonlocal done, best
        try:
            trial = candidate(z, rate_hz=search_rate)
            total = 0.0
            for flight, vehicle, baseline in zip(flights, vehicles, baselines):
                evaluation = evaluate_command(trial, flight, vehicle=vehicle)
                total += objective(evaluation, trial) + _worse_than(evaluation, baseline)
        except ParameterError:
            total = 1e6 * len(flights)
        done, best = done + 1, min(best, total)
        if progress is not None:
            progress(done, evaluations + 1, best)  # the start's, then at most `evaluations` of the search
        return total

    initial = cost(np.log(start))
    found = optimize.minimize(
        cost,
        np.log(start),
        method="Nelder-Mead",
        bounds=list(zip(low, high)),
        options={
            "maxfev": evaluations,
            "xatol": 1e-3,
            "fatol": 1e-4,
            "initial_simplex": _simplex(np.log(start), low, high),
        },
    )
    z = np.clip(found.x, low, high)  # the best vertex: the start is the first simplex's, so never worse
    tuned = candidate(z)
    return tuned, {
        "flights": [flight.name for flight in flights],
        "evaluations": done,
        "objective_default": float(initial),
        "objective_tuned": float(found.fun),
        "values": {name: getattr(tuned.cueing, name) for name in TUNED},
        "bounds": {name: [float(np.exp(lo)), float(np.exp(hi))] for name, lo, hi in zip(TUNED, low, high)},
        "on_bound": [name for name, zk, lo, hi in zip(TUNED, z, low, high) if hi > lo and min(zk - lo, hi - zk) < 1e-6],
    }


WORSE_WEIGHT = 10.0  # the tuner's cost per unit of a channel's relative excess over the default's felt error


def _worse_than(evaluation: dict[str, Any], baseline: dict[str, Any]) -> float:
    """The tuner's penalty for channels felt worse than with the default table: w Σ max(0, (e − e_d) / e_d).

    e is a channel's felt error, e_d the default table's (at least a hundredth of the threshold:
    a channel the default feels nothing of). An ℓ1 (exact) penalty: beyond a finite weight its
    minimiser satisfies the constraint e ≤ e_d itself, where a quadratic one only approaches it
    (Nocedal & Wright, *Numerical Optimization*, 2nd ed. 2006, §17.2), so the search keeps to
    tables no worse than the default in any channel of any flight (on the command), the condition
    the closed loop then checks (:func:`compare`).
    """
    cost = 0.0
    for name in CUED_CHANNELS:
        ch, base = evaluation["channels"][name], baseline["channels"][name]
        floor = max(base["rms_error_platform"], 0.01 * base["threshold"])
        cost += WORSE_WEIGHT * max(0.0, (ch["rms_error_platform"] - base["rms_error_platform"]) / floor)
    return cost


def compare(default: list[dict[str, Any]], tuned: list[dict[str, Any]]) -> dict[str, Any]:
    """Default against tuned, per flight and cued channel, from the closed-loop summaries of :func:`cue`.

    Per flight and channel: the felt error's ratio to the fixed base with each table; the tuned
    table is ``accepted`` when no channel of any flight has a larger felt error than with the
    default (``worse`` lists those that have).
    """
    rows, worse = [], []
    for before, after in zip(default, tuned):
        for name in CUED_CHANNELS:
            a, b = before["channels"][name], after["channels"][name]
            rows.append(
                {
                    "flight": before["flight"],
                    "channel": name,
                    "default": a["ratio"],
                    "tuned": b["ratio"],
                    "fixed_base": a["rms_error_fixed_base"],
                }
            )
            if b["rms_error_platform"] > a["rms_error_platform"]:
                worse.append(f"{before['flight']} {name}")
    return {"channels": rows, "worse": worse, "accepted": not worse}


def _simplex(z0: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """A first simplex of steps of a factor 1.5 from the start, inward at the bounds."""
    step = np.log(1.5)
    simplex = [z0]
    for k in range(len(z0)):
        z = z0.copy()
        z[k] = z0[k] + step if z0[k] + step <= high[k] else z0[k] - step
        simplex.append(np.clip(z, low, high))
    return np.array(simplex)
