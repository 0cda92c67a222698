"""Model-predictive cueing: the platform's jerks chosen by a QP over a horizon, scored by the same perception.

Per platform axis (heave, roll, pitch) and MPC step (``RATE_HZ``, a horizon of ``HORIZON``
steps), one condensed QP (docs/cueing.md, "Model-predictive cueing"):

- prediction model: the axis as a triple integrator of a piecewise-constant jerk (pose, rate,
  acceleration), the specific force at the head linearised about neutral (f_x from the pitch
  and its acceleration, f_y from the roll, f_z from the heave's acceleration:
  :func:`head_coefficients`, from :func:`perception.head_motion`), the otolith model on it and
  the canal model on the axis' rate (:mod:`perception`); discretised exactly (zero-order hold
  on the jerk);
- cost: the perceived error of the axis' channels against the vehicle's perceived signals,
  each weighted by 1/threshold², plus a weight on the platform's own perceived signal (a cue
  that is not worth its false part is not given), the washout to neutral (pose, rate,
  acceleration) and the jerk;
- constraints: the workspace less ``[cueing] margin``, ``[safety]`` velocity, acceleration and
  jerk; on roll and pitch the rate at most the tilt rate threshold, the acceleration at most
  the tilt acceleration threshold and the canals' perceived rate (the canal model on the rate)
  below its threshold, so the platform's rotation is never felt as rotation, a reversal
  neither; and
  the drives: the bounds are scaled down until the inverse dynamics on every corner of the
  pose, rate and acceleration box stays within the drives' voltage and current
  (:func:`drive_scale`), all with a back-off ``BACKOFF`` for the solver's tolerance and the
  motion between MPC steps.

The axes are coupled once: the tilts' plans are solved first and the f_z they drop at the head,
g (cos φ cos θ − 1) to first order, which the linear model does not see, is given to the heave's
QP as a known disturbance (through the heave's otolith model). :class:`MpcStepper` runs the MPC
one step at a time (a live session); :meth:`Mpc.run` loops it over a flight.

The step is C (``mb_mpc_step`` in ``src/libmb/mb_mpc.c`` through ``motionbase._mpc.Stepper``, the
whole step without the GIL); this module builds its models offline. The solver: ADMM with a fixed
factor, G's products as the triple integrator's recursion and its adjoint, warm started, at most
``max_iter`` iterations, no allocation per step; a solve that fails
(non-finite, or its iterate violating the bounds by more than ``accept``) falls back on the
previous plan shifted by one step, or with none, on a braking law to neutral; every fallback is
counted. The vehicle's future: held at the last input (``preview=False``, as in a live session)
or known (``preview=True``, a recorded flight). :func:`optimum` solves one QP over the whole
flight with Clarabel (a sparse interior-point solver) as the floor.

The command (:class:`MpcCommand`) is the jerk integrated exactly: pose, rate and acceleration
exact at any time, for ``mb.simulate(..., derivatives="exact")``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motionbase import _kernels, _mpc
from motionbase.core.axes import DOF_NAMES
from motionbase.core.params import Params
from motionbase.core.platform import Platform
from motionbase.studies import perception
from motionbase.studies.flight import Flight
from motionbase.studies.realisation import controller_canonical

RATE_HZ = 20.0  # MPC steps per second
HORIZON = 50  # steps: 2.5 s
BACKOFF = 0.95  # the constraints at 95 % of the bounds: the solver's tolerance and the motion between steps
SAMPLES = 50  # samples of the vehicle's input per step averaged into its inputs (1 kHz at 20 Hz)
BRAKE_RATE = 2.0  # rad/s: the triple pole of the fallback's brake to neutral (mb_brake_jerk; the live runner's too)
FORCE_AXIS = (2, 1, 0)  # the head's specific-force component each platform axis cues
RATE_AXIS = (None, 0, 1)  # and its rotation-rate component
FAILED = 2  # mb_mpc's status of a failed solve
HARD_OUTPUTS = 3  # the constrained outputs that are the platform's bounds (pose, rate, acceleration; mb_mpc.h)


@dataclass(frozen=True)
class Settings:
    """The MPC's weights (relative to 1/threshold² on each perceived error) and its solver's settings."""

    rate_hz: float = RATE_HZ
    horizon: int = HORIZON
    false_weight: float = 0.05  # the platform's own perceived signal, against the error's 1 (pitch)
    # the roll's: a held lateral force is mostly a transient (a gust, a kick), which the rate-limited roll reaches
    # late and holds after it is gone (docs/cueing.md: the doublet's f_y 1.029 at 0.05)
    roll_false_weight: float = 0.15
    heave_false_weight: float = 12.0  # the heave's: its cues are mostly the wrong way (docs/cueing.md)
    pose_weight: float = 0.005  # (pose / usable pose)², the washout to neutral, roll and pitch
    heave_pose_weight: float = 0.1  # the heave's: its sustained f_z cannot be cued, only its onsets
    velocity_weight: float = 0.02  # (rate / its bound)²
    acceleration_weight: float = 0.02  # (acceleration / its bound)²
    jerk_weight: float = 0.001  # (jerk / its bound)²
    terminal_weight: float = 20.0  # the rate and acceleration at the horizon's end, times the above
    rho: float = 0.1
    sigma: float = 1e-6
    alpha: float = 1.6
    eps: float = 1e-4  # of the scaled problem: jerks and constrained quantities in units of their bounds
    max_iter: int = 150
    # an unconverged iterate is used within 1.05 × the bounds the QP is given (0.9975 of the true ones): the safety
    # filter (mb_mpc.c's safe_jerk) keeps the applied jerk within the true bounds whatever the plan, and at an onset the
    # fallback (the last plan) would miss it
    accept: float = 1.0 - BACKOFF
    warm_start: bool = True  # from the last plan shifted by one step (its duals too); else from zero
    tilt_drop: bool = True  # the heave told the f_z drop of the tilts' plans, g (cos φ cos θ − 1) at the head
    checked_steps: int = 20  # over the horizon's first second: the part of a plan a fallback may apply
    perceived_rate_bound: bool = True  # roll and pitch: the canal's perceived rate within its threshold (rows of G)


def head_coefficients(params: Params) -> np.ndarray:
    """(3, 2): per axis (heave, roll, pitch) df/dx and df/dẍ of its force component at the head, at neutral."""
    head = np.array(params.cueing.head_position, dtype=np.float64)
    g = params.gravity
    out = np.zeros((3, 2))
    eps = 1e-6
    for axis in range(3):
        for k, which in enumerate((0, 2)):  # the pose, the acceleration
            rows = np.zeros((2, 3, 3))
            rows[0, which, axis], rows[1, which, axis] = eps, -eps
            f, _ = perception.head_motion(rows[:, 0], rows[:, 1], rows[:, 2], head, g)
            out[axis, k] = (f[0, FORCE_AXIS[axis]] - f[1, FORCE_AXIS[axis]]) / (2 * eps)
    return out


def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    from scipy import linalg

    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def drive_scale(params: Params, pose: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> float:
    """The largest factor ≤ 1 on the rate and acceleration bounds that keeps the drives within their limits.

    The motor inverse dynamics (:meth:`Platform.motor_inverse_dynamics`: current and voltage of
    the legs for a pose, rate and acceleration) on every corner of the box ±``pose``,
    ±``velocity``, ±``acceleration`` and its centre planes (3⁹ points) must stay under the
    drives' voltage and current; the factor is halved towards 0 until it does (bisection). A
    sampled bound, not a proof: the legs' loads are smooth in the pose and nearly linear in the
    rate and acceleration, so their extremes lie at or near the corners.
    """
    lim = params.limits
    if not (np.isfinite(lim.voltage) or np.isfinite(lim.current)):
        return 1.0
    plat = Platform(params)
    levels = np.array([-1.0, 0.0, 1.0])
    grid = np.stack(np.meshgrid(*([levels] * 9), indexing="ij"), axis=-1).reshape(-1, 9)

    def fits(scale: float) -> bool:
        x = grid[:, :3] * pose
        xd = grid[:, 3:6] * velocity * scale
        xdd = grid[:, 6:] * acceleration * scale
        i, v = plat.motor_inverse_dynamics(x, xd, xdd)
        return bool(np.max(np.abs(v)) <= lim.voltage and np.max(np.abs(i)) <= lim.current)

    if fits(1.0):
        return 1.0
    low, high = 0.0, 1.0
    for _ in range(20):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if fits(mid) else (low, mid)
    return low


@dataclass(frozen=True)
class AxisModel:
    """One axis' prediction model (discrete, at the MPC's step), its condensed QP and its vehicle predictor."""

    name: str
    Ad: np.ndarray  # (ns, ns): state [pose, rate, acceleration, otolith (2), canal (3, roll and pitch)]
    Bd: np.ndarray  # (ns,)
    outputs: np.ndarray  # (nc, ns): the perceived channels (force, and rate on roll and pitch)
    bounds: np.ndarray  # pose, rate, acceleration, jerk: the constraints (after the back-off)
    constrained: np.ndarray  # (nout, ns): the constrained outputs of the state (pose, rate, acceleration[, ω̂])
    limits: np.ndarray  # (nout,): their bounds (after the back-off)
    weights: np.ndarray  # per perceived channel: the error's weight, 1/threshold²
    qp: dict[str, np.ndarray]  # Minv, H, G (and its recursion A, b), Fx, Fr, Gx, lo, hi, rho: mb_mpc.h
    jerk_scale: float  # u = jerk / jerk_scale in the QP
    # the vehicle's perception: per channel discrete (Ad, Bd, C) at the step, for the hold prediction
    vehicle: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
    hold: list[tuple[np.ndarray, np.ndarray]]  # per channel: (N, n_c) from the state, (N,) from the held input
    forced: np.ndarray  # (N, N): the otolith's output over the horizon from a known input sequence (its Toeplitz)


def _false_weight(settings: Settings, axis: int) -> float:
    return (settings.heave_false_weight, settings.roll_false_weight, settings.false_weight)[axis]


def _model(params: Params, axis: int, settings: Settings, bounds: np.ndarray) -> AxisModel:
    from scipy import linalg

    dt = 1.0 / settings.rate_hz
    N = settings.horizon
    coef = head_coefficients(params)[axis]
    Ao, bo, co = controller_canonical(*perception.otolith_tf())
    channels = [(Ao, bo, co)]
    thresholds = [perception.FORCE_THRESHOLDS[FORCE_AXIS[axis]]]
    rate_axis = RATE_AXIS[axis]
    if rate_axis is not None:
        channels.append(controller_canonical(*perception.canal_tf()))
        thresholds.append(perception.RATE_THRESHOLDS[rate_axis])
    ns = 3 + sum(len(b) for _, b, _ in channels)
    A = np.zeros((ns, ns))
    B = np.zeros((ns, 1))
    A[0, 1] = A[1, 2] = 1.0
    B[2, 0] = 1.0
    outputs = np.zeros((len(channels), ns))
    start = 3
    for k, (a, b, c) in enumerate(channels):
        s = slice(start, start + len(b))
        A[s, s] = a
        if k == 0:  # the otolith on the linearised force at the head: c0 pose + c2 acceleration
            A[s, 0] += b * coef[0]
            A[s, 2] += b * coef[1]
        else:  # the canal on the rate
            A[s, 1] += b
        outputs[k, s] = c
        start += len(b)
    Ad, Bd2 = _zoh(A, B, dt)
    Bd = Bd2[:, 0]
    # condensing: the states at steps 1..N, S = Phi s0 + Gam u
    Phi = np.zeros((N, ns, ns))
    Gam = np.zeros((N, ns, N))
    powers = [np.eye(ns)]
    for _ in range(N):
        powers.append(Ad @ powers[-1])
    for i in range(N):
        Phi[i] = powers[i + 1]
        for j in range(i + 1):
            Gam[i, :, j] = powers[i - j] @ Bd
    weights = 1.0 / np.square(thresholds)
    false_weight = _false_weight(settings, axis)
    jerk = bounds[3]
    H = settings.jerk_weight / jerk**2 * np.eye(N)
    Fx = np.zeros((N, ns))
    Fr = np.zeros((N, N * len(channels)))
    for k in range(len(channels)):
        T = np.einsum("s,isj->ij", outputs[k], Gam)
        Y = np.einsum("s,ist->it", outputs[k], Phi)
        w = weights[k]
        H += (1 + false_weight) * w * T.T @ T
        Fx += (1 + false_weight) * w * T.T @ Y
        Fr[:, k * N : (k + 1) * N] = -w * T.T
    motion = [settings.heave_pose_weight if axis == 0 else settings.pose_weight]
    motion += [settings.velocity_weight, settings.acceleration_weight]
    for state in range(3):
        per_step = np.full(N, motion[state] / bounds[state] ** 2)
        if state > 0:
            per_step[-1] *= settings.terminal_weight
        T, Y = Gam[:, state, :], Phi[:, state, :]
        H += T.T @ (per_step[:, None] * T)
        Fx += T.T @ (per_step[:, None] * Y)
    # scale: u = jerk / J, the constrained rows in units of their bounds, the cost to a unit diagonal
    H, Fx, Fr = 2 * H * jerk**2, 2 * Fx * jerk, 2 * Fr * jerk
    cost = float(np.mean(np.diag(H)))
    H, Fx, Fr = H / cost, Fx / cost, Fr / cost
    # the constrained outputs: pose, rate, acceleration and, on roll and pitch, the canal's perceived rate ω̂ within
    # its threshold, so that a rotation is not felt even where the rate reverses (a reversal within the rate bound is
    # felt up to twice it by canals adapted to the first rate); each over its bound, in units of it
    constrained = np.eye(ns)[:3]
    limits = bounds[:3]
    if rate_axis is not None and settings.perceived_rate_bound:
        constrained = np.vstack([constrained, outputs[1]])
        limits = np.append(limits, BACKOFF * perception.RATE_THRESHOLDS[rate_axis])
    rows = constrained / limits[:, None]
    G = np.vstack([np.einsum("s,isj->ij", row, Gam) * jerk for row in rows] + [np.eye(N)])
    Gx = np.vstack([np.einsum("s,ist->it", row, Phi) for row in rows] + [np.zeros((N, ns))])
    m = G.shape[0]
    rho = settings.rho / np.sum(G**2, axis=1)  # the rows equilibrated: ρ_i = ρ / ‖G_i‖²
    Minv = np.linalg.inv(H + settings.sigma * np.eye(N) + G.T @ (rho[:, None] * G))
    qp = {
        "Minv": Minv,
        "H": H,
        "G": G,
        "Fx": Fx,
        "Fr": Fr,
        "Gx": Gx,
        "lo": -np.ones(m),
        "hi": np.ones(m),
        "rho": rho,
    }
    qp = {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in qp.items()}
    # G's structure for the solver (mb_mpc.h): the recursion over the states the constrained outputs need (the
    # triple integrator, and the canal it drives; the otolith feeds neither), in coordinates whose first states are
    # those outputs over their bounds (T = [rows; a basis of the rest], the rows' null space), its response to u
    keep = np.arange(3) if len(rows) == 3 else np.concatenate([np.arange(3), np.arange(ns - len(channels[1][1]), ns)])
    T = np.vstack([rows[:, keep], linalg.null_space(rows[:, keep]).T])
    qp["A"] = np.ascontiguousarray(T @ Ad[np.ix_(keep, keep)] @ np.linalg.inv(T))
    qp["b"] = np.ascontiguousarray(T @ Bd[keep] * jerk)
    vehicle, hold = [], []
    for a, b, c in channels:
        ad, bd = _zoh(a, b[:, None], dt)
        vehicle.append((ad, bd[:, 0], c))
        rows_x, rows_u = np.zeros((N, len(b))), np.zeros(N)
        M, acc = np.eye(len(b)), np.zeros(len(b))
        for i in range(N):
            acc = ad @ acc + bd[:, 0]
            M = ad @ M
            rows_x[i], rows_u[i] = c @ M, c @ acc
        hold.append((rows_x, rows_u))
    ad, bd, c = vehicle[0]
    markov = [c @ np.linalg.matrix_power(ad, i) @ bd for i in range(N)]
    forced = np.array([[markov[i - j] if j <= i else 0.0 for j in range(N)] for i in range(N)])
    return AxisModel(
        DOF_NAMES[axis], Ad, Bd, outputs, bounds, constrained, limits, weights, qp, jerk, vehicle, hold, forced
    )


@dataclass(frozen=True)
class Mpc:
    """The model-predictive cueing of one platform: three axis models and their QPs (:meth:`from_params`)."""

    params: Params
    settings: Settings
    models: tuple[AxisModel, AxisModel, AxisModel]
    limits: dict[str, list[float]]  # the constraints per axis before the back-off, and the drives' factor

    @classmethod
    def from_params(cls, params: Params, settings: Settings | None = None) -> Mpc:
        """Build the axis models and their QPs from the platform's workspace, ``[safety]`` and ``[cueing]``."""
        settings = Settings() if settings is None else settings
        c, s, w = params.cueing, params.safety, params.workspace
        pose = (1.0 - c.margin) * np.array([min(-lo, hi) for lo, hi in (w.heave, w.roll, w.pitch)])
        # a tilt β lowers f_z by g (1 − cos β): each tilt within tilt_max (the box, not the washout's circle)
        pose[1:] = np.minimum(pose[1:], c.tilt_max)
        velocity = np.array(s.velocity, dtype=np.float64)
        acceleration = np.array(s.acceleration, dtype=np.float64)
        velocity[1:] = np.minimum(velocity[1:], c.tilt_rate_threshold)  # rotation never felt as rotation
        acceleration[1:] = np.minimum(acceleration[1:], c.tilt_acceleration_threshold)
        scale = drive_scale(params, pose, velocity, acceleration)
        velocity, acceleration = velocity * scale, acceleration * scale
        # the jerk: [safety]'s, and at most what reverses the acceleration bound in one MPC step (2 A / dt), which
        # is all the rotation's small acceleration bound can use; the QP's variables are scaled by it
        jerk = np.minimum(np.array(s.jerk, dtype=np.float64), 2 * acceleration * settings.rate_hz)
        bounds = np.column_stack([pose, velocity, acceleration, jerk]) * BACKOFF
        models = tuple(_model(params, axis, settings, bounds[axis]) for axis in range(3))
        limits = {
            "pose": pose.tolist(),
            "velocity": velocity.tolist(),
            "acceleration": acceleration.tolist(),
            "jerk": jerk.tolist(),
            "drive_scale": [scale],
        }
        return cls(params, settings, models, limits)  # type: ignore[arg-type]

    def vehicle_inputs(self, flight: Flight) -> tuple[np.ndarray, np.ndarray]:
        """The grid's times and the vehicle's per-axis inputs (K + 1, 3, 2): force deviation and rate.

        Averaged over each MPC step (the step before the grid point) from the flight at 1 kHz, so
        an event shorter than a step is not lost or aliased.
        """
        rate = self.settings.rate_hz
        steps = int(np.ceil(flight.duration * rate - 1e-9))
        sub = SAMPLES
        fine = np.clip((np.arange(steps * sub + 1) - sub + 1) / (rate * sub), 0.0, flight.duration)
        f, omega = flight.at(fine)
        f = f + np.array([0.0, 0.0, self.params.gravity])
        out = np.zeros((steps + 1, 3, 2))
        for axis in range(3):
            fa = f[:, FORCE_AXIS[axis]]
            out[:, axis, 0] = np.concatenate([[fa[0]], fa[1:].reshape(steps, sub).mean(axis=1)])
            if RATE_AXIS[axis] is not None:
                wa = omega[:, RATE_AXIS[axis]]
                out[:, axis, 1] = np.concatenate([[wa[0]], wa[1:].reshape(steps, sub).mean(axis=1)])
        return np.arange(steps + 1) / rate, out

    def _start(self, model: AxisModel, axis: int, u0: np.ndarray) -> np.ndarray:
        """The axis' state at rest in the first sample's steady optimum, and its perception adapted to it."""
        st = self.settings
        coef = head_coefficients(self.params)[axis]
        gain = perception.OTOLITH_GAIN
        w = model.weights[0]
        pose = 0.0
        if axis > 0:  # the steady tilt: min (1 + λ) w (K c θ)² − 2 w K c θ K f0 + q θ²
            q = st.pose_weight / model.bounds[0] ** 2
            pose = w * gain**2 * coef[0] * u0[0] / ((1 + _false_weight(st, axis)) * w * (gain * coef[0]) ** 2 + q)
            pose = float(np.clip(pose, -0.9 * model.bounds[0], 0.9 * model.bounds[0]))
        s = np.zeros(model.Ad.shape[0])
        s[0] = pose
        Ao, bo, _ = model.vehicle[0]
        no = len(bo)
        s[3 : 3 + no] = np.linalg.solve(np.eye(no) - Ao, bo) * coef[0] * pose  # adapted to the tilt's force
        return s

    def reference(self, inputs: np.ndarray) -> np.ndarray:
        """The vehicle's perceived signals (K + 1, 3, 2) of its inputs (K + 1, 3, 2) (:meth:`vehicle_inputs`).

        From the steady state of the first sample, the heave's force relative to the first
        sample's (as :class:`MpcStepper` takes it); the rate channel of the heave is 0. The
        reference a preview knows (``MpcStepper.step``'s ``future``).
        """
        u_in = np.array(inputs, dtype=np.float64)
        u_in[:, 0, 0] -= u_in[0, 0, 0]
        out = np.zeros(u_in.shape)
        for axis, model in enumerate(self.models):
            for ch, (ad, bd, c) in enumerate(model.vehicle):
                x = _steady(ad, bd, u_in[0, axis, ch])
                xs = np.zeros((len(u_in), len(bd)))
                for k in range(len(u_in)):
                    if k > 0:
                        x = ad @ x + bd * u_in[k, axis, ch]
                    xs[k] = x
                out[:, axis, ch] = xs @ c
        return out

    def stepper(self, first_inputs: np.ndarray, *, fail: bool = False) -> MpcStepper:
        """The receding-horizon MPC one step at a time (:class:`MpcStepper`), from the first sample's steady state.

        ``first_inputs``: (3, 2) per axis [force deviation, rate], a row of :meth:`vehicle_inputs`.
        ``fail``: every solve is made to fail (the test of the fallback).
        """
        return MpcStepper(self, first_inputs, fail=fail)

    def run(self, flight: Flight, *, preview: bool = False, fail: bool = False) -> MpcCommand:
        """The receding-horizon MPC over a flight (:class:`MpcStepper` at every grid point).

        ``preview``: the vehicle's future perceived signals over the horizon are known (a recorded
        flight); otherwise the last input is held over the horizon (a live session). ``fail``:
        every solve is made to fail (the test of the fallback).
        """
        N = self.settings.horizon
        t, u_in = self.vehicle_inputs(flight)
        K = len(t) - 1
        ref = self.reference(u_in) if preview else None
        stepper = self.stepper(u_in[0], fail=fail)
        pva = np.zeros((K + 1, 3, 3))
        jerks = np.zeros((K, 3))
        pva[0] = stepper.state
        for k in range(K):
            future = None if ref is None else ref[np.minimum(np.arange(k + 1, k + N + 1), K)]
            jerks[k] = stepper.step(u_in[k], future)
            pva[k + 1] = stepper.state
        stats = stepper.stats()
        stats["preview"] = preview
        return MpcCommand(f"mpc{' preview' if preview else ''} {flight.name}", self.settings.rate_hz, pva, jerks, stats)


def _steady(ad: np.ndarray, bd: np.ndarray, u: float) -> np.ndarray:
    """The steady state of x' = ad x + bd u."""
    return np.linalg.solve(np.eye(len(bd)) - ad, bd) * u


class MpcStepper:
    """The receding-horizon MPC one step at a time (:meth:`Mpc.stepper`), as a live session runs it.

    At each step (every 1/``rate_hz`` s) :meth:`step` takes the vehicle's inputs averaged over
    the step before, advances the vehicle's perception models by them, predicts the perceived
    reference over the horizon (held at the input, or the ``future`` given), solves the three
    axes' QPs warm started from the last plan shifted by one step (the tilts first, the heave
    told the f_z their plans drop at the head), falls back on a failed solve (the last accepted
    plan, shifted; with none, a brake to neutral at ``BRAKE_RATE``), passes each jerk through
    the safety filter and advances the axes' models by it. All of it is C (``mb_mpc_step`` in
    ``src/libmb/mb_mpc.c``, through ``motionbase._mpc.Stepper``), run without the GIL; this
    class builds the stepper once from the axis models and the start state. :attr:`state` is
    the platform's pose, rate and acceleration per axis at the current step boundary; the
    per-step statuses, iterations, times and fallbacks are kept in C for :meth:`stats`.
    """

    def __init__(self, mpc: Mpc, first_inputs: np.ndarray, *, fail: bool = False) -> None:
        self.mpc = mpc
        args, kwargs = c_stepper_arguments(mpc, first_inputs, fail=fail)
        self._c = _mpc.Stepper(*args, **kwargs)

    @property
    def state(self) -> np.ndarray:
        """(3, 3): per axis (heave, roll, pitch) pose, rate and acceleration at the current step boundary."""
        return self._c.state

    @property
    def drop_state(self) -> np.ndarray:
        """The heave's otolith model on the tilts' f_z drop at the head (the vehicle's perception of it)."""
        return self._c.drop_state

    def step(self, inputs: np.ndarray, future: np.ndarray | None = None) -> np.ndarray:
        """The safe-filtered jerks (3,) over the next 1/``rate_hz`` s for this step's averaged inputs (3, 2).

        ``future``: (N, 3, 2) the vehicle's perceived signals over the horizon (a preview, as
        :meth:`Mpc.reference` gives them), or None: the input held.
        """
        return self._c.step(inputs, future)

    def applied(self, jerks: np.ndarray) -> None:
        """The platform applied these jerks (3,) over the last step, not those :meth:`step` returned.

        A live runner that braked instead (docs/live.md): the axes, and the heave's otolith on the
        tilts' f_z drop, advance from the step's start by what was applied.
        """
        self._c.applied(jerks)

    def records(self) -> dict[str, np.ndarray]:
        """The steps' records, kept in C: per step and axis (K, 3) and per step (K,).

        Per axis ``status``, ``iterations``, ``fallback``, the solve's ``seconds`` and
        ``cpu_seconds``; per step the whole step's ``step_seconds`` and ``step_cpu_seconds``
        (wall and the thread's CPU time).
        """
        return self._c.records()

    def stats(self) -> dict[str, Any]:
        """The solver's statistics over the steps so far: solves, failures, fallbacks, iterations and times."""
        st = self.mpc.settings
        records = self.records()
        statuses, iterations = records["status"], records["iterations"]
        return {
            "rate_hz": st.rate_hz,
            "horizon_steps": st.horizon,
            "horizon_s": st.horizon / st.rate_hz,
            "solves": int(statuses.size),
            "solved": int(np.sum(statuses == 0)),
            "inaccurate": int(np.sum(statuses == 1)),
            "failed": int(np.sum(statuses == FAILED)),
            "fallbacks": int(np.sum(records["fallback"])),
            "iterations_median": float(np.median(iterations)) if iterations.size else 0.0,
            "iterations_max": int(np.max(iterations)) if iterations.size else 0,
            "step_seconds": _timing(records["seconds"].sum(axis=1)),  # the three axes' solves of one step, wall
            "step_cpu_seconds": _timing(records["cpu_seconds"].sum(axis=1)),  # and the thread's CPU time
            "whole_step_seconds": _timing(records["step_seconds"]),  # the whole step in C around them, wall
            "whole_step_cpu_seconds": _timing(records["step_cpu_seconds"]),  # and its CPU time
            "limits": self.mpc.limits,
        }


def c_stepper_arguments(
    mpc: Mpc, first_inputs: np.ndarray, *, fail: bool = False
) -> tuple[tuple[Any, ...], dict[str, Any]]:
    """What ``_mpc.Stepper`` (mb_mpc_step's stepper) is built from: the axis models, the settings and the start.

    The start: each axis at rest in the first sample's steady optimum (:meth:`Mpc._start`), the
    vehicle's perception steady in the first sample, the heave's force relative to it.
    """
    first = np.array(first_inputs, dtype=np.float64).reshape(3, 2)
    st = mpc.settings
    f0 = float(first[0, 0])  # the heave cannot hold a sustained f_z: the pilot adapted to the first
    first[0, 0] -= f0
    start = [mpc._start(model, axis, first[axis]) for axis, model in enumerate(mpc.models)]
    vehicle = [  # per axis and channel: the vehicle's perception, steady in the first sample
        _steady(ad, bd, first[axis, ch])
        for axis, model in enumerate(mpc.models)
        for ch, (ad, bd, _) in enumerate(model.vehicle)
    ]
    args = (
        tuple(_c_axis(model) for model in mpc.models),
        mpc.models[0].forced,
        f0,
        np.concatenate(start),
        np.concatenate(vehicle),
    )
    kwargs = {
        "dt": 1.0 / st.rate_hz,
        "head": np.array(mpc.params.cueing.head_position, dtype=np.float64),
        "gravity": float(mpc.params.gravity),
        "brake_rate": BRAKE_RATE,
        "drop_gain": 1 + st.heave_false_weight,
        "sigma": st.sigma,
        "alpha": st.alpha,
        "eps": st.eps,
        "max_iter": st.max_iter,
        "accept": st.accept,
        "checked": st.checked_steps,
        "hard": HARD_OUTPUTS,
        "warm_start": st.warm_start,
        "tilt_drop": st.tilt_drop,
        "fail": fail,
    }
    return args, kwargs


def _c_axis(model: AxisModel) -> dict[str, Any]:
    """One axis model's arrays as ``_mpc.Stepper`` takes them (C-contiguous float64; mb_mpc.h's mb_mpc_axis)."""
    c = np.ascontiguousarray
    return {
        "qp": model.qp,
        "Ad": c(model.Ad),
        "Bd": c(model.Bd),
        "jerk_scale": float(model.jerk_scale),
        "bound": c(model.bounds / BACKOFF),  # the true bounds: the back-off is the solver's and the filter's room
        "vehicle": tuple((c(ad), c(bd)) for ad, bd, _ in model.vehicle),
        "hold": tuple((c(hx), c(hu)) for hx, hu in model.hold),
    }


def _timing(seconds: np.ndarray) -> dict[str, float]:
    if len(seconds) == 0:
        return {"median": 0.0, "p999": 0.0, "max": 0.0}
    return {
        "median": float(np.median(seconds)),
        "p999": float(np.quantile(seconds, 0.999)),
        "max": float(np.max(seconds)),
    }


@dataclass(frozen=True)
class MpcCommand:
    """The MPC's command: a piecewise-constant jerk integrated exactly; rows [x, ẋ, ẍ] at any time (a ``Command``)."""

    name: str
    rate: float  # Hz of the MPC's grid
    grid: np.ndarray  # (K + 1, 3 axes, 3): pose, rate, acceleration at t = k / rate
    jerks: np.ndarray  # (K, 3): the jerk over [k, k + 1) / rate
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Seconds covered by the grid."""
        return len(self.jerks) / self.rate

    def command(self, t: np.ndarray) -> np.ndarray:
        """Rows [x, ẋ, ẍ] (N, 9): exact, the jerk constant between grid points; held at rest outside."""
        t = np.asarray(t, dtype=np.float64)
        K = len(self.jerks)
        h = 1.0 / self.rate
        k = np.clip(np.floor(t * self.rate + 1e-9).astype(np.int64), 0, max(K - 1, 0))
        tau = np.clip(t - k * h, 0.0, h)[:, None]
        j = self.jerks[k] if K else np.zeros((len(t), 3))
        p, v, a = self.grid[k, :, 0], self.grid[k, :, 1], self.grid[k, :, 2]
        before = t < 0
        after = t > K * h
        x, xd, xdd = _kernels.constant_jerk(p, v, a, j, tau)  # the exact cubic, as the live runner's and the step's
        x[before], xd[before], xdd[before] = self.grid[0, :, 0], 0.0, 0.0
        end = self.grid[-1]
        x[after] = end[:, 0] + end[:, 1] * (t[after, None] - K * h)  # beyond: along the last rate
        xd[after], xdd[after] = end[:, 1], 0.0
        return np.hstack([x, xd, xdd])

    def limited(self, t: np.ndarray) -> np.ndarray:
        """No limiter: the constraints are the QP's (N,) of False."""
        return np.zeros(len(np.asarray(t)), dtype=bool)


# how far past its bounds the optimum's command may run, relative: the interior-point solver's tolerance
OPTIMUM_TOLERANCE = 1e-6


def optimum(params: Params, flight: Flight, settings: Settings | None = None) -> MpcCommand:
    """The full-preview optimum: one QP per axis over the whole flight (Clarabel, sparse), the floor.

    The same model, cost and constraints as :class:`Mpc` with the horizon the whole flight and
    the vehicle's perceived signals all known; solved to the interior-point solver's accuracy.
    The command, integrated from the QP's jerks, is checked against the QP's bounds (the
    workspace and ``[safety]``, backed off): a solve that failed raises ValueError rather than
    give a command beyond them.
    """
    import clarabel
    from scipy import sparse

    mpc = Mpc.from_params(params, settings)
    st = mpc.settings
    t, u_in = mpc.vehicle_inputs(flight)
    K = len(t) - 1
    pva = np.zeros((K + 1, 3, 3))
    jerks = np.zeros((K, 3))
    info: dict[str, Any] = {"solver": "clarabel " + clarabel.__version__, "status": []}
    ref = mpc.reference(u_in)
    u_in[:, 0, 0] -= u_in[0, 0, 0]  # as the stepper: the heave relative to the first sample's f_z
    for axis, model in enumerate(mpc.models):
        s0 = mpc._start(model, axis, u_in[0, axis])
        jerk, sol = _full_qp(model, st, s0, ref[1:, axis, : len(model.vehicle)], sparse, clarabel)
        info["status"].append(sol)
        jerks[:, axis] = np.clip(jerk, -model.bounds[3], model.bounds[3])
        s = s0
        pva[0, axis] = s[:3]
        for k in range(K):
            s = model.Ad @ s + model.Bd * jerks[k, axis]
            pva[k + 1, axis] = s[:3]
        # the pose, rate and acceleration over their bounds, at most: <= 1 where the QP holds them
        worst = float(np.max(np.abs(pva[:, axis]) / model.limits[:3]))
        if not worst <= 1 + OPTIMUM_TOLERANCE:  # NaN too: a solve that failed gives no command
            raise ValueError(
                f"optimum: {flight.name}: the {model.name} QP ({sol}) gives a command {worst:.3g} times its bounds "
                "(the workspace and [safety], backed off): refused, no command is written"
            )
    info["limits"] = mpc.limits
    return MpcCommand(f"optimum {flight.name}", st.rate_hz, pva, jerks, info)


def _full_qp(
    model: AxisModel, st: Settings, s0: np.ndarray, ref: np.ndarray, sparse: Any, clarabel: Any
) -> tuple[np.ndarray, str]:
    """One axis' QP over the whole flight in the sparse form: states and jerks, the dynamics as equalities."""
    K = len(ref)
    ns = model.Ad.shape[0]
    nx = K * ns
    J = model.bounds[3]
    # cost ½ wᵀ P w + qᵀ w with w = [s_1 … s_K, u_0 … u_{K−1}] (u the jerk / J)
    diag_state = np.zeros((K, ns, ns))
    lin = np.zeros((K, ns))
    for ch in range(len(model.vehicle)):
        c = model.outputs[ch]
        w = model.weights[ch]
        false_weight = _false_weight(st, DOF_NAMES.index(model.name))
        diag_state += (1 + false_weight) * w * np.outer(c, c)
        lin += -w * ref[:, ch, None] * c[None, :]
    motion = [st.heave_pose_weight if model.name == "heave" else st.pose_weight]
    motion += [st.velocity_weight, st.acceleration_weight]
    for state in range(3):
        per_step = np.full(K, motion[state] / model.bounds[state] ** 2)
        if state > 0:
            per_step[-1] *= st.terminal_weight
        diag_state[:, state, state] += per_step
    P = sparse.block_diag([sparse.block_diag(list(diag_state)), sparse.identity(K) * st.jerk_weight], format="csc")
    P = 2 * P
    q = 2 * np.concatenate([lin.ravel(), np.zeros(K)])
    scale = float(np.mean(P.diagonal()[P.diagonal() > 0]))
    P, q = P / scale, q / scale
    # dynamics: s_{k+1} − Ad s_k − Bd J u_k = 0 (s_0 given)
    eye = sparse.identity(nx, format="csc")
    shift = sparse.kron(sparse.eye(K, k=-1), model.Ad, format="csc")
    Bu = sparse.kron(sparse.identity(K), model.Bd[:, None] * J, format="csc")
    A_eq = sparse.hstack([eye - shift, -Bu], format="csc")
    b_eq = np.zeros(nx)
    b_eq[:ns] = model.Ad @ s0
    # bounds: the constrained outputs per step (|pose|, |rate|, |acceleration|, |ω̂|), |u| ≤ 1
    nout = len(model.limits)
    sel = sparse.kron(sparse.identity(K), sparse.csc_matrix(model.constrained), format="csc")
    C = sparse.vstack(
        [
            sparse.hstack([sel, sparse.csc_matrix((nout * K, K))]),
            sparse.hstack([sparse.csc_matrix((K, nx)), eye[:K, :K]]),
        ],
        format="csc",
    )
    bound = np.concatenate([np.tile(model.limits, K), np.ones(K)])
    A = sparse.vstack([A_eq, C, -C], format="csc")
    b = np.concatenate([b_eq, bound, bound])
    cones = [clarabel.ZeroConeT(nx), clarabel.NonnegativeConeT(2 * len(bound))]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(P, q, A, b, cones, settings)
    solution = solver.solve()
    w = np.asarray(solution.x)
    return w[nx:] * J, str(solution.status)


def with_settings(mpc: Mpc, **changes: Any) -> Mpc:
    """The same platform's MPC with settings changed (rebuilds the QPs)."""
    return Mpc.from_params(mpc.params, dataclasses.replace(mpc.settings, **changes))
