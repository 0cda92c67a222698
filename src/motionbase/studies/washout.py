"""The washout: from a vehicle's motion at the pilot to the platform's command, exact at any instant.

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
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motionbase import _kernels
from motionbase.core.axes import DOF_NAMES
from motionbase.core.params import Cueing, ParameterError, Params
from motionbase.studies.flight import Flight
from motionbase.studies.realisation import controller_canonical

CHANNELS = ("heave", "roll", "pitch", "tilt_pitch", "tilt_roll")  # the linear SISO channels, their order in u
# the key named when a bound of the command exceeds [safety], per bound and axis: the one that scales it most directly
BOUND_KEYS = {
    "velocity": ("heave_limit", "rate_limit", "rate_limit"),
    "acceleration": ("heave_limit", "rate_limit", "rate_limit"),
    "jerk": ("input_hz", "input_hz", "input_hz"),
}
PRE_FILTER_ORDER = 3  # the input pre-filter (ω_in / (s + ω_in))³: every channel's jerk is a bounded function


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
    blocks = [controller_canonical(num, den) for num, den in tfs]
    n = sum(a.shape[0] for a, *_ in blocks)
    A, B, C = np.zeros((n, n)), np.zeros((n, len(tfs))), np.zeros((len(tfs), n))
    slices, start = [], 0
    for k, (a, b, c) in enumerate(blocks):
        m = a.shape[0]
        s = slice(start, start + m)
        A[s, s], B[s, k], C[k, s] = a, b, c
        slices.append(s)
        start += m
    return A, B, C, slices


def hold_propagators(A: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
                    f"cueing.{key}: the cue's {kind} in {DOF_NAMES[axis]} can reach {bounds[kind][axis]:.3g} on some "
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
        adapted to it (:func:`motionbase.studies.perception.perceive`). Before t = 0 the command holds
        that state. An input that starts at 0 (a live session's ramp) starts at neutral, at rest.
        The input is linear between grid points; :meth:`run` is this on :meth:`inputs` of a
        flight, and a live session (``motionbase.apps.live``) feeds its packets' inputs here offline.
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
        self.Phi, self.F1, self.F2 = hold_propagators(washout.A, washout.B, h)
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
                    self._cache[offset] = hold_propagators(self.A, self.B, float(offset))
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


def _samples(name: str, value: Any) -> np.ndarray:
    """An (N, 3) array of finite float samples, or a ValueError naming the argument."""
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name}: expected an (N, 3) array, got shape {array.shape}")
    return array
