"""Geometry, body velocities and potential energy of the platform (docs/conventions.md §2-3).

Written once and evaluated with either SymPy (the readable Lagrange derivation in
``lagrange.py``) or CasADi SX (the Kane form in ``factory.py`` that gets code-generated).
A backend (``SYMPY`` or ``CASADI``) supplies the few operations that differ; matrices
of both libraries already share ``@``, ``.T`` and ``[i, j]``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import sympy as sp

from model import trig
from model.layout import N_PARAMS, PARAM_LAYOUT, PARAM_OFFSETS


@dataclass(frozen=True)
class Backend:
    """The operations the geometry needs from a symbolic library."""

    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    sqrt: Callable[[Any], Any]
    tanh: Callable[[Any], Any]
    matrix: Callable[[list[list[Any]]], Any]
    jacobian: Callable[[Any, Any], Any]

    def column(self, items: list[Any]) -> Any:
        """A column vector of ``items``."""
        return self.matrix([[item] for item in items])

    def row(self, matrix: Any, i: int) -> Any:
        """Row ``i`` of a 3x3 matrix as a column vector."""
        return self.column([matrix[i, 0], matrix[i, 1], matrix[i, 2]])


SYMPY = Backend(
    sin=sp.sin,
    cos=sp.cos,
    sqrt=sp.sqrt,
    tanh=sp.tanh,
    matrix=sp.Matrix,
    jacobian=lambda f, x: f.jacobian(x),
)

CASADI = Backend(
    sin=trig.sin,  # written out, no libm call (trig.py)
    cos=trig.cos,
    sqrt=ca.sqrt,
    tanh=ca.tanh,
    matrix=lambda rows: ca.vertcat(*[ca.horzcat(*r) for r in rows]),
    jacobian=ca.jacobian,
)


class Parameters:
    """Symbolic parameters addressed by their TOML key, e.g. ``P["payload.mass"]``."""

    def __init__(self, values: dict[str, Any]):
        self._values = values

    def __getitem__(self, key: str) -> Any:
        return self._values[key]

    @classmethod
    def casadi(cls, p: ca.SX) -> Parameters:
        """Slices of the flat vector ``p`` (matrices stored row by row)."""
        values: dict[str, Any] = {}
        for key, (offset, shape) in PARAM_OFFSETS.items():
            if shape == ():
                values[key] = p[offset]
            elif len(shape) == 1:
                values[key] = p[offset : offset + shape[0]]
            else:
                values[key] = ca.reshape(p[offset : offset + shape[0] * shape[1]], shape[1], shape[0]).T
        assert p.numel() == N_PARAMS
        return cls(values)

    @classmethod
    def sympy(cls) -> Parameters:
        """One real symbol per entry; vectors and matrices get indexed names."""
        values: dict[str, Any] = {}
        axes = "xyz"
        for key, shape, symbol in PARAM_LAYOUT:
            if shape == ():
                values[key] = sp.Symbol(symbol, real=True)
            elif len(shape) == 1:
                values[key] = sp.Matrix([sp.Symbol(f"{symbol}_{axes[k]}", real=True) for k in range(shape[0])])
            elif symbol == "I_c":
                values[key] = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"I_{axes[i]}{axes[j]}", real=True))
            else:  # one row per leg: a_1 = (a_1x, a_1y, a_1z)
                values[key] = sp.Matrix(3, 3, lambda i, j, s=symbol: sp.Symbol(f"{s}_{i + 1}{axes[j]}", real=True))
        return cls(values)

    def flat(self) -> list[Any]:
        """The symbols in layout order (the argument list of a lambdified function)."""
        out: list[Any] = []
        for key, shape, _ in PARAM_LAYOUT:
            value = self._values[key]
            out.extend([value] if shape == () else list(value))
        return out


def rotation(phi: Any, theta: Any, be: Backend) -> Any:
    """R = Ry(θ) Rx(φ): pitch about the slider-fixed y axis, then roll about the deck x axis."""
    return rotation_of(be.sin(phi), be.cos(phi), be.sin(theta), be.cos(theta), be)


def rotation_of(sphi: Any, cphi: Any, sth: Any, cth: Any, be: Backend) -> Any:
    """``rotation`` from the sines and cosines of φ and θ."""
    roll = be.matrix([[1, 0, 0], [0, cphi, -sphi], [0, sphi, cphi]])
    pitch = be.matrix([[cth, 0, sth], [0, 1, 0], [-sth, 0, cth]])
    return pitch @ roll


def cross(a: Any, b: Any, be: Backend) -> Any:
    """The cross product a × b of two 3-vectors."""
    return be.column([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def dot(a: Any, b: Any) -> Any:
    """The scalar product aᵀ b of two column vectors."""
    return (a.T @ b)[0, 0]


class Pose:
    """Joint points and legs at the pose ``x = [z, φ, θ]`` (docs/conventions.md §2)."""

    def __init__(self, x: Any, P: Parameters, be: Backend):
        self.x, self.P, self.be = x, P, be
        self.R = rotation(x[1], x[2], be)
        self.pivot = be.column([0, 0, x[0]])  # p: on the vertical line of the scissors
        self.com = self.pivot + self.R @ P["payload.com_offset"]
        self.deck_joints = [self.pivot + self.R @ be.row(P["geometry.platform_joints"], i) for i in range(3)]
        self.base_joints = [be.row(P["geometry.base_joints"], i) for i in range(3)]
        legs = [u - b for u, b in zip(self.deck_joints, self.base_joints)]
        self.lengths = [be.sqrt(dot(v, v)) for v in legs]
        self.units = [v / length for v, length in zip(legs, self.lengths)]

    def leg_lengths(self) -> Any:
        """The leg lengths as a column vector."""
        return self.be.column(self.lengths)

    def jacobian(self) -> Any:
        """J = ∂l/∂x (docs/conventions.md §2), so that l̇ = J ẋ (eq. 2)."""
        return self.be.jacobian(self.leg_lengths(), self.x)


def body_rates(x: Any, xd: Any, be: Backend) -> Any:
    """ω^m from skew(ω^m) = Rᵀ Ṙ; equals [φ̇, θ̇ cos φ, −θ̇ sin φ] (erratum 1 to A.3a)."""
    R = rotation(x[1], x[2], be)
    Rdot = be.jacobian(R[:, 0], x) @ xd, be.jacobian(R[:, 1], x) @ xd, be.jacobian(R[:, 2], x) @ xd
    # skew(ω) = Rᵀ Ṙ: ω_x = (Rᵀ Ṙ)[2,1], ω_y = (Rᵀ Ṙ)[0,2], ω_z = (Rᵀ Ṙ)[1,0]
    return be.column([dot(R[:, 2], Rdot[1]), dot(R[:, 0], Rdot[2]), dot(R[:, 1], Rdot[0])])


@dataclass
class Body:
    """One inertial term T = ½ wᵀ W w, with w = A(x) ẋ linear in ẋ.

    ``rotating`` marks angular velocities in a body-fixed frame, whose Euler equation
    carries the gyroscopic term ω × W ω.
    """

    name: str
    metric: Any
    velocity: Any
    rotating: bool = False


def bodies(x: Any, xd: Any, P: Parameters, be: Backend, *, rotors: bool, legs: bool) -> list[Body]:
    """The moving masses: payload and synchronizer (eq. 1), rotors (eq. 7-8), legs (§3)."""
    pose = Pose(x, P, be)
    eye = be.matrix([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    out = [
        Body("payload translation", P["payload.mass"] * eye, be.jacobian(pose.com, x) @ xd),
        Body("payload rotation", P["payload.inertia"], body_rates(x, xd, be), rotating=True),
        Body("synchronizer", be.matrix([[P["synchronizer.inertia_mass"]]]), be.column([xd[0]])),
    ]
    rates = pose.jacobian() @ xd
    if rotors:  # rotor speed ω_m = r l̇ (eq. 7)
        out += [
            Body(
                f"rotor {i + 1}",
                be.matrix([[P["motor.rotor_inertia"]]]),
                be.column([P["motor.screw_ratio"] * rates[i]]),
            )
            for i in range(3)
        ]
    if legs:
        # Cylinder (CoM at b + c_cyl n) and rod (CoM at u − c_rod n) turn with ω = n × ṅ; as
        # n ⊥ ṅ, |ω| = |ṅ|, so the cylinder's translation and both rotations are one term in ṅ.
        transverse = (
            P["legs.cylinder_mass"] * P["legs.cylinder_com"] ** 2 + P["legs.cylinder_inertia"] + P["legs.rod_inertia"]
        )
        for i in range(3):
            u_rate = be.jacobian(pose.deck_joints[i], x) @ xd
            n_rate = (u_rate - rates[i] * pose.units[i]) / pose.lengths[i]  # ṅ = (u̇ − l̇ n)/l
            out += [
                Body(f"leg {i + 1} swing", transverse * eye, n_rate),
                Body(f"rod {i + 1}", P["legs.rod_mass"] * eye, u_rate - P["legs.rod_com"] * n_rate),
            ]
    return out


def kinetic_energy(body_list: list[Body]) -> Any:
    """T = Σ ½ wᵀ W w over the body terms."""
    return sum(dot(b.velocity, b.metric @ b.velocity) / 2 for b in body_list)


def potential_energy(x: Any, P: Parameters, be: Backend, *, legs: bool) -> Any:
    """Gravity (z down) on payload, synchronizer and legs; the pneumatic force F_const pushes p up."""
    pose = Pose(x, P, be)
    g = P["gravity"]
    energy = -P["payload.mass"] * g * pose.com[2] - P["synchronizer.gravity_mass"] * g * x[0]
    energy += P["pneumatic.force"] * x[0]  # −F_const along −z: erratum 6 to A.2b
    if legs:
        for n, b, u in zip(pose.units, pose.base_joints, pose.deck_joints):
            energy -= g * P["legs.cylinder_mass"] * (b + P["legs.cylinder_com"] * n)[2]
            energy -= g * P["legs.rod_mass"] * (u - P["legs.rod_com"] * n)[2]
    return energy


def friction(x: Any, xd: Any, P: Parameters, be: Backend, *, rotors: bool) -> Any:
    """F_fr(ẋ): legs (eq. 6, erratum 4), pneumatic actuator (A.2b), motors (eq. 7-8).

    Coulomb terms use sgn(v) ≈ tanh(v / v_s), smooth for the integrator.
    """
    J = Pose(x, P, be).jacobian()
    return friction_forces(J, J @ xd, xd, P, be, rotors=rotors)


def friction_forces(J: Any, rates: Any, xd: Any, P: Parameters, be: Backend, *, rotors: bool) -> Any:
    """F_fr of ``friction`` from the leg Jacobian ``J`` and the leg rates ``rates`` = J ẋ."""
    leg = [
        P["legs.viscous"] * rates[i] + P["legs.coulomb"] * be.tanh(rates[i] / P["legs.coulomb_smoothing"])
        for i in range(3)
    ]
    if rotors:  # motor viscous torque b ω_m reflected to the leg: b r² l̇
        leg = [f + P["motor.viscous"] * P["motor.screw_ratio"] ** 2 * rates[i] for i, f in enumerate(leg)]
    pneumatic = P["pneumatic.damping"] * xd[0] + P["pneumatic.coulomb"] * be.tanh(
        xd[0] / P["pneumatic.coulomb_smoothing"]
    )
    return J.T @ be.column(leg) + be.column([pneumatic, 0, 0])
