"""The appendix's Newton-Euler form (A.1-A.4), an independent second derivation.

Velocities and accelerations are written by hand from rigid-body kinematics, not
differentiated from the geometry, with the exact angular-velocity map (erratum 1):

    ω^m = J_ω ẋ,  J_ω = [[0, 1, 0], [0, 0, cos φ], [0, 0, −sin φ]]             (A.3a)
    ω̇^m = J_ω ẍ + b_ω,  b_ω = [0, −φ̇ θ̇ sin φ, −φ̇ θ̇ cos φ]                     (A.3c)
    a_c = z̈ e_z + R (ω̇^m × d + ω^m × (ω^m × d))                                (A.3b, d)

Newton's law for payload and synchronizer along z (A.2a, here in p's z, so that the
coupling with the rotation comes with m on the payload's CoM acceleration; in the
appendix's z, the CoM's height, it comes with M_sync: errata 8 and 12 of
docs/conventions.md §4), with the legs' friction A.2a leaves out (erratum 16) and
opposing the motion (erratum 15), and Euler's law about p (A.1). The universal joint at p
transmits a moment normal to its two axes, the slider's y axis (pitch) and the deck's
x axis (roll); so the moment equation is projected onto those axes, which removes the
unknown reaction exactly. (A.1 keeps rows x and y of the moment equation, which holds
the reaction whenever θ ≠ 0.) The result is A(x) ẍ = b(x, ẋ, F_a), A not symmetric
(erratum 7), whose solution must equal Lagrange's ẍ.
"""

from __future__ import annotations

import casadi as ca

from model.geometry import CASADI, Parameters, cross, rotation
from model.layout import N_PARAMS


def newton_euler_acceleration() -> ca.Function:
    """ẍ(x, ẋ, F_a, p) of the controller model (no motors) by Newton-Euler."""
    x, xd, xdd, F_a, p = (ca.SX.sym(n, k) for n, k in (("x", 3), ("xd", 3), ("xdd", 3), ("F_a", 3), ("p", N_PARAMS)))
    P = Parameters.casadi(p)
    phi, theta = x[1], x[2]
    R = rotation(phi, theta, CASADI)
    e_z = ca.DM([0, 0, 1])
    J_w = ca.vertcat(ca.horzcat(0, 1, 0), ca.horzcat(0, 0, ca.cos(phi)), ca.horzcat(0, 0, -ca.sin(phi)))
    omega = J_w @ xd
    b_w = ca.vertcat(0, -xd[1] * xd[2] * ca.sin(phi), -xd[1] * xd[2] * ca.cos(phi))
    domega = J_w @ xdd + b_w
    m, I_c, d = P["payload.mass"], P["payload.inertia"], P["payload.com_offset"]
    a_c = e_z * xdd[0] + R @ (cross(domega, d, CASADI) + cross(omega, cross(omega, d, CASADI), CASADI))

    g = P["gravity"]
    vs = P["legs.coulomb_smoothing"]
    newton = (P["synchronizer.inertia_mass"] * xdd[0] + m * a_c[2]) - (m + P["synchronizer.gravity_mass"]) * g
    newton += P["pneumatic.force"] + P["pneumatic.damping"] * xd[0]
    newton += P["pneumatic.coulomb"] * ca.tanh(xd[0] / P["pneumatic.coulomb_smoothing"])
    D = R @ d
    euler = R @ (I_c @ domega + cross(omega, I_c @ omega, CASADI)) + cross(D, m * a_c, CASADI)
    euler -= cross(D, m * g * e_z, CASADI)
    for i in range(3):
        arm = R @ P["geometry.platform_joints"][i, :].T  # d_f,i: from p to the deck joint
        leg = e_z * x[0] + arm - P["geometry.base_joints"][i, :].T
        n = leg / ca.norm_2(leg)
        rate = ca.dot(n, e_z * xd[0] + R @ cross(omega, P["geometry.platform_joints"][i, :].T, CASADI))
        force = F_a[i] - P["legs.viscous"] * rate - P["legs.coulomb"] * ca.tanh(rate / vs)  # eq. 6
        newton -= force * n[2]
        euler -= cross(arm, force * n, CASADI)
    residual = ca.vertcat(newton, ca.dot(ca.DM([0, 1, 0]), euler), ca.dot(R[:, 0], euler))
    A = ca.jacobian(residual, xdd)
    b = -ca.substitute(residual, xdd, ca.DM.zeros(3))
    return ca.Function(
        "newton_euler_acceleration", [x, xd, F_a, p], [ca.solve(A, b), A], ["x", "xd", "F_a", "p"], ["xdd", "A"]
    )
