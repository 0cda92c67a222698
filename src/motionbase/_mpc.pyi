"""Type stubs of the binding src/motionbase/_mpc.c (the MPC's QP solver, src/libmb/mb_mpc.h)."""

import numpy as np

def solve(
    Minv: np.ndarray,
    H: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    Fx: np.ndarray,
    Fr: np.ndarray,
    Gx: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    rho: np.ndarray,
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
