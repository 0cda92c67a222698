"""A described mechanism rebuilt in Pinocchio, the independent multibody engine (issue 33).

Pinocchio loads the same URDF (``pin.buildModelFromUrdf``; the floating joint is its free flyer,
q = [p, quaternion], v = its body twist). The closures are constraints on its tree: the legs' joint
positions by Newton on the closures' points, their velocities and accelerations from the frames'
Jacobians and classical accelerations, and the actuators' efforts u with the closures' forces λ
from its RNEA, τ = S_aᵀ u + J_cᵀ λ. None of it uses motionbase's kinematics: only the
description's names, points and coordinates.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
POSE = ("x", "y", "z", "roll", "pitch", "yaw")


class PinocchioMechanism:
    def __init__(self, mech):
        self.mech = mech
        model = pin.buildModelFromUrdf(str(mech.urdf))
        model.gravity = pin.Motion(np.array([0.0, 0.0, mech.gravity]), np.zeros(3))  # z down
        self.pairs = []
        for k, closure in enumerate(mech.closures):
            ends = []
            for link, point in ((closure.link, closure.point), (closure.to, closure.to_point)):
                body = model.frames[model.getFrameId(link)]
                placement = body.placement * pin.SE3(np.eye(3), np.array(point))
                frame = pin.Frame(f"closure{k}_{link}", body.parentJoint, placement, pin.FrameType.OP_FRAME)
                ends.append(model.addFrame(frame))
            self.pairs.append(tuple(ends))
        self.model, self.data = model, model.createData()
        floating = [j for j in mech.joints if j.type == "floating"]
        assert len(floating) == 1 and floating[0].child == mech.platform, "the reference takes a floating platform"
        self.free = model.getJointId(floating[0].name)
        self.free_q, self.free_v = model.idx_qs[self.free], model.idx_vs[self.free]
        others = [j for j in range(1, model.njoints) if j != self.free]
        self.leg_q = np.array([model.idx_qs[j] for j in others])
        self.leg_v = np.array([model.idx_vs[j] for j in others])
        self.actuated_v = np.array([model.idx_vs[model.getJointId(name)] for name in mech.actuated])
        self.order = [POSE.index(c) for c in mech.coordinates]
        assert sorted(self.order) == list(range(6)), "the reference takes all six coordinates"
        self.q = pin.neutral(model)

    def _pose(self, x):
        pose = np.empty(6)
        pose[self.order] = x
        return pose[:3], pose[3:]

    def _closures(self, q):
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        residual, jacobian = [], []
        for a, b in self.pairs:
            residual.append(self.data.oMf[a].translation - self.data.oMf[b].translation)
            Ja = pin.getFrameJacobian(self.model, self.data, a, WORLD)[:3]
            Jb = pin.getFrameJacobian(self.model, self.data, b, WORLD)[:3]
            jacobian.append(Ja - Jb)
        return np.concatenate(residual), np.vstack(jacobian)

    def configuration(self, x):
        """q: the free flyer at the pose x, the legs' joints by Newton on the closures (from the last solution)."""
        position, rpy = self._pose(x)
        q = self.q.copy()
        q[self.free_q : self.free_q + 3] = position
        q[self.free_q + 3 : self.free_q + 7] = pin.Quaternion(pin.rpy.rpyToMatrix(rpy)).coeffs()
        for _ in range(30):
            residual, jacobian = self._closures(q)
            if np.max(np.abs(residual)) < 1e-14:
                break
            q[self.leg_q] -= np.linalg.solve(jacobian[:, self.leg_v], residual)
        self.q = q
        return q

    def free_velocity(self, x, xd):
        """The free flyer's body twist [Rᵀ ṗ, ω_body] from the pose's rates."""
        position_rate, rpy_rate = self._pose(xd)
        _, rpy = self._pose(x)
        R = pin.rpy.rpyToMatrix(rpy)
        return np.concatenate([R.T @ position_rate, pin.rpy.computeRpyJacobian(rpy, pin.LOCAL) @ rpy_rate])

    def free_acceleration(self, x, xd, xdd):
        """d/dt of the body twist: [Rᵀ p̈ − ω × Rᵀ ṗ, J_rpy rpÿ + J̇_rpy rpẏ]."""
        position_rate, rpy_rate = self._pose(xd)
        position_acc, rpy_acc = self._pose(xdd)
        _, rpy = self._pose(x)
        R = pin.rpy.rpyToMatrix(rpy)
        J = pin.rpy.computeRpyJacobian(rpy, pin.LOCAL)
        Jdot = pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpy_rate, pin.LOCAL)
        omega = J @ rpy_rate
        linear = R.T @ position_acc - np.cross(omega, R.T @ position_rate)
        return np.concatenate([linear, J @ rpy_acc + Jdot @ rpy_rate])

    def state(self, x, xd, xdd):
        """q, v, a of the whole tree at the platform's x, ẋ, ẍ (the closures held at every order)."""
        q = self.configuration(x)
        _, Jc = self._closures(q)
        v = np.zeros(self.model.nv)
        v[self.free_v : self.free_v + 6] = self.free_velocity(x, xd)
        v[self.leg_v] = np.linalg.solve(Jc[:, self.leg_v], -Jc @ v)
        a = np.zeros(self.model.nv)
        a[self.free_v : self.free_v + 6] = self.free_acceleration(x, xd, xdd)
        pin.forwardKinematics(self.model, self.data, q, v, a)  # the legs' a still 0: the drift
        drift = np.concatenate(
            [
                pin.getFrameClassicalAcceleration(self.model, self.data, i, WORLD).linear
                - pin.getFrameClassicalAcceleration(self.model, self.data, j, WORLD).linear
                for i, j in self.pairs
            ]
        )
        a[self.leg_v] = np.linalg.solve(Jc[:, self.leg_v], -drift)
        return q, v, a, Jc

    def efforts(self, x, xd, xdd, friction=True):
        """The actuated joints' efforts from RNEA and the closures: τ = S_aᵀ u + J_cᵀ λ, plus friction."""
        q, v, a, Jc = self.state(x, xd, xdd)
        tau = pin.rnea(self.model, self.data, q, v, a)
        S = np.zeros((self.model.nv, self.mech.m))
        S[self.actuated_v, np.arange(self.mech.m)] = 1.0
        u = np.linalg.solve(np.hstack([S, Jc.T]), tau)[: self.mech.m]
        if friction:
            rates = v[self.actuated_v]
            act = self.mech.actuators
            u = u + np.array(act.viscous) * rates + np.array(act.coulomb) * np.tanh(rates / act.coulomb_smoothing)
        return u

    def jacobian(self, x):
        """J with q̇_a = J ẋ, column by column."""
        columns = []
        for e in np.eye(self.mech.n):
            _, v, _, _ = self.state(x, e, np.zeros(self.mech.n))
            columns.append(v[self.actuated_v])
        return np.array(columns).T

    def mass_matrix(self, x):
        """M = Jᵀ ∂u/∂ẍ (the efforts are linear in ẍ; at ẋ = 0 no friction)."""
        zero = np.zeros(self.mech.n)
        base = self.efforts(x, zero, zero, friction=False)
        du = np.array([self.efforts(x, zero, e, friction=False) - base for e in np.eye(self.mech.n)]).T
        return self.jacobian(x).T @ du
