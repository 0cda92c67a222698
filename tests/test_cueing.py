"""Motion cueing: washout filters, perception, known answers in the closed loop, JSBSim flights, the CLI."""

import json

import numpy as np
import pytest

import motionbase as mb
from motionbase.apps.cli import main
from motionbase.apps.cli.cue import format_scores
from motionbase.core.params import ParameterError
from motionbase.core.result import CSV_HEADER
from motionbase.outputs.cue_files import COMMANDS_HEADER, PERCEPTION_HEADER
from motionbase.studies import cueing, flight, perception
from motionbase.studies.flight import MOTION_CHANNELS
from motionbase.studies.score import CUED_CHANNELS, score
from motionbase.studies.tune import TUNED, _with_cueing, compare, tune
from motionbase.studies.washout import (
    BLOCK,
    Washout,
    command_bounds,
    hold_propagators,
    impulse_norms,
    soft_limit,
    tilt_bounds,
)

G = 9.81
RATE = 200.0  # Hz of the synthetic flights


@pytest.fixture(scope="module")
def realistic() -> mb.Params:
    return mb.Params.preset("realistic")


@pytest.fixture(scope="module")
def takeoff() -> flight.Flight:
    """JSBSim's c172x takeoff and climb (scripts/c1723.xml), the first 60 s."""
    return flight.from_jsbsim("c172x", "scripts/c1723.xml", 60.0)


def synthetic(name, duration, f, omega=None, rate=RATE, jitter=0.0, seed=0) -> flight.Flight:
    """A flight from functions of time, sampled at ``rate`` (irregularly with ``jitter``)."""
    t = np.arange(int(duration * rate) + 1) / rate
    if jitter:
        t[1:-1] += np.random.default_rng(seed).uniform(-jitter, jitter, len(t) - 2) / rate
    forces = np.array([f(tk) for tk in t])
    rates = np.zeros((len(t), 3)) if omega is None else np.array([omega(tk) for tk in t])
    return flight.Flight(name, t, forces, rates)


def smooth_step(t, start, rise):
    """0 before ``start``, 1 after ``start + rise``, a C¹ cosine ramp between."""
    s = np.clip((t - start) / rise, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


# -- filters and command ----------------------------------------------------------------------


def test_soft_limit_is_smooth_and_bounded():
    x = np.linspace(-3, 3, 60001)
    low, high = np.full_like(x, -1.0), np.full_like(x, 2.0)
    y, slope, curvature = soft_limit(x, low, high, 0.7)
    assert np.all(y > -1.0) and np.all(y < 2.0)
    inside = (x >= -0.7) & (x <= 1.4)
    assert np.array_equal(y[inside], x[inside])
    h = x[1] - x[0]
    assert np.allclose(np.gradient(y, h)[1:-1], slope[1:-1], atol=1e-6)
    # the curvature is continuous but its derivative jumps at the knees: there a central difference is O(h)
    away = (np.abs(x + 0.7) > 2 * h) & (np.abs(x - 1.4) > 2 * h)
    assert np.allclose(np.gradient(slope, h)[away][1:-1], curvature[away][1:-1], atol=1e-6)
    assert np.max(np.abs(curvature[~away])) < 5 * h / 0.3**2  # s" = 2 d / w² a distance d past a knee: 0 at it


def test_command_derivatives_are_exact(realistic):
    """ẋ and ẍ from the filters' states agree with the pose's own derivatives, between grid points too."""
    record = synthetic(
        "wiggle",
        6.0,
        lambda t: [1.5 * np.sin(1.3 * t), -1.0 * np.sin(0.7 * t), -G + 2.0 * np.sin(2.1 * t)],
        lambda t: [0.2 * np.sin(1.9 * t), 0.15 * np.cos(1.1 * t), 0.0],
        jitter=0.3,
    )
    command = Washout.from_params(realistic).run(record)
    h = 1e-5
    t = np.linspace(1.0, 5.0, 37) + 0.37e-3  # off the filters' grid
    rows = command.command(t)
    ahead, behind = command.command(t + h), command.command(t - h)
    assert np.allclose((ahead[:, :3] - behind[:, :3]) / (2 * h), rows[:, 3:6], rtol=1e-6, atol=1e-9)
    assert np.allclose((ahead[:, 3:6] - behind[:, 3:6]) / (2 * h), rows[:, 6:9], rtol=1e-5, atol=1e-8)
    # the grid's states are the exact solution: a propagation across many grid steps lands on them
    k = 400
    Phi, F1, F2 = hold_propagators(command.A, command.B, 1.0 / command.rate)
    u = command.inputs
    manual = Phi @ command.states[k - 1] + F1 @ u[k - 1] + F2 @ (u[k] - u[k - 1]) * command.rate
    assert np.allclose(manual, command.states[k], rtol=1e-12, atol=1e-14)


def test_command_starts_in_the_first_samples_steady_state(realistic):
    """The filters start at rest on the first sample: tilted to its sustained force, the high-passes at 0."""
    record = synthetic("onset", 3.0, lambda t: [1.0, 0.5, -G - 1.0], lambda t: [0.1, 0.1, 0.0])
    command = Washout.from_params(realistic).run(record)
    start = command.command(np.array([0.0, -1e-4, -1.0]))
    assert np.allclose(start, start[0], rtol=0, atol=1e-15)  # before t = 0 it holds the start
    assert np.allclose(start[0, 3:], 0.0, atol=1e-12)  # at rest: no rate, no acceleration
    assert start[0, 0] == pytest.approx(0.0, abs=1e-12)  # heave: a high-pass, at 0
    k = realistic.cueing.tilt_scale
    theta = np.arcsin(k * 1.0 / G)  # fx = g sin θ
    assert start[0, 2] == pytest.approx(theta, rel=1e-9)
    assert start[0, 1] == pytest.approx(-np.arcsin(k * 0.5 / (G * np.cos(theta))), rel=1e-9)  # fy = -g cos θ sin φ
    t = np.arange(0, 30000) / 1e4
    rows = command.command(t)
    assert np.max(np.abs(np.diff(rows[:, 6:9], axis=0))) < 1e-2  # ẍ has no jumps on the control grid
    # a flight that starts at rest, level, starts at neutral (a live session's ramp from 0 too)
    level = Washout.from_params(realistic).run(synthetic("level", 1.0, lambda t: [0.0, 0.0, -G]))
    assert np.allclose(level.command(np.array([0.0, 0.5])), 0.0, atol=1e-15)


def test_a_flight_held_at_its_first_sample_gives_no_motion(realistic):
    """A non-level sample held 20 s: the platform stays on the start pose (the tilt), nothing is felt."""
    record = synthetic("held", 20.0, lambda t: [1.0, -0.8, -9.7])
    run = mb.cue(realistic, record)
    x = run.result.x
    k = realistic.cueing.tilt_scale
    theta = np.arcsin(k * 1.0 / G)
    start = np.array([0.0, -np.arcsin(-k * 0.8 / (G * np.cos(theta))), theta])
    assert np.allclose(x[0], start, atol=1e-9)  # the closed loop starts on the tilt, at rest
    assert np.max(np.abs(x[:, 0] - x[0, 0])) <= 1e-3  # ≤ 1 mm of heave
    assert np.max(np.abs(np.degrees(x[:, 1:] - x[0, 1:]))) <= 0.05  # ≤ 0.05° of roll and pitch
    assert run.summary["governor"]["periods"] == 0 and run.summary["limited_share"] == 0.0
    # the platform's perception starts adapted to its tilt, as the vehicle's does: no false onset
    for perceived in (*run.vehicle, *run.platform):
        assert np.max(np.abs(perceived - perceived[0])) < 1e-3
    # felt alike, but for the share of the force the tilt leaves out (tilt_scale), seen through the otoliths' gain
    steady = perception.OTOLITH_GAIN * (1 - k) * np.array([1.0, 0.8, 0.0, 0.0, 0.0, 0.0]) + 1e-4
    for (name, ch), bound in zip(run.summary["channels"].items(), steady):
        assert ch["rms_error_platform"] <= bound and ch["false_cue_share"] == 0.0, name
    assert run.summary["channels"]["fx"]["rms_error_fixed_base"] > 0.2  # the vehicle's surge is felt


def test_irregular_input_rates_give_the_same_command(realistic):
    """20 Hz, 1 kHz and irregular sampling of one smooth motion give nearly the same cue."""

    def forces(t):
        return [1.0 * smooth_step(t, 0.5, 2.0), 0.0, -G - 0.5 * np.sin(0.8 * t)]

    washout = Washout.from_params(realistic)
    t = np.linspace(0.5, 7.5, 71)
    reference = washout.run(synthetic("1k", 8.0, forces, rate=1000.0)).command(t)
    for rate, jitter in ((20.0, 0.0), (137.0, 0.4)):
        other = washout.run(synthetic("other", 8.0, forces, rate=rate, jitter=jitter)).command(t)
        assert np.max(np.abs(other[:, :3] - reference[:, :3])) < 2e-3 * np.max(np.abs(reference[:, :3]))


def test_tilt_bound_rejects_a_fast_tilt(realistic):
    rate, acceleration = tilt_bounds(realistic.cueing)
    assert rate <= realistic.cueing.tilt_rate_threshold and acceleration <= realistic.cueing.tilt_acceleration_threshold
    # the whole budget: with the tilt's input rate-limited, the bound is the threshold itself
    assert rate == pytest.approx(realistic.cueing.tilt_rate_threshold, rel=1e-3)
    with pytest.raises(ParameterError, match="cueing.tilt_break"):
        Washout.from_params(_with_cueing(realistic, tilt_break=20.0))
    with pytest.raises(ParameterError, match="cueing.rate_hz"):
        Washout.from_params(_with_cueing(realistic, rate_hz=300.0))


def test_a_full_tilt_uses_the_whole_rate_budget(realistic):
    """A sustained 1.8 m/s² surge: the tilt's rate reaches the 3°/s threshold, never more, and 90 % in under 4 s.

    1.8 m/s² is about the most the pitch tilt shows unlimited (10.0° of the usable 10.8°, docs/cueing.md).
    """
    record = synthetic("surge", 15.0, lambda t: [1.8 * (t >= 1.0), 0.0, -G])
    command = Washout.from_params(realistic).run(record)
    t = np.arange(0, 15000) / 1e3
    rows = command.command(t)
    threshold = realistic.cueing.tilt_rate_threshold
    assert np.max(np.abs(rows[:, 5])) <= threshold * (1 + 1e-9)
    assert np.max(np.abs(rows[:, 5])) >= 0.99 * threshold
    final = np.arcsin(realistic.cueing.tilt_scale * 1.8 / G)
    assert rows[-1, 2] == pytest.approx(final, rel=1e-6)
    reached = t[np.argmax(rows[:, 2] >= 0.9 * final)] - 1.0
    assert reached < 4.0  # 0.9 × 10.0° at 3°/s is 3.0 s, and 0.5 s of smoothing (a linear filter: 9.8 s)


def test_impulse_norms_known_answers():
    """‖h‖₁ of 1/(s + a) is 1/a; of a²/(s + a)²: ‖h‖₁ = 1, ‖h'‖₁ = 2a/e; an impulse in h' is infinite."""
    a = 3.0
    assert impulse_norms(np.array([1.0]), np.array([1.0, a]), (0,))[0] == pytest.approx(1 / a, rel=1e-4)
    norms = impulse_norms(np.array([a * a]), np.array([1.0, 2 * a, a * a]), (0, 1, 2))
    assert norms[0] == pytest.approx(1.0, rel=1e-4) and norms[1] == pytest.approx(2 * a / np.e, rel=1e-4)
    assert np.isinf(impulse_norms(np.array([1.0]), np.array([1.0, a]), (1,))[0])


def test_the_cue_stays_inside_safety_on_any_flight(realistic):
    """The bounds from the filters hold on hostile inputs and stay within [safety]; a table beyond them is refused."""
    bounds = command_bounds(realistic)
    for kind in ("velocity", "acceleration", "jerk"):
        assert np.all(bounds[kind] <= np.array(getattr(realistic.safety, kind))), kind
    rng = np.random.default_rng(1)

    def hostile(t):  # a 5 m/s² one-sample jump in fz (JSBSim), bang-bang forces and rates at 0.5-3 rad/s
        k = int(t * RATE)
        return [
            3.0 * np.sign(np.sin(2.1 * t)),
            -3.0 * np.sign(np.sin(1.3 * t + 1)),
            -G + (5.0 if k == 400 else 0.0) + 4.0 * np.sign(np.sin(3.0 * t)),
        ]

    jumps = rng.choice([-1.0, 1.0], size=201)
    record = synthetic("hostile", 20.0, hostile, lambda t: [0.6 * jumps[int(t * 10)], -0.6 * jumps[int(t * 7)], 0.0])
    command = Washout.from_params(realistic).run(record)
    t = np.arange(0, 200000) / 1e4
    rows = command.command(t)
    jerk = np.diff(rows[:, 6:9], axis=0) * 1e4
    assert np.all(np.max(np.abs(rows[:, 3:6]), axis=0) <= bounds["velocity"])
    assert np.all(np.max(np.abs(rows[:, 6:9]), axis=0) <= bounds["acceleration"])
    assert np.all(np.max(np.abs(jerk), axis=0) <= bounds["jerk"])
    assert np.max(np.abs(rows[:, 3:6])) > 0.3 * bounds["velocity"].min()  # the flight does move the platform
    with pytest.raises(ParameterError, match="cueing.heave_limit"):
        Washout.from_params(_with_cueing(realistic, heave_limit=3.0))
    with pytest.raises(ParameterError, match="cueing.input_hz: the cue's jerk in roll"):
        Washout.from_params(_with_cueing(realistic, input_hz=6.0, heave_scale=0.0))
    with pytest.raises(ParameterError, match="cueing.rate_limit"):
        Washout.from_params(_with_cueing(realistic, rate_limit=0.6))


def test_head_motion_at_rest_and_tilted():
    x = np.array([[0.05, 0.1, -0.2]])
    f, omega = perception.head_motion(x, np.zeros((1, 3)), np.zeros((1, 3)), np.array([0.3, 0.1, -1.2]), G)
    R = _rotation(0.1, -0.2)
    assert np.allclose(f[0], R.T @ [0, 0, -G], atol=1e-12) and np.allclose(omega, 0)
    # against finite differences of the head's position r(t) = p + R h, for a moving deck
    t0, h = 0.3, 1e-4

    def pose(t):
        return np.array([0.1 * np.sin(2 * t), 0.2 * np.sin(3 * t), 0.15 * np.cos(1.7 * t)])

    def head(t):
        z, phi, theta = pose(t)
        return np.array([0, 0, z]) + _rotation(phi, theta) @ [0.3, 0.1, -1.2]

    xd = (pose(t0 + h) - pose(t0 - h)) / (2 * h)
    xdd = (pose(t0 + h) - 2 * pose(t0) + pose(t0 - h)) / h**2
    f, omega = perception.head_motion(pose(t0)[None], xd[None], xdd[None], np.array([0.3, 0.1, -1.2]), G)
    accel = (head(t0 + h) - 2 * head(t0) + head(t0 - h)) / h**2
    R = _rotation(*pose(t0)[1:])
    assert np.allclose(f[0], R.T @ (accel - [0, 0, G]), atol=1e-5)
    Rd = (_rotation(*pose(t0 + h)[1:]) - _rotation(*pose(t0 - h)[1:])) / (2 * h)
    skew = R.T @ Rd
    assert np.allclose(omega[0], [skew[2, 1], skew[0, 2], skew[1, 0]], atol=1e-7)


def _rotation(phi, theta):
    c, s = np.cos(phi), np.sin(phi)
    Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    c, s = np.cos(theta), np.sin(theta)
    Ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return Ry @ Rx


def test_perception_models_dc_and_thresholds():
    """Otolith: steady gain K = 0.4; canals: no steady response to a constant rate."""
    t = np.arange(0, 400.0, 0.01)
    step = (t > 1.0).astype(float)
    f = np.column_stack([step, 0 * t, -G + 0 * t])
    omega = np.column_stack([0.1 * step, 0 * t, 0 * t])
    f_hat, omega_hat = perception.perceive(f, omega, 100.0, G)
    assert f_hat[-1, 0] == pytest.approx(perception.OTOLITH_GAIN, rel=1e-3)
    assert abs(omega_hat[-1, 0]) < 1e-3 and omega_hat[np.searchsorted(t, 1.5), 0] > 0.09
    assert np.allclose(f_hat[:, 2], 0.0, atol=1e-12)


def test_score_is_the_literatures_form():
    """The threshold is a dead zone on each perceived signal, then the error; a false rotation is not free."""
    n = 1000
    th = perception.RATE_THRESHOLDS[1]
    zero = np.zeros((n, 3))

    def pitch(value):
        omega = np.zeros((n, 3))
        omega[:, 1] = value
        return omega

    # the vehicle barely below threshold, the platform at 1.8 thresholds: the error on the error (the old
    # form) was 0.8 - 0.9 thresholds below one threshold, free; felt alone it is 0.8 thresholds, a false cue
    s = score((zero, pitch(0.9 * th)), (zero, pitch(1.8 * th)), 100.0)["q"]
    assert s["rms_error_platform"] == pytest.approx(0.8 * th) and s["rms_error_fixed_base"] == 0.0
    assert s["false_cue_share"] == 1.0 and s["wrong_sign_share"] == 0.0 and s["ratio"] == np.inf
    assert s["rms_false_cue"] == pytest.approx(0.8 * th) and s["rms_linear_error_platform"] == pytest.approx(0.9 * th)
    # both felt: the difference of what is felt; a platform below threshold is no error beyond the fixed base's
    s = score((zero, pitch(3 * th)), (zero, pitch(-2 * th)), 100.0)["q"]
    assert s["rms_error_platform"] == pytest.approx(3 * th) and s["wrong_sign_share"] == 1.0
    s = score((zero, pitch(3 * th)), (zero, pitch(0.5 * th)), 100.0)["q"]
    assert s["rms_error_platform"] == pytest.approx(s["rms_error_fixed_base"]) and s["ratio"] == pytest.approx(1.0)
    assert s["modern"]["threshold"] == pytest.approx(perception.MODERN_RATE_THRESHOLDS[1])


def test_the_scores_table_flags_a_channel_worse_than_a_fixed_base():
    zero = np.zeros((100, 3))
    force = np.zeros((100, 3))
    force[:, 0] = 1.0
    summary = {
        "flight": "f",
        "duration": 1.0,
        "tuned": False,
        "tuning": None,
        "channels": score((zero, zero), (force, zero), 100.0),
        "workspace": {"z": {"used": 0.0}},
        "limited_share": 0.0,
        "tilt_rotation_above_threshold": {
            "peak_tilt_rate_roll": 0.0,
            "peak_tilt_rate_pitch": 0.0,
            "roll": 0,
            "pitch": 0,
        },
        "tilt_bounds": {"rate": 0.05},
    }
    text = format_scores(summary)
    assert "lower is better" in text and "worse than a fixed base: fx" in text


# -- known answers in the closed loop ---------------------------------------------------------


def test_sustained_forward_acceleration_is_felt_by_tilt(realistic):
    """1 m/s² forward for 20 s: gravity through the tilt supplies it, felt within 10 %, tilt rate under 3°/s.

    The tilt delivers the specific force within 10 % 10 s after the onset; the perceived fx
    takes longer to agree, since the vehicle's pilot felt the onset sooner and the otoliths
    adapt with τ_L = 5.33 s: by the end of the 20 s the two agree within 10 %.
    """
    onset = 1.0
    record = synthetic("surge", onset + 20.0, lambda t: [1.0 * (t >= onset), 0.0, -G])
    run = mb.cue(realistic, record)
    threshold = realistic.cueing.tilt_rate_threshold
    assert np.max(np.abs(run.result.xd[:, 2])) <= threshold  # the closed loop's pitch rate: all tilt
    assert np.max(np.abs(run.result.x[:, 1])) < 1e-4  # no roll
    every = int(round(realistic.control.rate_hz / realistic.simulation.record_hz))
    x, xd = run.result.x[::every], run.result.xd[::every]
    xdd = mb.Plant(realistic).rhs(np.hstack([x, xd, run.result.i[::every]]), run.result.v[::every])[:, 3:6]
    f, _ = perception.head_motion(x, xd, xdd, np.array(realistic.cueing.head_position), G)
    tilted = run.t >= onset + 10.0
    assert np.all(np.abs(f[tilted, 0] - 1.0) <= 0.1)
    end = run.t >= onset + 19.5
    felt, wanted = run.platform[0][end, 0], run.vehicle[0][end, 0]
    assert np.all(np.abs(felt - wanted) <= 0.1 * np.abs(wanted))
    assert np.all(run.platform[0][tilted, 0] > 0) and run.summary["tilt_rotation_above_threshold"]["pitch"] == 0.0
    assert run.summary["governor"]["periods"] == 0  # the cue itself stays within [safety]


def test_a_flight_over_a_minute_is_scored_at_record_hz(realistic):
    """A closed loop over a minute is recorded at record_hz already: the scores use those rows, not a tenth."""
    record = synthetic("surge", 61.0, lambda t: [0.5 * (t >= 1.0), 0.0, -G])
    run = mb.cue(realistic, record)
    assert run.result.row_rate == realistic.simulation.record_hz  # the simulation thinned the rows itself
    assert np.allclose(np.diff(run.t), 1 / realistic.simulation.record_hz)
    assert len(run.t) == len(run.result.t) and len(run.platform[0]) == len(run.t)


def test_vertical_onset_right_sign_then_washes_out(realistic):
    """2 m/s² upward onset: the platform heaves up first, never a felt wrong cue, washes out, inside the workspace.

    Within ``[safety]`` (0.3 m/s in heave) no heave onset reaches the otoliths' threshold
    (0.28 m/s²): a 2 m/s² onset is perceived at about 0.12 m/s² (docs/cueing.md), with the right
    sign, and its return is smaller still.
    """
    onset = 0.5
    record = synthetic("heave", 14.0, lambda t: [0.0, 0.0, -G - 2.0 * (t >= onset)])
    run = mb.cue(realistic, record)
    perceived = run.platform[0][:, 2]  # the otoliths' Δfz: upward is negative
    threshold = perception.FORCE_THRESHOLDS[2]
    after = run.t > onset
    first = np.argmax(np.abs(perceived[after]) > 0.01)
    assert perceived[after][first] < 0  # the first perceived heave is upward, as the vehicle's
    assert perceived.min() < -0.1 and perceived.max() < 0.5 * threshold  # the return is smaller than the onset
    assert run.summary["channels"]["fz"]["false_cue_share"] == 0.0
    assert run.summary["channels"]["fz"]["wrong_sign_share"] == 0.0
    zdd = np.gradient(run.result.xd[:, 0], run.result.t)
    assert zdd[np.argmax(np.abs(zdd) > 0.05)] < 0  # the platform accelerates upward (z down) first
    w = realistic.workspace
    assert w.heave[0] < run.result.x[:, 0].min() and run.result.x[:, 0].max() < w.heave[1]
    g = realistic.geometry
    assert g.leg_length_min < run.result.l.min() and run.result.l.max() < g.leg_length_max
    assert abs(run.result.x[-1, 0]) < 1e-3 and abs(run.result.xd[-1, 0]) < 1e-3  # washed out to neutral
    assert run.summary["drives"]["limited_periods"] == 0 and run.summary["governor"]["periods"] == 0


@pytest.mark.slow  # a cued flight, simulated
def test_coordinated_turn_has_no_felt_roll_after_its_onset(realistic):
    """Roll into a 30° coordinated turn at 50 m/s in 3 s: the platform rolls the right way, no false roll is felt."""
    bank, speed, start, roll_in = np.radians(30.0), 50.0, 1.0, 3.0

    def phi(t):
        return bank * smooth_step(t, start, roll_in)

    def phid(t):
        s = np.clip((t - start) / roll_in, 0.0, 1.0)
        return bank * 0.5 * np.pi / roll_in * np.sin(np.pi * s) if 0 < s < 1 else 0.0

    def forces(t):  # coordinated: no side force; the load factor 1 / cos φ
        return [0.0, 0.0, -G / np.cos(phi(t))]

    def rates(t):
        yaw_rate = G * np.tan(phi(t)) / speed
        return [phid(t), yaw_rate * np.sin(phi(t)), yaw_rate * np.cos(phi(t))]

    record = synthetic("turn", 40.0, forces, rates)
    run = mb.cue(realistic, record)
    after = run.t > start + roll_in + 0.5  # the roll-in, delayed by the pre-filter (0.32 s) and the canals
    assert np.max(np.abs(run.platform[1][after, 0])) < perception.RATE_THRESHOLDS[0]
    # the roll high-pass rolls the right way first; within its share of the workspace (rate_limit, the rest
    # is the tilt's) it stays under the canals' threshold, so it is never felt, the wrong way least of all
    roll_rate = run.result.xd[:, 1]
    assert roll_rate[np.argmax(np.abs(roll_rate) > 1e-3)] > 0
    assert np.max(np.abs(run.platform[1][:, 0])) > 0.3 * perception.RATE_THRESHOLDS[0]
    p = run.summary["channels"]["p"]
    assert p["ratio"] <= 1.0 and p["false_cue_share"] == 0.0 and p["wrong_sign_share"] == 0.0
    assert run.summary["governor"]["periods"] == 0


# -- JSBSim flights ---------------------------------------------------------------------------


@pytest.mark.slow  # a JSBSim flight, cued and simulated
def test_jsbsim_takeoff_inside_limits_and_better_than_a_fixed_base(realistic, takeoff):
    assert takeoff.duration == pytest.approx(60.0, abs=0.01)
    assert np.median(np.diff(takeoff.t)) == pytest.approx(1 / 120, rel=1e-3)
    assert np.mean(takeoff.f[:200, 2]) == pytest.approx(-G, abs=0.05)  # at rest, brakes on
    run = mb.cue(realistic, takeoff)
    s = run.summary
    w = realistic.workspace
    for k, (low, high) in enumerate((w.heave, w.roll, w.pitch)):
        assert low < run.result.x[:, k].min() and run.result.x[:, k].max() < high
    assert all(leg["margin_to_stroke_ends"] > 0 for leg in s["legs"].values())
    assert s["drives"]["limited_periods"] == 0 and s["fault"] is None and s["governor"]["periods"] == 0
    assert s["drives"]["peak_voltage"] < realistic.limits.voltage
    assert s["limited_share"] <= 0.01
    ratios = {name: ch["ratio"] for name, ch in s["channels"].items()}
    # the sustained forces, by tilt: 0.329 and 0.303 (docs/cueing.md); fx was 0.287 before the rotation channel met
    # the OMCT's targets, its high-pass taking 3.8° of the pitch workspace from the tilt and showing a false fx
    assert ratios["fx"] < 0.335 and ratios["fy"] < 0.31, ratios
    assert all(ratio <= 1.0 for ratio in ratios.values()), ratios  # no channel worse than a fixed base


AIRLINER = {
    "turn": ("737", "scripts/737_cruise_steady_turn.xml", 30.0),  # a level turn at cruise, rolled into from trim
    "rudder kick": ("737", "scripts/rudder_kick.xml", 20.0),  # a sudden full rudder: sideslip, yaw, roll
}


@pytest.mark.slow  # JSBSim flights, cued and simulated
@pytest.mark.parametrize("name", list(AIRLINER))
def test_jsbsim_airliner_flights_inside_safety_and_never_worse_than_a_fixed_base(realistic, name):
    """JSBSim's 737 on two shipped scripts: the cue keeps inside [safety] (no governor), no channel worse."""
    aircraft, script, duration = AIRLINER[name]
    record = flight.from_jsbsim(aircraft, script, duration)
    run = mb.cue(realistic, record)
    s = run.summary
    assert s["governor"]["periods"] == 0 and s["fault"] is None and s["drives"]["limited_periods"] == 0
    assert s["limited_share"] <= 0.01
    ratios = {name: ch["ratio"] for name, ch in s["channels"].items()}
    assert all(ratio <= 1.0 for ratio in ratios.values()), ratios
    assert ratios["fx"] < 0.72, ratios  # the sustained surge force, by tilt: 0.699 on the turn, 0.284 on the kick


@pytest.mark.slow
def test_tuned_takeoff_no_worse_than_a_fixed_base_in_every_channel(realistic, takeoff):
    run = mb.cue(realistic, takeoff, tune_washout=True, evaluations=150)
    s = run.summary
    assert s["tuning"]["objective_tuned"] < s["tuning"]["objective_default"]
    for name in CUED_CHANNELS:  # p and q: nothing to feel on this flight, at best the fixed base's
        ch = s["channels"][name]
        assert ch["rms_error_platform"] <= ch["rms_error_fixed_base"], name
    for name in ("fx", "fy"):
        assert s["channels"][name]["ratio"] < 0.5, name
    assert s["drives"]["limited_periods"] == 0 and s["fault"] is None and s["governor"]["periods"] == 0


@pytest.mark.slow  # Nelder-Mead over cued flights
def test_tuning_lowers_the_cost_on_a_short_flight(realistic, takeoff):
    short = takeoff.until(30.0)
    tuned, record = tune(realistic, short, evaluations=24)
    assert record["objective_tuned"] <= record["objective_default"]
    assert record["evaluations"] <= 26
    Washout.from_params(tuned)  # the tuned table is valid
    for name in TUNED:
        ratio = getattr(tuned.cueing, name) / getattr(realistic.cueing, name)
        assert 0.25 - 1e-9 <= ratio <= 4 + 1e-9
        if name.endswith("_scale"):
            assert getattr(tuned.cueing, name) <= 1.0


def test_jsbsim_errors():
    with pytest.raises(flight.FlightError, match="flies 'c172x', not 'c172r'"):
        flight.from_jsbsim("c172r", "scripts/c1723.xml", 1.0)
    with pytest.raises(flight.FlightError, match="no such script"):
        flight.from_jsbsim("c172x", "scripts/nowhere.xml", 1.0)


# -- files and the command line ---------------------------------------------------------------


def test_csv_round_trip_and_errors(tmp_path):
    record = synthetic("csv", 2.0, lambda t: [0.1 * t, 0.0, -G], jitter=0.3)
    path = tmp_path / "flight.csv"
    flight.write_csv(record, path)
    again = flight.read_csv(path)
    assert np.allclose(again.t, record.t) and np.allclose(again.f, record.f) and np.allclose(again.omega, 0)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,fx,fy,fz,p,q\n0,0,0,-9.81,0,0\n")
    with pytest.raises(flight.FlightError, match="bad.csv: the header must be"):
        flight.read_csv(bad)
    bad.write_text("t,fx,fy,fz,p,q,r\n0,0,0,-9.81,0,0,0\n0.2,0,0,-9.81,0,0,0\n")
    with pytest.raises(flight.FlightError, match="bad.csv: a gap of 0.2 s"):
        flight.read_csv(bad)
    bad.write_text("t,fx,fy,fz,p,q,r\n0,0,0,-9.81,0,0,0\n0,0,0,-9.81,0,0,0\n")
    with pytest.raises(flight.FlightError, match="times must increase"):
        flight.read_csv(bad)


def test_cue_cli_writes_the_run_folder(tmp_path, capsys):
    record = synthetic("cli", 3.0, lambda t: [0.8 * (t > 0.5), 0.0, -G - 0.5 * (t > 1.0)], jitter=0.2)
    source = tmp_path / "flight.csv"
    flight.write_csv(record, source)
    out = tmp_path / "run"
    assert main(["cue", "--input", str(source), "--out", str(out)]) == 0
    assert (out / "commands.csv").read_text().splitlines()[0] == COMMANDS_HEADER
    assert (out / "timeseries.csv").read_text().splitlines()[0] == CSV_HEADER
    assert (out / "perception.csv").read_text().splitlines()[0] == PERCEPTION_HEADER
    commands = np.loadtxt(out / "commands.csv", delimiter=",", skiprows=1)
    series = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert commands.shape == (3000, 10) and series.shape == (3000, len(CSV_HEADER.split(",")))
    assert np.allclose(commands[:, 1:4], series[:, 4:7])  # the command the closed loop followed
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["channels"]) == set(MOTION_CHANNELS) and summary["tuned"] is False
    assert mb.Params.from_toml(out / "params.toml") == mb.Params.preset("realistic")
    for name in ("cue_perception.png", "cue_workspace.png", "cue_legs.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*partial"))
    printed = capsys.readouterr().out
    assert "fixed base" in printed and "workspace used" in printed and "lower is better" in printed
    assert set(summary["command_bounds"]) == {"pose", "velocity", "acceleration", "jerk"}


@pytest.mark.parametrize(
    "argv, message",
    [
        (["cue", "--out", "x"], "one of the arguments --input --jsbsim is required"),
        (["cue", "--input", "nowhere.csv", "--out", "x"], "nowhere.csv: cannot read"),
        (["cue", "--jsbsim", "c172x", "--script", "scripts/none.xml", "--out", "x"], "no such script"),
        (["cue", "--jsbsim", "c172x", "--duration", "-3", "--out", "x"], "must be a positive number"),
        (["cue", "--jsbsim", "c172x", "--evaluations", "0", "--tune", "--out", "x"], "--evaluations must be >= 1"),
    ],
)
def test_cue_cli_bad_input_is_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


# -- chunks: memory bounded in the flight's length ---------------------------------------------


def wavy(name, duration, rate=50.0):
    """A flight with motion in every channel, sampled at ``rate``."""
    return synthetic(
        name,
        duration,
        lambda t: [1.2 * np.sin(0.4 * t), 0.8 * np.sin(0.23 * t + 1), -G + 0.6 * np.sin(1.7 * t)],
        lambda t: [0.06 * np.sin(0.9 * t), 0.05 * np.sin(0.5 * t), 0.02 * np.sin(0.2 * t)],
        rate=rate,
    )


def test_the_grid_in_blocks_is_the_grid_in_one_piece(realistic):
    """The washout's states block by block (and asked for again, out of order) equal one recursion, bit for bit."""
    washout = Washout.from_params(realistic)
    record = wavy("blocks", 2.6 * BLOCK / realistic.cueing.rate_hz)
    command = washout.run(record)
    rate = realistic.cueing.rate_hz
    grid = np.arange(command.points) / rate
    u = washout.limit_tilt_rate(washout.inputs(*record.at(grid)))
    Phi, F1, F2 = hold_propagators(washout.A, washout.B, 1 / rate)
    drive = u[:-1] @ F1.T + (u[1:] - u[:-1]) @ F2.T / (1 / rate)
    states = np.empty((len(u), washout.A.shape[0]))
    x = states[0] = washout.steady_state(u[0])
    for k in range(len(u) - 1):
        x = Phi @ x + drive[k]
        states[k + 1] = x
    assert command.grid.blocks == 3
    assert np.array_equal(command.inputs, u) and np.array_equal(command.states, states)
    t = np.sort(np.random.default_rng(1).uniform(-0.01, record.duration, 500))
    early = command.command(t[t < 1.0])  # block 0 again, after the construction left the last ones
    assert np.array_equal(np.vstack([early, command.command(t[t >= 1.0])]), command.command(t))
    again = washout.run_inputs(u, "given")  # the inputs given whole: the same grid
    assert np.array_equal(again.command(t), command.command(t))


@pytest.mark.parametrize("closed_loop", [False, True])
def test_a_cue_in_chunks_is_the_cue_in_one_piece(realistic, monkeypatch, closed_loop):
    """Chunks of a few hundred rows: perception the same bits, the scores the same to rounding, the run's exact."""
    record = wavy("chunks", 4.0)
    whole = mb.cue(realistic, record, closed_loop=closed_loop)
    monkeypatch.setattr(cueing, "CHUNK_ROWS", 3000 if closed_loop else 300)  # 300 rows of perception each
    chunked = mb.cue(realistic, record, closed_loop=closed_loop)
    assert np.array_equal(whole.t, chunked.t)
    for a, b in ((whole.vehicle, chunked.vehicle), (whole.platform, chunked.platform)):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    for name, ch in whole.summary["channels"].items():
        for key, value in ch.items():
            if key != "modern":
                assert chunked.summary["channels"][name][key] == pytest.approx(value, rel=1e-13, abs=1e-300), key
    for key in ("limited_share", "workspace", "tilt_rotation_above_threshold"):
        assert chunked.summary[key] == whole.summary[key], key
    if closed_loop:
        for key in ("legs", "events", "drives", "governor", "max_tracking_error"):
            assert chunked.summary[key] == whole.summary[key], key
        run = whole.result.summary()
        assert whole.summary["legs"] == run["legs"] and whole.summary["events"] == run["events"]


def test_a_streamed_cue_writes_the_same_folder(realistic, tmp_path, monkeypatch):
    """record_to and a Writer (what the CLI does) write the tables of write_outputs, byte for byte."""
    from motionbase.outputs import cue_files

    record = wavy("stream", 3.0)
    kept = mb.cue(realistic, record)
    (tmp_path / "kept").mkdir()
    cue_files.write_outputs(kept, tmp_path / "kept")
    monkeypatch.setattr(cueing, "CHUNK_ROWS", 5000)
    (tmp_path / "streamed").mkdir()
    (tmp_path / "records").mkdir()
    writer = cue_files.Writer(tmp_path / "streamed")
    streamed = mb.cue(realistic, record, record_to=tmp_path / "records", on_chunk=writer)
    assert streamed.t is None and streamed.vehicle is None
    writer.finish(streamed)
    for name in ("commands.csv", "timeseries.csv", "perception.csv", "flight.csv", "params.toml"):
        assert (tmp_path / "streamed" / name).read_bytes() == (tmp_path / "kept" / name).read_bytes(), name
    assert not list((tmp_path / "streamed").glob(".*"))


def test_the_figures_envelope_keeps_every_peak():
    envelope = cueing._Envelope(4)
    t = np.arange(10.0)
    values = np.column_stack([np.sin(t), -t])
    envelope.add("a", t[:8], values[:8])
    envelope.add("a", t[8:], values[8:])
    times, kept = envelope.result()["a"]
    assert len(times) == 6 and kept[:, 0].max() == values[:, 0].max() and kept[:, 1].min() == -9.0
    assert np.array_equal(times, [0, 3, 4, 7, 8, 9])


PEAK_RSS = """
import resource, sys, tempfile
import motionbase as mb
from motionbase.outputs import cue_files
from motionbase.studies import cueing, flight
record = flight.read_csv(sys.argv[1])
with tempfile.TemporaryDirectory() as folder:
    writer = cue_files.Writer(folder)
    result = mb.cue(mb.Params.preset("realistic"), record, record_to=folder, on_chunk=writer)
    writer.finish(result)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


@pytest.mark.heavy
@pytest.mark.slow  # two closed loops of minutes at 10 kHz, in children
def test_a_long_flights_memory_does_not_grow_with_its_length(tmp_path):
    """Peak memory of a streamed cue: 2 and 6 minutes of flight within 15 % (before: 400 MB and about 1.3 GB)."""
    import subprocess
    import sys

    peaks = {}
    for minutes in (2, 6):
        path = tmp_path / f"f{minutes}.csv"
        flight.write_csv(wavy(f"{minutes} min", 60.0 * minutes, rate=20.0), path)
        done = subprocess.run([sys.executable, "-c", PEAK_RSS, str(path)], capture_output=True, text=True, check=True)
        peaks[minutes] = int(done.stdout.split()[-1])  # kB
    assert peaks[6] < 1.15 * peaks[2], peaks


# -- tuning over several flights ----------------------------------------------------------------


def test_tuning_over_two_flights_reports_progress_and_bounds(realistic):
    calls = []
    flights = [wavy("one", 6.0), synthetic("two", 6.0, lambda t: [1.5 * smooth_step(t, 1.0, 1.0), 0.0, -G])]
    tuned, record = tune(realistic, flights, evaluations=14, progress=lambda *a: calls.append(a))
    assert record["flights"] == ["one", "two"] and record["evaluations"] == len(calls)
    assert [c[0] for c in calls] == list(range(1, len(calls) + 1)) and all(c[1] == 15 for c in calls)
    bests = [c[2] for c in calls]
    assert bests == list(np.minimum.accumulate(bests)) and bests[-1] == record["objective_tuned"]
    assert record["objective_tuned"] <= record["objective_default"]
    one = tune(realistic, flights[0], evaluations=1)[1]["objective_default"]
    two = tune(realistic, flights[1], evaluations=1)[1]["objective_default"]
    assert record["objective_default"] == pytest.approx(one + two, rel=1e-12)  # the sum over the flights
    assert {"tilt_break", "tilt_max"} <= set(record["values"])
    Washout.from_params(tuned)
    for name in record["on_bound"]:
        low, high = record["bounds"][name]
        assert min(abs(np.log(record["values"][name] / low)), abs(np.log(record["values"][name] / high))) < 1e-6


def test_the_tuned_table_is_refused_where_a_channel_is_worse():
    def summary(name, errors):
        return {
            "flight": name,
            "channels": {
                c: {"ratio": e, "rms_error_platform": e, "rms_error_fixed_base": 1.0}
                for c, e in zip(CUED_CHANNELS, errors)
            },
        }

    default = [summary("a", [0.5, 0.5, 1, 1, 1]), summary("b", [0.4, 0.3, 1, 1, 1])]
    better = [summary("a", [0.4, 0.5, 1, 1, 1]), summary("b", [0.4, 0.2, 1, 1, 1])]
    assert compare(default, better)["accepted"]
    worse = [summary("a", [0.1, 0.1, 1, 1, 1]), summary("b", [0.4, 0.3, 1.01, 1, 1])]
    comparison = compare(default, worse)
    assert not comparison["accepted"] and comparison["worse"] == ["b fz"]
    assert len(comparison["channels"]) == 10


def test_cue_cli_tunes_over_several_flights(tmp_path, capsys):
    sources = []
    for name, record in (
        ("climb", wavy("climb", 4.0)),
        ("surge", synthetic("s", 4.0, lambda t: [1.0 * (t > 1), 0, -G])),
    ):
        sources.append(tmp_path / f"{name}.csv")
        flight.write_csv(record, sources[-1])
    out = tmp_path / "out"
    argv = ["cue", "--input", *map(str, sources), "--tune", "--evaluations", "6", "--out", str(out)]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "tuning [" in captured.err and "best objective" in captured.err
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["flights"]) == {"climb", "surge"}
    comparison = summary["tuning"]["comparison"]
    assert len(comparison["channels"]) == 2 * len(CUED_CHANNELS)
    used = mb.Params.from_toml(out / "params.toml")
    assert comparison["accepted"] == summary["tuned"]
    values = summary["tuning"]["values"] if summary["tuned"] else vars(mb.Params.preset("realistic").cueing)
    assert all(getattr(used.cueing, name) == values[name] for name in TUNED)
    for name in ("climb", "surge"):
        folder = out / name
        assert mb.Params.from_toml(folder / "params.toml") == used
        inner = json.loads((folder / "summary.json").read_text())
        assert inner["tuned"] == summary["tuned"]
        row = [r for r in comparison["channels"] if r["flight"] == str(sources[0 if name == "climb" else 1])]
        chosen = "tuned" if summary["tuned"] else "default"
        assert [r[chosen] for r in row] == [inner["channels"][c]["ratio"] for c in CUED_CHANNELS]
        if comparison["accepted"]:  # never a channel worse than the default
            assert all(r["tuned"] <= r["default"] for r in row)
    assert "default" in captured.out and "tuned" in captured.out and "lower is better" in captured.out
    assert not list(out.glob(".*")) and not list(tmp_path.glob(".*"))
