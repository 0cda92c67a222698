"""The closed loop: the model-based controller (Fig. 2) on the complete plant (section 4).

The loop runs in C (``_kernels.Model.simulate``): per control period the sensors read the
leg lengths and rates, the controller step turns them and the command into three voltages,
held over the period (zero-order hold) while the plant advances by ``substeps`` RK4 steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motionbase.controller import DERIVATIVES, choose, initial_state, kernel_name
from motionbase.params import Params
from motionbase.platform import Plant, Platform
from motionbase.scenarios import AXES, Command, make

STARTS = ("neutral", "on-trajectory")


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
    params: Params
    scenario: Command
    controller: str
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = x_c − x."""
        return self.x_cmd - self.x

    def summary(self) -> dict[str, Any]:
        """Errors per axis and actuator demands per leg (see ``docs/simulation.md``)."""
        e = np.abs(self.error)
        at = {s: int(np.searchsorted(self.t, s - 1e-12)) for s in (0.1, 0.3)}
        axes = {}
        for k, axis in enumerate(AXES):
            after = {s: e[at[s] :, k] for s in at}
            axes[axis] = {
                "initial_error": float(e[0, k]),
                "error_at_0.1s": float(e[at[0.1], k]) if at[0.1] < len(e) else None,
                "error_at_0.1s_relative": float(e[at[0.1], k] / e[0, k]) if e[0, k] > 0 and at[0.1] < len(e) else None,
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
        }


def simulate(
    params: Params,
    scenario: str | Command = "paper",
    *,
    space: str | None = None,
    controller: str = "computed-torque",
    filter_hz: float | None = None,
    derivatives: str = "filter",
    start: str = "neutral",
    duration: float = 10.0,
    rate_hz: float | None = None,
    substeps: int | None = None,
    plant_params: Params | None = None,
    **scenario_options: Any,
) -> Result:
    """Simulate the closed loop and return its arrays.

    Parameters
    ----------
    params : Params
        The platform; ``filter_hz``, ``rate_hz`` and ``substeps`` override its values.
    scenario : str or Scenario
        ``"paper"`` (eq. 14), ``"step"``, ``"ramp"``, ``"sine"`` (with ``axis=``,
        ``amplitude=``, ``frequency=``), or any command (``scenarios.Command``).
    space : {"operational", "joint"}, optional
        Where the computed-torque controller closes the loop (Fig. 2a or 2b); default
        operational. The PD baseline works in joint space.
    controller : {"computed-torque", "pd"}
        The model-based controller of the paper, or a linear PD designed at neutral.
    derivatives : {"filter", "exact"}
        Command derivatives from the derivative filter H(s) = ω_f s/(s + ω_f), or exact.
    start : {"neutral", "on-trajectory"}
        At rest in the neutral pose holding itself (the paper), or on the command.
    duration : float
        Seconds.
    plant_params : Params, optional
        A plant that differs from the controller's model (e.g. another payload); default
        ``params``. The control settings (rate, filter) are always ``params``'.
    """
    kind = kernel_name(controller, space)
    choose("derivatives", derivatives, DERIVATIVES)
    choose("start", start, STARTS)
    space = "joint" if kind == "pd" else kind
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    changes = {"control.filter_hz": filter_hz, "control.rate_hz": rate_hz, "simulation.substeps": substeps}
    changes = {k: v for k, v in changes.items() if v is not None}
    if changes:
        params = params.replace(**changes)
    command = make(scenario, params, **scenario_options) if isinstance(scenario, str) else scenario

    rate = params.control.rate_hz
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    commands = command.command(t)
    platform, plant = Platform(params), Plant(params if plant_params is None else plant_params)
    x_c0, xd_c0, xdd_c0 = commands[0, :3], commands[0, 3:6], commands[0, 6:9]
    if start == "neutral":
        state = plant.equilibrium(np.zeros(3))
    else:
        state = plant.state_for(x_c0, xd_c0, xdd_c0)
    previous = command.command(np.array([-1 / rate]))[0] if start == "on-trajectory" else commands[0]
    cstate = initial_state(platform, kind, state[:3], state[3:6], previous, on_trajectory=start == "on-trajectory")
    run = platform._model.simulate(
        kind, state, cstate, commands, derivatives == "filter", params.simulation.substeps, plant._model
    )
    s, info = run["state"], run["info"]
    return Result(
        t=t,
        x=s[:, :3],
        xd=s[:, 3:6],
        x_cmd=commands[:, :3],
        l=run["lengths"],
        ld=run["rates"],
        F_a=run["force"],
        i=s[:, 6:9],
        v=run["voltage"],
        x_hat=info[:, :3],
        fk_residual=info[:, 9],
        params=params,
        scenario=command,
        controller=f"{controller} ({space} space)" if controller == "computed-torque" else "pd (joint space)",
        settings={
            "derivatives": derivatives,
            "start": start,
            "filter_hz": params.control.filter_hz,
            "rate_hz": rate,
            "substeps": params.simulation.substeps,
        },
    )
