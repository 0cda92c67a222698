"""The plant integrator's accuracy on the paper scenario: step h against h/4 and h/16.

Two measures, both against the same plant integrated with more substeps per control
period (issue 14 asks for a reference at 4x the substeps):

- the plant alone, driven by the voltages of the closed-loop run, from its initial state:
  the integrator's own error, period by period;
- the closed loop, ``simulate(..., substeps=4)`` against the default: what a user sees.

The observed order of convergence, from h, h/4 and h/16 on the plant alone, shows which
scheme is running (about 4 for Runge–Kutta–Nyström 4 where the run is smooth, until the error
reaches rounding; less where it is not: docs/performance.md).
"""

from __future__ import annotations

import math

import numpy as np
from common import save

import motionbase as mb

HORIZON = 2.0  # s of the paper run driven open loop: its violent start and the first seconds of tracking


def plant_alone(params: mb.Params, voltages: np.ndarray, state: np.ndarray, substeps: int) -> np.ndarray:
    """Poses [z, φ, θ] at each period's start, the plant stepped ``substeps`` times per period."""
    plant = mb.Plant(params)
    h = 1 / params.control.rate_hz / substeps
    poses = np.empty((len(voltages), 3))
    for k, v in enumerate(voltages):
        poses[k] = state[:3]
        for _ in range(substeps):
            state = plant.step(state, v, h)
    return poses


def main() -> None:
    """Print both errors and the observed order; save them to results.json."""
    params = mb.Params.preset("paper")
    run = mb.simulate(params, "paper")
    n = int(round(HORIZON * params.control.rate_hz))
    start = np.concatenate([run.x[0], run.xd[0], run.i[0]])
    poses = {s: plant_alone(params, run.v[:n], start, s) for s in (1, 4, 16)}
    error_h = float(np.max(np.abs(poses[1] - poses[16])[:, 0]))
    error_h4 = float(np.max(np.abs(poses[4] - poses[16])[:, 0]))
    order = math.log(error_h / error_h4, 4) if error_h4 > 0 else math.inf
    angle_h = float(np.max(np.abs(poses[1] - poses[16])[:, 1:]))

    fine = mb.simulate(params, "paper", substeps=4)
    closed_heave = float(np.max(np.abs(run.x[:, 0] - fine.x[:, 0])))
    closed_angle = float(np.max(np.abs(run.x[:, 1:] - fine.x[:, 1:])))
    print(f"\nplant integrator accuracy, paper scenario (h = {1e6 / params.control.rate_hz:.0f} µs)")
    print(f"plant alone, first {HORIZON:g} s:   |z(h) - z(h/16)| <= {error_h:.3g} m, angles {angle_h:.3g} rad")
    print(f"                        |z(h/4) - z(h/16)| <= {error_h4:.3g} m, observed order {order:.2f}")
    print(f"closed loop, 10 s:      |z(h) - z(h/4)| <= {closed_heave:.3g} m, angles {closed_angle:.3g} rad")
    save(
        "accuracy",
        {
            "plant_alone_horizon_s": HORIZON,
            "plant_alone_heave_error_m": error_h,
            "plant_alone_angle_error_rad": angle_h,
            "plant_alone_heave_error_h4_m": error_h4,
            "observed_order": order,
            "closed_loop_heave_error_m": closed_heave,
            "closed_loop_angle_error_rad": closed_angle,
        },
    )


if __name__ == "__main__":
    main()
