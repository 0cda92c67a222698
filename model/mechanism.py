"""The derivation for any member of the family: kinematics and dynamics of a described mechanism (issue 33).

From a :class:`motionbase.core.mechanism.Mechanism` (a URDF tree, closures, coordinates x and actuated
joints) :class:`MechanismModel` builds CasADi functions of x, ẋ, ẍ and the run-time parameter vector p
(gravity, every link's inertia, the actuators' friction: ``Mechanism.parameter_layout``):

- the joint coordinates q(x): the platform's chain from the coordinates (its joints are the pose's
  translations and rotations, ``platform_chain``), then each closure's leg: in closed form where the
  chain gives it (a universal joint, a slide and a ball, 6-UPS; a crank, a universal joint and a
  ball, 6-RSS), else by Newton with the generated point Jacobian;
- q̇ = G(x) ẋ from the implicit function theorem on the closures Φ(q) = 0, leg by leg
  (A_i q̇_leg = the velocity of its platform point), and q̈ likewise from the closures' accelerations,
  so J (q̇_a = J ẋ) and J̇ẋ are exact;
- the dynamics of every link with mass, projected onto x by the principle of virtual power (Kane's
  form): with w_k = A_k(x) ẋ the link's CoM velocity and angular velocity,
  τ_x = Σ A_kᵀ [m_k (a_k − g e_z); I_k α_k + ω_k × I_k ω_k] = M ẍ + V + G, M = Σ A_kᵀ W_k A_k — the same
  as Gᵀ M_tree G and Gᵀ (M_tree Ġẋ + h_tree) of the tree's equations;
- the actuators' efforts u = J⁻ᵀ τ_x + F_fr(q̇_a) (virtual work: τ_x = Jᵀ u), the forward dynamics
  ẍ = M⁻¹ (Jᵀ (u − F_fr) − V − G) and forward kinematics by Newton on q_a(x) = q_a.

Everything is plain rigid-body kinematics written out (no differentiation through the Newton
solves); ``tests/test_mechanism_pinocchio.py`` compares it with Pinocchio building the same URDF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from model import trig
from model.factory import kernel, solve3
from motionbase.core.mechanism import (
    COORDINATES,
    TRANSLATIONS,
    Algebra,
    Frames,
    Mechanism,
    MechanismError,
    Motion,
    ancestors,
    axis_rotation,
    closure_points,
    cross,
    dot,
    frames,
    point_jacobian,
)

CASADI = Algebra(
    vector=lambda items: ca.vertcat(*items),
    columns=lambda columns: ca.horzcat(*columns),
    const=lambda value: ca.DM(np.asarray(value, dtype=float)),
    sin=trig.sin,  # written out, no libm call (trig.py)
    cos=trig.cos,
)
FK_ITERATIONS = 4  # Newton steps of forward kinematics from a nearby pose (issue 33: converged in <= 4)
LEG_NEWTON_ITERATIONS = 12  # a leg without a closed form: Newton from its neutral joint values
FK_TOLERANCE = 1e-9  # the largest residual |q_a(x) − q_a| (m or rad) forward kinematics trusts
SINGULAR_CONDITION = 1e3  # J's condition number beyond which a pose counts as near a singularity
# the rotations of a pose, in the order a chain of joints composes them: R = Rz(yaw) Ry(pitch) Rx(roll)
ROTATIONS = (("yaw", (0.0, 0.0, 1.0)), ("pitch", (0.0, 1.0, 0.0)), ("roll", (1.0, 0.0, 0.0)))
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _identity_origin(step: Motion) -> bool:
    return np.allclose(step.xyz, 0.0, atol=1e-15) and np.allclose(step.rotation, np.eye(3), atol=1e-15)


def platform_chain(mech: Mechanism) -> dict[int, int]:
    """The platform chain's joint coordinates, each the index of the coordinate it is (q_i = x_k).

    The chain from the base to the platform must be the pose itself: identity origins, translations
    along the base's x, y, z, then rotations about z, y, x (R = Rz Ry Rx), one joint per declared
    coordinate. A floating joint is exactly this; so is the paper's column and universal joint.
    """
    path = [step for step in mech.motions if step.frame in _path_frames(mech, mech.frames[mech.platform])]
    names = []
    for step in path:
        name = _pose_coordinate(step)
        if name is None or not _identity_origin(step):
            raise MechanismError(
                f"{mech.source}: mechanism.platform: joint {step.joint!r} of {mech.urdf.name} on the chain to the "
                "platform is not one of the pose's translations or rotations with an identity origin; this "
                "derivation needs the chain to be the pose (docs/mechanisms.md)"
            )
        names.append(name)
    moving = [n for n in names if n != "fixed"]
    order = [n for n in COORDINATES[:3] if n in moving] + [n for n, _ in ROTATIONS if n in moving]
    if moving != order or sorted(moving) != sorted(mech.coordinates):
        raise MechanismError(
            f"{mech.source}: mechanism.coordinates: the chain to the platform moves {', '.join(moving) or 'nothing'}"
            f" (in that order), not the coordinates {', '.join(mech.coordinates)} as translations then rotations "
            "about z, y, x"
        )
    moving_steps = [s for s in path if s.kind != "fixed"]
    return {step.index: mech.coordinates.index(name) for step, name in zip(moving_steps, moving)}


def _path_frames(mech: Mechanism, frame: int) -> set[int]:
    """The frames made by the steps on the path from the base to ``frame`` (fixed ones too)."""
    made = {step.frame: step for step in mech.motions}
    out = set()
    while frame != 0:
        out.add(frame)
        frame = made[frame].parent
    return out


def _pose_coordinate(step: Motion) -> str | None:
    if step.kind == "fixed":
        return "fixed"
    axis = tuple(float(v) for v in step.axis)
    if step.kind == "prismatic":
        return next((n for n in TRANSLATIONS if np.allclose(axis, AXES[n], atol=1e-15)), None)
    return next((n for n, a in ROTATIONS if np.allclose(axis, a, atol=1e-15)), None)


@dataclass(frozen=True)
class Leg:
    """A closure and the three joint coordinates it determines; ``form`` how: "ups", "rus" or "newton"."""

    closure: int
    unknowns: tuple[int, int, int]
    form: str
    branches: tuple[float, float]  # the signs that pick the neutral pose's solution of a closed form


def legs(mech: Mechanism) -> list[Leg]:
    """Each closure's unknown joint coordinates (three, given the ones before) and its closed form, if any."""
    known = set(platform_chain(mech))
    chains = ancestors(mech)
    out = []
    for k, closure in enumerate(mech.closures):
        steps = [s for s in chains[mech.frames[closure.link]] + chains[mech.frames[closure.to]] if s.index not in known]
        unknowns = tuple(dict.fromkeys(s.index for s in steps))
        if len(unknowns) != 3:
            raise MechanismError(
                f"{mech.source}: mechanism.closure[{k}]: it leaves {len(unknowns)} joint coordinates to find "
                f"({', '.join(mech.coordinate_names[i] for i in unknowns) or 'none'}); this derivation closes "
                "each ball joint on three (docs/mechanisms.md)"
            )
        out.append(Leg(k, unknowns, *_closed_form(mech, k, unknowns)))  # type: ignore[arg-type]
        known |= set(unknowns)
    return out


def _closed_form(mech: Mechanism, k: int, unknowns: tuple[int, ...]) -> tuple[str, tuple[float, float]]:
    """Which closed form the leg of closure ``k`` has, and the branch signs that give its neutral pose."""
    closure = mech.closures[k]
    chain = [s for s in mech.motions if s.frame in _path_frames(mech, mech.frames[closure.link])]
    tail = chain[-3:]
    if len(chain) < 3 or [s.index for s in tail] != list(unknowns) or tail[-1].frame != mech.frames[closure.link]:
        return "newton", (0.0, 0.0)
    first, second, third = tail
    kinds = tuple(s.kind for s in tail)
    if kinds == ("revolute", "revolute", "prismatic") and np.allclose(second.xyz, 0.0, atol=1e-15):
        w0 = np.array(third.xyz) + np.array(third.rotation) @ np.array(closure.point)
        e = np.array(third.rotation) @ np.array(third.axis)
        if np.linalg.norm(np.cross(w0, e)) > 1e-12 * max(1.0, float(np.linalg.norm(w0))):
            return "newton", (0.0, 0.0)
        form = "ups"
    elif kinds == ("revolute",) * 3 and np.allclose(third.xyz, 0.0, atol=1e-15):
        if np.linalg.norm(np.cross(first.axis, second.xyz)) < 1e-9:  # no crank: the arm is along its axis
            return "newton", (0.0, 0.0)
        form = "rus"
    else:
        return "newton", (0.0, 0.0)
    neutral = np.array(mech.neutral)
    for branches in ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)):
        leg = Leg(k, unknowns, form, branches)  # type: ignore[arg-type]
        x = ca.SX.sym("x", mech.n)
        values = _leg_values(mech, leg, _platform_values(mech, x), {})
        at_neutral = ca.Function("neutral", [x], [ca.vertcat(*[ca.vertcat(*_pair(values[i])) for i in unknowns])])
        found = np.array(at_neutral(np.zeros(mech.n))).ravel()
        wanted = np.concatenate([_pair_of(mech, i, neutral[i]) for i in unknowns])
        if np.all(np.isfinite(found)) and np.allclose(found, wanted, atol=1e-9):
            return form, branches
    return "newton", (0.0, 0.0)


def _pair(value: Any) -> tuple[Any, Any]:
    return value if isinstance(value, tuple) else (value, value)


def _pair_of(mech: Mechanism, i: int, q: float) -> np.ndarray:
    kind = next(s.kind for s in mech.motions if s.index == i)
    return np.array([math.cos(q), math.sin(q)] if kind == "revolute" else [q, q])


def _platform_values(mech: Mechanism, x: Any) -> dict[int, Any]:
    """The platform chain's joint values from x: (cos, sin) of a rotation, the translation itself."""
    kinds = {s.index: s.kind for s in mech.motions}
    return {
        i: (CASADI.cos(x[k]), CASADI.sin(x[k])) if kinds[i] == "revolute" else x[k]
        for i, k in platform_chain(mech).items()
    }


def _frames(mech: Mechanism, values: dict[int, Any]) -> Frames:
    """``frames`` over the joints whose values are known (the rest only affect frames not asked for)."""
    N = len(mech.coordinate_names)
    kinds = {s.index: s.kind for s in mech.motions}
    full = [values.get(i, (1.0, 0.0) if kinds[i] == "revolute" else 0.0) for i in range(N)]
    return frames(mech, full, CASADI)


def _rotate_onto(axis: Any, p: Any, q: Any) -> tuple[Any, Any]:
    """(cos θ, sin θ) of the rotation about the unit ``axis`` that takes p to q (Paden–Kahan subproblem 1)."""
    u = p - axis * dot(axis, p)
    v = q - axis * dot(axis, q)
    norm = ca.sqrt(dot(u, u) * dot(v, v))
    return dot(u, v) / norm, dot(axis, cross(u, v, CASADI)) / norm


def _universal(w1: np.ndarray, w2: np.ndarray, p: np.ndarray, q: Any, branch: float) -> tuple[Any, Any]:
    """(cos, sin) of θ1, θ2 with Rot(w1, θ1) Rot(w2, θ2) p = q for unit p, q (Paden–Kahan subproblem 2).

    Murray, Li & Sastry, *A Mathematical Introduction to Robotic Manipulation* (1994), §2.3.2: the
    intermediate z = Rot(w2, θ2) p = α w1 + β w2 + γ w1 × w2; ``branch`` the sign of γ.
    """
    c12 = float(w1 @ w2)
    w1_, w2_, p_ = (CASADI.const(v) for v in (w1, w2, p))
    w2p = float(w2 @ p)
    alpha = (c12 * w2p - dot(w1_, q)) / (c12**2 - 1)
    beta = (c12 * dot(w1_, q) - w2p) / (c12**2 - 1)
    normal = np.cross(w1, w2)
    gamma = branch * ca.sqrt((1 - alpha**2 - beta**2 - 2 * alpha * beta * c12) / float(normal @ normal))
    z = alpha * w1_ + beta * w2_ + gamma * CASADI.const(normal)
    return _rotate_onto(w1_, z, q), _rotate_onto(w2_, p_, z)


def _leg_values(mech: Mechanism, leg: Leg, values: dict[int, Any], angles: dict[int, Any]) -> dict[int, Any]:
    """``values`` with the leg's three joint values added, by its closed form or by Newton.

    A revolute joint's value is (cos q, sin q); Newton's angles themselves go into ``angles``.
    """
    closure = mech.closures[leg.closure]
    f = _frames(mech, values)
    _, target = closure_points(mech, f, closure, CASADI)
    out = dict(values)
    if leg.form == "newton":
        return _leg_newton(mech, leg, out, angles)
    steps = {s.index: s for s in mech.motions}
    first, second, third = (steps[i] for i in leg.unknowns)
    R_in, p_in = f.rotations[first.parent], f.origins[first.parent]
    R_1 = R_in @ CASADI.const(first.rotation)  # the first joint's frame, before its motion
    o_1 = p_in + R_in @ CASADI.const(first.xyz)
    a_1 = np.array(first.axis)
    R_O2, R_O3 = np.array(second.rotation), np.array(third.rotation)
    if leg.form == "ups":
        # universal joint at o_1, slide along e through it: the point is (k + s) e in the cross's frame
        e = R_O3 @ np.array(third.axis)
        k = float((np.array(third.xyz) + R_O3 @ np.array(closure.point)) @ e)
        leg_vector = target - o_1
        length = ca.sqrt(dot(leg_vector, leg_vector))
        sigma = leg.branches[0]
        q_local = sigma * (R_1.T @ leg_vector) / length
        pair1, pair2 = _universal(a_1, R_O2 @ np.array(second.axis), R_O2 @ e, q_local, leg.branches[1])
        out[first.index], out[second.index], out[third.index] = pair1, pair2, sigma * length - k
        return out
    # crank: the universal joint's centre c(α) = o_1 + R_1 Rot(a_1, α) d on a circle, |target − c| = L
    d = np.array(second.xyz)
    d_axial = a_1 * (a_1 @ d)
    point = np.array(closure.point)
    L2 = float(point @ point)
    w = R_1.T @ (target - o_1)
    A = dot(w, CASADI.const(d - d_axial))
    B = dot(w, CASADI.const(np.cross(a_1, d)))
    C = (dot(w, w) + float(d @ d) - L2) / 2 - dot(w, CASADI.const(a_1)) * float(a_1 @ d)
    r = ca.sqrt(A**2 + B**2)
    c_hat = C / r
    s_hat = leg.branches[0] * ca.sqrt(1 - c_hat**2)  # NaN where the rod cannot reach: unreachable
    c1, s1 = (A * c_hat - B * s_hat) / r, (B * c_hat + A * s_hat) / r
    R_crank = R_1 @ axis_rotation(first.axis, c1, s1, CASADI)
    centre = o_1 + R_crank @ CASADI.const(d)
    q_local = (R_crank @ CASADI.const(R_O2)).T @ (target - centre) / math.sqrt(L2)
    pair2, pair3 = _universal(
        np.array(second.axis), R_O3 @ np.array(third.axis), R_O3 @ point / math.sqrt(L2), q_local, leg.branches[1]
    )
    out[first.index], out[second.index], out[third.index] = (c1, s1), pair2, pair3
    return out


def _leg_newton(mech: Mechanism, leg: Leg, values: dict[int, Any], angles: dict[int, Any]) -> dict[int, Any]:
    """The leg's joint values by Newton on its closure from the neutral pose's (no closed form)."""
    closure = mech.closures[leg.closure]
    kinds = {s.index: s.kind for s in mech.motions}
    q: Any = ca.vertcat(*[mech.neutral[i] for i in leg.unknowns])

    def with_leg(q: Any) -> dict[int, Any]:
        leg_values = {
            i: (CASADI.cos(q[j]), CASADI.sin(q[j])) if kinds[i] == "revolute" else q[j]
            for j, i in enumerate(leg.unknowns)
        }
        return {**values, **leg_values}

    for _ in range(LEG_NEWTON_ITERATIONS):
        f = _frames(mech, with_leg(q))
        u, w = closure_points(mech, f, closure, CASADI)
        link_columns = point_jacobian(mech, f, mech.frames[closure.link], u, CASADI)
        to_columns = point_jacobian(mech, f, mech.frames[closure.to], w, CASADI)
        zero = CASADI.vector([0.0, 0.0, 0.0])
        A = ca.horzcat(*[link_columns.get(i, zero) - to_columns.get(i, zero) for i in leg.unknowns])
        q = q - solve3(A, u - w)
    angles.update({i: q[j] for j, i in enumerate(leg.unknowns) if kinds[i] == "revolute"})
    return with_leg(q)


class MechanismModel:
    """The functions of one mechanism, built from its description; ``kernels()`` lists the code-generated ones."""

    def __init__(self, mech: Mechanism):
        self.mech = mech
        self.prefix = "mb_" + mech.name.replace("-", "_") + "_"
        n, m = mech.n, mech.m
        layout = mech.parameter_layout()
        self.n_params = sum(math.prod(shape) for _, shape in layout)
        x, xd, xdd = ca.SX.sym("x", n), ca.SX.sym("xd", n), ca.SX.sym("xdd", n)
        p = ca.SX.sym("p", self.n_params)
        self.P = self._parameters(p, layout)
        self.platform = platform_chain(mech)
        self.legs = legs(mech)
        kin = self.kinematics(x)
        qd = self.velocities(kin, xd)
        J = ca.jacobian(ca.vertcat(*[qd[i] for i in mech.actuated_indices]), xd)
        qdd = self.accelerations(kin, qd, xdd)
        qdd0 = self.accelerations(kin, qd, ca.DM.zeros(n))
        jdot_xd = ca.vertcat(*[qdd0[i] for i in mech.actuated_indices])
        q_all = self.angles(kin)
        q_a = ca.vertcat(*[q_all[i] for i in mech.actuated_indices])

        tau, M, U = self.dynamics(kin, qd, qdd, xd)
        bias = ca.substitute(tau, xdd, ca.DM.zeros(n))
        gravity = ca.substitute(bias, xd, ca.DM.zeros(n))
        friction = self.friction(J @ xd)
        effort = ca.solve(J.T, tau) + friction  # τ_x = Jᵀ (u − F_fr)
        u = ca.SX.sym("u", m)
        xdd_of_u = ca.solve(M, J.T @ (u - friction) - bias)

        self.J = ca.Function("J", [x, p], [J])
        self.q_a = ca.Function("q_a", [x, p], [q_a])
        self.inverse_kinematics = kernel(
            self.prefix + "inverse_kinematics", {"x": x, "p": p}, {"q_a": q_a, "q": ca.vertcat(*q_all)}
        )
        self.jacobian = kernel(self.prefix + "jacobian", {"x": x, "p": p}, {"J": J.T})  # row-major in C
        self.jacobian_rate = kernel(self.prefix + "jacobian_rate", {"x": x, "xd": xd, "p": p}, {"jdot_xd": jdot_xd})
        self.mass_matrix = kernel(self.prefix + "mass_matrix", {"x": x, "p": p}, {"M": M})
        self.velocity_terms = kernel(self.prefix + "velocity_terms", {"x": x, "xd": xd, "p": p}, {"V": bias - gravity})
        self.gravity = kernel(self.prefix + "gravity", {"x": x, "p": p}, {"G": gravity})
        self.inverse_dynamics = kernel(
            self.prefix + "inverse_dynamics", {"x": x, "xd": xd, "xdd": xdd, "p": p}, {"u": effort}
        )
        self.forward_dynamics = kernel(
            self.prefix + "forward_dynamics", {"x": x, "xd": xd, "u": u, "p": p}, {"xdd": xdd_of_u}
        )
        self.energy = kernel(self.prefix + "energy", {"x": x, "xd": xd, "p": p}, {"E": ca.dot(xd, M @ xd) / 2 + U})
        self._build_forward_kinematics(p)

    # -- parameters ----------------------------------------------------------------------------

    @staticmethod
    def _parameters(p: ca.SX, layout: tuple[tuple[str, tuple[int, ...]], ...]) -> dict[str, Any]:
        """Slices of p by key; matrices stored row by row."""
        values: dict[str, Any] = {}
        offset = 0
        for key, shape in layout:
            size = math.prod(shape)
            block = p[offset : offset + size]
            values[key] = block if len(shape) < 2 else ca.reshape(block, shape[1], shape[0]).T
            if shape == ():
                values[key] = p[offset]
            offset += size
        return values

    # -- kinematics ----------------------------------------------------------------------------

    def kinematics(self, x: Any) -> tuple[dict[int, Any], Frames]:
        """Every joint's value at x (the platform chain's, then each leg's) and the frames there."""
        values = _platform_values(self.mech, x)
        self._angles: dict[int, Any] = {i: x[k] for i, k in self.platform.items()}
        for leg in self.legs:
            values = _leg_values(self.mech, leg, values, self._angles)
        return values, _frames(self.mech, values)

    def angles(self, kin: tuple[dict[int, Any], Frames]) -> list[Any]:
        """Q itself: a revolute joint's angle from its cosine and sine (or Newton's), a slide's position."""
        values, _ = kin
        out = []
        for i in range(len(self.mech.coordinate_names)):
            v = values[i]
            if i in self._angles:
                out.append(self._angles[i])
            elif isinstance(v, tuple):
                out.append(ca.atan2(v[1], v[0]))  # a closed form's angle, from its cosine and sine
            else:
                out.append(v)
        return out

    def _known_rates(self, rates: Any) -> dict[int, Any]:
        return {i: rates[k] for i, k in self.platform.items()}

    def velocities(self, kin: tuple[dict[int, Any], Frames], xd: Any) -> dict[int, Any]:
        """q̇ = G ẋ: the platform chain's from ẋ, each leg's from A_i q̇_leg = ẇ_to − (known terms)."""
        _, f = kin
        qd = self._known_rates(xd)
        for leg in self.legs:
            A, rhs = self._leg_system(f, leg, qd)
            solved = solve3(A, rhs)
            qd.update({i: solved[j] for j, i in enumerate(leg.unknowns)})
        return qd

    def _leg_system(self, f: Frames, leg: Leg, qd: dict[int, Any]) -> tuple[Any, Any]:
        """A (the closure's Jacobian in the leg's unknowns) and −(the closure's rate from the known rates)."""
        mech = self.mech
        closure = mech.closures[leg.closure]
        u, w = closure_points(mech, f, closure, CASADI)
        link_columns = point_jacobian(mech, f, mech.frames[closure.link], u, CASADI)
        to_columns = point_jacobian(mech, f, mech.frames[closure.to], w, CASADI)
        zero = CASADI.vector([0.0, 0.0, 0.0])
        A = ca.horzcat(*[link_columns.get(i, zero) - to_columns.get(i, zero) for i in leg.unknowns])
        rhs = zero
        for i, column in to_columns.items():
            if i not in leg.unknowns:
                rhs = rhs + column * qd[i]
        for i, column in link_columns.items():
            if i not in leg.unknowns:
                rhs = rhs - column * qd[i]
        return A, rhs

    def spatial(self, f: Frames, qd: dict[int, Any], qdd: dict[int, Any]) -> list[tuple[Any, Any, Any, Any]]:
        """Per frame (ω, v, α, a) of its origin in the base frame; joints missing from ``qdd`` accelerate at 0."""
        zero = CASADI.vector([0.0, 0.0, 0.0])
        out: list[Any] = [None] * (1 + len(self.mech.motions))
        out[0] = (zero, zero, zero, zero)
        for step in self.mech.motions:
            omega, v, alpha, a = out[step.parent]
            r = f.origins[step.frame] - f.origins[step.parent]  # includes a slide's travel
            v = v + cross(omega, r, CASADI)
            a = a + cross(alpha, r, CASADI) + cross(omega, cross(omega, r, CASADI), CASADI)
            if step.kind == "revolute":
                axis = f.axes[step.index]
                rate = axis * qd[step.index]
                alpha = alpha + cross(omega, rate, CASADI) + axis * qdd.get(step.index, 0.0)
                omega = omega + rate
            elif step.kind == "prismatic":
                axis = f.axes[step.index]
                v = v + axis * qd[step.index]
                a = a + 2 * cross(omega, axis * qd[step.index], CASADI) + axis * qdd.get(step.index, 0.0)
            out[step.frame] = (omega, v, alpha, a)
        return out

    def point_acceleration(self, spatial: list[Any], f: Frames, frame: int, point_w: Any) -> Any:
        """A point's acceleration from its frame's spatial acceleration."""
        omega, _, alpha, a = spatial[frame]
        r = point_w - f.origins[frame]
        return a + cross(alpha, r, CASADI) + cross(omega, cross(omega, r, CASADI), CASADI)

    def accelerations(self, kin: tuple[dict[int, Any], Frames], qd: dict[int, Any], xdd: Any) -> dict[int, Any]:
        """q̈: the platform chain's from ẍ, each leg's from the closure's acceleration, A_i q̈_leg = −(the rest)."""
        _, f = kin
        mech = self.mech
        qdd = self._known_rates(xdd)
        for leg in self.legs:
            closure = mech.closures[leg.closure]
            spatial = self.spatial(f, qd, qdd)  # the leg's own q̈ still 0
            u, w = closure_points(mech, f, closure, CASADI)
            drift = self.point_acceleration(spatial, f, mech.frames[closure.link], u)
            drift = drift - self.point_acceleration(spatial, f, mech.frames[closure.to], w)
            A, _ = self._leg_system(f, leg, qd)
            solved = solve3(A, -drift)
            qdd.update({i: solved[j] for j, i in enumerate(leg.unknowns)})
        return qdd

    # -- dynamics ------------------------------------------------------------------------------

    def dynamics(
        self, kin: tuple[dict[int, Any], Frames], qd: dict[int, Any], qdd: dict[int, Any], xd: Any
    ) -> tuple[Any, Any, Any]:
        """τ_x = M ẍ + V + G by virtual power over every link with mass, M = Σ Aᵀ W A, and the potential U."""
        _, f = kin
        mech = self.mech
        spatial = self.spatial(f, qd, qdd)
        g = self.P["gravity"]
        n = mech.n
        tau = ca.SX.zeros(n, 1)
        M = ca.SX.zeros(n, n)
        U = 0
        for link in mech.links:
            if link.inertial is None:
                continue
            frame = mech.frames[link.name]
            R = f.rotations[frame]
            com = f.origins[frame] + R @ self.P[f"{link.name}.com"]
            mass = self.P[f"{link.name}.mass"]
            inertia = R @ self.P[f"{link.name}.inertia"] @ R.T
            omega, v, alpha, a = spatial[frame]
            r = com - f.origins[frame]
            v_com = v + cross(omega, r, CASADI)
            a_com = self.point_acceleration(spatial, f, frame, com)
            A_v, A_w = ca.jacobian(v_com, xd), ca.jacobian(omega, xd)
            force = mass * (a_com - g * CASADI.vector([0.0, 0.0, 1.0]))  # z down: gravity +g e_z
            moment = inertia @ alpha + cross(omega, inertia @ omega, CASADI)
            tau += A_v.T @ force + A_w.T @ moment
            M += mass * (A_v.T @ A_v) + A_w.T @ inertia @ A_w
            U -= mass * g * com[2]
        return tau, M, U

    def friction(self, rates: Any) -> Any:
        """F_fr at the actuated joints: b q̇ + f tanh(q̇ / v_s), positive along the motion (eq. 6's form)."""
        P = self.P
        return P["actuators.viscous"] * rates + P["actuators.coulomb"] * ca.tanh(
            rates / P["actuators.coulomb_smoothing"]
        )

    def _build_forward_kinematics(self, p: ca.SX) -> None:
        """X from the actuated joints' coordinates: Newton from ``guess``, its residual and J's condition there."""
        q_a, guess = ca.SX.sym("q_a", self.mech.m), ca.SX.sym("guess", self.mech.n)
        x = guess
        for _ in range(FK_ITERATIONS):
            x = x - ca.solve(self.J(x, p), self.q_a(x, p) - q_a)
        J = self.J(x, p)
        inverse = ca.solve(J, ca.DM.eye(self.mech.n))
        condition = ca.sqrt(ca.sumsqr(J) * ca.sumsqr(inverse))  # Frobenius: ≥ the 2-norm condition
        self.forward_kinematics = kernel(
            self.prefix + "forward_kinematics",
            {"q_a": q_a, "guess": guess, "p": p},
            {"x": x, "residual": ca.mmax(ca.fabs(self.q_a(x, p) - q_a)), "condition": condition},
        )

    def kernels(self) -> list[ca.Function]:
        """The functions code-generated for this mechanism, in a fixed order."""
        return [
            self.inverse_kinematics,
            self.jacobian,
            self.jacobian_rate,
            self.forward_kinematics,
            self.mass_matrix,
            self.velocity_terms,
            self.gravity,
            self.inverse_dynamics,
            self.forward_dynamics,
            self.energy,
        ]


def flagged(residual: Any, condition: Any) -> np.ndarray:
    """Forward kinematics' verdict per pose: not converged (residual above FK_TOLERANCE) or near a singularity.

    ``condition`` is J's (Frobenius) condition number at the pose found; beyond SINGULAR_CONDITION
    a small error in the actuators' coordinates moves the pose without bound, so the pose is not trusted.
    """
    residual, condition = np.asarray(residual, dtype=float), np.asarray(condition, dtype=float)
    with np.errstate(invalid="ignore"):
        trusted = (residual <= FK_TOLERANCE) & (condition <= SINGULAR_CONDITION)
    return np.ravel(~trusted)
