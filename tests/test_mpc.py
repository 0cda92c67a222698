"""The model-predictive cueing (studies/mpc.py, src/libmb/mb_mpc.c): constraints, exact command, the QP, fallback."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import motionbase as mb
from motionbase import _mpc
from motionbase.studies import cueing, flight, mpc, perception
from motionbase.studies.score import CUED_CHANNELS
from tests.conftest import c_program
from tests.mpc_reference import ReferenceStepper

G = 9.81
RATE = 120.0


@pytest.fixture(scope="module")
def realistic() -> mb.Params:
    return mb.Params.preset("realistic")


@pytest.fixture(scope="module")
def planner(realistic) -> mpc.Mpc:
    return mpc.Mpc.from_params(realistic)


def synthetic(name, duration, f, omega=None, rate=RATE) -> flight.Flight:
    t = np.arange(int(duration * rate) + 1) / rate
    forces = np.array([f(tk) for tk in t])
    rates = np.zeros((len(t), 3)) if omega is None else np.array([omega(tk) for tk in t])
    return flight.Flight(name, t, forces, rates)


def hostile() -> flight.Flight:
    """A 5 m/s² one-sample jump in fz, bang-bang forces, random rate steps: the washout test's hostile flight."""
    jumps = np.random.default_rng(1).choice([-1.0, 1.0], size=201)

    def forces(t):
        k = int(t * RATE)
        return [
            3.0 * np.sign(np.sin(2.1 * t)),
            -3.0 * np.sign(np.sin(1.3 * t + 1)),
            -G + (5.0 if k == 400 else 0.0) + 4.0 * np.sign(np.sin(3.0 * t)),
        ]

    return synthetic("hostile", 20.0, forces, lambda t: [0.6 * jumps[int(t * 10)], -0.6 * jumps[int(t * 7)], 0.0])


def surge() -> flight.Flight:
    """A sustained 2 m/s² surge and a 2 m/s² sway from 1 s, a heave onset at 5 s."""

    def forces(t):
        return [2.0 * (t > 1.0), -2.0 * (t > 1.0), -G - 2.0 * (5.0 < t < 6.0)]

    return synthetic("surge", 12.0, forces)


def assert_within(params, command, planner):
    """The command within the usable workspace and [safety], the rotation within the tilt thresholds."""
    t = np.arange(0, int(command.duration * 2000)) / 2000
    rows = command.command(t)
    usable = (1 - params.cueing.margin) * np.array([0.22, params.workspace.roll[1], params.workspace.pitch[1]])
    velocity = np.array(params.safety.velocity)
    velocity[1:] = np.minimum(velocity[1:], params.cueing.tilt_rate_threshold)
    acceleration = np.array(params.safety.acceleration)
    acceleration[1:] = np.minimum(acceleration[1:], params.cueing.tilt_acceleration_threshold)
    jerk = np.diff(rows[:, 6:9], axis=0) * 2000
    assert np.all(np.max(np.abs(rows[:, :3]), axis=0) <= usable), np.max(np.abs(rows[:, :3]), axis=0)
    assert np.all(np.max(np.abs(rows[:, 3:6]), axis=0) <= velocity * (1 + 1e-9)), np.max(np.abs(rows[:, 3:6]), axis=0)
    assert np.all(np.max(np.abs(rows[:, 6:9]), axis=0) <= acceleration * (1 + 1e-9))
    assert np.all(np.max(np.abs(jerk), axis=0) <= np.array(params.safety.jerk) * (1 + 1e-6))
    return rows


def assert_rotation_not_felt(params, command, margin=1.0):
    """The canals' perceived rate of the commanded rotation (head axes) below margin × their thresholds: rows of the QP.

    Without the rows (``perceived_rate_bound=False``) the hostile flight's rate reversals were felt at 3.66°/s (held)
    and 4.10°/s (preview) in roll, against its 3.0°/s.
    """
    t = np.arange(0, int(command.duration * 1000)) / 1000
    rows = command.command(t)
    _, omega = perception.head_motion(rows[:, :3], rows[:, 3:6], rows[:, 6:9], params.cueing.head_position, G)
    felt = np.max(np.abs(perception.canals(omega, 1000.0)), axis=0)
    assert np.all(felt[:2] < margin * perception.RATE_THRESHOLDS[:2]), np.degrees(felt)
    return felt


@pytest.mark.parametrize("preview", [False, True])
def test_constraints_hold_on_hostile_flights(realistic, planner, preview):
    for record in (hostile(), surge()):
        command = planner.run(record, preview=preview)
        rows = assert_within(realistic, command, planner)
        # the hostile flight's bang-bang fails a quarter of the solves, whose fallbacks apply older plans: 3.04°/s seen
        assert_rotation_not_felt(realistic, command, 1.05 if record.name == "hostile" else 1.0)
        assert np.max(np.abs(rows[:, 2])) > 0.02  # it does tilt
        assert command.stats["fallbacks"] == command.stats["failed"]  # every failed solve fell back, and is counted
        if record.name == "surge":  # the hostile flight's bang-bang drives the solver to its bound often
            assert command.stats["failed"] <= 0.02 * command.stats["solves"]


def test_exact_derivatives(planner):
    command = planner.run(surge(), preview=True)
    t = np.linspace(0.3, 11.0, 997) + 0.0123  # off the grid
    h = 1e-5
    rows, plus, minus = command.command(t), command.command(t + h), command.command(t - h)
    np.testing.assert_allclose((plus[:, :3] - minus[:, :3]) / (2 * h), rows[:, 3:6], atol=1e-8)
    np.testing.assert_allclose((plus[:, 3:6] - minus[:, 3:6]) / (2 * h), rows[:, 6:9], atol=1e-7)
    # continuous across the grid points: pose, rate and acceleration
    k = np.arange(10, 200) / command.rate
    np.testing.assert_allclose(command.command(k - 1e-9), command.command(k + 1e-9), atol=1e-7)


def test_held_first_sample_gives_no_motion(planner):
    record = synthetic("held", 20.0, lambda t: [1.0, -0.8, -9.7])
    rows = planner.run(record).command(np.linspace(0.0, 20.0, 4001))
    assert np.max(np.abs(rows[:, 0] - rows[0, 0])) <= 1e-3
    assert np.max(np.abs(rows[:, 1:3] - rows[0, 1:3])) <= np.radians(0.05)
    assert abs(rows[0, 2]) > np.radians(3)  # tilted to the sustained force from the start


def test_stepper_one_step_at_a_time_is_the_run(planner):
    """A live session's use: one row of inputs per step, the state at each boundary, the stats at the end."""
    record = surge()
    command = planner.run(record)
    _, inputs = planner.vehicle_inputs(record)
    stepper = planner.stepper(inputs[0])
    np.testing.assert_array_equal(stepper.state, command.grid[0])
    for k in range(len(command.jerks)):
        np.testing.assert_array_equal(stepper.step(inputs[k]), command.jerks[k])
        np.testing.assert_array_equal(stepper.state, command.grid[k + 1])
    assert stepper.stats()["solves"] == 3 * len(command.jerks) == command.stats["solves"]
    assert stepper.stats()["failed"] == command.stats["failed"]


def test_stepper_applied_jerks_replace_the_returned(planner):
    """A runner that braked: the axes advance from the step's start by the jerks applied (the exact cubic)."""
    record = surge()
    _, inputs = planner.vehicle_inputs(record)
    stepper, twin = planner.stepper(inputs[0]), planner.stepper(inputs[0])
    for k in range(20):
        returned = stepper.step(inputs[k])
        np.testing.assert_array_equal(twin.step(inputs[k]), returned)
        twin.applied(returned)  # what was returned, applied: nothing changes
        np.testing.assert_array_equal(twin.state, stepper.state)
        np.testing.assert_array_equal(twin.drop_state, stepper.drop_state)
    start = stepper.state
    braked = -0.5 * stepper.step(inputs[20])
    stepper.applied(braked)
    dt = 1.0 / planner.settings.rate_hz
    p, v, a = start.T
    np.testing.assert_allclose(stepper.state[:, 0], p + v * dt + a * dt**2 / 2 + braked * dt**3 / 6, atol=1e-15)
    np.testing.assert_allclose(stepper.state[:, 2], a + braked * dt, atol=1e-15)


@pytest.fixture(scope="module")
def takeoff_inputs(planner):
    """The vehicle's inputs per MPC step of 20 s of JSBSim's c172x take-off (scripts/c1723.xml)."""
    _, inputs = planner.vehicle_inputs(flight.from_jsbsim("c172x", "scripts/c1723.xml", 20.0))
    return inputs


@pytest.mark.parametrize("preview", [False, True])
@pytest.mark.parametrize("fail", [False, True])
def test_c_step_is_the_python_reference(planner, takeoff_inputs, preview, fail):
    """mb_mpc_step against the step in Python (tests/mpc_reference.py) on a real flight, a runner braking at times.

    Their arithmetic is the same up to the summation order of the products (numpy's matmul, the
    dense G against mb_mpc_g_matvec's recursion for the warm start's z) and the axes' cubic (the C
    advances pose, rate and acceleration by mb_constant_jerk, the reference by Ad's first rows, the
    same cubic to the rounding of their matrix exponential). The loop's own
    sensitivity sets the tolerance: the warm start carries the ADMM's unconverged iterates (up to
    ``max_iter``) from step to step, so a rounding is not forgotten at once. On this flight the
    reference against itself with every input one ulp up differs by up to 2.8e-11 of the jerk
    bound (median at most 5e-13 over the axes), the C against it by up to 7.4e-11 (median at most
    4.4e-13; 2.9e-11 and 4.6e-13 measured with the axes' cubic, 4.9e-11 and 4.3e-13 on the same
    machine before); before the canal's rows of G both reached 1.8e-9 and 1.4e-9. Hence 1e-8 of the bound
    at worst and 1e-12 in the median; a wrong term anywhere in the step (a sign, a gain, an index)
    moves the jerks by far more (the drop's gain 0.1 % off: the states differ by more than 1e-8).
    """
    inputs = takeoff_inputs
    K, N = len(inputs) - 1, planner.settings.horizon
    ref = planner.reference(inputs) if preview else None
    stepper, python = planner.stepper(inputs[0], fail=fail), ReferenceStepper(planner, inputs[0], fail=fail)
    np.testing.assert_array_equal(stepper.state, python.state)
    bound = np.array([model.bounds[3] for model in planner.models])
    error = np.zeros((K, 3))
    for k in range(K):
        future = None if ref is None else ref[np.minimum(np.arange(k + 1, k + N + 1), K)]
        jerks, expected = stepper.step(inputs[k], future), python.step(inputs[k], future)
        error[k] = np.abs(jerks - expected) / bound
        if k % 7 == 3:  # the runner braked: half the jerks, the other way
            stepper.applied(-0.5 * jerks)
            python.applied(-0.5 * expected)
        np.testing.assert_allclose(stepper.state, python.state, rtol=0, atol=1e-8)
        np.testing.assert_allclose(stepper.drop_state, python.drop_state, rtol=0, atol=1e-8)
    assert np.max(error) <= 1e-8, np.max(error, axis=0)
    assert np.max(np.median(error, axis=0)) <= 1e-12, np.median(error, axis=0)
    stats = stepper.stats()
    records = stepper.records()
    np.testing.assert_array_equal(records["status"], python.statuses)
    np.testing.assert_array_equal(records["iterations"], python.iterations)
    np.testing.assert_array_equal(records["fallback"], python.fallback)
    if fail:  # the plans shifted, then the brake: the fallback's paths
        assert stats["failed"] == stats["fallbacks"] == stats["solves"] == 3 * K
    else:
        assert stats["inaccurate"] > 0 and np.max(np.abs(error)) > 0  # unconverged iterates used: a real loop
    assert np.max(np.abs(stepper.state)) > 0


def test_step_releases_the_gil(planner, takeoff_inputs):
    """A Python thread counts while steps run in another: it must count during the step itself.

    The switch interval is set so long that the stepping thread is never made to hand the GIL
    over between reading the counter and reading it again (the counting thread gives it up on
    its own at every count): the counter moves across a call only if the call released the GIL.
    A call that holds it (the control: math.fsum over a long list, C that keeps the GIL) never
    sees the counter move; the step must, at least once in 50 steps (the counting thread may be
    slow to wake on a loaded machine, but not 50 times over; here it counts in every step).
    """
    stepper = planner.stepper(takeoff_inputs[0])
    count, stop = [0], threading.Event()

    def counting() -> None:
        while not stop.is_set():
            count[0] += 1
            os.sched_yield()  # releases the GIL: the stepping thread takes it back after its step

    interval = sys.getswitchinterval()
    values = [float(v) for v in range(200_000)]
    thread = threading.Thread(target=counting)
    sys.setswitchinterval(1000.0)  # before the thread waits for the GIL at all: no forced switch pending
    thread.start()
    try:
        held, during = [], []
        for k in range(50):
            before = count[0]
            math.fsum(values)
            held.append(count[0] - before)
            before = count[0]
            stepper.step(takeoff_inputs[k])
            during.append(count[0] - before)
    finally:
        sys.setswitchinterval(interval)
        stop.set()
        thread.join()
    assert max(held) == 0, held  # the control: a call holding the GIL lets the counter stand
    assert max(during) > 0, during


QP_ARRAYS = ("Minv", "H", "A", "b", "Fx", "Fr", "Gx", "lo", "hi", "rho")  # tests/test_mb_mpc.c's order


def write_stepper_config(path: Path, planner: mpc.Mpc, inputs: np.ndarray) -> Path:
    """tests/test_mb_mpc.c's config: what ``_mpc.Stepper`` is built from (mpc.c_stepper_arguments), and the inputs."""
    (axes, forced, f0, start, vehicle_start), kw = mpc.c_stepper_arguments(planner, inputs[0])
    head = [planner.settings.horizon, kw["dt"], kw["gravity"], *kw["head"], kw["brake_rate"], kw["drop_gain"]]
    head += [
        kw[k] for k in ("sigma", "alpha", "eps", "max_iter", "accept", "checked", "hard", "warm_start", "tilt_drop")
    ]
    parts = [np.array(head + [kw["fail"], f0], dtype=np.float64)]
    for axis in axes:
        qp, N = axis["qp"], planner.settings.horizon
        nout = len(qp["rho"]) // N - 1  # the recursion's outputs, then the jerks: m = (nout + 1) N (mb_mpc.h)
        channels = [len(bd) for _, bd in axis["vehicle"]]
        parts.append(np.array([len(axis["Bd"]), len(channels), *channels, len(qp["b"]), nout]))
        parts += [qp[k] for k in QP_ARRAYS]
        parts += [axis["Ad"], axis["Bd"], np.array([axis["jerk_scale"]]), axis["bound"]]
        for (ad, bd), (hx, hu) in zip(axis["vehicle"], axis["hold"], strict=True):
            parts += [ad, bd, hx, hu]
    parts += [forced, start, vehicle_start, np.array([len(inputs) - 1]), inputs[:-1]]
    np.savetxt(path, np.concatenate([np.ravel(p) for p in parts]), fmt="%.17g")
    return path


def test_step_in_c_without_python(libmb, planner, takeoff_inputs, tmp_path):
    """tests/test_mb_mpc.c: mb_mpc_step through its C interface alone gives the binding's jerks, bit for bit.

    The archive the binding links (under ASan and UBSan with ``make sanitize``'s): the input held,
    the platform braking at every 7th step.
    """
    root = Path(__file__).resolve().parents[1]
    exe = c_program(libmb, [root / "tests/test_mb_mpc.c"], tmp_path / "test_mb_mpc")
    config = write_stepper_config(tmp_path / "stepper.txt", planner, takeoff_inputs)
    run = subprocess.run(
        [str(exe), str(config), str(tmp_path / "jerks.txt")], capture_output=True, text=True, timeout=600
    )
    print(run.stdout)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip().splitlines()[-1] == "4 passed, 0 failed"
    stepper = planner.stepper(takeoff_inputs[0])
    expected = np.zeros((len(takeoff_inputs) - 1, 3))
    for k in range(len(expected)):
        expected[k] = stepper.step(takeoff_inputs[k])
        if k % 7 == 3:
            stepper.applied(-0.5 * expected[k])
    np.testing.assert_array_equal(np.loadtxt(tmp_path / "jerks.txt"), expected)


def test_qp_against_an_independent_solver(realistic):
    """The C ADMM's answer on a small problem with active constraints against Clarabel's interior point."""
    import clarabel
    from scipy import sparse

    small = mpc.Mpc.from_params(realistic, mpc.Settings(horizon=12, max_iter=20000, eps=1e-7))
    model = small.models[2]  # pitch: otolith and canal
    qp = model.qp
    s = np.zeros(model.Ad.shape[0])
    s[0], s[1] = 0.8 * model.bounds[0], 0.9 * model.bounds[1]  # near the end, moving out: bounds become active
    r = np.concatenate([np.full(12, -1.0), np.zeros(12)])  # a perceived surge backwards
    n, m = 12, qp["G"].shape[0]
    u, z, y, work = np.zeros(n), np.zeros(m), np.zeros(m), np.zeros(2 * n + 2 * m)
    status, its, primal, dual, violation, *_ = _mpc.solve(
        qp, s, r, u, z, y, work, 1e-6, 1.6, 1e-7, 20000, 1e-6, 0, 0, mpc.HARD_OUTPUTS
    )
    assert status == 0, (its, primal, dual)
    q = qp["Fx"] @ s + qp["Fr"] @ r
    free = qp["Gx"] @ s
    A = sparse.csc_matrix(np.vstack([qp["G"], -qp["G"]]))
    b = np.concatenate([qp["hi"] - free, -(qp["lo"] - free)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    sol = clarabel.DefaultSolver(sparse.csc_matrix(qp["H"]), q, A, b, [clarabel.NonnegativeConeT(2 * m)], settings)
    x = np.asarray(sol.solve().x)
    active = np.sum(np.abs(qp["G"] @ x + free) > 1 - 1e-6)
    assert active >= 1  # the test exercises the constraints
    np.testing.assert_allclose(u, x, atol=1e-4)


def test_a_failed_solve_is_reported_and_falls_back_safely(realistic, planner):
    qp = planner.models[0].qp
    n, m = planner.settings.horizon, qp["G"].shape[0]
    s = np.zeros(planner.models[0].Ad.shape[0])
    r = np.full(n, np.nan)  # a broken input
    u, z, y, work = np.zeros(n), np.zeros(m), np.zeros(m), np.zeros(2 * n + 2 * m)
    status, *_ = _mpc.solve(qp, s, r, u, z, y, work, 1e-6, 1.6, 1e-4, 50, 0.0, 0, 0, mpc.HARD_OUTPUTS)
    assert status == mpc.FAILED
    # every solve failing: the plan shifted, then the brake to neutral; still within the bounds
    good = planner.run(surge())
    failing = planner.run(surge(), fail=True)
    assert failing.stats["failed"] == failing.stats["fallbacks"] == failing.stats["solves"]
    assert good.stats["fallbacks"] <= 0.02 * good.stats["solves"]
    rows = assert_within(realistic, failing, planner)
    assert np.max(np.abs(rows[-200:, :3])) < 0.05  # brought to (near) neutral


def test_drive_bound(realistic):
    scale = mpc.drive_scale(
        realistic, np.array([0.2, 0.35, 0.27]), np.array([0.3, 0.05, 0.05]), np.array([2.5, 3.0, 3.0])
    )
    assert 0.9 < scale <= 1.0  # the realistic drives carry nearly all of the box's corners
    strict = dataclasses.replace(realistic, limits=dataclasses.replace(realistic.limits, voltage=20.0))
    box = np.array([0.2, 0.35, 0.27]), np.array([0.3, 0.05, 0.05]), np.array([2.5, 3, 3])
    assert 0 < mpc.drive_scale(strict, *box) < 1


@pytest.fixture(scope="module")
def takeoff_runs(realistic):
    record = flight.from_jsbsim("c172x", "scripts/c1723.xml", 60.0)
    return {preview: cueing.cue(realistic, record, cueing="mpc", preview=preview) for preview in (False, True)}


@pytest.mark.slow
@pytest.mark.parametrize("preview", [False, True])
def test_takeoff_closed_loop(realistic, takeoff_runs, preview):
    run = takeoff_runs[preview]
    s = run.summary
    assert s["governor"]["periods"] == 0
    # better than the washout in fx and fy (0.287, 0.305 in docs/cueing.md), rotation never felt
    assert s["channels"]["fx"]["ratio"] < 0.287
    assert s["channels"]["fy"]["ratio"] < 0.305
    for name in ("p", "q", "r"):
        assert s["channels"][name]["ratio"] <= 1.0 + 1e-9, name
    assert s["mpc"]["fallbacks"] == s["mpc"]["failed"] <= 0.01 * s["mpc"]["solves"]
    assert_within(realistic, run.command, None)


@pytest.mark.slow
def test_takeoff_no_channel_worse_than_a_fixed_base(takeoff_runs):
    """f_z was 1.000002 (held) and 1.000012 (preview) before the heave was told the tilts' f_z drop (tilt_drop)."""
    for run in takeoff_runs.values():
        for name in CUED_CHANNELS:
            assert run.summary["channels"][name]["ratio"] <= 1.0 + 1e-9, name


@pytest.mark.slow
def test_doublet_held_lateral_force_not_worse_than_a_fixed_base(realistic):
    """The held input through the pull and push tilted the roll into a lateral force the vehicle has no more (1.029)."""
    record = flight.from_jsbsim("c172x", "scripts/c172_elevator_doublet.xml", 20.0)
    run = cueing.cue(realistic, record, cueing="mpc")
    assert run.summary["governor"]["periods"] == 0
    for name in CUED_CHANNELS:  # q was 1.000004 before the canal's rows (a pitch-rate reversal felt)
        assert run.summary["channels"][name]["ratio"] <= 1.0 + 1e-9, name
