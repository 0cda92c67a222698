"""Linear models of the platform at a pose: the plant, and the sampled closed loop, as python-control objects.

Both come from the exact Jacobians of the generated kernels (``mb_plant_linear``, the controllers'
``mb_controller_step*_linear``: CasADi's automatic differentiation of the same expressions the
kernels evaluate, generated into ``generated/`` like them), not from finite differences.

- ``part="plant"``: the complete plant of section 4 (legs, scissors, pneumatic column, motors
  with their electrics) around rest at the pose, held there by its currents; continuous time,
  states [z, φ, θ, ż, φ̇, θ̇, i1, i2, i3], inputs the three motor voltages, outputs the sensors
  (leg lengths and rates) and the pose.
- ``part="closed-loop"``: the supervised controller of the run (sensors, forward kinematics,
  derivative filter, computed torque, v = R_a i* + L_a di*/dt + K_b r l̇) on that plant, as the
  **exact sampled-data model**: a discrete ``StateSpace`` with ``dt = 1/control.rate_hz``. The
  controller is a discrete system (Tustin filters, backward differences, a one-step warm start
  of forward kinematics), and the voltage it computes is held over the period (zero-order hold),
  so the plant is discretized exactly under that hold (the matrix exponential of the continuous
  Jacobian) and closed with the controller's Jacobian. At a sample, the model gives what the
  simulation records (``mb.simulate``'s state before the period's step, the command of the
  period); its frequency response is exact at every frequency below Nyquist (31,416 rad/s at
  10 kHz), where a continuous equivalent of the controller would be an approximation of it.

Coulomb friction is smooth, f tanh(v/v_s) with v_s = 1 mm/s (docs/model.md), so at rest its
small-signal gain f/v_s (150 kN s/m per leg, 400 kN s/m on the pneumatic column) is part of the
plant's linearization: the model holds for rates well below v_s. In the closed loop the controller
compensates the same law, so only the difference between the estimate's rate and the true one is
left of it.

Names and units (SI, angles in rad): states ``z`` [m], ``phi``, ``theta`` [rad], ``z_dot`` [m/s],
``phi_dot``, ``theta_dot`` [rad/s], ``i1``–``i3`` [A]; plant inputs ``v1``–``v3`` [V]; outputs
``l1``–``l3`` [m], ``l1_dot``–``l3_dot`` [m/s], ``z`` [m], ``phi``, ``theta`` [rad]. The closed
loop adds the controller's states (``controller_x_hat_z``, …, ``controller_current_3``, as
``model.factory.CONTROLLER_STATE_LAYOUT``) and takes the commands ``z_cmd`` [m], ``phi_cmd``,
``theta_cmd`` [rad]; its outputs are the pose and the leg lengths.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from motionbase import _kernels
from motionbase.core.axes import POSE_NAMES
from motionbase.core.controller import kernel_name
from motionbase.core.guards import check_pose
from motionbase.core.params import Params
from motionbase.core.platform import Plant, Platform

if TYPE_CHECKING:  # pragma: no cover
    import control

PARTS = ("plant", "closed-loop")
PLANT_STATES = ("z", "phi", "theta", "z_dot", "phi_dot", "theta_dot", "i1", "i2", "i3")
PLANT_INPUTS = ("v1", "v2", "v3")
SENSORS = ("l1", "l2", "l3", "l1_dot", "l2_dot", "l3_dot")
COMMANDS = tuple(f"{axis}_cmd" for axis in POSE_NAMES)
UNITS = {
    **dict(zip(PLANT_STATES, ("m", "rad", "rad", "m/s", "rad/s", "rad/s", "A", "A", "A"))),
    **dict.fromkeys(PLANT_INPUTS, "V"),
    **dict(zip(SENSORS, ("m", "m", "m", "m/s", "m/s", "m/s"))),
    **dict(zip(COMMANDS, ("m", "rad", "rad"))),
}
_LEG_SUFFIX = ("1", "2", "3")
N_CONTROLLER_INPUTS = 3 + 3 + 9 + _kernels.CONTROLLER_STATE_SIZE  # l, ld, command, controller state
NEWTON_STEPS = 6  # the closed loop's rest: Newton on the sampled map converges in three or four
REST_TOLERANCE = 1e-10  # the closed loop's rest must be a fixed point of the nonlinear map to this (m, rad, 10 A)


def controller_states() -> tuple[str, ...]:
    """Names of the controller's 18 states, ``controller_<part>_<entry>`` (model.factory.CONTROLLER_STATE_LAYOUT)."""
    names = []
    for part, (_, size) in sorted(_kernels.CONTROLLER_STATE_OFFSETS.items(), key=lambda item: item[1][0]):
        suffix = _LEG_SUFFIX if part == "current" else POSE_NAMES  # a part that holds a pose
        names += [f"controller_{part}_{suffix[k]}" for k in range(size)]
    return tuple(names)


def _matrix(values: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """A kernel's matrix output (row-major in C whatever shape the binding gives it) as (rows, cols)."""
    return np.ascontiguousarray(values).reshape(rows, cols)


def rest_state(params: Params, pose) -> tuple[np.ndarray, np.ndarray]:
    """The plant at rest at ``pose`` held by its currents, and the voltages that hold them, v = R_a i."""
    state = Plant(params).equilibrium(np.asarray(pose, dtype=np.float64))
    return state, params.motor.resistance * state[6:9]


def plant_jacobians(params: Params, state, v) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A = ∂ṡ/∂s (9, 9), B = ∂ṡ/∂v (9, 3) and C = ∂[l, l̇]/∂s (6, 9) of the complete plant, exact."""
    A, B, C = Plant(params)._model.plant_linear(np.asarray(state, float), np.asarray(v, float))
    return _matrix(A, 9, 9), _matrix(B, 9, 3), _matrix(C, 6, 9)


def controller_jacobians(
    params: Params, l, ld, command, controller_state, kind: str = "operational"
) -> tuple[np.ndarray, np.ndarray]:
    """∂v (3, 33) and ∂(controller state next) (18, 33) of one control period, exact.

    The columns: the leg lengths, the leg rates, the command [x_c, ẋ_c, ẍ_c] and the controller
    state, in that order; with the derivative filter (the derivatives of the command unused).
    """
    name = {"operational": "controller_step_linear", "joint": "controller_step_joint_linear"}.get(
        kind, "controller_step_pd_linear"
    )
    arguments = (np.asarray(a, dtype=np.float64) for a in (l, ld, command, [1.0], controller_state))
    D_v, D_state = getattr(Platform(params)._model, name)(*arguments)
    return _matrix(D_v, 3, N_CONTROLLER_INPUTS), _matrix(D_state, _kernels.CONTROLLER_STATE_SIZE, N_CONTROLLER_INPUTS)


@dataclass(frozen=True)
class Rest:
    """The closed loop at rest under a constant command: plant state, controller state, voltages."""

    command: np.ndarray  # (9,) [x_c, 0, 0]
    plant_state: np.ndarray  # (9,)
    controller_state: np.ndarray  # (18,)
    v: np.ndarray  # (3,)
    residual: float  # max relative change of the state over one period of the nonlinear loop


def _closed_step(platform: Platform, plant: Plant, kind: str, command, s, c, T: float):
    """One period of the nonlinear sampled loop (as libmb's mb_run, without the supervisor): s, c → s', c', v."""
    l, ld = plant._model.leg_sensors(s)
    step = {"operational": "controller_step", "joint": "controller_step_joint"}.get(kind, "controller_step_pd")
    v, c_next, _ = getattr(platform._model, step)(l, ld, command, np.ones(1), c)
    return plant.step(s, v, T), c_next, v


def closed_loop_rest(params: Params, pose, controller: str = "computed-torque", space: str | None = None) -> Rest:
    """The closed loop's rest under the constant command ``pose``: a fixed point of the sampled nonlinear loop.

    The controller model leaves out the legs' mass, so the loop rests a few µm off the command
    (K_p e makes up for it); Newton's method on the loop's map, with the sampled-data Jacobian,
    finds that point to rounding.
    """
    kind = kernel_name(controller, space)
    platform, plant = Platform(params), Plant(params)
    T = 1 / params.control.rate_hz
    x_c = np.asarray(pose, dtype=np.float64)
    command = np.concatenate([x_c, np.zeros(6)])
    s, _ = rest_state(params, x_c)
    c = np.concatenate([x_c, np.zeros(3), _reference(params, x_c, kind), np.zeros(6), s[6:9]])
    n = s.size + c.size
    scale = np.concatenate([np.ones(6), np.full(3, 10.0), np.ones(15), np.full(3, 10.0)])  # m, rad and A
    residual = np.inf
    for _ in range(NEWTON_STEPS):
        s_next, c_next, v = _closed_step(platform, plant, kind, command, s, c, T)
        change = np.concatenate([s_next - s, c_next - c])
        residual = float(np.max(np.abs(change) / scale))
        if residual <= REST_TOLERANCE:
            break
        Phi = _sampled_loop(params, kind, s, c, command, v)[0]
        step = np.linalg.solve(np.eye(n) - Phi, change)
        s, c = s + step[:9], c + step[9:]
    if not residual <= REST_TOLERANCE:
        raise ValueError(f"the closed loop finds no rest at {tuple(x_c)} (residual {residual:.3g} after Newton)")
    s_next, c_next, v = _closed_step(platform, plant, kind, command, s, c, T)
    return Rest(command, s, c, v, residual)


def _reference(params: Params, x_c: np.ndarray, kind: str) -> np.ndarray:
    """The controller state's reference at rest: the command, or its leg lengths in joint space."""
    return x_c if kind == "operational" else Platform(params).leg_lengths(x_c)


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretization under zero-order hold: e^{AT} and ∫₀ᵀ e^{Aτ} dτ B (Van Loan's block exponential)."""
    from scipy.linalg import expm  # SciPy on first use, not at import

    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A * T, B * T
    E = expm(block)
    return E[:n, :n], E[:n, n:]


def _sampled_loop(params: Params, kind: str, s, c, command, v) -> tuple[np.ndarray, np.ndarray]:
    """The sampled closed loop's Φ (27, 27) and Γ (27, 3) in the state [plant state s_k, controller state c_{k−1}]."""
    T = 1 / params.control.rate_hz
    A, B, C = plant_jacobians(params, s, v)
    Ad, Bd = zoh(A, B, T)
    l, ld = Plant(params)._model.leg_sensors(s)
    D_v, D_c = controller_jacobians(params, l, ld, command, c, kind)
    y, u, q = slice(0, 6), slice(6, 9), slice(15, 15 + _kernels.CONTROLLER_STATE_SIZE)  # x_c: columns 6:9
    m = _kernels.CONTROLLER_STATE_SIZE
    Phi = np.zeros((9 + m, 9 + m))
    Phi[:9, :9] = Ad + Bd @ D_v[:, y] @ C
    Phi[:9, 9:] = Bd @ D_v[:, q]
    Phi[9:, :9] = D_c[:, y] @ C
    Phi[9:, 9:] = D_c[:, q]
    Gamma = np.vstack([Bd @ D_v[:, u], D_c[:, u]])
    return Phi, Gamma


def linearize(
    params: Params,
    pose=(0.0, 0.0, 0.0),
    part: str = "plant",
    *,
    controller: str = "computed-torque",
    space: str | None = None,
) -> control.StateSpace:
    """The platform linearized at rest at ``pose``: the plant, or the sampled closed loop.

    Parameters
    ----------
    params : Params
        The platform (``control`` sets the controller's gains, filter and rate).
    pose : tuple of float
        z, φ, θ (m, rad, rad), inside ``[workspace]``.
    part : {"plant", "closed-loop"}
        ``"plant"``: continuous, inputs ``v1``–``v3`` [V], outputs ``l1``–``l3`` [m],
        ``l1_dot``–``l3_dot`` [m/s], ``z`` [m], ``phi``, ``theta`` [rad], states
        ``z``, ``phi``, ``theta``, ``z_dot``, ``phi_dot``, ``theta_dot``, ``i1``–``i3`` [A].
        ``"closed-loop"``: the exact sampled-data model (``dt = 1/control.rate_hz``) of the
        controller with its derivative filter on that plant, inputs ``z_cmd`` [m], ``phi_cmd``,
        ``theta_cmd`` [rad], outputs ``z``, ``phi``, ``theta`` and ``l1``–``l3``; states the
        plant's and the controller's 18 (``controller_…``). Both are deviations from the rest
        point (``rest`` in the module).
    controller, space : str
        As in :func:`motionbase.simulate`: ``"computed-torque"`` in operational space, or
        ``"pd"`` (the joint-space computed torque has no Jacobian kernel).

    Returns
    -------
    control.StateSpace
        Named signals; SI units (module docstring, ``UNITS``).

    Raises
    ------
    ValueError
        An unknown ``part``, a pose outside ``[workspace]``, or ``space="joint"``.
    """
    import control  # python-control (and SciPy) on first use, not at import

    if part not in PARTS:
        raise ValueError(f"part must be one of {', '.join(PARTS)}, got {part!r}")
    check_pose(params, pose, "pose")
    x0 = np.asarray(pose, dtype=np.float64)
    if part == "plant":
        s, v = rest_state(params, x0)
        A, B, C = plant_jacobians(params, s, v)
        C_full = np.vstack([C, np.eye(3, 9)])
        return control.ss(
            A,
            B,
            C_full,
            np.zeros((9, 3)),
            states=list(PLANT_STATES),
            inputs=list(PLANT_INPUTS),
            outputs=list(SENSORS + POSE_NAMES),
            name="plant",
        )
    kind = kernel_name(controller, space)
    if kind == "joint":
        raise ValueError(
            "part='closed-loop': the joint-space controller has no Jacobian kernel (its size, model/factory.py); "
            "linearize the operational-space one (space='operational') or the PD baseline"
        )
    rest = closed_loop_rest(params, x0, controller, space)
    Phi, Gamma = _sampled_loop(params, kind, rest.plant_state, rest.controller_state, rest.command, rest.v)
    _, _, C = plant_jacobians(params, rest.plant_state, rest.v)
    n = Phi.shape[0]
    outputs = np.zeros((6, n))
    outputs[:3, :3] = np.eye(3)
    outputs[3:, :9] = C[:3]
    return control.ss(
        Phi,
        Gamma,
        outputs,
        np.zeros((6, 3)),
        1 / params.control.rate_hz,
        states=list(PLANT_STATES + controller_states()),
        inputs=list(COMMANDS),
        outputs=list(POSE_NAMES + SENSORS[:3]),
        name="closed_loop",
    )


def frequency_response(system: control.StateSpace, omega, outputs=POSE_NAMES, inputs=COMMANDS) -> np.ndarray:
    """H (outputs, inputs, len(omega)) of ``system`` between the named signals at ``omega`` (rad/s)."""
    import control  # python-control (and SciPy) on first use, not at import

    rows = [system.output_labels.index(name) for name in outputs]
    cols = [system.input_labels.index(name) for name in inputs]
    h = np.asarray(control.frequency_response(system, np.asarray(omega, dtype=float)).complex)
    return h[np.ix_(rows, cols)]
