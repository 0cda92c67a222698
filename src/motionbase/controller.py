"""The model-based controller as an object: one call per control period, state kept in C.

``Controller.step(l, ld, command)`` takes what the platform's sensors give (leg lengths
and rates) and the command [x_c, ẋ_c, ẍ_c] (the derivatives are used only with
``derivatives="exact"``), and returns the three motor voltages: forward kinematics
warm-started from the last period, the derivative filter, the law of eq. 9-13 on the
controller model with motors (eq. 8), and v = R_a i* + L_a di*/dt + K_b r l̇ (eq. 7).
"""

from __future__ import annotations

import numpy as np

from motionbase import _kernels
from motionbase.params import Params
from motionbase.platform import Platform

CONTROLLERS = ("computed-torque", "pd")
# the status bits of a control period, the controller's and the supervised loop's (codegen/contract.py)
STATUS_BITS = _kernels.STATUS_BITS
SPACES = ("operational", "joint")
DERIVATIVES = ("filter", "exact")


def choose(name: str, value: str, options: tuple[str, ...]) -> str:
    """``value`` if it is one of ``options``, else a ValueError naming ``name``."""
    if value not in options:
        raise ValueError(f"{name} must be one of {', '.join(options)}, got {value!r}")
    return value


def kernel_name(controller: str, space: str | None) -> str:
    """The controller kernel: ``operational`` (Fig. 2a), ``joint`` (Fig. 2b) or ``pd``."""
    choose("controller", controller, CONTROLLERS)
    if controller == "pd":
        if space == "operational":
            raise ValueError("the PD baseline works in joint space: use space='joint' or leave it unset")
        return "pd"
    return choose("space", space or "operational", SPACES)


def initial_state(
    platform: Platform, kind: str, x: np.ndarray, xd: np.ndarray, previous: np.ndarray, *, on_trajectory: bool
) -> np.ndarray:
    """[x̂, x̂̇, reference at k−1, filtered rate, filtered acceleration, i* at k−1] before the first period.

    The derivative filters start in steady state: at rest on the first command for a start
    off it (no kick, SPEC §8); for a start on it, on the command one period before t = 0 and
    its exact derivatives there, which is the filters' state on a smooth command up to its lag.
    """
    x_c, xd_c, xdd_c = previous[:3], previous[3:6], previous[6:9]
    if kind == "operational":
        reference, rate, acc = x_c, xd_c, xdd_c
    else:  # joint space: the command's leg lengths and their derivatives
        J = platform.jacobian(x_c)
        reference, rate, acc = platform.leg_lengths(x_c), J @ xd_c, J @ xdd_c + platform.jacobian_rate(x_c, xd_c)
    if not on_trajectory:
        rate, acc = np.zeros(3), np.zeros(3)
    current, _ = platform.motor_inverse_dynamics(x, xd, xdd_c if on_trajectory else np.zeros(3))
    return np.concatenate([x, xd, reference, rate, acc, current])


class Controller:
    """The controller of Fig. 2 for one platform, stepped once per control period.

    Parameters
    ----------
    params : Params
        The platform; ``params.control`` sets gains, filter and rate.
    l, ld : array_like
        The sensors at start: leg lengths (m) and rates (m/s).
    command : array_like
        The first command [x_c, ẋ_c, ẍ_c] (9,).
    controller, space, derivatives : str
        As in :func:`motionbase.simulate`.
    on_trajectory : bool
        Start the filters on the command's derivatives (the platform is on the command)
        instead of at rest on it.
    """

    def __init__(
        self,
        params: Params,
        l,
        ld,
        command,
        *,
        controller: str = "computed-torque",
        space: str | None = None,
        derivatives: str = "filter",
        on_trajectory: bool = False,
    ):
        self.kind = kernel_name(controller, space)
        choose("derivatives", derivatives, DERIVATIVES)
        platform = Platform(params)
        x = platform.forward_kinematics(l)
        xd = np.linalg.solve(platform.jacobian(x), np.asarray(ld, dtype=np.float64))
        state = initial_state(
            platform, self.kind, x, xd, np.asarray(command, dtype=np.float64), on_trajectory=on_trajectory
        )
        self._controller = _kernels.Controller(platform._model, self.kind, state, derivatives == "filter")
        self.step = self._controller.step  # the hot path: straight into C
        self.params = params

    @property
    def state(self) -> np.ndarray:
        """A copy of the controller's state (see ``initial_state``)."""
        return self._controller.state

    @property
    def estimate(self) -> np.ndarray:
        """The last step's pose estimate x̂ from forward kinematics."""
        return self._controller.info[:3]

    @property
    def fk_residual(self) -> float:
        """The last step's forward-kinematics residual max |l(x̂) − l| (m)."""
        return float(self._controller.info[9])
