"""Type stubs of the binding src/motionbase/_mpc.c (the MPC's QP solver and its step, src/libmb/mb_mpc.h)."""

from typing import Any

import numpy as np

def solve(
    qp: dict[str, np.ndarray],
    s: np.ndarray,
    r: np.ndarray,
    u: np.ndarray,
    z: np.ndarray,
    y: np.ndarray,
    work: np.ndarray,
    sigma: float,
    alpha: float,
    eps: float,
    max_iter: int,
    accept: float,
    block: int,
    checked: int,
    hard: int,
) -> tuple[int, int, float, float, float, float, float]: ...

class Stepper:
    """The receding-horizon step in C (mb_mpc_step), the whole step without the GIL."""

    def __init__(
        self,
        axes: tuple[dict[str, Any], ...],  # heave, roll, pitch
        forced: np.ndarray,
        f0: float,
        start: np.ndarray,
        vehicle_start: np.ndarray,
        *,
        dt: float,
        head: np.ndarray,
        gravity: float,
        brake_rate: float,
        drop_gain: float,
        sigma: float,
        alpha: float,
        eps: float,
        max_iter: int,
        accept: float,
        checked: int,
        hard: int,
        warm_start: bool,
        tilt_drop: bool,
        fail: bool,
    ) -> None: ...
    def step(self, inputs: np.ndarray, future: np.ndarray | None = None, /) -> np.ndarray: ...
    def applied(self, jerks: np.ndarray, /) -> None: ...
    def records(self) -> dict[str, np.ndarray]: ...
    @property
    def state(self) -> np.ndarray: ...
    @property
    def drop_state(self) -> np.ndarray: ...
