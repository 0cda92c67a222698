"""The objective motion cueing test (OMCT): the frequency response of the whole motion cueing chain.

ICAO 9625 (the Manual of Criteria for the Qualification of Flight Simulation Training Devices)
includes Hosman & Advani's Objective Motion Cueing Test: the simulator's complete motion cueing
system (the cueing algorithm, the platform's transformation and control laws, its hardware) is
driven by sinusoidal vehicle motions at a set of frequencies, and the motion at the pilot's
head is compared with the vehicle's as a gain and a phase per frequency (docs/cueing.md, "The
objective motion cueing test", for the sources and what could and could not be checked).

Here the chain is the cueing (the washout, :class:`motionbase.studies.washout.Washout`, or the
model-predictive cueing, :class:`motionbase.studies.mpc.Mpc` with the vehicle's future held, as
live), libmb's governor and controller and the complete plant with the preset's drives
(:func:`motionbase.core.simulate.simulate`);
the output is the specific force and the angular velocity at the head
(:func:`motionbase.studies.perception.head_motion`, deck axes), from the plant's own state and
acceleration. One run per input channel and frequency: the vehicle's motion is a sine on that
channel (rotation rate in rad/s, specific force in m/s², the rest of the vehicle at rest and
level), the run settles for :data:`SETTLE` seconds, and the response is fitted over whole
periods after it (:func:`phasor`: a least-squares fit of sine, cosine and a constant, the
describing function of the fundamental). Every output of a run is kept, so one run serves the
direct test and the cross-coupling of its input (the pitch rate's run: test 1, pitch, and 7, pitch to surge).

:func:`washout_model` is the washout's own linear answer: the filters' transfer functions
(the state-space systems of the washout), their inputs linearised (scales, small-angle tilt)
and the head's motion linearised about rest. The measured washout alone agrees with it where its
nonlinear elements (the soft limits, the tilt's rate limit) do not act; the closed loop follows
it at low frequency (its bandwidth is hundreds of rad/s).
"""

from __future__ import annotations

import math
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motionbase.core.params import Params
from motionbase.core.platform import Plant
from motionbase.core.simulate import simulate
from motionbase.studies import mpc, perception
from motionbase.studies.cueing import REALTIME_CUEINGS
from motionbase.studies.flight import MOTION_CHANNELS, Flight
from motionbase.studies.frequency import cores
from motionbase.studies.washout import CuedCommand, Washout

# twelve frequencies, a fifth of a decade apart, from 0.1 to 15.85 rad/s
FREQUENCIES = 0.1 * 10.0 ** (np.arange(12) / 5.0)
# the vehicle's sine amplitude per input channel (the standard's own amplitudes were not at hand: chosen)
AMPLITUDES = {"fx": 0.5, "fy": 0.5, "fz": 0.5, "p": 0.05, "q": 0.05, "r": 0.05}  # m/s², rad/s
SETTLE = 20.0  # s of the sine before the fitted window: the slowest washout poles (0.5 rad/s twice): 11 e^-10
WINDOW = 5.0  # s at least in the fitted window, always whole periods
REFERENCE_OMEGA = 1.0  # rad/s: where the targets are read


@dataclass(frozen=True)
class Test:
    """One OMCT test: a vehicle input channel and the head's output channel it is read on."""

    number: int
    name: str
    kind: str  # "rotational", "specific force" or "cross-coupling"
    input: str
    output: str
    applies: bool
    note: str = ""

    @property
    def label(self) -> str:
        """A short label: ``"1 pitch (q -> q)"``."""
        return f"{self.number} {self.name} ({self.input} -> {self.output})"


# Hosman & Advani's ten tests: three rotational, three specific force, four cross-couplings
TESTS = (
    Test(1, "pitch", "rotational", "q", "q", True),
    Test(2, "roll", "rotational", "p", "p", True),
    Test(3, "yaw", "rotational", "r", "r", False, "not applicable: the platform has no yaw (the washout ignores r)"),
    Test(4, "surge", "specific force", "fx", "fx", True, "through pitch tilt only: no surge translation"),
    Test(5, "sway", "specific force", "fy", "fy", True, "through roll tilt only: no sway translation"),
    Test(6, "heave", "specific force", "fz", "fz", True),
    Test(7, "pitch to surge", "cross-coupling", "q", "fx", True, "false fx of the pitch (gravity, head lever arm)"),
    Test(8, "roll to sway", "cross-coupling", "p", "fy", True, "false fy of the roll (gravity, head lever arm)"),
    Test(9, "surge to pitch", "cross-coupling", "fx", "q", True, "rotation of the pitch tilt"),
    Test(10, "sway to roll", "cross-coupling", "fy", "p", True, "rotation of the roll tilt"),
)
# the targets at 1 rad/s (issue 24; not the standard's boundaries, which were not at hand)
TARGETS = {
    "pitch": {"gain_min": 0.5, "phase_abs_max": 40.0},
    "roll": {"gain_min": 0.5, "phase_abs_max": 40.0},
    "heave": {"phase_abs_max": 90.0},
}


def by_name(name: str) -> Test:
    """The test called ``name``."""
    for t in TESTS:
        if t.name == name:
            return t
    raise KeyError(f"no OMCT test {name!r}; the tests: {', '.join(t.name for t in TESTS)}")


def applicable_inputs(tests: tuple[Test, ...] = TESTS) -> tuple[str, ...]:
    """The input channels the applicable tests need, in ``MOTION_CHANNELS`` order."""
    needed = {t.input for t in tests if t.applies}
    return tuple(c for c in MOTION_CHANNELS if c in needed)


# -- the measurement ----------------------------------------------------------------------------


def phasor(t: np.ndarray, y: np.ndarray, omega: float) -> complex:
    """The complex amplitude Y of y(t) ≈ Re(Y e^{iωt}) + c, by least squares on sine, cosine and a constant.

    Over whole periods the harmonics of a nonlinear response are nearly orthogonal to the
    fundamental, so Y is its describing function's numerator; the constant takes any offset
    (the −g of fz) without leaking into Y, whatever the window's sampling.
    """
    t = np.asarray(t, dtype=np.float64)
    basis = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, np.asarray(y, dtype=np.float64), rcond=None)
    return complex(a, -b)  # a cos + b sin = Re((a − i b) e^{iωt})


def sine_flight(channel: str, omega: float, amplitude: float, duration: float, rate: float, gravity: float) -> Flight:
    """A vehicle at rest and level but for ``amplitude`` sin(ωt) on ``channel`` (of MOTION_CHANNELS) at ``rate``."""
    if channel not in MOTION_CHANNELS:
        raise ValueError(f"channel must be one of {', '.join(MOTION_CHANNELS)}, got {channel!r}")
    t = np.arange(int(math.ceil(duration * rate - 1e-9)) + 1) / rate
    motion = np.zeros((len(t), 6))
    motion[:, 2] = -gravity
    motion[:, MOTION_CHANNELS.index(channel)] += amplitude * np.sin(omega * t)
    return Flight(f"OMCT {channel} {omega:.4g} rad/s", t, motion[:, :3], motion[:, 3:])


def window(omega: float) -> tuple[float, float]:
    """The fitted window (start, end), s: after :data:`SETTLE`, whole periods, at least :data:`WINDOW` s."""
    period = 2 * math.pi / omega
    return SETTLE, SETTLE + period * max(1, math.ceil(WINDOW / period - 1e-9))


@dataclass(frozen=True)
class Run:
    """One input channel at one frequency: the response of every head channel and what acted."""

    input: str
    omega: float
    amplitude: float
    response: dict[str, complex]  # head channel -> output phasor / input phasor
    governor_share: float  # share of the control periods the governor changed the command
    tilt_rate_limited: bool  # the washout's tilt rate limit acted on the input (never, for the MPC)
    limiter_share: float  # share of the time the workspace's soft limiter acted
    peak_pose: tuple[float, float, float]  # |z|, |φ|, |θ| at most, m and rad
    fault: dict[str, Any] | None = None  # the closed loop's fault that started a controlled stop (Result.fault)


def measure(
    params: Params,
    channel: str,
    omega: float,
    *,
    amplitude: float | None = None,
    closed_loop: bool = True,
    cueing: str = "washout",
    washout: Washout | None = None,
    planner: mpc.Mpc | None = None,
) -> Run:
    """One OMCT run: a sine on the vehicle's ``channel`` at ``omega`` through the chain; every head channel's response.

    Parameters
    ----------
    params : Params
        The platform, with its ``[cueing]`` table (e.g. ``Params.preset("realistic")``).
    channel : str
        The vehicle's input channel, one of ``MOTION_CHANNELS``.
    omega : float
        rad/s.
    amplitude : float, optional
        Of the vehicle's sine (m/s² or rad/s); default :data:`AMPLITUDES`.
    closed_loop : bool
        The whole chain (cueing, governor, controller, complete plant with the preset's drives);
        otherwise the cueing's command alone.
    cueing : {"washout", "mpc"}
        The washout, or the model-predictive cueing with the vehicle's future held (``preview=False``).
    washout : Washout, optional
        For the washout; built from ``params`` when not given.
    planner : Mpc, optional
        For the MPC; built from ``params`` when not given.

    Returns
    -------
    Run
        Per head channel (``MOTION_CHANNELS``) the complex ratio of output to input phasor, and the
        governor's, the tilt rate limit's and the soft limiter's share.
    """
    if cueing not in REALTIME_CUEINGS:
        raise ValueError(f"cueing must be one of {', '.join(REALTIME_CUEINGS)}, got {cueing!r}")
    amplitude = AMPLITUDES[channel] if amplitude is None else float(amplitude)
    start, end = window(omega)
    g = params.gravity
    rate = params.cueing.rate_hz
    record = sine_flight(channel, omega, amplitude, end, rate, g)
    command: CuedCommand | mpc.MpcCommand
    if cueing == "washout":
        washout = Washout.from_params(params) if washout is None else washout
        f_in, omega_in = record.at(np.arange(int(round(record.duration * rate)) + 1) / rate)
        raw = washout.inputs(f_in, omega_in)
        limited = washout.limit_tilt_rate(raw)
        command = washout.run_inputs(limited, record.name)
        rate_limited = bool(np.max(np.abs(limited[:, 3:] - raw[:, 3:])) > 1e-12)
    else:
        planner = mpc.Mpc.from_params(params) if planner is None else planner
        command = planner.run(record, preview=False)
        rate_limited = False
    governed, fault = 0.0, None
    if closed_loop:
        result = simulate(params, command, derivatives="exact", duration=record.duration, start="on-trajectory")
        every = result.stride(params.simulation.record_hz)
        state = np.hstack([result.x, result.xd, result.i])[::every]
        xdd = Plant(params).rhs(state, result.v[::every])[:, 3:6]  # ẍ from the plant: no finite differences
        t, x, xd = result.t[::every], state[:, :3], state[:, 3:6]
        events = result.summary()["events"]
        governed = events.get("command_governed", {"periods": 0})["periods"] / len(result.t)
        fault = result.fault
    else:
        t = np.arange(int(round(record.duration * params.simulation.record_hz)) + 1) / params.simulation.record_hz
        rows = command.command(t)
        x, xd, xdd = rows[:, :3], rows[:, 3:6], rows[:, 6:9]
    f, w = perception.head_motion(x, xd, xdd, np.array(params.cueing.head_position), g)
    head = np.hstack([f, w])
    keep = (t >= start - 1e-9) & (t <= end + 1e-9)
    f_v, omega_v = record.at(t[keep])
    vehicle = np.hstack([f_v, omega_v])[:, MOTION_CHANNELS.index(channel)]
    reference = phasor(t[keep], vehicle, omega)
    response = {name: phasor(t[keep], head[keep, k], omega) / reference for k, name in enumerate(MOTION_CHANNELS)}
    return Run(
        input=channel,
        omega=float(omega),
        amplitude=amplitude,
        response=response,
        governor_share=float(governed),
        tilt_rate_limited=rate_limited,
        limiter_share=float(np.mean(command.limited(t))),
        peak_pose=tuple(float(v) for v in np.max(np.abs(x), axis=0)),  # type: ignore[arg-type]
        fault=fault,
    )


@dataclass(frozen=True)
class OMCT:
    """The OMCT of one platform and cueing: every run, and per test its gain and phase over ``omega``."""

    cueing: str
    closed_loop: bool
    omega: np.ndarray
    amplitudes: dict[str, float]
    runs: dict[tuple[str, float], Run]
    tests: tuple[Test, ...] = TESTS
    model: dict[str, np.ndarray] = field(default_factory=dict)  # test name -> washout_model's response

    def response(self, name: str) -> np.ndarray:
        """The complex response of the test ``name`` at ``omega`` (NaN where it does not apply)."""
        t = by_name(name)
        if not t.applies:
            return np.full(len(self.omega), np.nan + 0j)
        return np.array([self.runs[(t.input, float(w))].response[t.output] for w in self.omega])

    def rows(self) -> list[dict[str, Any]]:
        """One row per applicable test and frequency: test, input, output, omega, gain, phase (degrees, wrapped)."""
        out = []
        for t in self.tests:
            if not t.applies:
                continue
            for w, h in zip(self.omega, self.response(t.name)):
                out.append(
                    {
                        "test": t.name,
                        "input": t.input,
                        "output": t.output,
                        "omega_rad_s": float(w),
                        "gain": float(abs(h)),
                        "phase_deg": float(np.degrees(np.angle(h))),
                    }
                )
        return out

    def at(self, name: str, omega: float = REFERENCE_OMEGA) -> tuple[float, float]:
        """Gain and phase (degrees, wrapped) of the test ``name`` at the measured frequency nearest ``omega``."""
        k = int(np.argmin(np.abs(np.log(self.omega / omega))))
        h = self.response(name)[k]
        return float(abs(h)), float(np.degrees(np.angle(h)))

    def targets(self) -> dict[str, dict[str, Any]]:
        """The issue's targets at 1 rad/s (:data:`TARGETS`), the measured values and whether each is met."""
        out = {}
        for name, target in TARGETS.items():
            gain, phase = self.at(name)
            met = abs(phase) <= target["phase_abs_max"] and gain >= target.get("gain_min", 0.0)
            out[name] = {"omega_rad_s": REFERENCE_OMEGA, "gain": gain, "phase_deg": phase, **target, "met": bool(met)}
        return out

    def summary(self) -> dict[str, Any]:
        """What ``summary.json`` holds: per test the curve, the value at 1 rad/s, the model; the targets; the runs."""
        tests = []
        for t in self.tests:
            entry: dict[str, Any] = {
                "number": t.number,
                "name": t.name,
                "kind": t.kind,
                "input": t.input,
                "output": t.output,
                "applies": t.applies,
                "note": t.note,
            }
            if t.applies:
                h = self.response(t.name)
                gain, phase = self.at(t.name)
                entry.update(
                    gain=np.abs(h).tolist(),
                    phase_deg=np.degrees(np.angle(h)).tolist(),
                    at_1_rad_s={"gain": gain, "phase_deg": phase},
                )
                if t.name in self.model:
                    m = self.model[t.name]
                    entry["washout_model"] = {"gain": np.abs(m).tolist(), "phase_deg": np.degrees(np.angle(m)).tolist()}
            tests.append(entry)
        runs = list(self.runs.values())
        return {
            "cueing": self.cueing,
            "closed_loop": self.closed_loop,
            "omega_rad_s": self.omega.tolist(),
            "amplitudes": self.amplitudes,
            "settle_s": SETTLE,
            "tests": tests,
            "targets": self.targets(),
            "governor_share_max": max(r.governor_share for r in runs),
            "limiter_share_max": max(r.limiter_share for r in runs),
            "tilt_rate_limited": [{"input": r.input, "omega_rad_s": r.omega} for r in runs if r.tilt_rate_limited],
            "faults": [{"input": r.input, "omega_rad_s": r.omega, "fault": r.fault} for r in runs if r.fault],
            "reference_boundaries": None,  # the standard's published boundaries were not at hand (docs/cueing.md)
        }


def omct(
    params: Params,
    *,
    cueing: str = "washout",
    omega: np.ndarray | None = None,
    amplitudes: dict[str, float] | None = None,
    closed_loop: bool = True,
    tests: tuple[Test, ...] = TESTS,
    workers: int | None = None,
    progress: bool = False,
) -> OMCT:
    """The OMCT of ``params``'s cueing: one run per input channel and frequency, in parallel threads.

    Parameters
    ----------
    params : Params
        The platform, its ``[cueing]`` table and drives (``Params.preset("realistic")``).
    cueing : {"washout", "mpc"}
        The cueing algorithm: the washout, or the MPC with the vehicle's future held (as live).
    omega : ndarray, optional
        rad/s; default :data:`FREQUENCIES` (twelve, 0.1 to 15.85 rad/s).
    amplitudes : dict, optional
        The vehicle's sine amplitude per input channel; default :data:`AMPLITUDES`.
    closed_loop : bool
        The whole chain (default), or the cueing's command alone.
    tests : tuple of Test
        Which tests; their inputs decide the runs.
    workers : int, optional
        Threads (the closed loop runs without the GIL); default every core.
    progress : bool
        A progress bar on a terminal (stderr).

    Returns
    -------
    OMCT
        Every run and, per test, the gain and phase; for the washout, :func:`washout_model` beside them.
    """
    from tqdm import tqdm

    if cueing not in REALTIME_CUEINGS:
        raise ValueError(f"cueing must be one of {', '.join(REALTIME_CUEINGS)}, got {cueing!r}")
    omega = FREQUENCIES if omega is None else np.asarray(omega, dtype=np.float64)
    amps = {**AMPLITUDES, **(amplitudes or {})}
    washout = Washout.from_params(params)  # for the MPC too: it checks the [cueing] table the MPC shares
    planner = mpc.Mpc.from_params(params) if cueing == "mpc" else None
    jobs = [(c, float(w)) for c in applicable_inputs(tests) for w in omega]
    jobs.sort(key=lambda job: job[1])  # the longest runs (lowest frequencies) first: the threads end together

    def one(job: tuple[str, float]) -> Run:
        return measure(
            params,
            job[0],
            job[1],
            amplitude=amps[job[0]],
            closed_loop=closed_loop,
            cueing=cueing,
            washout=washout,
            planner=planner,
        )

    with ThreadPoolExecutor(max_workers=workers or cores()) as pool:
        results = list(
            tqdm(
                pool.map(one, jobs),
                total=len(jobs),
                desc="omct",
                unit="run",
                file=sys.stderr,
                disable=None if progress else True,
            )
        )
    model = washout_model(params, omega, tests, washout) if cueing == "washout" else {}
    runs = {(r.input, r.omega): r for r in results}
    return OMCT(cueing, closed_loop, omega, {c: amps[c] for c in MOTION_CHANNELS}, runs, tests, model)


# -- the washout's own linear answer ------------------------------------------------------------


def head_jacobians(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The head's motion linearised about rest: (6, 3) matrices J0, J1, J2, head channels per z, φ, θ.

    [f + (0, 0, g); ω] ≈ J0 x + J1 ẋ + J2 ẍ for a small pose x and its derivatives, by central
    differences of :func:`perception.head_motion` (smooth, so the step's error is ~1e-12).
    """
    head = np.array(params.cueing.head_position)
    step = 1e-6
    out = []
    for which in range(3):
        J = np.zeros((6, 3))
        for axis in range(3):
            args = [np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3))]
            args[which][0, axis], args[which][1, axis] = step, -step
            f, w = perception.head_motion(args[0], args[1], args[2], head, params.gravity)
            both = np.hstack([f, w])
            J[:, axis] = (both[0] - both[1]) / (2 * step)
        out.append(J)
    return out[0], out[1], out[2]


def washout_model(
    params: Params, omega: np.ndarray, tests: tuple[Test, ...] = TESTS, washout: Washout | None = None
) -> dict[str, np.ndarray]:
    """Each applicable test's response of the washout alone, linearised: its transfer functions at ``omega``.

    The pose per input channel is the channels' transfer functions C_k (sI − A)⁻¹ B_k of the
    washout's state-space system times the input's linearised scale: heave k_z (fz + g), roll
    k_p p, pitch k_q q, the pitch tilt asin(k_t fx / g) ≈ k_t fx / g, the roll tilt
    −k_t fy / g; the head's channels are (J0 + s J1 + s² J2) of that pose (:func:`head_jacobians`).
    Exact for inputs small enough that no soft limit and no tilt rate limit acts.
    """
    washout = Washout.from_params(params) if washout is None else washout
    c, g = washout.cueing, params.gravity
    J0, J1, J2 = head_jacobians(params)
    # input channel -> (washout channel, pose axis, scale)
    paths = {
        "fz": [(0, 0, c.heave_scale)],
        "p": [(1, 1, c.roll_scale)],
        "q": [(2, 2, c.pitch_scale)],
        "fx": [(3, 2, c.tilt_scale / g)],
        "fy": [(4, 1, -c.tilt_scale / g)],
        "r": [],
    }
    n = washout.A.shape[0]
    out = {}
    for t in tests:
        if not t.applies:
            continue
        h = np.zeros(len(omega), dtype=complex)
        for k, w in enumerate(omega):
            s = 1j * w
            pose = np.zeros(3, dtype=complex)
            for channel, axis, scale in paths[t.input]:
                pose[axis] += scale * (
                    washout.C[channel] @ np.linalg.solve(s * np.eye(n) - washout.A, washout.B[:, channel])
                )
            h[k] = ((J0 + s * J1 + s**2 * J2) @ pose)[MOTION_CHANNELS.index(t.output)]
        out[t.name] = h
    return out
