"""The controller model's inverse dynamics in plain NumPy: what a Python user writes first.

Newton-Euler of the appendix (A.1-A.3, exact angular-velocity map): the force and the
moments the payload and synchronizer need, resolved onto the three legs.
"""

from __future__ import annotations

import numpy as np

import motionbase as mb


class NumPyPlatform:
    def __init__(self, params: mb.Params):
        self.P = params
        self.a = np.array(params.geometry.platform_joints)
        self.b = np.array(params.geometry.base_joints)
        self.d = np.array(params.payload.com_offset)
        self.I = np.array(params.payload.inertia)

    @staticmethod
    def rotation(phi: float, theta: float) -> np.ndarray:
        cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        return np.array([[ct, sp * st, cp * st], [0.0, cp, -sp], [-st, sp * ct, cp * ct]])  # Ry(θ) Rx(φ)

    def leg_forces(self, x: np.ndarray, xd: np.ndarray, xdd: np.ndarray) -> np.ndarray:
        P = self.P
        z, phi, theta = x
        R = self.rotation(phi, theta)
        sp, cp = np.sin(phi), np.cos(phi)
        omega = np.array([xd[1], xd[2] * cp, -xd[2] * sp])  # ω^m (erratum 1)
        domega = np.array([xdd[1], xdd[2] * cp - xd[1] * xd[2] * sp, -xdd[2] * sp - xd[1] * xd[2] * cp])
        m = P.payload.mass
        e_z = np.array([0.0, 0.0, 1.0])
        a_c = xdd[0] * e_z + R @ (np.cross(domega, self.d) + np.cross(omega, np.cross(omega, self.d)))
        D = R @ self.d
        # what the legs must supply: Newton along z, Euler about p on the joint axes
        force_z = P.synchronizer.inertia_mass * xdd[0] + m * a_c[2] - (m + P.synchronizer.gravity_mass) * P.gravity
        force_z += P.pneumatic.force + P.pneumatic.damping * xd[0]
        force_z += P.pneumatic.coulomb * np.tanh(xd[0] / P.pneumatic.coulomb_smoothing)
        moment = R @ (self.I @ domega + np.cross(omega, self.I @ omega)) + np.cross(D, m * (a_c - P.gravity * e_z))
        arms = self.a @ R.T
        legs = z * e_z + arms - self.b
        n = legs / np.linalg.norm(legs, axis=1)[:, None]
        rates = np.einsum("ij,ij->i", n, xd[0] * e_z + np.cross(R @ omega, arms))
        friction = P.legs.viscous * rates + P.legs.coulomb * np.tanh(rates / P.legs.coulomb_smoothing)
        axes = np.array([[0.0, 1.0, 0.0], R[:, 0]])
        leg_moments = np.cross(arms, n)
        A = np.vstack([n[:, 2], leg_moments @ axes[0], leg_moments @ axes[1]])
        rhs = np.array([force_z, moment @ axes[0], moment @ axes[1]])
        return np.linalg.solve(A, rhs) + friction
