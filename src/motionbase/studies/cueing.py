"""Motion cueing: from a vehicle's motion at the pilot to the platform's command, scored by perception.

Classical washout adapted to heave, roll and pitch (docs/cueing.md), with the values of the
``[cueing]`` table:

- the heave, roll and pitch inputs pass a critically damped pre-filter P(s) = ω_in³ / (s + ω_in)³;
- heave: a = soft(k_z (fz + g)), high-passed in third order and integrated twice,
  z = P s / ((s + ω_b)(s² + 2ζ ω_z s + ω_z²)) a;
- roll and pitch: soft(k_p p) and soft(k_q q) high-passed in second order and integrated,
  φ = P s / (s² + 2ζ ω s + ω²) p;
- tilt coordination: the sustained fx and fy become a pitch and a roll that show the pilot
  gravity instead, asin(soft(k_t f / g)) within the usable tilt of each axis (:func:`tilt_limits`)
  and in magnitude within ``tilt_max``, its slope limited to the tilt rate threshold R
  (:meth:`Washout.limit_tilt_rate`), smoothed by ω_t³ / (s + ω_t)³: the tilt's rate reaches R and
  never passes it.

Every channel starts in the steady state of the first sample (:meth:`Washout.steady_state`), as
the pilot's perception does. Each channel is a linear state-space system with relative degree ≥ 3,
so the pose, its rate and its acceleration are C x, C A x and C A² x: exact and continuous. The
input is interpolated linearly onto the grid ``[cueing] rate_hz`` and the systems are
discretised exactly for such an input (first-order hold); between grid points the state is
propagated exactly to any instant. The inputs are bounded, so the L1 norms of the filters'
impulse responses bound the cue's rate, acceleration and jerk on any flight
(:func:`command_bounds`), checked against ``[safety]`` when the washout is built. Near the
workspace's ends a smooth limiter (C²) scales the pose down; the defaults keep the pose below
its knee. The runtime's command governor is only the backstop.

The score (:func:`score`) is the literature's: the perception threshold a dead zone on the
vehicle's and on the platform's perceived signal, then their difference; beside it the plain RMS
and the false cues. It takes any two perceived signal sets, so any cueing is scored alike.
"""

from __future__ import annotations

import dataclasses
import os
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motionbase import _kernels
from motionbase.core.params import Cueing, ParameterError, Params
from motionbase.core.platform import Plant, Platform
from motionbase.core.simulate import Result, release_pages, simulate
from motionbase.studies import mpc, perception
from motionbase.studies.flight import Flight

CHANNELS = ("heave", "roll", "pitch", "tilt_pitch", "tilt_roll")  # the linear SISO channels, their order in u
SCORE_CHANNELS = ("fx", "fy", "fz", "p", "q", "r")  # perceived specific force and rotation per head axis
CUED_CHANNELS = ("fx", "fy", "fz", "p", "q")  # what a heave-roll-pitch platform can cue (not yaw)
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
AXES = ("heave", "roll", "pitch")
CUEINGS = ("washout", "mpc", "optimum")  # cue(cueing=...): the washout, the MPC, the full-preview optimum (the floor)
# the key named when a bound of the command exceeds [safety], per bound and axis: the one that scales it most directly
BOUND_KEYS = {
    "velocity": ("heave_limit", "rate_limit", "rate_limit"),
    "acceleration": ("heave_limit", "rate_limit", "rate_limit"),
    "jerk": ("input_hz", "input_hz", "input_hz"),
}
PRE_FILTER_ORDER = 3  # the input pre-filter (ω_in / (s + ω_in))³: every channel's jerk is a bounded function
SEARCH_RATE_HZ = 200.0  # the tuner's grid for the filters (the result is filtered at [cueing] rate_hz)
DRIVE_MARGIN = 0.8  # the tuner keeps the inverse-dynamics voltage and current under 80 % of the limits
SAFETY_MARGIN = 0.9  # and the command's rate, acceleration and jerk under 90 % of [safety]


# -- the smooth limiter -------------------------------------------------------------------------


def soft_limit(
    x: np.ndarray, low: np.ndarray, high: np.ndarray, knee: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The smooth limiter s(x) and its derivatives s'(x), s''(x): identity up to ``knee``, then tanh to the limit.

    For |x| ≤ k L, s(x) = x; beyond, s(x) = sgn(x) (k L + (1 − k) L tanh((|x| − k L) / ((1 − k) L))),
    with L = ``high`` for x > 0 and ``-low`` for x < 0: continuous to the second derivative at
    the knee (tanh'' (0) = 0) and never reaching L. The live runner's limiter: ``mb_soft_limit``
    (src/libmb/mb_motion.c) over the broadcast arrays.
    """
    return _kernels.soft_limit(x, low, high, knee)


def _soft_symmetric(x: np.ndarray, limit: float, knee: float) -> np.ndarray:
    return soft_limit(x, np.asarray(-limit), np.asarray(limit), knee)[0]


# -- the washout filters ------------------------------------------------------------------------


def _channel_tfs(c: Cueing) -> list[tuple[np.ndarray, np.ndarray]]:
    """Numerator and denominator (descending powers of s) of each channel, in ``CHANNELS`` order."""
    w_in = 2 * np.pi * c.input_hz
    pre = (np.array([w_in**PRE_FILTER_ORDER]), np.poly(np.full(PRE_FILTER_ORDER, -w_in)))

    def series(*parts):
        num, den = np.array([1.0]), np.array([1.0])
        for n, d in parts:
            num, den = np.polymul(num, n), np.polymul(den, d)
        return num, den

    def high_pass_integrated(w, zeta):  # s² / (s² + 2ζωs + ω²) · 1/s
        return np.array([1.0, 0.0]), np.array([1.0, 2 * zeta * w, w**2])

    heave = (
        np.array([1.0, 0.0]),
        np.polymul([1.0, c.heave_washout], [1.0, 2 * c.heave_damping * c.heave_break, c.heave_break**2]),
    )
    # the tilt's input is rate-limited instead of pre-filtered (Washout.limit_tilt_rate): a critically
    # damped third-order low-pass, h ≥ 0 with unit steady gain, relative degree 3
    tilt = (np.array([c.tilt_break**3]), np.poly(np.full(3, -c.tilt_break)))
    return [
        series(pre, heave),
        series(pre, high_pass_integrated(c.roll_break, c.rotation_damping)),
        series(pre, high_pass_integrated(c.pitch_break, c.rotation_damping)),
        tilt,
        tilt,
    ]


def _realise(tfs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[slice]]:
    """One block-diagonal state-space system (A, B, C) of the SISO channels, and each channel's states."""
    from scipy import signal  # SciPy on first use: importing cueing costs no more than the core

    blocks = [signal.tf2ss(num, den) for num, den in tfs]
    n = sum(a.shape[0] for a, *_ in blocks)
    A, B, C = np.zeros((n, n)), np.zeros((n, len(tfs))), np.zeros((len(tfs), n))
    slices, start = [], 0
    for k, (a, b, c, d) in enumerate(blocks):
        if np.any(d != 0):
            raise ValueError("a cueing channel must be strictly proper")
        m = a.shape[0]
        s = slice(start, start + m)
        A[s, s], B[s, k], C[k, s] = a, b[:, 0], c[0]
        slices.append(s)
        start += m
    return A, B, C, slices


def _hold_propagators(A: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ, F1, F2 with x(τ) = Φ x0 + F1 u0 + F2 u̇ for an input u0 + u̇ s over [0, τ] (exact)."""
    from scipy import linalg

    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n], M[:n, n : n + m], M[n : n + m, n + m :] = A, B, np.eye(m)
    E = linalg.expm(M * tau)
    return E[:n, :n], E[:n, n : n + m], E[:n, n + m :]


@dataclass(frozen=True)
class Washout:
    """The cueing filters of one ``[cueing]`` table on one platform: build with :meth:`from_params`."""

    params: Params
    cueing: Cueing
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    slices: list[slice]
    tilt_limits: tuple[float, float] = (0.0, 0.0)  # the largest tilt in pitch and roll (tilt_limits())

    @classmethod
    def from_params(cls, params: Params, cueing: Cueing | None = None) -> Washout:
        """Check the ``[cueing]`` values against the platform and build the filters.

        Raises
        ------
        ParameterError
            If the grid does not divide the control rate, a share is out of range, or the tilt's
            rate or acceleration bound exceeds its threshold.
        TypeError
            If ``params`` is not a :class:`Params` (a dict: ``Params.from_dict``).
        """
        if not isinstance(params, Params):
            raise TypeError(f"params: expected motionbase.Params, got {type(params).__name__}")
        c = params.cueing if cueing is None else cueing
        ratio = params.control.rate_hz / c.rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError(
                f"cueing.rate_hz: {c.rate_hz} Hz must divide control.rate_hz ({params.control.rate_hz} Hz)"
            )
        for name in ("margin", "soft_knee"):
            if not getattr(c, name) < 1:
                raise ParameterError(f"cueing.{name}: must be below 1, got {getattr(c, name)}")
        if not c.tilt_max < np.pi / 2:
            raise ParameterError(f"cueing.tilt_max: must be below pi/2, got {c.tilt_max}")
        if not c.input_hz < c.rate_hz / 2:
            raise ParameterError(f"cueing.input_hz: {c.input_hz} Hz must be below half of cueing.rate_hz")
        A, B, C, slices = _realise(_channel_tfs(c))
        limits = tilt_limits(params, c)
        if c.tilt_scale > 0 and min(limits) <= 0:
            raise ParameterError(
                "cueing.rate_limit: the roll and pitch high-passes can use all of the workspace up to the "
                f"limiter's knee, leaving no tilt (pitch {np.degrees(limits[0]):.3g} deg, roll "
                f"{np.degrees(limits[1]):.3g} deg); lower cueing.rate_limit or raise the breaks"
            )
        washout = cls(params, c, A, B, C, slices, limits)
        rate, acceleration = washout.tilt_bounds()
        if rate > c.tilt_rate_threshold * (1 + 1e-9):
            raise ParameterError(
                f"cueing.tilt_break: the tilt rate can reach {np.degrees(rate):.3g} deg/s with tilt_max "
                f"{np.degrees(c.tilt_max):.3g} deg, above cueing.tilt_rate_threshold "
                f"({np.degrees(c.tilt_rate_threshold):.3g} deg/s); lower tilt_break or tilt_max"
            )
        if acceleration > c.tilt_acceleration_threshold * (1 + 1e-9):
            raise ParameterError(
                f"cueing.tilt_break: the tilt acceleration can reach {acceleration:.3g} rad/s^2, above "
                f"cueing.tilt_acceleration_threshold ({c.tilt_acceleration_threshold:.3g} rad/s^2)"
            )
        if c.heave_limit * (c.heave_scale > 0) > params.safety.acceleration[0]:
            raise ParameterError(
                f"cueing.heave_limit: {c.heave_limit:g} m/s^2 exceeds safety.acceleration in heave "
                f"({params.safety.acceleration[0]:g} m/s^2): a heave onset passes in full at first"
            )
        bounds = command_bounds(params, c)
        for kind in ("velocity", "acceleration", "jerk"):
            limit = np.asarray(getattr(params.safety, kind), dtype=np.float64)
            for axis in np.flatnonzero(bounds[kind] > limit * (1 + 1e-9)):
                key = BOUND_KEYS[kind][axis]
                raise ParameterError(
                    f"cueing.{key}: the cue's {kind} in {AXES[axis]} can reach {bounds[kind][axis]:.3g} on some "
                    f"flight, above safety.{kind} ({limit[axis]:.3g}); lower cueing.{key}"
                )
        return washout

    def tilt_bounds(self) -> tuple[float, float]:
        """Bounds on |β̇| and |β̈| for any input: ‖h'‖₁ β_max and ‖h''‖₁ β_max (rad/s, rad/s²)."""
        return tilt_bounds(self.cueing)

    def inputs(self, f: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """The channels' inputs (N, 5): scaled, smoothly limited (and for tilt, turned into angles).

        Each tilt is limited smoothly to its axis' usable tilt (:func:`tilt_limits`) and the
        tilt's magnitude √(θ_t² + φ_t²) to ``tilt_max``: stateless, sample by sample (a live
        session calls this per packet).
        """
        f, omega = _samples("f", f), _samples("omega", omega)
        if len(f) != len(omega):
            raise ValueError(f"f and omega: {len(f)} and {len(omega)} samples, expected as many")
        c, g = self.cueing, self.params.gravity
        knee = c.soft_knee
        heave = _soft_symmetric(c.heave_scale * (f[:, 2] + g), c.heave_limit, knee)
        roll = _soft_symmetric(c.roll_scale * omega[:, 0], c.rate_limit, knee)
        pitch = _soft_symmetric(c.pitch_scale * omega[:, 1], c.rate_limit, knee)
        pitch_max, roll_max = self.tilt_limits
        tilt_pitch = np.arcsin(_soft_symmetric(c.tilt_scale * f[:, 0] / g, np.sin(pitch_max), knee))  # fx = g sin θ
        # fy = −g cos θ sin φ: the roll that shows fy through the pitched deck
        tilt_roll = -np.arcsin(
            _soft_symmetric(c.tilt_scale * f[:, 1] / (g * np.cos(tilt_pitch)), np.sin(roll_max), knee)
        )
        # the whole tilt within tilt_max too: a tilt β lowers fz by g (1 − cos β), a false heave cue
        size = np.hypot(tilt_pitch, tilt_roll)
        shrink = np.where(size > 0, _soft_symmetric(size, c.tilt_max, knee) / np.where(size > 0, size, 1.0), 1.0)
        return np.column_stack([heave, roll, pitch, tilt_pitch * shrink, tilt_roll * shrink])

    def steady_state(self, u0: np.ndarray) -> np.ndarray:
        """The filters' state at rest on the constant input ``u0`` (5,): x0 = −A⁻¹ B u0.

        The high-pass channels (heave, roll, pitch) then output 0, with zero rate and
        acceleration; the tilt channels output their input (unit steady gain): the tilt that
        shows the sustained force. It is also the discrete fixed point x0 = (I − Φ)⁻¹ F1 u0 of
        the first-order-hold propagation (a constant input stays at x0 exactly).
        """
        return -np.linalg.solve(self.A, self.B @ np.asarray(u0, dtype=np.float64))

    def run(self, flight: Flight) -> CuedCommand:
        """Filter a flight into the platform's command, from the steady state of its first sample.

        The grid's inputs and states are made block by block from the flight when they are
        needed (:class:`Grid`): memory does not grow with the flight's length.
        """
        rate = self.cueing.rate_hz
        steps = int(np.ceil(flight.duration * rate - 1e-9))

        def inputs(first: int, end: int, tilts: np.ndarray | None) -> np.ndarray:
            f, omega = flight.at(np.arange(first, end) / rate)
            u = self.inputs(f, omega)
            return self._limit_tilts(u, u[0, 3:] if tilts is None else tilts)

        return self._command(Grid(self, steps + 1, inputs), f"cued {flight.name}")

    def limit_tilt_rate(self, u: np.ndarray) -> np.ndarray:
        """The inputs ``u`` (K + 1, 5) on the grid with the tilts' slopes limited to the tilt rate threshold.

        Each tilt input moves towards its value by at most R / ``rate_hz`` per grid step,
        R = ``tilt_rate_threshold``: linear between grid points, its slope is at most R, and
        through the tilt filter (a low-pass with h ≥ 0 and unit steady gain, so ‖h‖₁ = 1) the
        tilt's rate stays below R on any flight, while a full tilt reaches it: the whole budget.
        The first sample is kept (the steady start).
        """
        u = np.asarray(u, dtype=np.float64)
        return self._limit_tilts(u, u[0, 3:])

    def _limit_tilts(self, u: np.ndarray, first: np.ndarray) -> np.ndarray:
        """:meth:`limit_tilt_rate` of a block of the grid whose first point's limited tilts are ``first`` (2,)."""
        c = self.cueing
        step = c.tilt_rate_threshold / c.rate_hz
        out = np.array(u, dtype=np.float64)
        for column, start in zip((3, 4), first):
            target = out[:, column]
            limited = np.empty_like(target)
            previous = limited[0] = start
            for k in range(1, len(target)):  # a first-order nonlinearity: sequential
                previous += min(max(target[k] - previous, -step), step)
                limited[k] = previous
            out[:, column] = limited
        return out

    def run_inputs(self, u: np.ndarray, name: str) -> CuedCommand:
        """Filter the channels' inputs ``u`` (K + 1, 5) on the grid, from the steady state of ``u[0]``.

        The filters start at rest on the first input (:meth:`steady_state`): tilted to the first
        sample's sustained force, every high-pass at 0, as the vehicle's perception starts
        adapted to it (:func:`motionbase.perception.perceive`). Before t = 0 the command holds
        that state. An input that starts at 0 (a live session's ramp) starts at neutral, at rest.
        The input is linear between grid points; :meth:`run` is this on :meth:`inputs` of a
        flight, and a live session (``motionbase.live``) feeds its packets' inputs here offline.
        """
        u = np.array(u, dtype=np.float64)
        return self._command(Grid(self, len(u), lambda first, end, tilts: u[first:end]), name)

    def _command(self, grid: Grid, name: str) -> CuedCommand:
        w = self.params.workspace
        usable = 1.0 - self.cueing.margin
        return CuedCommand(
            name=name,
            rate=self.cueing.rate_hz,
            grid=grid,
            A=self.A,
            B=self.B,
            outputs=np.vstack([self.C, self.C @ self.A, self.C @ self.A @ self.A]),
            low=usable * np.array([w.heave[0], w.roll[0], w.pitch[0]]),
            high=usable * np.array([w.heave[1], w.roll[1], w.pitch[1]]),
            knee=self.cueing.soft_knee,
        )


BLOCK = 1 << 13  # grid points per block of Grid: 8 s at 1 kHz, 1.4 MB of states


class Grid:
    """The washout's inputs and states on its grid, made block by block when they are needed.

    ``inputs(first, end, tilts)`` gives the inputs of the grid points [first, end), the tilts'
    rate limit continued from ``tilts`` (the limited tilts at ``first``; None at the first
    point). Making a block keeps the state at the next block's first point and the tilts'
    limited value there (a few numbers per block), so the blocks are made in time order the
    first time (as the closed loop asks for them), and a block asked for again is propagated
    from its first point by the same operations: the same bits. The last blocks made are kept.
    """

    KEPT = 3  # blocks kept: the closed loop's chunk of control periods spans at most two

    def __init__(self, washout: Washout, points: int, inputs: Callable[[int, int, np.ndarray | None], np.ndarray]):
        self.points, self.source = points, inputs
        h = 1.0 / washout.cueing.rate_hz
        self.h = h
        self.Phi, self.F1, self.F2 = _hold_propagators(washout.A, washout.B, h)
        self.kept: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.lock = threading.Lock()  # the closed loop evaluates commands on a look-ahead thread
        u0 = self.source(0, 1, None)[0]
        self.first_state = washout.steady_state(u0)
        # per block made so far and the next: the state and the limited tilts at its first point (None: u0's own)
        self.starts: list[tuple[np.ndarray, np.ndarray | None]] = [(self.first_state, None)]

    @property
    def blocks(self) -> int:
        """Blocks of the grid."""
        return -(-self.points // BLOCK)

    def _propagate(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """The inputs and states of block ``j``'s points and of the next block's first point (if any)."""
        first = j * BLOCK
        end = min(self.points, first + BLOCK + 1)
        x0, tilts = self.starts[j]
        u = self.source(first, end, tilts)
        drive = u[:-1] @ self.F1.T + (u[1:] - u[:-1]) @ self.F2.T / self.h
        states = np.empty((len(u), len(x0)))
        x = states[0] = x0
        for k in range(len(u) - 1):  # the exact discretisation for an input linear between grid points
            x = self.Phi @ x + drive[k]
            states[k + 1] = x
        return u, states

    def _keep(self, j: int, u: np.ndarray, x: np.ndarray) -> None:
        self.kept[j] = (u, x)
        while len(self.kept) > self.KEPT:
            self.kept.pop(next(iter(self.kept)))

    def _make(self, j: int) -> None:
        u, x = self._propagate(j)
        if j + 1 == len(self.starts) and j + 1 < self.blocks:
            self.starts.append((x[BLOCK].copy(), u[BLOCK, 3:].copy()))  # copies: not views of the block
        self._keep(j, u, x)

    def block(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Block ``j``: its points' inputs and states, and the next block's first point's."""
        with self.lock:
            while j not in self.kept:  # the blocks before it first, if its first point is not known yet
                self._make(min(j, len(self.starts) - 1))
            return self.kept[j]

    def all(self) -> tuple[np.ndarray, np.ndarray]:
        """Every grid point's inputs (K + 1, 5) and states (K + 1, n): memory that grows with the flight."""
        blocks = [self.block(j) for j in range(self.blocks)]
        return np.vstack([u[:BLOCK] for u, _ in blocks]), np.vstack([x[:BLOCK] for _, x in blocks])


def _powers(E: np.ndarray, x: np.ndarray, count: int) -> np.ndarray:
    """The rows x, E x, E² x, …, E^(count−1) x, by doubling (log₂ count matrix products)."""
    out, P = x[None, :], E
    while len(out) < count:
        out = np.vstack([out, out @ P.T])
        P = P @ P
    return out[:count]


def impulse_norms(num: np.ndarray, den: np.ndarray, orders: tuple[int, ...]) -> np.ndarray:
    """``_impulse_norms`` of a transfer function, cached (the tuner builds many washouts)."""
    key = (tuple(np.atleast_1d(num).tolist()), tuple(np.atleast_1d(den).tolist()), tuple(orders))
    if key not in _NORMS:
        if len(_NORMS) > 4096:
            _NORMS.clear()
        _NORMS[key] = _impulse_norms(np.atleast_1d(num), np.atleast_1d(den), tuple(orders))
    return _NORMS[key].copy()


_NORMS: dict[tuple, np.ndarray] = {}


def _impulse_norms(num: np.ndarray, den: np.ndarray, orders: tuple[int, ...]) -> np.ndarray:
    """‖h⁽ᵏ⁾‖₁ = ∫₀^∞ |dᵏh/dtᵏ| dt for each k in ``orders``, h the impulse response of num/den.

    For an input bounded by |u| ≤ U the k-th derivative of the output is bounded by
    ‖h⁽ᵏ⁾‖₁ U, and the bound is reached by some input (u = U sgn h⁽ᵏ⁾(t₀ − t)). h⁽ᵏ⁾ has no
    impulse when the relative degree exceeds k (C Aʲ B = 0 for j < k); otherwise the norm is
    infinite. The integral is a trapezoidal sum of |C Aᵏ e^{At} B| on two uniform grids: 4000
    steps over 40 time constants of the fastest pole, then 12000 over 60 of the slowest.
    """
    from scipy import linalg

    A, B, C, _ = _realise([(np.atleast_1d(num), np.atleast_1d(den))])
    b, c = B[:, 0], C[0]
    poles = np.abs(np.linalg.eigvals(A))
    fast, slow = poles.max(), poles.min()
    pieces, x, t0 = [], b, 0.0
    for length, count in ((40.0 / fast, 4000), (60.0 / slow, 12000)):
        dt = length / count
        rows = _powers(linalg.expm(A * dt), x, count + 1)
        pieces.append((rows, dt))
        x, t0 = rows[-1], t0 + length
    out = []
    scale = np.linalg.norm(c) * np.linalg.norm(b) * max(fast, 1.0) ** max(orders)
    for k in orders:
        row = c @ np.linalg.matrix_power(A, k)
        if any(abs(c @ np.linalg.matrix_power(A, j) @ b) > 1e-12 * scale for j in range(k)):
            out.append(np.inf)
            continue
        total = 0.0
        for rows, dt in pieces:
            y = np.abs(rows @ row)
            total += dt * (np.sum(y) - 0.5 * (y[0] + y[-1]))
        out.append(total)
    return np.array(out)


def tilt_bounds(c: Cueing, rate_limited: bool = True) -> tuple[float, float]:
    """Bounds on the tilt's rate and acceleration for any flight, rad/s and rad/s².

    The tilt channel's impulse response h starts with h = h' = 0 (relative degree ≥ 3), so
    β̇ = h * u̇ = h' * u and β̈ = h' * u̇ = h'' * u (:func:`impulse_norms`). With the input's slope
    limited to R (:meth:`Washout.limit_tilt_rate`, ``rate_limited``) |β̇| ≤ ‖h‖₁ R and
    |β̈| ≤ ‖h'‖₁ R; for any input bounded by β_max (a live session's, which is not rate-limited)
    |β̇| ≤ ‖h'‖₁ β_max and |β̈| ≤ ‖h''‖₁ β_max, the worst case a swing from −β_max to +β_max.
    Each bound is the smaller of the two that apply.
    """
    num, den = _channel_tfs(c)[3]
    norms = impulse_norms(num, den, (0, 1, 2))
    rate, acceleration = norms[1:] * c.tilt_max
    if rate_limited:
        rate, acceleration = (
            min(rate, norms[0] * c.tilt_rate_threshold),
            min(acceleration, norms[1] * c.tilt_rate_threshold),
        )
    return float(rate), float(acceleration)


def _usable(params: Params, c: Cueing) -> np.ndarray:
    """Half of the usable range per axis (z, φ, θ): the workspace less the margin, the nearer end."""
    w = params.workspace
    return (1.0 - c.margin) * np.array([min(-lo, hi) for lo, hi in (w.heave, w.roll, w.pitch)])


def tilt_limits(params: Params, cueing: Cueing | None = None) -> tuple[float, float]:
    """The largest tilt in pitch and in roll, rad: the usable tilt of each axis.

    Each is ``tilt_max`` or less: what is left of the limiter's knee on that axis (``soft_knee``
    of the usable range) once the rotation high-pass has taken its bound (‖h‖₁ ``rate_limit``),
    so that the pose never reaches the knee and the workspace limiter never acts in roll and
    pitch, by construction. With the defaults, pitch (±17°) and roll (±22°) give different tilts.
    """
    c = params.cueing if cueing is None else cueing
    tfs = _channel_tfs(c)
    room = c.soft_knee * _usable(params, c)
    limits = []
    for axis, k, scale in ((2, 2, c.pitch_scale), (1, 1, c.roll_scale)):
        high_pass = c.rate_limit * impulse_norms(*tfs[k], (0,))[0] if scale > 0 else 0.0
        limits.append(float(min(c.tilt_max, room[axis] - high_pass)))
    return limits[0], limits[1]


# the smooth limiter's largest |s2| w and |s3| w^2 (w its width, s2, s3 its second and third derivatives)
_LIMITER_CURVATURE = 4.0 / (3.0 * np.sqrt(3.0))
_LIMITER_THIRD = 2.0


def command_bounds(params: Params, cueing: Cueing | None = None) -> dict[str, np.ndarray]:
    """Bounds on the command's |x|, |ẋ|, |ẍ| and jerk per axis (z, φ, θ) for any flight.

    Each channel's input is bounded by construction (heave by ``heave_limit``, roll and pitch by
    ``rate_limit``, the tilts by ``tilt_max`` and their slopes by ``tilt_rate_threshold``), so
    each derivative of its output is bounded by ‖h⁽ᵏ⁾‖₁ times that bound, or for a tilt by
    ‖h⁽ᵏ⁻¹⁾‖₁ R (:func:`impulse_norms`); an axis adds its channels (roll: the roll high-pass and
    the roll tilt). These are the bounds of :meth:`Washout.run`, whose tilts are rate-limited.
    Where the pose can pass the limiter's knee, the limiter's chain rule adds its curvature,
    ẍ_c = s2 ẋ² + s1 ẍ and x⃛_c = s3 ẋ³ + 3 s2 ẋ ẍ + s1 x⃛ with s1, s2, s3 its derivatives,
    |s1| ≤ 1, |s2| ≤ 0.770 / w, |s3| ≤ 2 / w², w the limiter's width. Returns arrays (3,)
    under ``pose``, ``velocity``, ``acceleration``, ``jerk`` (m or rad, per s, s², s³).
    """
    c = params.cueing if cueing is None else cueing
    tfs = _channel_tfs(c)
    sizes = [
        c.heave_limit * (c.heave_scale > 0),
        c.rate_limit * (c.roll_scale > 0),
        c.rate_limit * (c.pitch_scale > 0),
        *(limit * (c.tilt_scale > 0) for limit in tilt_limits(params, c)),
    ]
    axes = (0, 1, 2, 2, 1)  # heave, roll, pitch, pitch tilt, roll tilt
    raw = np.zeros((4, 3))
    for k, ((num, den), size, axis) in enumerate(zip(tfs, sizes, axes)):
        if size > 0:
            norms = impulse_norms(num, den, (0, 1, 2, 3))
            bound = size * norms
            if k >= 3:  # a tilt: its input's slope is at most R (Washout.limit_tilt_rate), so β⁽ᵏ⁾ = h⁽ᵏ⁻¹⁾ * u̇
                bound[1:] = np.minimum(bound[1:], c.tilt_rate_threshold * norms[:-1])
            raw[:, axis] += bound
    usable = _usable(params, c)
    width = (1.0 - c.soft_knee) * usable
    pose, velocity, acceleration, jerk = raw
    knee = pose > c.soft_knee * usable * (1 + 1e-9)  # the limiter can act on this axis
    curvature = np.where(knee, _LIMITER_CURVATURE / width, 0.0)
    third = np.where(knee, _LIMITER_THIRD / width**2, 0.0)
    return {
        "pose": np.minimum(pose, usable),
        "velocity": velocity,
        "acceleration": acceleration + curvature * velocity**2,
        "jerk": jerk + 3 * curvature * velocity * acceleration + third * velocity**3,
    }


@dataclass(frozen=True)
class CuedCommand:
    """The platform command from the washout's states: rows [x, ẋ, ẍ] exact at any time (a ``Command``)."""

    name: str
    rate: float  # Hz of the filters' grid
    grid: Grid  # the inputs (linear between grid points) and states at t = k / rate, block by block
    A: np.ndarray
    B: np.ndarray
    outputs: np.ndarray  # [C; C A; C A²] (15, n)
    low: np.ndarray  # usable workspace, per axis
    high: np.ndarray
    knee: float
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def points(self) -> int:
        """Grid points, K + 1."""
        return self.grid.points

    @property
    def duration(self) -> float:
        """Seconds covered by the grid."""
        return (self.points - 1) / self.rate

    @property
    def states(self) -> np.ndarray:
        """The filters' states (K + 1, n) at the grid points (all in memory)."""
        return self.grid.all()[1]

    @property
    def inputs(self) -> np.ndarray:
        """The channels' inputs (K + 1, 5) at the grid points (all in memory)."""
        return self.grid.all()[0]

    def states_at(self, t: np.ndarray) -> np.ndarray:
        """The filters' state (N, n) at the times ``t``: exact propagation from the grid point before."""
        t = np.asarray(t, dtype=np.float64)
        last = self.points - 1
        h = 1.0 / self.rate
        k = np.clip(np.floor(t * self.rate + 1e-9).astype(np.int64), 0, last)
        tau = np.round((t - k * h) * 1e9) / 1e9  # to the nanosecond: the control grid has few distinct offsets
        out = np.zeros((len(t), len(self.grid.first_state)))
        before = tau < 0
        out[before] = self.grid.first_state  # before t = 0: at rest in the first sample's steady state
        block = k // BLOCK
        for j in np.unique(block[~before]):
            inside = ~before & (block == j)
            inputs, states = self.grid.block(int(j))
            kj = k[inside]
            local = kj - j * BLOCK
            ahead = np.minimum(local + 1, len(inputs) - 1)
            slope = np.where((kj < last)[:, None], inputs[ahead] - inputs[local], 0.0) / h
            for offset in np.unique(tau[inside]):
                rows = tau[inside] == offset
                where = np.flatnonzero(inside)[rows]
                if offset == 0:
                    out[where] = states[local[rows]]
                    continue
                if offset not in self._cache:
                    self._cache[offset] = _hold_propagators(self.A, self.B, float(offset))
                Phi, F1, F2 = self._cache[offset]
                out[where] = states[local[rows]] @ Phi.T + inputs[local[rows]] @ F1.T + slope[rows] @ F2.T
        return out

    def channels(self, t: np.ndarray) -> np.ndarray:
        """Each channel's output, rate and acceleration (N, 3, 5), before the limiter."""
        y = self.states_at(t) @ self.outputs.T
        return y.reshape(len(y), 3, 5)

    def command(self, t: np.ndarray) -> np.ndarray:
        """Rows [x_c, ẋ_c, ẍ_c] (N, 9): heave, roll + roll tilt, pitch + pitch tilt, smoothly limited."""
        return self.command_and_limited(t)[0]

    def limited(self, t: np.ndarray) -> np.ndarray:
        """Whether the limiter scales the pose down at the times ``t`` (N,)."""
        return self.command_and_limited(t)[1]

    def command_and_limited(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows of :meth:`command` and the flags of :meth:`limited` in one pass."""
        return self.limit(self.channels(np.asarray(t, dtype=np.float64)))

    def limit(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows of :meth:`command` and the flags of :meth:`limited` from :meth:`channels`' outputs ``y``."""
        raw = np.stack([y[:, :, 0], y[:, :, 1] + y[:, :, 4], y[:, :, 2] + y[:, :, 3]], axis=2)  # (N, 3, 3 axes)
        x, xd, xdd = raw[:, 0], raw[:, 1], raw[:, 2]
        s, sd, sdd = _kernels.soft_limit_motion(x, xd, xdd, self.low, self.high, self.knee)  # the live runner's
        limited = np.any((x > self.knee * self.high) | (x < self.knee * self.low), axis=1)
        return np.hstack([s, sd, sdd]), limited


# -- the score ----------------------------------------------------------------------------------


def felt(signal: np.ndarray, threshold: float | np.ndarray) -> np.ndarray:
    """The perception threshold as a dead zone on a perceived signal: sgn(y) max(|y| − threshold, 0)."""
    return np.sign(signal) * np.maximum(np.abs(signal) - threshold, 0.0)


def _channel_sums(v: np.ndarray, p: np.ndarray, threshold: float) -> dict[str, float]:
    """What one channel's score adds up over samples: the vehicle's and the platform's perceived ``v``, ``p``."""
    dv, dp = felt(v, threshold), felt(p, threshold)
    vehicle_felt, platform_felt = np.abs(v) > threshold, np.abs(p) > threshold
    false = platform_felt & ~vehicle_felt  # felt on the platform, nothing felt in the vehicle
    wrong = platform_felt & vehicle_felt & (p * v < 0)  # both felt, opposite signs
    return {
        "error": float(np.sum((dp - dv) ** 2)),
        "fixed": float(np.sum(dv**2)),
        "linear": float(np.sum((p - v) ** 2)),
        "vehicle": float(np.sum(v**2)),
        "false_cue": float(np.sum(np.where(false | wrong, dp, 0.0) ** 2)),
        "false": int(np.sum(false)),
        "wrong": int(np.sum(wrong)),
        "peak": float(np.max(np.abs(p - v))),
    }


def _channel_score(sums: dict[str, float], count: int, threshold: float) -> dict[str, float]:
    """The scores of one channel from its sums over ``count`` samples."""

    def rms(key: str) -> float:
        return float(np.sqrt(sums[key] / count))

    error, fixed = rms("error"), rms("fixed")
    return {
        "rms_error_platform": error,
        "rms_error_fixed_base": fixed,
        "ratio": error / fixed if fixed > 0 else (0.0 if error == 0 else float("inf")),
        "rms_linear_error_platform": rms("linear"),
        "rms_linear_error_fixed_base": rms("vehicle"),
        "peak_error_platform": sums["peak"],
        "false_cue_share": sums["false"] / count,
        "wrong_sign_share": sums["wrong"] / count,
        "rms_false_cue": rms("false_cue"),
        "threshold": float(threshold),
    }


class Scorer:
    """:func:`score` of perceived signals that arrive in chunks: each channel's sums carried.

    One chunk gives :func:`score`'s numbers exactly; several give the same up to the rounding
    of adding the chunks' sums (about 1e-16 relative).
    """

    THRESHOLDS = (
        np.concatenate([perception.FORCE_THRESHOLDS, perception.RATE_THRESHOLDS]),
        np.concatenate([perception.MODERN_FORCE_THRESHOLDS, perception.MODERN_RATE_THRESHOLDS]),
    )

    def __init__(self) -> None:
        self.count = 0
        self.sums: list[list[dict[str, float]]] = [[{} for _ in SCORE_CHANNELS] for _ in self.THRESHOLDS]

    def add(self, vehicle: tuple[np.ndarray, np.ndarray], platform: tuple[np.ndarray, np.ndarray]) -> None:
        """The next chunk's perceived (f̂, ω̂) of the vehicle and of the platform."""
        v, p = np.hstack(vehicle), np.hstack(platform)
        self.count += len(v)
        for sums, thresholds in zip(self.sums, self.THRESHOLDS):
            for k, total in enumerate(sums):
                for key, value in _channel_sums(v[:, k], p[:, k], thresholds[k]).items():
                    total[key] = max(total.get(key, value), value) if key == "peak" else total.get(key, 0) + value

    def result(self) -> dict[str, dict[str, Any]]:
        """Per channel: the scores of :func:`score`."""
        out: dict[str, dict[str, Any]] = {}
        standard, modern = self.THRESHOLDS
        for k, name in enumerate(SCORE_CHANNELS):
            out[name] = _channel_score(self.sums[0][k], self.count, standard[k])
            sensitivity = _channel_score(self.sums[1][k], self.count, modern[k])
            out[name]["modern"] = {
                key: sensitivity[key]
                for key in ("rms_error_platform", "rms_error_fixed_base", "ratio", "false_cue_share", "threshold")
            }
        return out


def score(
    vehicle: tuple[np.ndarray, np.ndarray], platform: tuple[np.ndarray, np.ndarray], rate: float
) -> dict[str, dict[str, Any]]:
    """Per channel: the perceived error in the literature's form, the plain RMS, and the false cues.

    ``vehicle`` and ``platform`` are the perceived (f̂, ω̂) of :func:`perception.perceive`. The
    threshold is a dead zone on each perceived signal, the vehicle's and the platform's
    separately (:func:`felt`), and the error is the difference of what is felt,
    e = felt(ŷ_platform) − felt(ŷ_vehicle): a motion below threshold is not felt, on either side,
    and a platform's motion above it is an error however small the vehicle's. A fixed base
    feels nothing, so its error is felt(ŷ_vehicle). Beside it: the plain RMS of ŷ_platform −
    ŷ_vehicle (``rms_linear_*``, no threshold); the false cues, the share of time the platform
    is felt while the vehicle is not (``false_cue_share``), felt with the sign opposite to the
    vehicle's felt one (``wrong_sign_share``), and the RMS of what is felt then
    (``rms_false_cue``, over the whole run); and the same error with the lower thresholds of
    :data:`perception.MODERN_FORCE_THRESHOLDS` and :data:`perception.MODERN_RATE_THRESHOLDS`
    (``modern``: the score's sensitivity to them). Lower is better everywhere; a ``ratio``
    (platform / fixed base) above 1 is a cue worse than no motion. :class:`Scorer` scores a
    run that arrives in chunks.
    """
    scorer = Scorer()
    scorer.add(vehicle, platform)
    return scorer.result()


def platform_perception(
    params: Params, x: np.ndarray, xd: np.ndarray, xdd: np.ndarray, rate: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pilot's perceived (f̂, ω̂) on the platform moving along x, ẋ, ẍ (sampled at ``rate``)."""
    f, omega = perception.head_motion(x, xd, xdd, np.array(params.cueing.head_position), params.gravity)
    return perception.perceive(f, omega, rate, params.gravity)


def vehicle_perception(params: Params, flight: Flight, t: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The pilot's perceived (f̂, ω̂) in the vehicle, at the times ``t`` (uniform at ``rate``)."""
    f, omega = flight.at(t)
    return perception.perceive(f, omega, rate, params.gravity)


class TiltFelt:
    """How often the canals feel a tilt's rotation, over chunks: :func:`tilt_rotation_share`."""

    def __init__(self, rate: float):
        self.canals = perception.Stream(perception.canal_tf(), rate)
        self.count, self.felt, self.peak = 0, np.zeros(2, dtype=np.int64), np.zeros(2)

    def add(self, roll_rate: np.ndarray, pitch_rate: np.ndarray) -> None:
        """The next chunk's tilt rates in roll and pitch, rad/s."""
        felt = self.canals(np.column_stack([roll_rate, pitch_rate, np.zeros(len(roll_rate))]))
        self.count += len(felt)
        self.felt += [int(np.sum(np.abs(felt[:, k]) > perception.RATE_THRESHOLDS[k])) for k in (0, 1)]
        self.peak = np.maximum(self.peak, [np.max(np.abs(roll_rate)), np.max(np.abs(pitch_rate))])

    def result(self) -> dict[str, float]:
        """The shares of time felt and the peak tilt rates, as :func:`tilt_rotation_share`."""
        return {
            "roll": int(self.felt[0]) / self.count,
            "pitch": int(self.felt[1]) / self.count,
            "peak_tilt_rate_roll": float(self.peak[0]),
            "peak_tilt_rate_pitch": float(self.peak[1]),
        }


def tilt_rotation_share(command: CuedCommand, t: np.ndarray, rate: float) -> dict[str, float]:
    """Share of time the canals' response to the tilt alone exceeds the roll and pitch thresholds."""
    y = command.channels(t)
    share = TiltFelt(rate)
    share.add(y[:, 1, 4], y[:, 1, 3])  # roll tilt, pitch tilt
    return share.result()


# -- cueing a flight ----------------------------------------------------------------------------


CHUNK_ROWS = 1 << 14  # the closed loop's recorded rows handled at a time (every period of a short run): 6 MB
FIGURE_POINTS = 4000  # buckets of the figures' min/max envelope (a page's width is about 1,300 pixels)


@dataclass
class CueChunk:
    """Rows of a cued flight at the perception's times, handed on as the cue advances (``cue(on_chunk=...)``)."""

    t: np.ndarray
    command: np.ndarray  # rows [x_c, ẋ_c, ẍ_c] (N, 9) at t
    run: Result | None  # the closed loop's recorded rows of this stretch (every period of a short run)
    vehicle: tuple[np.ndarray, np.ndarray]
    platform: tuple[np.ndarray, np.ndarray]


@dataclass
class CueResult:
    """A cued flight: the command, the closed-loop run, perception and the scores (``summary``).

    ``t``, ``vehicle`` and ``platform`` are None for a cue streamed with ``record_to`` (memory
    bounded in the flight's length: the rows went to ``on_chunk``); ``series`` holds, either
    way, what the figures draw: per name a time vector and columns, thinned to a min/max envelope.
    """

    flight: Flight
    params: Params  # with the [cueing] table used (the tuned one after tune=True)
    command: CuedCommand | mpc.MpcCommand  # the washout's, or the MPC's (or the full-preview optimum's)
    result: Result | None
    t: np.ndarray | None  # times of the perception arrays
    vehicle: tuple[np.ndarray, np.ndarray] | None
    platform: tuple[np.ndarray, np.ndarray] | None
    summary: dict[str, Any]
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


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
        raise TypeError("flights: expected a motionbase.flight.Flight or a non-empty list of them")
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


def _samples(name: str, value: Any) -> np.ndarray:
    """An (N, 3) array of finite float samples, or a ValueError naming the argument."""
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name}: expected an (N, 3) array, got shape {array.shape}")
    return array


def cue(
    params: Params,
    flight: Flight,
    *,
    tune_washout: bool = False,
    closed_loop: bool = True,
    evaluations: int = 150,
    cueing: str = "washout",
    preview: bool = False,
    mpc_settings: mpc.Settings | None = None,
    record_to: str | os.PathLike[str] | None = None,
    on_chunk: Callable[[CueChunk], None] | None = None,
) -> CueResult:
    """Cue a flight: the cueing's command (the washout's by default), the closed loop on it, and the perceived error.

    Parameters
    ----------
    params : Params
        The platform, with its ``[cueing]`` table (e.g. ``Params.preset("realistic")``).
    flight : Flight
        The vehicle's motion at the pilot (:func:`motionbase.flight.read_csv`,
        :func:`motionbase.flight.from_jsbsim`).
    tune_washout : bool
        First fit the washout to this flight and platform (:func:`tune`), then cue it with the
        default and with the tuned table and keep the tuned one only if no channel is worse
        (:func:`compare`, in ``summary["tuning"]["comparison"]``).
    closed_loop : bool
        Score the platform's motion in the closed loop (controller and complete plant, with
        the preset's drive limits); otherwise the command's own motion.
    evaluations : int
        Largest number of cost evaluations of the tuner.
    cueing : {"washout", "mpc", "optimum"}
        The washout (:class:`Washout`), the model-predictive cueing (:class:`motionbase.studies.mpc.Mpc`)
        or the full-preview optimum (:func:`motionbase.studies.mpc.optimum`, one QP over the
        whole flight: the floor, not a cueing that runs live).
    preview : bool
        For ``cueing="mpc"``: the vehicle's future over the horizon is known (a recorded
        flight); otherwise the last input is held (as in a live session).
    mpc_settings : Settings, optional
        The MPC's weights and solver settings (:class:`motionbase.studies.mpc.Settings`).
    record_to : str or path, optional
        An existing folder: the closed loop's arrays are streamed there (``simulate``'s
        ``record_to``) and the cue keeps no array that grows with the flight's length: its rows
        go to ``on_chunk`` as they are scored, and the result's ``t``, ``vehicle`` and
        ``platform`` are None. Without it they are kept in memory.
    on_chunk : callable, optional
        Called with each :class:`CueChunk` in time order (``outputs.cue_files`` writes them).

    Returns
    -------
    CueResult
        The command (a ``Command``), the run, perception arrays and ``summary``: scores per
        channel, false cues, workspace and drive use.
    """
    if not isinstance(params, Params):
        raise TypeError(f"params: expected motionbase.Params, got {type(params).__name__}")
    if not isinstance(flight, Flight):
        raise TypeError(f"flight: expected a motionbase.flight.Flight (flight.read_csv), got {type(flight).__name__}")
    if isinstance(evaluations, bool) or not isinstance(evaluations, int) or evaluations < 1:
        raise ValueError(f"evaluations: must be an integer >= 1, got {evaluations!r}")
    if cueing not in CUEINGS:
        raise ValueError(f"cueing: one of {', '.join(CUEINGS)}, got {cueing!r}")
    if tune_washout and cueing != "washout":
        raise ValueError("tune_washout: only the washout is tuned")
    if tune_washout:
        if on_chunk is not None:
            raise ValueError("on_chunk: not with tune_washout (the default's and the tuned table's cues would mix)")
        tuned, tuning = tune(params, flight, evaluations=evaluations)
        default, candidate = (
            cue(table, flight, closed_loop=closed_loop, record_to=record_to) for table in (params, tuned)
        )
        tuning["comparison"] = compare([default.summary], [candidate.summary])
        chosen = candidate if tuning["comparison"]["accepted"] else default  # never a channel worse
        chosen.summary["tuned"], chosen.summary["tuning"] = chosen is candidate, tuning
        return chosen
    washout = Washout.from_params(params)
    command: CuedCommand | mpc.MpcCommand
    if cueing == "washout":
        command = washout.run(flight)
        grid_rate = command.rate
        grid_points = command.points
    else:
        if cueing == "mpc":
            command = mpc.Mpc.from_params(params, mpc_settings).run(flight, preview=preview)
        else:
            command = mpc.optimum(params, flight, mpc_settings)
        grid_rate = params.cueing.rate_hz
        grid_points = int(np.ceil(flight.duration * grid_rate - 1e-9)) + 1
    result, every, rate, rows = None, 1, grid_rate, grid_points
    if closed_loop:
        # the platform starts on the command's first pose, at rest: the steady state of the first sample
        result = simulate(
            params, command, derivatives="exact", duration=flight.duration, start="on-trajectory", record_to=record_to
        )
        every = result.stride(
            params.simulation.record_hz
        )  # the recorded rows are already at record_hz for a long flight
        rate = result.row_rate / every
        rows = -(-len(result.t) // every)
    bucket = max(1, -(-rows // FIGURE_POINTS))
    step = bucket * max(1, CHUNK_ROWS // every // bucket)  # rows at `rate` per chunk, whole buckets
    g, head = params.gravity, np.array(params.cueing.head_position)
    plant = Plant(params)
    vehicle_perceiver, platform_perceiver = perception.Perceiver(rate, g), perception.Perceiver(rate, g)
    scorer, tilt, envelope, stats = Scorer(), TiltFelt(rate), _Envelope(bucket), _RunStats()
    limited, pose = 0, np.empty((0, 3))
    kept: list[tuple[np.ndarray, ...]] = []
    for first in range(0, rows, step):
        part = None
        if result is not None:
            part = _part(result, slice(first * every, (first + step) * every))
            state = np.hstack([part.x, part.xd, part.i])[::every]
            xdd = plant.rhs(state, part.v[::every])[:, 3:6]  # ẍ from the plant: no finite differences
            t, x, xd = part.t[::every], state[:, :3], state[:, 3:6]
            stats.add(part)
            envelope.add("pose", t, np.hstack([x, part.x_cmd[::every]]))
            envelope.add("legs", t, np.hstack([part.l[::every], part.v[::every], part.i[::every]]))
        else:
            t = np.arange(first, min(first + step, rows)) / rate
        commanded, flags, tilt_rates = _commanded(command, t)
        if result is None:
            x, xd, xdd = commanded[:, :3], commanded[:, 3:6], commanded[:, 6:9]
        vehicle = vehicle_perceiver(*flight.at(t))
        platform = platform_perceiver(*perception.head_motion(x, xd, xdd, head, g))
        scorer.add(vehicle, platform)
        tilt.add(*tilt_rates)
        limited += int(np.sum(flags))
        pose = np.vstack([pose, x.min(axis=0), x.max(axis=0)])
        envelope.add("perception", t, np.hstack([*vehicle, *platform]))
        if on_chunk is not None:
            on_chunk(CueChunk(t, commanded, part, vehicle, platform))
        if record_to is None:
            kept.append((t, *vehicle, *platform))
        if result is not None:
            release_pages(result)  # the rows just read: memory stays bounded in the flight's length
    summary: dict[str, Any] = {
        "flight": flight.name,
        "duration": flight.duration,
        "cueing_method": cueing + (" preview" if cueing == "mpc" and preview else ""),
        "tuned": False,
        "tuning": None,
        "channels": scorer.result(),
        "limited_share": limited / rows,
        "workspace": _workspace_use(params, pose),
        "cueing": dataclasses.asdict(params.cueing),
        "tilt_rotation_above_threshold": tilt.result(),
    }
    if isinstance(command, CuedCommand):
        summary["tilt_bounds"] = dict(zip(("rate", "acceleration"), washout.tilt_bounds()))
        summary["tilt_limits"] = dict(zip(("pitch", "roll"), washout.tilt_limits))
        # bounds of the command on any flight, per axis z, φ, θ (command_bounds), below [safety] by construction
        summary["command_bounds"] = {kind: bound.tolist() for kind, bound in command_bounds(params).items()}
    else:
        summary["tilt_bounds"] = {"rate": command.stats["limits"]["velocity"][1], "acceleration": 0.0}
        summary["tilt_bounds"]["acceleration"] = command.stats["limits"]["acceleration"][1]
        summary["mpc"] = command.stats
    if result is not None:
        run = stats.summary()
        lim = params.limits
        summary["legs"] = run["legs"]
        summary["events"] = run["events"]
        summary["fault"] = result.fault
        summary["drives"] = {
            "peak_voltage": max(leg["peak_voltage"] for leg in run["legs"].values()),
            "peak_current": max(leg["peak_current"] for leg in run["legs"].values()),
            "voltage_limit": lim.voltage,
            "current_limit": lim.current,
            "limited_periods": run["events"]["voltage_limited"]["periods"]
            + run["events"]["current_limited"]["periods"],
        }
        governed = run["events"].get("command_governed", {"periods": 0})["periods"]
        summary["governor"] = {"periods": governed, "share": governed / len(result.t)}
        summary["max_tracking_error"] = run["max_tracking_error"]
    out = CueResult(flight, params, command, result, None, None, None, summary, envelope.result())
    if record_to is None:
        t, *columns = (np.concatenate(parts) for parts in zip(*kept))
        out.t, out.vehicle, out.platform = t, (columns[0], columns[1]), (columns[2], columns[3])
    return out


def _commanded(
    command: CuedCommand | mpc.MpcCommand, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """The command's rows at ``t``, where its limiter acts, and its tilt rates (roll, pitch).

    The MPC's whole rotation is its tilt; the washout's tilt is its tilt channels'.
    """
    if isinstance(command, CuedCommand):
        y = command.channels(t)
        rows, limited = command.limit(y)
        return rows, limited, (y[:, 1, 4], y[:, 1, 3])
    rows = command.command(t)
    return rows, command.limited(t), (rows[:, 4], rows[:, 5])


def _arrays(result: Result) -> list[str]:
    """The names of a run's arrays (one row per recorded period)."""
    return [f.name for f in dataclasses.fields(result) if isinstance(getattr(result, f.name), np.ndarray)]


def _part(result: Result, index: slice | np.ndarray) -> Result:
    """The rows ``index`` of a run, copied out of its arrays (memory maps of a streamed run)."""
    arrays: dict[str, Any] = {name: np.array(getattr(result, name)[index]) for name in _arrays(result)}
    return dataclasses.replace(result, **arrays)


def _joined(parts: list[Result]) -> Result:
    """One run of the rows of ``parts``, in order."""
    arrays: dict[str, Any] = {name: np.concatenate([getattr(p, name) for p in parts]) for name in _arrays(parts[0])}
    return dataclasses.replace(parts[0], **arrays)


class _RunStats:
    """What the cue reports of a run (``Result.summary``'s legs and events, the tracking error), over chunks.

    The legs' numbers are extremes, so ``Result.summary`` of the rows where each chunk's extremes
    lie gives them exactly; the events' periods add up.
    """

    def __init__(self) -> None:
        self.extremes: list[Result] = []
        self.events: dict[str, dict[str, Any]] = {}
        self.period = 0.0
        self.error = np.zeros(3)

    def add(self, part: Result) -> None:
        """The next rows of the run."""
        index = set()
        for values in (part.l, np.abs(part.F_a), np.abs(part.i), np.abs(part.v)):
            index.update(np.argmin(values, axis=0).tolist() + np.argmax(values, axis=0).tolist())
        self.extremes.append(_part(part, np.array(sorted(index))))
        if not self.events and len(part.t) > 1:
            self.period = float(part.t[1] - part.t[0])
        for name, event in part.events().items():
            total = self.events.setdefault(name, {"first": None, "periods": 0, "time": 0.0})
            total["first"] = event["first"] if total["first"] is None else total["first"]
            total["periods"] += event["periods"]
        self.error = np.maximum(self.error, np.abs(part.error).max(axis=0))

    def summary(self) -> dict[str, Any]:
        """The legs, the events and the largest tracking error per axis of the rows added."""
        legs = _joined(self.extremes).summary()["legs"]
        events = {name: {**e, "time": float(e["periods"] * self.period)} for name, e in self.events.items()}
        return {"legs": legs, "events": events, "max_tracking_error": self.error.tolist()}


class _Envelope:
    """Columns thinned for the figures, chunk by chunk: per bucket of rows its smallest and largest value.

    Drawn as a line, the two points per bucket (at its first and last time) trace the envelope
    of every sample, so a peak is never lost (min/max decimation); with buckets of one row the
    columns are kept as they are.
    """

    def __init__(self, bucket: int):
        self.bucket = bucket
        self.parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}

    def add(self, name: str, t: np.ndarray, values: np.ndarray) -> None:
        if self.bucket > 1:
            edges = np.arange(0, len(t), self.bucket)
            ends = np.minimum(edges + self.bucket - 1, len(t) - 1)
            t = np.column_stack([t[edges], t[ends]]).ravel()
            low, high = np.minimum.reduceat(values, edges, axis=0), np.maximum.reduceat(values, edges, axis=0)
            values = np.stack([low, high], axis=1).reshape(-1, values.shape[1])
        self.parts.setdefault(name, []).append((t, values))

    def result(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {
            name: (np.concatenate([t for t, _ in parts]), np.vstack([v for _, v in parts]))
            for name, parts in self.parts.items()
        }


def _workspace_use(params: Params, x: np.ndarray) -> dict[str, Any]:
    """Per axis: the pose's range and the largest share of the workspace's half-range it used."""
    w = params.workspace
    out = {}
    for k, (axis, (low, high)) in enumerate(zip(("z", "phi", "theta"), (w.heave, w.roll, w.pitch))):
        lo, hi = float(x[:, k].min()), float(x[:, k].max())
        out[axis] = {"range": [lo, hi], "used": max(hi / high, lo / low, 0.0)}
    return out
