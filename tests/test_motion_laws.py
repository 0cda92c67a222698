"""The motion laws libmb's loops share (src/libmb/mb_motion.h): one C implementation, which Python calls.

The governor, the live runner and the MPC's step call them in C; ``motionbase._kernels`` exposes
them as NumPy ufuncs, which ``washout.soft_limit``, ``CuedCommand.limit``, ``MpcCommand.command``
and the live session's offline ramp call. Each law against its closed form; then what sharing
them gives: the live runner's MPC axes, the MPC stepper's state and ``MpcCommand`` agree bit for
bit, and so do the runner's ramp and the offline one. tests/test_mb_motion.c checks the laws
Python does not call (the jerk window, the braking law, the clamp).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from motionbase import _kernels, _live
from motionbase.apps import live
from motionbase.apps.live import offline
from motionbase.core.params import Params
from motionbase.studies import flight, mpc
from tests.conftest import c_program

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def realistic() -> Params:
    return Params.preset("realistic")


# -- the laws ------------------------------------------------------------------------------------


def test_constant_jerk_is_the_cubic_and_its_derivatives(rng):
    x, v, a, j = rng.normal(size=(4, 2000))
    tau = rng.uniform(0.0, 0.1, 2000)
    X, V, A = _kernels.constant_jerk(x, v, a, j, tau)
    np.testing.assert_allclose(X, x + v * tau + a * tau**2 / 2 + j * tau**3 / 6, rtol=0, atol=1e-15)
    np.testing.assert_allclose(V, v + a * tau + j * tau**2 / 2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(A, a + j * tau, rtol=0, atol=1e-15)
    # a constant jerk's flow: tau1 then tau2 is tau1 + tau2
    half = _kernels.constant_jerk(*_kernels.constant_jerk(x, v, a, j, tau / 2), j, tau / 2)
    np.testing.assert_allclose(np.array(half), np.array([X, V, A]), rtol=0, atol=1e-15)
    # the rate and the acceleration are the pose's and the rate's derivatives in tau
    h = 1e-6
    plus, minus = _kernels.constant_jerk(x, v, a, j, tau + h), _kernels.constant_jerk(x, v, a, j, tau - h)
    np.testing.assert_allclose((plus[0] - minus[0]) / (2 * h), V, rtol=0, atol=1e-8)
    np.testing.assert_allclose((plus[1] - minus[1]) / (2 * h), A, rtol=0, atol=1e-8)


def test_the_laws_are_ufuncs():
    """Broadcast, cast to float64, out=: one pose against many times, integers in."""
    tau = np.arange(4)
    x, v, a = _kernels.constant_jerk(1, 2, 0, 0, tau)
    assert x.dtype == np.float64 and np.array_equal(x, 1 + 2 * tau) and np.array_equal(v, np.full(4, 2.0))
    out = np.empty(4)
    assert _kernels.ramp(tau / 3, out=out) is out and out[0] == 0.0 and out[-1] == 1.0
    y, _, _ = _kernels.soft_limit(np.zeros((5, 3)), np.array([-1.0, -2.0, -3.0]), np.array([1.0, 2.0, 3.0]), 0.5)
    assert y.shape == (5, 3)


def test_ramp_is_smooth_from_0_to_1():
    s = np.linspace(-0.5, 1.5, 20001)
    r = _kernels.ramp(s)
    inside = (s > 0) & (s < 1)
    np.testing.assert_allclose(r[inside], 3 * s[inside] ** 2 - 2 * s[inside] ** 3, rtol=0, atol=1e-15)
    assert np.all(r[s <= 0] == 0.0) and np.all(r[s >= 1] == 1.0)
    assert np.all(np.diff(r) >= 0)  # monotone
    np.testing.assert_allclose(_kernels.ramp(1 - s[inside]), 1 - r[inside], rtol=0, atol=1e-15)  # odd about 1/2
    h = 1e-7  # no step in the ramped input's rate: zero slope at both ends
    assert abs(_kernels.ramp(h) / h) < 1e-6 and abs((1 - _kernels.ramp(1 - h)) / h) < 1e-6


def test_the_limiter_on_a_motion_is_its_chain_rule():
    """soft_limit_motion: s(x), s'(x) ẋ, s''(x) ẋ² + s'(x) ẍ, the limiter's own derivatives; and along a motion
    that crosses the knee, the limited rate and acceleration are the limited pose's time derivatives."""
    low, high, knee = np.array([-0.2, -0.3, -0.25]), np.array([0.25, 0.3, 0.35]), 0.7
    t = np.linspace(0.0, 4.0, 40001)[:, None]
    w = np.array([1.3, 2.1, 0.7])
    x, xd, xdd = 0.6 * np.sin(w * t), 0.6 * w * np.cos(w * t), -0.6 * w**2 * np.sin(w * t)  # past the limits
    y, yd, ydd = _kernels.soft_limit_motion(x, xd, xdd, low, high, knee)
    s, slope, curvature = _kernels.soft_limit(x, low, high, knee)
    assert np.array_equal(y, s)
    assert np.array_equal(yd, slope * xd) and np.array_equal(ydd, curvature * xd * xd + slope * xdd)
    assert np.all((y > low) & (y < high)) and np.any(np.abs(x) > np.maximum(-low, high))  # limited
    dt = t[1, 0] - t[0, 0]

    def integral(rate: np.ndarray) -> np.ndarray:  # the trapezoids' running sum from t = 0
        return np.vstack([np.zeros(3), np.cumsum((rate[1:] + rate[:-1]) / 2 * dt, axis=0)])

    np.testing.assert_allclose(y - y[0], integral(yd), rtol=0, atol=1e-7)
    np.testing.assert_allclose(yd - yd[0], integral(ydd), rtol=0, atol=1e-6)


def test_motion_laws_in_c(libmb, tmp_path):
    """tests/test_mb_motion.c: the jerk window, the braking law's closed loop, the clamp (against libmb's archive;
    ``make sanitize`` passes its sanitized one)."""
    exe = c_program(libmb, [ROOT / "tests/test_mb_motion.c"], tmp_path / "test_mb_motion", [ROOT / "tests"])
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip().splitlines()[-1].endswith(" 0 failed")


# -- one law, so the C and Python sides agree bit for bit ----------------------------------------


def test_mpc_command_lands_on_the_steppers_next_state(realistic):
    """MpcCommand's cubic over a whole step from a grid point is the stepper's state at the next, bit for bit."""
    planner = mpc.Mpc.from_params(realistic)
    command = planner.run(flight.from_jsbsim("c172x", "scripts/c1723.xml", 6.0))
    grid, jerks, h = command.grid, command.jerks, 1.0 / command.rate
    landed = np.stack(_kernels.constant_jerk(grid[:-1, :, 0], grid[:-1, :, 1], grid[:-1, :, 2], jerks, h), axis=2)
    assert np.abs(jerks).max() > 0
    assert np.array_equal(landed, grid[1:])
    k = np.arange(len(jerks))
    assert np.array_equal(command.command(k * h).reshape(-1, 3, 3).transpose(0, 2, 1), grid[:-1])


def test_runner_axes_are_the_mpc_steppers_state(realistic):
    """The live runner in virtual time with its MPC, steps late at times: at every step boundary the runner's
    axes (its cued command there) are the state the stepper predicted for it, bit for bit; after a late step
    (the runner braked) the stepper's from the jerks the runner applied (:meth:`MpcStepper.applied`)."""
    settings = live.Settings(cueing="mpc", record_hz=1000.0)
    model = mpc.Mpc.from_params(realistic)
    every = live.mpc_grid(realistic, model)[0]
    runner, cue = live.make_runner(realistic, settings, model=model), live.MpcCue(model, every)
    late = {every * k for k in (20, 21, 45)}  # no jerks queued for these boundaries: the runner brakes
    predicted: dict[int, np.ndarray] = {}  # boundary period -> the stepper's state there
    chunks = []

    def run_to(period: int) -> None:
        while runner.period < period:
            runner.run_until(min(period, runner.period + every))
            for row in np.frombuffer(runner.drain_steps(), dtype=np.float64).reshape(-1, _live.STEP_WIDTH):
                boundary, jerks = cue.record(row)
                if boundary not in late:  # the stepper is now at the end of the step its jerks start
                    runner.push_jerks(boundary, *jerks)
                    predicted[boundary + every] = cue.stepper.state.copy()
            chunks.append(live.trace_rows(runner.drain()[0]))

    # JSBSim's take-off at 60 Hz, off the steps' grid
    times = np.arange(int(3.5 * 60)) / 60
    f, omega = flight.from_jsbsim("c172x", "scripts/c1723.xml", 4.0).at(times)
    inputs = live.cue_inputs(realistic, settings)
    for seq, (t, force, rate) in enumerate(zip(times, f, omega, strict=True), 1):
        period = 37 + int(round(t * realistic.control.rate_hz))
        run_to(period)
        assert runner.push(_live.INPUT, seq, period, *inputs(live.Sample(tuple(force), tuple(rate))))
    run_to(int(4.0 * realistic.control.rate_hz))
    rows = {int(row[0]): row for row in np.concatenate(chunks)}
    compared = [period for period in predicted if period in rows]
    for period in compared:
        axes = rows[period][4:13].reshape(3, 3).T  # the cued command at the boundary: per axis pose, rate, accel
        assert np.array_equal(axes, predicted[period]), (period, axes - predicted[period])
    assert len(compared) >= 70 and max(np.abs(predicted[period]).max() for period in compared) > 1e-3


def test_runner_ramp_is_the_offline_ramp(realistic):
    """The ramp the runner applied (the trace's column) is ``offline._ramp`` of its periods: mb_ramp on both sides."""
    settings = live.Settings(record_hz=1000.0, resume_ramp=0.5)
    runner = live.make_runner(realistic, settings)
    runner.push(_live.INPUT, 1, 0, 1.0, 0.5, -0.2, 0.1, 0.05)
    runner.run_until(int(1.0 * realistic.control.rate_hz))
    rows = live.trace_rows(runner.drain()[0])
    every = int(round(realistic.control.rate_hz / realistic.cueing.rate_hz))
    periods = rows[:, 0].astype(np.int64)
    grid = periods[periods % every == 0]
    ramp = rows[periods % every == 0, 3]  # the factor of the grid point's input: that of the next grid point
    expected = offline._ramp(grid + every, settings.resume_ramp * realistic.control.rate_hz)
    assert np.any((ramp > 0) & (ramp < 1)) and ramp[-1] == 1.0
    assert np.array_equal(ramp, expected)
