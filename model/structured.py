"""The dynamics in structured form: what the code-generated kernels evaluate (issue 14).

Kane's form in ``factory.kane`` gets each body term's A = ∂w/∂ẋ and the velocity product
(∂w/∂x) ẋ by automatic differentiation of the geometry. Here both come from rigid-body
kinematics written out, which CasADi cannot find by itself, and every term is reduced to the
deck joints before anything is summed:

- the deck turns with the spatial rate ω = φ̇ R e_x + θ̇ e_y (R = Ry(θ) Rx(φ)); the point p + r of
  a deck-fixed offset r = R a moves with ż e_z + ω × r, so its Jacobian is
  A_r = [e_z, R e_x × r, e_y × r], and accelerates with ω × (ω × r) + α₀ × r at ẍ = 0,
  α₀ = φ̇ θ̇ (e_y × R e_x);
- the body rates ω^m = [φ̇, θ̇ cos φ, −θ̇ sin φ] and their ẍ = 0 rate b_ω carry the payload's
  rotation, with the gyroscopic ω^m × I_c ω^m (A.3a and A.3c as corrected: docs/conventions.md §4);
- leg i (n = (u − b)/l, P = I − n nᵀ, l̇ = nᵀu̇, ṅ = P u̇ / l): its swing (W = t, w = ṅ) and its
  rod (W = m_rod, w = u̇ − c_rod ṅ) are, with A_n = P A_u / l and P² = P,

      M_i = A_uᵀ (m_rod I + β P) A_u,   β = (t + m_rod c_rod²)/l² − 2 m_rod c_rod / l,

  so M_i = (m_rod + β) A_uᵀ A_u − β J_iᵀ J_i with J_i = nᵀ A_u, the row of the leg Jacobian;
  its rotor (W = J_m, w = r l̇) adds J_m r² J_iᵀ J_i; the velocity products follow from
  ü₀ (the joint's acceleration at ẍ = 0), l̈₀ = nᵀü₀ + |ṅ|² l and n̈₀ = (P ü₀ − 2 l̇ ṅ)/l − |ṅ|² n:
  the swing's and the rod's, A_nᵀ f_n + A_uᵀ f_u with f_n = t n̈₀ − m_rod c_rod (ü₀ − c_rod n̈₀) and
  f_u = m_rod (ü₀ − c_rod n̈₀), collect (with P ṅ = ṅ) into one force at the joint,

      A_uᵀ [(m_rod + β) ü₀ − 2 l̇ (β + m_rod c_rod / l) ṅ + (m_rod c_rod |ṅ|² − β nᵀü₀) n].

``tests/test_dynamics.py`` checks M, V, G and F against Kane's form at all three levels, on the
preset and on randomised parameters (``test_structured_equals_kane``), against Lagrange's
(``test_lagrange_equals_structured``), and l, J and J̇ẋ against the differentiated geometry. The
complete plant's M and bias take 1,038 operations here against Kane's 2,576 (both with the
written-out sin and cos of ``trig.py``).
"""

from __future__ import annotations

import casadi as ca

from model.geometry import CASADI, Parameters, cross, friction_forces, rotation_of

Trig = tuple[ca.SX, ca.SX, ca.SX, ca.SX]  # sin φ, cos φ, sin θ, cos θ
E_Y = ca.DM([0, 1, 0])
E_Z = ca.DM([0, 0, 1])


def _dot(a: ca.SX, b: ca.SX) -> ca.SX:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _gram(A: ca.SX) -> ca.SX:
    """Aᵀ A for a 3x3 A, each off-diagonal entry computed once."""
    G = ca.SX.zeros(3, 3)
    for j in range(3):
        for k in range(j, 3):
            G[j, k] = G[k, j] = _dot(A[:, j], A[:, k])
    return G


def _outer(a: ca.SX) -> ca.SX:
    """The outer product a aᵀ of a 3-vector (a row of J as a column), each off-diagonal entry once."""
    G = ca.SX.zeros(3, 3)
    for j in range(3):
        for k in range(j, 3):
            G[j, k] = G[k, j] = a[j] * a[k]
    return G


class Deck:
    """The deck's kinematics at (x, ẋ): rotation, spatial rate and the points fixed to it.

    ``trig`` gives (sin φ, cos φ, sin θ, cos θ) where they are known another way (the
    controller's estimate, from its warm start's by angle addition: ``trig.near``).
    """

    def __init__(self, x: ca.SX, xd: ca.SX, trig: Trig | None = None):
        self.x, self.xd = x, xd
        self.trig: Trig = trig or (CASADI.sin(x[1]), CASADI.cos(x[1]), CASADI.sin(x[2]), CASADI.cos(x[2]))
        sphi, cphi, sth, cth = self.trig
        self.R = rotation_of(sphi, cphi, sth, cth, CASADI)
        self.roll_axis = self.R[:, 0]  # R e_x = [cos θ, 0, −sin θ]
        self.omega = xd[1] * self.roll_axis + xd[2] * E_Y
        self.alpha0 = xd[1] * xd[2] * cross(E_Y, self.roll_axis, CASADI)

    def point(self, a: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """For the deck-fixed offset ``a`` from p: position, Jacobian A_r, velocity and ẍ = 0 acceleration."""
        r = self.R @ a
        A = ca.horzcat(E_Z, cross(self.roll_axis, r, CASADI), cross(E_Y, r, CASADI))
        velocity = self.xd[0] * E_Z + cross(self.omega, r, CASADI)
        acceleration0 = cross(self.alpha0, r, CASADI) + cross(self.omega, cross(self.omega, r, CASADI), CASADI)
        return E_Z * self.x[0] + r, A, velocity, acceleration0


class Legs:
    """The three legs at (x, ẋ): lengths, unit vectors, the Jacobian J (eq. 2) and J̇ẋ."""

    def __init__(self, deck: Deck, P: Parameters):
        self.A, self.u_acc0 = [], []
        self.lengths, self.units, self.J_rows, self.rates, self.n_rates, self.acc0 = [], [], [], [], [], []
        U_rows = []
        for i in range(3):
            u, A, u_rate, u_acc0 = deck.point(P["geometry.platform_joints"][i, :].T)
            leg = u - P["geometry.base_joints"][i, :].T
            length = ca.sqrt(_dot(leg, leg))
            n = leg / length
            rate = _dot(n, u_rate)
            n_rate = (u_rate - rate * n) / length
            self.A.append(A)
            self.u_acc0.append(u_acc0)
            self.lengths.append(length)
            self.units.append(n)
            self.J_rows.append(A.T @ n)  # J_i = nᵀ A_u, as a column
            U_rows.append(A.T @ leg)  # l_i J_i, without the square root and the division
            self.rates.append(rate)
            self.n_rates.append(n_rate)
            self.acc0.append(_dot(n, u_acc0) + _dot(n_rate, n_rate) * length)  # l̈ at ẍ = 0
        self.l = ca.vertcat(*self.lengths)
        self.J = ca.horzcat(*self.J_rows).T
        self.U = ca.horzcat(*U_rows).T  # diag(l) J
        self.ld = ca.vertcat(*self.rates)
        self.Jdot_xd = ca.vertcat(*self.acc0)


def dynamics(
    x: ca.SX,
    xd: ca.SX,
    P: Parameters,
    *,
    rotors: bool,
    legs: bool,
    trig: Trig | None = None,
    leg_rates: ca.SX | None = None,
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """M, V, G and F_fr of eq. 1 (with motors, eq. 8; the complete plant, §3); ``trig`` as for ``Deck``.

    ``leg_rates``: l̇ = J ẋ where it is known another way (the controller measures it).
    """
    deck = Deck(x, xd, trig)
    kinematics = Legs(deck, P)
    g = P["gravity"]
    m, I_c = P["payload.mass"], P["payload.inertia"]

    # payload translation: W = m I, w = the CoM's velocity
    _, A_c, _, a_c0 = deck.point(P["payload.com_offset"])
    M = m * _gram(A_c)
    V = m * (A_c.T @ a_c0)
    G = -m * g * A_c[2, :].T  # ∂U/∂x of −m g com_z (z down)

    # payload rotation (A.3a, A.3c): W = I_c in deck axes, body-fixed rates
    sphi, cphi = deck.trig[0], deck.trig[1]
    J_w = ca.vertcat(ca.horzcat(0, 1, 0), ca.horzcat(0, 0, cphi), ca.horzcat(0, 0, -sphi))
    omega_m = J_w @ xd
    b_w = xd[1] * xd[2] * ca.vertcat(0, -sphi, -cphi)
    M += J_w.T @ I_c @ J_w
    V += J_w.T @ (I_c @ b_w + cross(omega_m, I_c @ omega_m, CASADI))

    # synchronizer, and the pneumatic actuator's constant force (erratum 6 to A.2b)
    M[0, 0] += P["synchronizer.inertia_mass"]
    G[0] += P["pneumatic.force"] - P["synchronizer.gravity_mass"] * g

    # the rotors' and the legs' terms along J_i (J_iᵀ J_i in M, J_i in V), summed per leg
    outer_weights, row_weights = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    if rotors:
        rotor = P["motor.rotor_inertia"] * P["motor.screw_ratio"] ** 2  # J_m r²: w = r l̇
        for i, acc0 in enumerate(kinematics.acc0):
            outer_weights[i] += rotor
            row_weights[i] += rotor * acc0
    if legs:
        t = P["legs.cylinder_mass"] * P["legs.cylinder_com"] ** 2 + P["legs.cylinder_inertia"] + P["legs.rod_inertia"]
        m_rod, c_rod = P["legs.rod_mass"], P["legs.rod_com"]
        m_cyl, c_cyl = P["legs.cylinder_mass"], P["legs.cylinder_com"]
        for i in range(3):
            A, n, length, J_i = kinematics.A[i], kinematics.units[i], kinematics.lengths[i], kinematics.J_rows[i]
            n_rate, rate, u_acc0 = kinematics.n_rates[i], kinematics.rates[i], kinematics.u_acc0[i]
            beta = (t + m_rod * c_rod**2) / length**2 - 2 * m_rod * c_rod / length
            M += (m_rod + beta) * _gram(A)
            outer_weights[i] -= beta
            # the two terms' W (∂w/∂x) ẋ reduced to the joint (module docstring), A_uᵀ n = J_i
            V += A.T @ ((m_rod + beta) * u_acc0 - 2 * rate * (beta + m_rod * c_rod / length) * n_rate)
            row_weights[i] += m_rod * c_rod * _dot(n_rate, n_rate) - beta * _dot(n, u_acc0)
            # gravity on the cylinder (CoM b + c_cyl n) and the rod (CoM u − c_rod n)
            n_z_row = (A[2, :].T - n[2] * J_i) / length  # ∂n_z/∂x = (A_u row z − n_z J_i)/l
            G -= g * (m_rod * A[2, :].T + (m_cyl * c_cyl - m_rod * c_rod) * n_z_row)
    if rotors or legs:
        for outer_weight, row_weight, J_i in zip(outer_weights, row_weights, kinematics.J_rows):
            M += outer_weight * _outer(J_i)
            V += row_weight * J_i
    rates = kinematics.ld if leg_rates is None else leg_rates
    return M, V, G, friction_forces(kinematics.J, rates, xd, P, CASADI, rotors=rotors)
