"""The complete plant against MuJoCo building it as a closed chain (benchmarks/mujoco_plant.py).

Both are driven alone with the same held voltages from the same moving states, 4th-order steps
(motionbase's Runge–Kutta–Nyström, MuJoCo's RK4) at the control period. MuJoCo's constraint
stabilization leaves the chain open by about τ² J̇ q̇ (benchmarks/bench_plant.py); with J̇ q̇
added to its reference acceleration (the diagnostic ``velocity_product``) the two must agree to
rounding of that gap, which checks the mapping of every body, friction law and motor; MuJoCo's
own model must stay within 1e-6.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from mujoco_plant import MuJoCoPlant  # noqa: E402

import motionbase as mb  # noqa: E402

STEPS = 500  # 50 ms at 10 kHz


def moving_states(params: mb.Params, plant: mb.Plant, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """States inside half the workspace, moving, with currents that accelerate them."""
    w = params.workspace
    low, high = np.array([w.heave[0], w.roll[0], w.pitch[0]]) / 2, np.array([w.heave[1], w.roll[1], w.pitch[1]]) / 2
    return [
        plant.state_for(rng.uniform(low, high), rng.uniform(-1, 1, 3) * [0.2, 0.5, 0.4], rng.uniform(-1, 1, 3) * 3)
        for _ in range(n)
    ]


def largest_differences(params: mb.Params, state: np.ndarray, v: np.ndarray, **options) -> tuple[np.ndarray, float]:
    """max |Δ| of [x, ẋ, i] over STEPS periods, and the largest current (A) on the way."""
    plant = mb.Plant(params)
    peer = MuJoCoPlant(params, **options)
    peer.set_state(state)
    h = 1 / params.control.rate_hz
    worst, peak = np.zeros(9), 0.0
    for _ in range(STEPS):
        state = plant.step(state, v, h)
        peer.step(v)
        worst = np.maximum(worst, np.abs(peer.state() - state))
        peak = max(peak, float(np.abs(state[6:9]).max()))
    return worst, peak


@pytest.mark.slow
@pytest.mark.parametrize("limited", [False, True], ids=["paper", "750V-150A"])
def test_plant_agrees_with_mujoco(params, plant, limited):
    if limited:
        params = params.replace(**{"limits.voltage": 750.0, "limits.current": 150.0})
    rng = np.random.default_rng(14)
    for state in moving_states(params, plant, rng, 2):
        legs = plant.outputs(state, np.zeros(3))[1]
        # the voltage that holds the currents, plus a random drive that clips at the limit
        v = params.motor.resistance * state[6:9] + params.motor.back_emf * params.motor.screw_ratio * legs
        v = v + rng.uniform(-1, 1, 3) * 800.0
        exact, peak = largest_differences(params, state, v, velocity_product=True)
        print(f"with J̇q̇: max |Δx| {exact[:3].max():.1e}, |Δi| {exact[6:].max():.1e} A of {peak:.3g} A")
        assert exact[:3].max() < 1e-8  # m, rad: measured 1e-10 to 1.3e-9
        assert exact[6:].max() < 1e-6 * peak  # measured up to 2.8e-7 of the peak
        ours, _ = largest_differences(params, state, v)
        print(f"MuJoCo's model: max |Δx| {ours[:3].max():.1e}")
        assert ours[:3].max() < 1e-7  # the chain's gap τ² J̇ q̇, 1e-8 m per m/s² at τ = 1e-4 s: measured 2e-9 to 8e-9
