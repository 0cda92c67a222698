"""Every kernel re-implemented from SymPy's Lagrange matrices, lambdified to NumPy.

The third leg of the kernel check: compiled C = interpreted CasADi = this. The
compositions (Newton iterations, the Runge–Kutta–Nyström step, the control laws) are written again here in
NumPy, from the paper's equations, so they check the kernels' logic as well.
"""

from __future__ import annotations

import math

import numpy as np

from model.factory import (
    FK_ITERATIONS,
    FK_TOLERANCE,
    FK_WARM_ITERATIONS,
    NO_POSE,
    STATUS_COMMAND_LIMITED,
    STATUS_CURRENT_LIMITED,
    STATUS_FK_FAILED,
    STATUS_VOLTAGE_LIMITED,
    SUBNORMAL_FLUSH,
)
from model.lagrange import derive, lambdify


class SymPyReference:
    def __init__(self, p: np.ndarray, params):
        self.p, self.params = p, params
        ctrl, mot, plant = derive(), derive(rotors=True), derive(rotors=True, legs=True)
        jdot_xd = (ctrl.J @ ctrl.xd).jacobian(ctrl.x) @ ctrl.xd
        self._kin = lambdify(ctrl, ctrl.l, ctrl.J, jdot_xd)
        self._ctrl = lambdify(ctrl, ctrl.M, ctrl.V + ctrl.G + ctrl.F)
        self._mot = lambdify(mot, mot.M, mot.V + mot.G + mot.F, mot.G)
        self._plant = lambdify(plant, plant.M, plant.V + plant.G + plant.F)
        m = params.motor
        self.rK = m.screw_ratio * m.torque_constant

    # kinematics
    def leg_lengths(self, x):
        return self._kin(x, np.zeros(3), self.p)[0].ravel()

    def jacobian(self, x):
        return self._kin(x, np.zeros(3), self.p)[1]

    def jacobian_rate(self, x, xd):
        return self._kin(x, xd, self.p)[2].ravel()

    def _newton(self, l, x, iterations):
        for _ in range(iterations):
            x = x - np.linalg.solve(self.jacobian(x), self.leg_lengths(x) - l)
        return x, np.max(np.abs(self.leg_lengths(x) - l))

    def forward_kinematics(self, l, guess):
        x, residual = self._newton(l, guess, FK_ITERATIONS)
        return x, np.array([residual])

    # controller model
    def mass_matrix(self, x):
        return self._ctrl(x, np.zeros(3), self.p)[0]

    def bias(self, x, xd):
        return self._ctrl(x, xd, self.p)[1].ravel()

    def leg_forces(self, x, xd, xdd):
        M, bias = self._ctrl(x, xd, self.p)
        return np.linalg.solve(self.jacobian(x).T, M @ xdd + bias.ravel())  # eq. 1, 4

    def _current(self, x, xd, xdd):
        M, bias, _ = self._mot(x, xd, self.p)
        return np.linalg.solve(self.jacobian(x).T, M @ xdd + bias.ravel()) / self.rK  # eq. 8

    def motor_inverse_dynamics(self, x, xd, xdd):
        m = self.params.motor
        i = self._current(x, xd, xdd)
        return i, m.resistance * i + m.back_emf * m.screw_ratio * (self.jacobian(x) @ xd)

    # plant
    def _xdd(self, state):
        x, xd, i = state[:3], state[3:6], state[6:]
        M, bias = self._plant(x, xd, self.p)
        return np.linalg.solve(M, self.jacobian(x).T @ (self.rK * i) - bias.ravel())

    def plant_rhs(self, state, v):
        x, xd, i = state[:3], state[3:6], state[6:]
        m, lim = self.params.motor, self.params.limits
        v = np.clip(v, -lim.voltage, lim.voltage)
        di = (v - m.resistance * i - m.back_emf * m.screw_ratio * (self.jacobian(x) @ xd)) / m.inductance
        di = np.where((np.abs(i) >= lim.current) & (i * di > 0), 0.0, di)
        return np.concatenate([xd, self._xdd(state), di])

    def plant_step(self, state, v, h):
        """Runge–Kutta–Nyström 4 on [x | ẋ, i]: stages 2 and 3 at one configuration."""
        h = float(np.ravel(h)[0])
        x, rates = state[:3], state[3:]

        def f(position, velocity):
            return self.plant_rhs(np.concatenate([position, velocity]), v)[3:]

        f1 = f(x, rates)
        middle = x + h / 2 * rates[:3] + h**2 / 8 * f1[:3]
        f2 = f(middle, rates + h / 2 * f1)
        f3 = f(middle, rates + h / 2 * f2)
        f4 = f(x + h * rates[:3] + h**2 / 2 * f3[:3], rates + h * f3)
        x_next = x + h * rates[:3] + h**2 / 6 * (f1[:3] + f2[:3] + f3[:3])
        return np.concatenate([x_next, rates + h / 6 * (f1 + 2 * f2 + 2 * f3 + f4)]), self.plant_outputs(state, v)[2]

    def plant_outputs(self, state, v):
        x, xd, i = state[:3], state[3:6], state[6:]
        m = self.params.motor
        J = self.jacobian(x)
        lddot = J @ self._xdd(state) + self.jacobian_rate(x, xd)
        F_a = self.rK * i - m.rotor_inertia * m.screw_ratio**2 * lddot - m.viscous * m.screw_ratio**2 * (J @ xd)
        return self.leg_lengths(x), J @ xd, F_a  # eq. 7

    def leg_sensors(self, state):
        return self.leg_lengths(state[:3]), self.jacobian(state[:3]) @ state[3:6]

    # controllers (Fig. 2, eq. 9-13)
    def _filter(self, u, u_prev, y_prev):
        c = self.params.control
        w_f, alpha = 2 * math.pi * c.filter_hz, 2 * c.rate_hz
        y = ((alpha - w_f) * y_prev + w_f * alpha * (u - u_prev)) / (alpha + w_f)
        return np.where(np.abs(y) < SUBNORMAL_FLUSH, 0.0, y)

    def _controller(self, law, l, ld, command, use_filter, cstate):
        c, m = self.params.control, self.params.motor
        Kp, Kd = c.natural_frequency**2, 2 * c.damping_ratio * c.natural_frequency
        x_prev, xd_prev, cmd_prev, rate_prev, acc_prev, i_prev = np.split(np.asarray(cstate, float), 6)
        x, residual = self._newton(l, x_prev + xd_prev / c.rate_hz, FK_WARM_ITERATIONS)
        xd = np.linalg.solve(self.jacobian(x), ld)
        x_raw, xd_raw, xdd_raw = np.split(np.asarray(command, float), 3)
        w = self.params.workspace
        x_c = np.clip(x_raw, [w.heave[0], w.roll[0], w.pitch[0]], [w.heave[1], w.roll[1], w.pitch[1]])
        clamped = x_c != x_raw  # a clamped axis has no rate or acceleration
        xd_c, xdd_c = np.where(clamped, 0.0, xd_raw), np.where(clamped, 0.0, xdd_raw)
        if law == "operational":
            ref, ref_rate, ref_acc, meas, meas_rate = x_c, xd_c, xdd_c, x, xd
        else:
            Jc = self.jacobian(x_c)
            ref, meas, meas_rate = self.leg_lengths(x_c), l, ld
            ref_rate, ref_acc = Jc @ xd_c, Jc @ xdd_c + self.jacobian_rate(x_c, xd_c)
        rate_f = self._filter(ref, cmd_prev, rate_prev)
        acc_f = self._filter(rate_f, rate_prev, acc_prev)
        rate, acc = (rate_f, acc_f) if float(np.ravel(use_filter)[0]) > 0.5 else (ref_rate, ref_acc)
        e, e_rate = ref - meas, rate - meas_rate
        a = acc + Kd * e_rate + Kp * e  # eq. 9, 13
        if law == "operational":
            i = self._current(x, xd, a)
            leg_acc = self.jacobian(x) @ a + self.jacobian_rate(x, xd)
        elif law == "joint":
            i = self._current(x, xd, np.linalg.solve(self.jacobian(x), a - self.jacobian_rate(x, xd)))
            leg_acc = a
        else:  # PD designed at neutral
            zero = np.zeros(3)
            J0 = self.jacobian(zero)
            M0, _, G0 = self._mot(zero, zero, self.p)
            M_star = np.linalg.solve(J0.T, M0) @ np.linalg.inv(J0)
            i = (np.linalg.solve(J0.T, G0.ravel()) + M_star @ (Kp * e + Kd * e_rate)) / self.rK
            leg_acc = np.zeros(3)
        lim = self.params.limits
        demand, i = i, np.clip(i, -lim.current, lim.current)
        rate_mid = ld + leg_acc / (2 * c.rate_hz)  # back-EMF at the period's midpoint
        v = m.resistance * i + m.back_emf * m.screw_ratio * rate_mid + m.inductance * (i - i_prev) * c.rate_hz
        v_out = np.clip(v, -lim.voltage, lim.voltage)
        g = self.params.geometry
        in_stroke = np.all((l >= g.leg_length_min - 0.01) & (l <= g.leg_length_max + 0.01))
        finite = np.all(np.isfinite(np.concatenate([x, xd, i, v_out])))
        trusted = bool(residual <= FK_TOLERANCE and finite and in_stroke)
        status = (
            STATUS_COMMAND_LIMITED * clamped.any()
            + STATUS_FK_FAILED * (not trusted)
            + STATUS_VOLTAGE_LIMITED * (v_out != v).any()
            + STATUS_CURRENT_LIMITED * (i != demand).any()
        )
        if not trusted:  # hold the prediction, short the motors
            predicted = x_prev + xd_prev / c.rate_hz
            state = np.concatenate([predicted, xd_prev, ref, rate_f, acc_f, i_prev])
            reported = residual if np.isfinite(residual) else NO_POSE
            return np.zeros(3), state, np.concatenate([predicted, xd_prev, i_prev, [reported, status]])
        state = np.concatenate([x, xd, ref, rate_f, acc_f, i])
        return v_out, state, np.concatenate([x, xd, i, [residual, status]])

    def controller_step(self, *args):
        return self._controller("operational", *args)

    def controller_step_joint(self, *args):
        return self._controller("joint", *args)

    def controller_step_pd(self, *args):
        return self._controller("pd", *args)
