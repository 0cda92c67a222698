"""The controller model rebuilt in Pinocchio, the independent multibody engine.

Heave slider (PZ), then pitch (RY), then roll (RX), so that R = Ry(θ) Rx(φ); the payload's
inertia at its CoM offset on the roll joint; M_sync as the slider's armature. The
synchronizer's weight m_sync g and the pneumatic force enter as generalized forces, and so
does friction. Pinocchio's q = [z, θ, φ]; ours x = [z, φ, θ].
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import motionbase as mb

ORDER = [0, 2, 1]  # ours -> Pinocchio's, and back (a swap)


class PinocchioPlatform:
    def __init__(self, params: mb.Params):
        self.params = params
        model = pin.Model()
        model.gravity = pin.Motion(np.array([0.0, 0.0, params.gravity]), np.zeros(3))  # z down
        heave = model.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "heave")
        pitch = model.addJoint(heave, pin.JointModelRY(), pin.SE3.Identity(), "pitch")
        roll = model.addJoint(pitch, pin.JointModelRX(), pin.SE3.Identity(), "roll")
        pl = params.payload
        model.appendBodyToJoint(
            roll, pin.Inertia(pl.mass, np.array(pl.com_offset), np.array(pl.inertia)), pin.SE3.Identity()
        )
        model.armature = np.array([params.synchronizer.inertia_mass, 0.0, 0.0])
        self.frames = []
        for i, a in enumerate(params.geometry.platform_joints):
            frame = pin.Frame(f"deck_joint_{i + 1}", roll, pin.SE3(np.eye(3), np.array(a)), pin.FrameType.OP_FRAME)
            self.frames.append(model.addFrame(frame))
        self.model, self.data = model, model.createData()
        self.base = np.array(params.geometry.base_joints)

    def _q(self, x):
        return np.asarray(x, dtype=float)[ORDER]

    def leg_geometry(self, x):
        """Leg lengths, unit vectors and J = ∂l/∂x from the frames' placements and Jacobians."""
        q = self._q(x)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        lengths, J = np.empty(3), np.empty((3, 3))
        for i, frame in enumerate(self.frames):
            leg = self.data.oMf[frame].translation - self.base[i]
            lengths[i] = np.linalg.norm(leg)
            n = leg / lengths[i]
            Jf = pin.getFrameJacobian(self.model, self.data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            J[i] = (n @ Jf[:3])[ORDER]
        return lengths, J

    def mass_matrix(self, x):
        M = pin.crba(self.model, self.data, self._q(x))
        M = np.triu(M) + np.triu(M, 1).T
        return M[np.ix_(ORDER, ORDER)]

    def _generalized_forces(self, x, xd, J):
        """Synchronizer weight, pneumatic force and friction (eq. 6, A.2b), on the left of eq. 1."""
        P = self.params
        rates = J @ xd
        leg = P.legs.viscous * rates + P.legs.coulomb * np.tanh(rates / P.legs.coulomb_smoothing)
        tau = J.T @ leg
        pn = P.pneumatic
        tau[0] += -P.synchronizer.gravity_mass * P.gravity + pn.force
        tau[0] += pn.damping * xd[0] + pn.coulomb * np.tanh(xd[0] / pn.coulomb_smoothing)
        return tau

    def gravity(self, x):
        G = pin.computeGeneralizedGravity(self.model, self.data, self._q(x))[ORDER]
        G[0] += -self.params.synchronizer.gravity_mass * self.params.gravity + self.params.pneumatic.force
        return G

    def leg_forces(self, x, xd, xdd):
        tau = pin.rnea(self.model, self.data, self._q(x), self._q(xd), self._q(xdd))[ORDER]
        _, J = self.leg_geometry(x)
        return np.linalg.solve(J.T, tau + self._generalized_forces(x, xd, J))


class PinocchioLeg:
    """One leg as its own chain in Pinocchio: a universal joint at b_i (RX, then RY) and the rod's
    prismatic joint along the leg; the cylinder on the universal joint, the rod on the slider.

    Both parts get no inertia about the leg's axis, as in our model (docs/conventions.md §3); the universal
    joint's small spin about that axis then carries no energy.
    """

    def __init__(self, params: mb.Params, leg: int):
        g = params.legs
        model = pin.Model()
        model.gravity = pin.Motion(np.array([0.0, 0.0, params.gravity]), np.zeros(3))
        base = pin.SE3(np.eye(3), np.array(params.geometry.base_joints[leg]))
        rx = model.addJoint(0, pin.JointModelRX(), base, "ux")
        ry = model.addJoint(rx, pin.JointModelRY(), pin.SE3.Identity(), "uy")
        slider = model.addJoint(ry, pin.JointModelPZ(), pin.SE3.Identity(), "rod")
        transverse = lambda I: np.diag([I, I, 0.0])  # noqa: E731
        model.appendBodyToJoint(
            ry,
            pin.Inertia(g.cylinder_mass, np.array([0, 0, g.cylinder_com]), transverse(g.cylinder_inertia)),
            pin.SE3.Identity(),
        )
        model.appendBodyToJoint(
            slider, pin.Inertia(g.rod_mass, np.array([0, 0, -g.rod_com]), transverse(g.rod_inertia)), pin.SE3.Identity()
        )
        self.model, self.data = model, model.createData()

    @staticmethod
    def coordinates(u, b):
        """Joint angles and length with Rx(α) Ry(β) e_z = n = (u − b)/|u − b|."""
        leg = u - b
        length = np.linalg.norm(leg)
        n = leg / length
        beta = np.arcsin(n[0])
        alpha = np.arctan2(-n[1], n[2])
        return np.array([alpha, beta, length])

    def energies(self, q, v):
        """Kinetic and potential energy of the leg."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, q, v)
        return kinetic, pin.computePotentialEnergy(self.model, self.data, q)
