"""The bridge to the C runner (``motionbase._live``, ``src/libmb/mb_live.c``): its configuration and inputs, the MPC.

The runner runs the washout, or integrates the MPC's jerks, the supervised loop and the
simulated plant every control period on absolute deadlines; no Python runs per control period.
:func:`runner_config` gives it the platform and the washout's propagators, :func:`cue_inputs`
turns each accepted sample into its five inputs (the washout's, :meth:`Washout.inputs
<motionbase.studies.washout.Washout.inputs>`, or the MPC's: the specific force's deviation from
rest and the rates), and with ``cueing="mpc"`` :class:`MpcCue` computes the MPC's jerks one step
ahead of the runner from the step records it publishes.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from motionbase import _kernels, _live
from motionbase.apps.live.protocols import Sample
from motionbase.apps.live.settings import LiveError, Settings
from motionbase.core.params import Params
from motionbase.core.platform import Plant
from motionbase.core.simulate import FAULTS
from motionbase.studies import mpc
from motionbase.studies.washout import Washout, hold_propagators


def mpc_grid(params: Params, model: mpc.Mpc) -> tuple[int, int]:
    """Control periods per MPC step, and between the input's samples (``Mpc.vehicle_inputs``' grid)."""
    rate = params.control.rate_hz
    step = rate / model.settings.rate_hz
    sample = step / mpc.SAMPLES
    if abs(sample - round(sample)) > 1e-9 or round(sample) < 1:
        raise LiveError(
            f"--cueing mpc: the control rate {rate:g} Hz is not a multiple of the MPC's input samples "
            f"({model.settings.rate_hz:g} Hz x {mpc.SAMPLES})"
        )
    return int(round(step)), int(round(sample))


def runner_config(
    params: Params, settings: Settings, drive_fd: int = -1, model: mpc.Mpc | None = None
) -> dict[str, Any]:
    """The C runner's configuration: the loop, the plant at rest at neutral, the washout's propagators.

    ``drive_fd``: a connected UDP socket the runner sends the drive datagram to every period
    (docs/live.md), or -1. With ``settings.cueing == "mpc"``: the MPC's step and sampling grid and
    its braking law's bounds, from ``model`` (built from ``params`` when None).
    """
    washout = Washout.from_params(params)
    rate, grid = params.control.rate_hz, params.cueing.rate_hz
    every = int(round(rate / grid))
    h = 1.0 / grid
    phi, f1, f2 = hold_propagators(washout.A, washout.B, h)
    blocks = [hold_propagators(washout.A, washout.B, j / rate) for j in range(every)]
    w = params.workspace
    usable = 1.0 - params.cueing.margin
    p = params.vector(_kernels.PARAM_LAYOUT)
    decimate = max(1, int(round(rate / settings.record_hz)))

    def flat(a: Any) -> bytes:
        return np.ascontiguousarray(a, dtype=np.float64).tobytes()

    cueing_config: dict[str, Any] = {
        "cueing": _live.WASHOUT,
        "step_periods": 0,
        "sample_every": 0,
        "brake_rate": flat([0.0]),
        "jerk_bound": flat(np.zeros(3)),
        "acceleration_bound": flat(np.zeros(3)),
    }
    if settings.cueing == "mpc":
        model = mpc.Mpc.from_params(params) if model is None else model
        step_periods, sample_every = mpc_grid(params, model)
        cueing_config = {
            "cueing": _live.MPC,
            "step_periods": step_periods,
            "sample_every": sample_every,
            "brake_rate": flat([mpc.BRAKE_RATE]),
            # the true bounds, as the safety filter's (mb_mpc.c's safe_jerk): the back-off is the QP's room
            "jerk_bound": flat(model.limits["jerk"]),
            "acceleration_bound": flat(model.limits["acceleration"]),
        }

    return {
        "p": flat(p),
        "plant_p": flat(p),
        "plant_state": flat(Plant(params).equilibrium(np.zeros(3))),
        "substeps": int(params.simulation.substeps),
        "controller": 0,  # computed torque in operational space (the paper's)
        "use_filter": 1,
        "stop_mask": int(FAULTS),
        "hold_after_stop": int(params.safety.after_stop == "hold"),
        "n": int(washout.A.shape[0]),
        "every": every,
        "phi": flat(phi),
        "f1": flat(f1),
        "f2": flat(f2),
        "phi_j": flat(np.stack([b[0] for b in blocks])),
        "f1_j": flat(np.stack([b[1] for b in blocks])),
        "f2_j": flat(np.stack([b[2] for b in blocks])),
        "outputs": flat(np.vstack([washout.C, washout.C @ washout.A, washout.C @ washout.A @ washout.A])),
        "low": flat(usable * np.array([w.heave[0], w.roll[0], w.pitch[0]])),
        "high": flat(usable * np.array([w.heave[1], w.roll[1], w.pitch[1]])),
        "scalars": flat([h, params.cueing.soft_knee, params.cueing.tilt_rate_threshold / params.cueing.rate_hz]),
        "washout_periods": int(round(settings.washout_time * rate)),
        "ramp_periods": int(round(settings.resume_ramp * rate)),
        "end_periods": int(round(settings.end_time * rate)),
        "decimate": decimate,
        "drive_fd": int(drive_fd),
        **cueing_config,
    }


def make_runner(params: Params, settings: Settings, drive_fd: int = -1, model: mpc.Mpc | None = None) -> Any:
    """A ``motionbase._live.Runner`` for this platform and these settings (``model``: the MPC's, with its cueing)."""
    return _live.Runner(runner_config(params, settings, drive_fd, model))


def trace_rows(data: bytes) -> np.ndarray:
    """The runner's drained bytes as trace rows (N, ``_live.ROW_WIDTH``) of float64, without a copy."""
    return np.frombuffer(data, dtype=np.float64).reshape(-1, _live.ROW_WIDTH)


# -- the MPC, one step ahead of the runner ---------------------------------------------------------

# mpc.f64: a row per MPC step boundary: the runner's step record (period, source, jerks applied,
# inputs of the step just ended), the jerks computed from it for the next step, the step's wall time
# in the MPC's thread and how long after the boundary they were queued (s; 0 in virtual time)
MPC_COLUMNS = _live.STEP_WIDTH + 3 + 2
STEP_SOURCES = {
    _live.STEP_MPC: "mpc",
    _live.STEP_LATE: "late",
    _live.STEP_REJECTED: "rejected",
    _live.STEP_BRAKE: "brake",
    _live.STEP_START: "start",
}


def mpc_inputs(sample: Sample, gravity: float) -> tuple[float, ...]:
    """The MPC's five inputs for one sample: f_x, f_y, f_z + g, p, q (as :meth:`Mpc.vehicle_inputs` takes them)."""
    f, omega = sample.f, sample.omega
    return (float(f[0]), float(f[1]), float(f[2]) + gravity, float(omega[0]), float(omega[1]))


# the MPC's inputs (3, 2) per axis [force deviation, rate] from the five: heave f_z + g; roll f_y, p; pitch f_x, q
_FORCE_INPUT = np.array(mpc.FORCE_AXIS)
_RATE_INPUT = [None if axis is None else 3 + axis for axis in mpc.RATE_AXIS]


def axis_inputs(inputs: np.ndarray) -> np.ndarray:
    """The five inputs (f_x, f_y, f_z + g, p, q) as the stepper's (3, 2) per axis [force deviation, rate]."""
    out = np.zeros((3, 2))
    out[:, 0] = inputs[_FORCE_INPUT]
    for axis, k in enumerate(_RATE_INPUT):
        if k is not None:
            out[axis, 1] = inputs[k]
    return out


class MpcCue:
    """The MPC one step ahead of the C runner: its step records in, the next step's jerks out (docs/live.md).

    At each MPC step boundary the runner publishes a record: the jerks it applies from there
    (the MPC's, or its braking law's when they were late or not finite) and the mean of the
    vehicle's input over the step just ended. The jerks are applied exactly, so the state at the
    next boundary is known now: :meth:`record` advances the stepper (:meth:`Mpc.stepper`) by the
    step's inputs and returns the jerks of the next step, for the runner to find there. A
    ``start`` record (the session's start, a resume) starts a stepper at rest at neutral, where
    the runner starts, whose first jerk is the runner's 0.
    """

    def __init__(self, model: mpc.Mpc, step_periods: int):
        self.mpc = model
        self.step_periods = step_periods
        self.stepper: mpc.MpcStepper | None = None
        self.returned: dict[int, np.ndarray] = {}  # boundary period -> the jerks the stepper returned for it
        self.seconds: list[float] = []  # per step: the stepper's wall time
        self.corrected = 0  # boundaries where the runner applied other jerks than the stepper's
        self.solver: dict[str, int] = {}  # the solver's counts summed over the steppers (one per start)

    def record(self, row: np.ndarray) -> tuple[int, np.ndarray]:
        """One step record (``_live.STEP_WIDTH``): the boundary period and the jerks (3,) of the next step."""
        period, source = int(row[0]), int(row[1])
        applied, inputs = row[2:5], row[5 : 5 + 5]
        if source == _live.STEP_START:
            self._count()
            rest = np.zeros((3, 2))  # the vehicle's input at the start: the ramp's 0
            self.stepper = self.mpc.stepper(rest)
            self.returned = {period: self.stepper.step(rest)}
        returned = self.returned.pop(period, None)
        if self.stepper is None or returned is None:
            raise LiveError(f"MPC: no step record before period {period} (the runner's ring overflowed)")
        if not np.array_equal(returned, applied):  # the runner braked: the axes advanced by what it applied
            self.corrected += 1
            self.stepper.applied(applied)
        start = time.perf_counter()
        jerks = self.stepper.step(axis_inputs(inputs))
        self.seconds.append(time.perf_counter() - start)
        self.returned[period + self.step_periods] = jerks
        return period + self.step_periods, jerks

    def _count(self) -> None:
        if self.stepper is not None:
            stats = self.stepper.stats()
            for key in ("solves", "solved", "inaccurate", "failed", "fallbacks"):
                self.solver[key] = self.solver.get(key, 0) + int(stats[key])
            self.stepper = None

    def summary(self) -> dict[str, Any]:
        """The solver's counts over the session and the steps' wall times in the MPC's thread (s)."""
        self._count()
        seconds = np.array(self.seconds)
        times: dict[str, float | None] = {"median": None, "p999": None, "worst": None}
        if len(seconds):
            times = {
                "median": float(np.median(seconds)),
                "p999": float(np.quantile(seconds, 0.999)),
                "worst": float(seconds.max()),
            }
        return {
            "rate_hz": self.mpc.settings.rate_hz,
            "horizon_s": self.mpc.settings.horizon / self.mpc.settings.rate_hz,
            "computed": len(seconds),
            "corrected": self.corrected,
            "step_seconds": times,
            **{key: self.solver.get(key, 0) for key in ("solves", "solved", "inaccurate", "failed", "fallbacks")},
        }


def washout_inputs(washout: Any, sample: Sample) -> tuple[float, ...]:
    """The washout's five channel inputs for one sample (:meth:`motionbase.studies.washout.Washout.inputs`)."""
    u = washout.inputs(np.array([sample.f]), np.array([sample.omega]))[0]
    return tuple(float(v) for v in u)


def cue_inputs(params: Params, settings: Settings) -> Callable[[Sample], tuple[float, ...]]:
    """The runner's five inputs of a sample for the session's cueing (:func:`washout_inputs`, :func:`mpc_inputs`)."""
    if settings.cueing == "mpc":
        return functools.partial(mpc_inputs, gravity=params.gravity)
    return functools.partial(washout_inputs, Washout.from_params(params))
