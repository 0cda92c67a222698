"""The complete plant (docs/conventions.md §3) rebuilt in MuJoCo as a closed chain, from ``Params``.

The independent peer of ``mb.Plant``: MuJoCo's own multibody dynamics, constraint solver and
RK4, with the same physics as ``model/geometry.py`` and ``model/factory.py``'s plant:

- the slider (heave): a body of mass M_sync on a slide along +z (z is down, gravity is
  ``[0, 0, +g]``). Gravity pulls it with M_sync g, the model with m_sync g, and the pneumatic
  actuator pushes p up with F_const: the constant generalized force (m_sync − M_sync) g − F_const
  on the slide makes up both (erratum 6). Pneumatic damping is the slide's ``damping``;
- the payload on the universal joint at p: two hinges in one body, pitch about the slider's y
  first, then roll about the deck's x, which MuJoCo composes as R = Ry(θ) Rx(φ); the body's
  inertial frame holds m at d^m with the full I_c^m (``fullinertia``);
- each leg: a cylinder on a universal joint at b_i (two hinges, x then y of a frame whose z is
  the neutral leg direction), the rod on a slide along the leg whose coordinate is the leg
  length l_i, and a ``connect`` equality joining the rod's end to the deck joint a_i^m on the
  payload (the spherical joint). Cylinder and rod carry their transverse inertia about their
  own CoM; the model has none about the leg axis (the universal joint's small spin about it
  carries no energy there), which MuJoCo cannot have for a moving body: it gets
  ``AXIAL_INERTIA`` (1e-9 kg m², some 1e-10 of the transverse), negligible;
- the motors: the rotors are the rod slide's ``armature`` J_m r², motor and leg viscosity its
  ``damping`` b_leg + b_m r² (erratum 17); the current is the activation of an integrator
  actuator on the rod's slide with gain r K_a (force r K_a i along the leg, eq. 7). Its input
  is di/dt = (v − R i − K_b r l̇)/L (eq. 7, erratum 14), which the control callback writes at
  every RK4 stage from that stage's i and l̇, so the electrics are integrated by the same RK4 as
  the mechanics. The voltage v is held over the step (zero-order hold), clipped at
  ``limits.voltage``; at ``limits.current`` di/dt stops pushing outwards and the activation is
  clamped (``actrange``), as the plant's right-hand side and step do;
- Coulomb friction of the legs and the pneumatic actuator, f tanh(v / v_s) against the motion:
  MuJoCo's ``frictionloss`` is a constraint, not this smooth law, so the same callback writes it
  into ``qfrc_applied`` at every stage, with the slider's constant force.

MuJoCo calls ``mjcb_control`` in every ``mj_forward``, after the velocity stage and before the
actuators and the constraint solver: once for each of RK4's four stages. Callbacks are
process-wide in MuJoCo: one ``MuJoCoPlant`` is active at a time (the latest built, or the one
whose ``activate`` was called last).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

import motionbase as mb

AXIAL_INERTIA = 1e-9  # kg m²: the legs' inertia about their own axis, zero in the model (see above)
SLIDER_INERTIA = 1.0  # kg m²: the slider does not rotate, any positive value is exact
DAMPING_RATIO = 1.0  # of the connects' reference acceleration (solref's second number)
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)  # impedance at its maximum (mjMAXIMP): the stiffest constraint


def _vec(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def mjcf(params: mb.Params, timestep: float | None = None, timeconst: float | None = None) -> str:
    """The MJCF of the complete plant: slider, payload, three legs closed by ``connect``, motors.

    Parameters
    ----------
    params : motionbase.Params
        The platform.
    timestep : float, optional
        RK4 step (s); default one control period divided by ``simulation.substeps``.
    timeconst : float, optional
        Time constant (s) of the connects' Baumgarte stabilization (``solref``); default one
        ``timestep``, half of what MuJoCo's ``refsafe`` allows (it is disabled): RK4 stays stable,
        and the chain's gap, which scales with its square, is four times smaller.

    Returns
    -------
    str
        The model as an MJCF document.
    """
    if timestep is None:
        timestep = 1.0 / params.control.rate_hz / params.simulation.substeps
    if timeconst is None:
        timeconst = timestep
    P, g, legs, mot = params, params.geometry, params.legs, params.motor
    pl, sync = P.payload, P.synchronizer
    r = mot.screw_ratio
    I_c = np.array(pl.inertia)
    a, b = np.array(g.platform_joints), np.array(g.base_joints)
    i_max = P.limits.current
    act_limits = f'actlimited="true" actrange="{-i_max!r} {i_max!r}"' if math.isfinite(i_max) else 'actlimited="false"'
    leg_bodies, connects, actuators = [], [], []
    for k in range(3):
        leg = a[k] - b[k]
        length = float(np.linalg.norm(leg))
        leg_bodies.append(f"""
    <body name="cylinder{k + 1}" pos="{_vec(b[k])}" zaxis="{_vec(leg / length)}">
      <joint name="leg{k + 1}_x" type="hinge" axis="1 0 0"/>
      <joint name="leg{k + 1}_y" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 {legs.cylinder_com!r}" mass="{legs.cylinder_mass!r}"
                diaginertia="{legs.cylinder_inertia!r} {legs.cylinder_inertia!r} {AXIAL_INERTIA!r}"/>
      <body name="rod{k + 1}" pos="0 0 {length!r}">
        <joint name="leg{k + 1}_length" type="slide" axis="0 0 1" ref="{length!r}"
               armature="{mot.rotor_inertia * r**2!r}" damping="{legs.viscous + mot.viscous * r**2!r}"/>
        <inertial pos="0 0 {-legs.rod_com!r}" mass="{legs.rod_mass!r}"
                  diaginertia="{legs.rod_inertia!r} {legs.rod_inertia!r} {AXIAL_INERTIA!r}"/>
      </body>
    </body>""")
        connects.append(
            f'    <connect body1="rod{k + 1}" body2="payload" anchor="0 0 0" solref="{timeconst!r} {DAMPING_RATIO!r}" '
            f'solimp="{_vec(SOLIMP)}"/>'
        )
        actuators.append(
            f'    <general name="motor{k + 1}" joint="leg{k + 1}_length" dyntype="integrator" ctrllimited="false" '
            f'gaintype="fixed" gainprm="{r * mot.torque_constant!r}" biastype="none" {act_limits}/>'
        )
    return f"""<mujoco model="motionbase complete plant">
  <compiler angle="radian" autolimits="false" balanceinertia="false" boundmass="0" boundinertia="0"/>
  <option timestep="{timestep!r}" integrator="RK4" gravity="0 0 {P.gravity!r}" solver="Newton"
          tolerance="1e-15" iterations="50" ls_iterations="50" jacobian="dense" cone="pyramidal">
    <flag contact="disable" frictionloss="disable" refsafe="disable"/>
  </option>
  <worldbody>
    <body name="slider" pos="0 0 0">
      <joint name="heave" type="slide" axis="0 0 1" damping="{P.pneumatic.damping!r}"/>
      <inertial pos="0 0 0" mass="{sync.inertia_mass!r}"
                diaginertia="{SLIDER_INERTIA!r} {SLIDER_INERTIA!r} {SLIDER_INERTIA!r}"/>
      <body name="payload" pos="0 0 0">
        <joint name="pitch" type="hinge" axis="0 1 0"/>
        <joint name="roll" type="hinge" axis="1 0 0"/>
        <inertial pos="{_vec(pl.com_offset)}" mass="{pl.mass!r}"
                  fullinertia="{_vec([I_c[0, 0], I_c[1, 1], I_c[2, 2], I_c[0, 1], I_c[0, 2], I_c[1, 2]])}"/>
      </body>
    </body>{"".join(leg_bodies)}
  </worldbody>
  <equality>
{chr(10).join(connects)}
  </equality>
  <actuator>
{chr(10).join(actuators)}
  </actuator>
</mujoco>
"""


class MuJoCoPlant:
    """The plant in MuJoCo, stepped with given motor voltages; state ``[x, ẋ, i]`` as ``mb.Plant``.

    Parameters
    ----------
    params : motionbase.Params
        The platform.
    timestep : float, optional
        RK4 step (s); default one control period divided by ``simulation.substeps``.
    timeconst : float, optional
        The connects' stabilization time constant (s), see :func:`mjcf`.
    velocity_product : bool
        A diagnostic, off by default: add the joint points' velocity-product acceleration J̇ q̇,
        which MuJoCo's reference acceleration of a constraint leaves to the stabilization, to
        ``efc_aref`` at each stage. What then remains of the difference to ``mb.Plant`` is not
        the chain's stabilization.
    """

    def __init__(
        self,
        params: mb.Params,
        timestep: float | None = None,
        timeconst: float | None = None,
        velocity_product: bool = False,
    ):
        self.params = params
        self.velocity_product = velocity_product
        self.xml = mjcf(params, timestep, timeconst)
        mujoco.set_mjcb_control(None)  # compiling runs the dynamics: not with another plant's callback
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        joint = {name: m.joint(name) for name in ("heave", "pitch", "roll")}
        self._qpos = {name: int(j.qposadr[0]) for name, j in joint.items()}
        self._dof = {name: int(j.dofadr[0]) for name, j in joint.items()}
        self._leg_qpos = [[int(m.joint(f"leg{k + 1}_{s}").qposadr[0]) for s in ("x", "y", "length")] for k in range(3)]
        self._leg_dof = [[int(m.joint(f"leg{k + 1}_{s}").dofadr[0]) for s in ("x", "y", "length")] for k in range(3)]
        self._rod_dofs = [dofs[2] for dofs in self._leg_dof]
        self._leg_joints = [[int(m.joint(f"leg{k + 1}_{s}").id) for s in ("x", "y", "length")] for k in range(3)]
        self._deck_joints = [int(joint[name].id) for name in ("pitch", "roll")]
        self._payload = int(m.body("payload").id)
        # the frames of the universal joints at b_i (their z along the neutral leg), from the compiled model
        mujoco.mj_kinematics(m, self.data)
        self._leg_frames = [self.data.body(f"cylinder{k + 1}").xmat.reshape(3, 3).copy() for k in range(3)]
        P = params
        self._heave_dof = self._dof["heave"]
        self._pneumatic = (P.pneumatic.coulomb, P.pneumatic.coulomb_smoothing)
        self._leg_coulomb = (P.legs.coulomb, P.legs.coulomb_smoothing)
        mot = P.motor
        self._emf = mot.back_emf * mot.screw_ratio
        self._resistance, self._inductance = mot.resistance, mot.inductance
        self._i_max, self._v_max = P.limits.current, P.limits.voltage
        self.voltage = [0.0, 0.0, 0.0]  # V, held over a step; ctrl carries di/dt
        # views into mjData's buffers, valid for the data's life: cheaper than attribute access per stage
        self._qvel, self._act = self.data.qvel, self.data.act
        self._ctrl, self._qfrc_applied = self.data.ctrl, self.data.qfrc_applied
        sync = P.synchronizer
        self._slider_force = (sync.gravity_mass - sync.inertia_mass) * P.gravity - P.pneumatic.force
        self.activate()

    def activate(self) -> None:
        """Install this plant's callback (MuJoCo's callbacks are process-wide)."""
        mujoco.set_mjcb_control(self._stage)

    def _stage(self, m, d) -> None:
        """At one RK4 stage: Coulomb friction, the slider's constant force, and di/dt of each motor."""
        qvel, current = self._qvel.tolist(), self._act.tolist()  # Python floats: cheaper than NumPy scalars
        force, rate = self._qfrc_applied, self._ctrl
        coulomb, smoothing = self._pneumatic
        h = self._heave_dof
        force[h] = self._slider_force - coulomb * math.tanh(qvel[h] / smoothing)
        coulomb, smoothing = self._leg_coulomb
        for k, dof in enumerate(self._rod_dofs):
            ld, i = qvel[dof], current[k]
            force[dof] = -coulomb * math.tanh(ld / smoothing)
            di = (self.voltage[k] - self._resistance * i - self._emf * ld) / self._inductance  # eq. 7
            rate[k] = 0.0 if abs(i) >= self._i_max and i * di > 0 else di  # the drive's current limit
        if self.velocity_product:
            self._add_velocity_product(d)

    def _add_velocity_product(self, d) -> None:
        """efc_aref −= J̇ q̇ of each connect: the rod end's bias acceleration less the deck joint's.

        A point at r from a body's rotation centre has a = ω̇ × r + ω × (ω × r) at q̈ = 0, with ω̇
        the product term of two hinges in series, q̇₁ q̇₂ (e₁ × e₂); the rod's end also has the
        Coriolis term 2 l̇ ω × n of its slide. Rows are connect-major, world x, y, z (MuJoCo's).
        """
        q, v, axis = d.qpos, d.qvel, d.xaxis
        pitch, roll = self._deck_joints
        e_pitch, e_roll = axis[pitch], axis[roll]
        w_deck = v[self._dof["pitch"]] * e_pitch + v[self._dof["roll"]] * e_roll
        dw_deck = v[self._dof["pitch"]] * v[self._dof["roll"]] * np.cross(e_pitch, e_roll)
        rows = np.flatnonzero(d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        a = np.array(self.params.geometry.platform_joints)
        for k in range(3):
            jx, jy, jl = self._leg_joints[k]
            vx, vy, vl = self._leg_dof[k]
            e1, e2, n = axis[jx], axis[jy], axis[jl]
            w = v[vx] * e1 + v[vy] * e2
            dw = v[vx] * v[vy] * np.cross(e1, e2)
            length = q[self._leg_qpos[k][2]]
            rod = 2 * v[vl] * np.cross(w, n) + length * (np.cross(dw, n) + np.cross(w, np.cross(w, n)))
            arm = d.xmat[self._payload].reshape(3, 3) @ a[k]
            joint = np.cross(dw_deck, arm) + np.cross(w_deck, np.cross(w_deck, arm))
            d.efc_aref[rows[3 * k : 3 * k + 3]] -= rod - joint

    def set_state(self, state) -> None:
        """Set ``[x, ẋ, i]``; the legs' joints follow from the pose (they close the chain exactly)."""
        state = np.asarray(state, dtype=np.float64)
        x, xd, current = state[0:3], state[3:6], state[6:9]
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[self._qpos["heave"]], d.qpos[self._qpos["roll"]], d.qpos[self._qpos["pitch"]] = x
        d.qvel[self._dof["heave"]], d.qvel[self._dof["roll"]], d.qvel[self._dof["pitch"]] = xd
        d.act[:] = current
        z, phi, theta = x
        c, s = math.cos, math.sin
        R = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]]) @ np.array(
            [[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]]
        )
        # Ṙ = R skew(ω^m), ω^m = [φ̇, θ̇ cos φ, −θ̇ sin φ] (erratum 1)
        w = np.array([xd[1], xd[2] * c(phi), -xd[2] * s(phi)])
        skew = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        a, b = np.array(self.params.geometry.platform_joints), np.array(self.params.geometry.base_joints)
        for k in range(3):
            u = np.array([0.0, 0.0, z]) + R @ a[k]
            u_rate = np.array([0.0, 0.0, xd[0]]) + R @ skew @ a[k]
            length = float(np.linalg.norm(u - b[k]))
            n = (u - b[k]) / length
            length_rate = float(n @ u_rate)
            n_rate = (u_rate - length_rate * n) / length
            Q = self._leg_frames[k]
            nl, nl_rate = Q.T @ n, Q.T @ n_rate  # = Rx(α) Ry(β) e_z = [sin β, −sin α cos β, cos α cos β]
            beta = math.asin(nl[0])
            alpha = math.atan2(-nl[1], nl[2])
            dn = np.array(
                [
                    [0.0, c(beta)],
                    [-c(alpha) * c(beta), s(alpha) * s(beta)],
                    [-s(alpha) * c(beta), -c(alpha) * s(beta)],
                ]
            )  # ∂(Rx(α) Ry(β) e_z)/∂(α, β)
            rates = np.linalg.lstsq(dn, nl_rate, rcond=None)[0]
            qx, qy, ql = self._leg_qpos[k]
            d.qpos[qx], d.qpos[qy], d.qpos[ql] = alpha, beta, length
            vx, vy, vl = self._leg_dof[k]
            d.qvel[vx], d.qvel[vy], d.qvel[vl] = rates[0], rates[1], length_rate
        mujoco.mj_forward(self.model, d)

    def state(self) -> np.ndarray:
        """The current ``[x, ẋ, i]``."""
        d = self.data
        q, v = self._qpos, self._dof
        return np.array(
            [
                d.qpos[q["heave"]],
                d.qpos[q["roll"]],
                d.qpos[q["pitch"]],
                d.qvel[v["heave"]],
                d.qvel[v["roll"]],
                d.qvel[v["pitch"]],
                *d.act,
            ]
        )

    def step(self, v, steps: int = 1) -> None:
        """Advance ``steps`` RK4 steps with the voltages ``v`` held (clipped at ``limits.voltage``)."""
        v_max = self._v_max
        self.voltage = [min(max(float(u), -v_max), v_max) for u in v]
        mujoco.mj_step(self.model, self.data, steps)

    def constraint_violation(self) -> float:
        """The largest distance (m) between a rod's end and its deck joint: how far the chain is open."""
        d = self.data
        deck = d.body("payload")
        R = deck.xmat.reshape(3, 3)
        a = np.array(self.params.geometry.platform_joints)
        return max(float(np.linalg.norm(d.body(f"rod{k + 1}").xpos - deck.xpos - R @ a[k])) for k in range(3))
