"""What the pilot's vestibular system perceives: otoliths (specific force) and semicircular canals (rotation).

Linear models per head axis, the classical ones of motion-cueing work:

- otolith: f̂/f = K (τ_a s + 1) / ((τ_L s + 1)(τ_s s + 1)), τ_a = 13.2 s, τ_L = 5.33 s,
  τ_s = 0.66 s: Young & Meiry's revised otolith model (Young & Meiry 1968, *A revised dynamic
  otolith model*, Aerospace Medicine 39), as tabulated for motion cueing by Reid & Nahon
  (*Flight simulation motion-base drive algorithms*, UTIAS, 1985; Part 2, *Selecting the system
  parameters*, is UTIAS Report 307), K = 0.4; applied to the specific force's deviation from
  rest, f − (0, 0, −g);
- canals: ω̂/ω = τ_a τ_L s² / ((τ_a s + 1)(τ_L s + 1)(τ_s s + 1)), τ_L = 5.73 s, τ_s = 0.005 s
  (the torsion-pendulum canal with an adaptation term τ_a = 80 s, as tabulated by Reid &
  Nahon); the same long time constant and adaptation (5.7 s, 80 s) are those of the canals in
  Merfeld's observer model (e.g. the parameter table of J. Neurophysiol. 102:2232-2244, 2009,
  doi:10.1152/jn.00116.2009), which adds the central estimation this linear model leaves out;
- thresholds (Reid & Nahon's table): 0.17, 0.17, 0.28 m/s² (x, y, z), 3.0, 3.6, 2.6 °/s (roll,
  pitch, yaw); and, for the score's sensitivity, the lower direction-detection thresholds
  measured since: 0.063, 0.057, 0.154 m/s² (Benson, Spencer & Stott 1986, Aviat. Space Environ.
  Med. 57:1088-1096, x, y and z body axes) and 2.04, 2.07, 1.5 °/s (Benson, Hutt & Brown 1989,
  Aviat. Space Environ. Med. 60:205-213, x, y, z axes).

The reports themselves were not at hand: the values are those as tabulated in the motion-cueing
literature (Telban & Cardullo, NASA CR-2005-213747, collect the same ones); check them against
the sources before relying on absolute perceived levels. A score compares platform and vehicle
through the same model, which makes it less sensitive to them.

The models are linear and time-invariant, so they are discretised exactly for an input linear
between samples (first-order hold) and run as difference equations. They start in the steady
state of the first sample: the pilot is adapted to the motion before the record starts, in the
vehicle and on the platform alike (the washout starts in the same steady state,
:meth:`motionbase.studies.washout.Washout.run_inputs`, and the closed loop on its first pose).
"""

from __future__ import annotations

import numpy as np

# Young & Meiry (1968) as tabulated by Reid & Nahon (1985)
OTOLITH_GAIN = 0.4
OTOLITH_LEAD = 13.2  # s, τ_a
OTOLITH_LONG = 5.33  # s, τ_L
OTOLITH_SHORT = 0.66  # s, τ_s
# the canals as tabulated by Reid & Nahon (1985); 5.7 s and 80 s also in Merfeld's observer
CANAL_ADAPTATION = 80.0  # s, τ_a
CANAL_LONG = 5.73  # s, τ_L
CANAL_SHORT = 0.005  # s, τ_s
FORCE_THRESHOLDS = np.array([0.17, 0.17, 0.28])  # m/s², head x, y, z (Reid & Nahon 1985)
RATE_THRESHOLDS = np.radians([3.0, 3.6, 2.6])  # rad/s, roll, pitch, yaw (Reid & Nahon 1985)
MODERN_FORCE_THRESHOLDS = np.array([0.063, 0.057, 0.154])  # m/s², x, y, z (Benson, Spencer & Stott 1986)
MODERN_RATE_THRESHOLDS = np.radians([2.04, 2.07, 1.5])  # rad/s, x, y, z (Benson, Hutt & Brown 1989)


def otolith_tf() -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator (descending powers of s) of the otolith model."""
    num = OTOLITH_GAIN * np.array([OTOLITH_LEAD, 1.0])
    den = np.polymul([OTOLITH_LONG, 1.0], [OTOLITH_SHORT, 1.0])
    return num, den


def canal_tf() -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator (descending powers of s) of the semicircular-canal model."""
    num = np.array([CANAL_ADAPTATION * CANAL_LONG, 0.0, 0.0])
    den = np.polymul(np.polymul([CANAL_ADAPTATION, 1.0], [CANAL_LONG, 1.0]), [CANAL_SHORT, 1.0])
    return num, den


class Stream:
    """A linear model applied to a signal that arrives in chunks, its state carried from one to the next.

    The first chunk starts the model in the steady state of its first sample (``zi * u[0]``); a
    signal cut into chunks gives the output of the whole bit for bit (the same difference
    equations, the state handed on exactly), so a long flight is perceived in bounded memory.
    """

    def __init__(self, tf: tuple[np.ndarray, np.ndarray], rate: float):
        from scipy import signal  # on first use: importing perception costs no more than the core

        num, den, _ = signal.cont2discrete(tf, 1.0 / rate, method="foh")
        self.b, self.a = np.ravel(num), np.ravel(den)
        self.zi = signal.lfilter_zi(self.b, self.a)
        self.state: list[np.ndarray] | None = None

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """The output for the next chunk ``u`` (N, m), each column filtered."""
        from scipy import signal

        u = np.asarray(u, dtype=np.float64)
        if self.state is None:
            self.state = [self.zi * u[0, k] for k in range(u.shape[1])]
        out = np.empty_like(u)
        for k in range(u.shape[1]):
            out[:, k], self.state[k] = signal.lfilter(self.b, self.a, u[:, k], zi=self.state[k])
        return out


class Perceiver:
    """:func:`perceive` of a motion that arrives in chunks: the otoliths' and canals' states carried."""

    def __init__(self, rate: float, gravity: float):
        self.otolith, self.canal = Stream(otolith_tf(), rate), Stream(canal_tf(), rate)
        self.rest = np.array([0.0, 0.0, gravity])

    def __call__(self, f: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Perceived specific force (deviation from rest) and angular velocity of the next chunk."""
        deviation = np.asarray(f, dtype=np.float64) + self.rest
        return self.otolith(deviation), self.canal(omega)


def _filter(tf: tuple[np.ndarray, np.ndarray], u: np.ndarray, rate: float) -> np.ndarray:
    """The model ``tf`` applied to each column of ``u`` sampled at ``rate``, from the first sample's steady state."""
    return Stream(tf, rate)(u)


def canals(omega: np.ndarray, rate: float) -> np.ndarray:
    """The semicircular canals' output (N, 3), rad/s, for the angular velocity ``omega`` (N, 3) at ``rate`` Hz."""
    return _filter(canal_tf(), np.asarray(omega, dtype=np.float64), rate)


def perceive(f: np.ndarray, omega: np.ndarray, rate: float, gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """Perceived specific force (deviation from rest) and angular velocity.

    Parameters
    ----------
    f : ndarray, shape (N, 3)
        Specific force at the head, head axes (x forward, y right, z down), m/s²; at rest,
        level, it is (0, 0, −g).
    omega : ndarray, shape (N, 3)
        Angular velocity of the head, head axes, rad/s.
    rate : float
        Sampling rate of ``f`` and ``omega``, Hz (uniform).
    gravity : float
        g, m/s².

    Returns
    -------
    f_hat : ndarray, shape (N, 3)
        The otoliths' output for f − (0, 0, −g), m/s².
    omega_hat : ndarray, shape (N, 3)
        The canals' output, rad/s.
    """
    return Perceiver(rate, gravity)(f, omega)


def _axis_rotation(axis: int, angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations about ``axis`` (N, 3, 3) and the skew matrix S of the axis, so that dR/dangle = R S."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros((len(angle), 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[:, axis, axis] = 1.0
    R[:, i, i], R[:, i, j], R[:, j, i], R[:, j, j] = c, -s, s, c
    S = np.zeros((3, 3))
    S[i, j], S[j, i] = -1.0, 1.0
    return R, S


def head_motion(
    x: np.ndarray, xd: np.ndarray, xdd: np.ndarray, head: np.ndarray, gravity: float
) -> tuple[np.ndarray, np.ndarray]:
    """Specific force and angular velocity at the head on the deck, in deck axes.

    The head sits at ``head`` (deck axes, from the pivot p); the deck's pose is p = (0, 0, z)
    and R = Ry(θ) Rx(φ) (x forward, y right, z down), so the head is at r = p + R h and its specific
    force is Rᵀ (r̈ − g), gravity g = (0, 0, g) pointing down: a tilted deck shows the pilot
    gravity sideways, which is what tilt coordination uses.

    Parameters
    ----------
    x, xd, xdd : ndarray, shape (N, 3)
        Pose [z, φ, θ] and its first and second time derivatives.
    head : ndarray, shape (3,)
        Head position from p, deck axes, m.
    gravity : float
        g, m/s².

    Returns
    -------
    f : ndarray, shape (N, 3)
        Specific force at the head, deck axes, m/s² ((0, 0, −g) at rest, level).
    omega : ndarray, shape (N, 3)
        Angular velocity of the deck in deck axes, rad/s.
    """
    x, xd, xdd = (np.atleast_2d(np.asarray(a, dtype=np.float64)) for a in (x, xd, xdd))
    h = np.asarray(head, dtype=np.float64)
    Rx, Sx = _axis_rotation(0, x[:, 1])
    Ry, Sy = _axis_rotation(1, x[:, 2])
    phid, thetad = xd[:, 1, None, None], xd[:, 2, None, None]
    phidd, thetadd = xdd[:, 1, None, None], xdd[:, 2, None, None]
    # dR/dt of one axis is R S (rate); its second derivative R (S² rate² + S acceleration)
    Rx_d, Ry_d = Rx @ Sx * phid, Ry @ Sy * thetad
    Rx_dd = Rx @ (Sx @ Sx * phid**2 + Sx * phidd)
    Ry_dd = Ry @ (Sy @ Sy * thetad**2 + Sy * thetadd)
    R = Ry @ Rx
    R_dd = Ry_dd @ Rx + 2 * Ry_d @ Rx_d + Ry @ Rx_dd
    r_dd = R_dd @ h
    r_dd[:, 2] += xdd[:, 0]
    r_dd[:, 2] -= gravity  # specific force r̈ − g, g pointing down (+z)
    f = np.einsum("nji,nj->ni", R, r_dd)
    # ω in deck axes: φ̇ e_x + θ̇ Rxᵀ e_y
    omega = np.column_stack([xd[:, 1], xd[:, 2] * np.cos(x[:, 1]), -xd[:, 2] * np.sin(x[:, 1])])
    return f, omega
