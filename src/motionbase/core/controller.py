"""The supervised controller as an object: one call per control period, its state kept in C.

``Controller.step(l, ld, command)`` takes what the platform's sensors give (leg lengths
and rates) and the command [x_c, ẋ_c, ẍ_c] (the derivatives are used only with
``derivatives="exact"``), and returns the three motor voltages: the supervisor's checks and
governor, then forward kinematics warm-started from the last period, the derivative filter,
the law of eq. 9-13 on the controller model with motors (eq. 8), and
v = R_a i* + L_a di*/dt + K_b r l̇ (eq. 7).
"""

from __future__ import annotations

import numpy as np

from motionbase import _kernels
from motionbase.core.params import Params
from motionbase.core.platform import Platform

CONTROLLERS = ("computed-torque", "pd")
# the status bits of a control period, the controller's and the supervised loop's (codegen/contract.py)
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


class Controller:
    """The supervised control loop of one platform (libmb's), stepped once per control period.

    The same C code as :func:`motionbase.simulate` and a real-time target run: per period it
    checks the readings (a lost one is replaced), bounds the command with the governor, runs
    the controller of Fig. 2, times the drives' saturation, and on a fault brakes to rest and
    parks (``docs/safety.md``).

    Parameters
    ----------
    params : Params
        The platform; ``params.control`` sets gains, filter and rate, ``params.safety`` the
        governor, the stop and the park.
    l, ld : array_like
        The sensors at start: leg lengths (m) and rates (m/s). The estimate starts from their
        forward kinematics.
    command : array_like, optional
        Where the governed command starts, [x_c, ẋ_c, ẍ_c] (9,) one period before the first
        step (clipped into the workspace and [safety]); default: at rest at the estimate.
    controller, space, derivatives : str
        As in :func:`motionbase.simulate`.
    on_trajectory : bool
        Start the derivative filters on the command's derivatives (the platform is on it).
    stop_on_fault : bool
        On a fault, brake to rest and park (default), or ride through.
    """

    def __init__(
        self,
        params: Params,
        l,
        ld,
        command=None,
        *,
        controller: str = "computed-torque",
        space: str | None = None,
        derivatives: str = "filter",
        on_trajectory: bool = False,
        stop_on_fault: bool = True,
    ):
        self.kind = kernel_name(controller, space)
        choose("derivatives", derivatives, DERIVATIVES)
        self._loop = _kernels.Loop(
            Platform(params)._model,
            self.kind,
            l,
            ld,
            command,
            use_filter=derivatives == "filter",
            stop_mask=_kernels.STATUS_FAULTS if stop_on_fault else 0,
            on_trajectory=on_trajectory,
            hold_after_stop=params.safety.after_stop == "hold",
        )
        self.step = self._loop.step  # the hot path: straight into C
        self.park = self._loop.park
        self.params = params

    def __copy__(self) -> Controller:
        """Refused: a copy would share the loop's C state with this controller (make a new Controller)."""
        raise TypeError("Controller: its loop state lives in C and drives one platform; make a new Controller")

    def __deepcopy__(self, memo: dict) -> Controller:
        """Refused, as :meth:`__copy__`."""
        return self.__copy__()

    @property
    def state(self) -> np.ndarray:
        """A copy of the controller's state ([x̂, x̂̇, reference, filters, i*])."""
        return self._loop.state

    @property
    def command(self) -> np.ndarray:
        """The governed command [x_c, ẋ_c, ẍ_c] the controller received at the last step."""
        return self._loop.command

    @property
    def status(self) -> int:
        """The last step's status bits (``motionbase._kernels.STATUS_BITS``)."""
        return self._loop.status

    @property
    def mode(self) -> str:
        """The supervisor's mode: run, stopping, parking or parked."""
        return _kernels.MODES[self._loop.mode]

    @property
    def estimate(self) -> np.ndarray:
        """The last step's pose estimate x̂ from forward kinematics."""
        return self._loop.info[:3]

    @property
    def fk_residual(self) -> float:
        """The last step's forward-kinematics residual max |l(x̂) − l| (m)."""
        return float(self._loop.info[9])
