"""Type stubs of the compiled kernels (src/motionbase/_kernels.c)."""

from typing import Any

import numpy as np

PARAM_LAYOUT: tuple[tuple[str, int, int], ...]
SIGNATURES: dict[str, tuple[list[tuple[str, int, int]], list[tuple[str, int, int]]]]
N_PARAMS: int
STATE_SIZE: int
CONTROLLER_STATE_SIZE: int
INFO_SIZE: int
FK_TOLERANCE: float
STATUS_COMMAND_LIMITED: int
STATUS_FK_FAILED: int
STATUS_VOLTAGE_LIMITED: int
STATUS_CURRENT_LIMITED: int
STATUS_SENSOR_FAULT: int
STATUS_SATURATION_FAULT: int

class Model:
    p: np.ndarray
    def __init__(self, p: Any) -> None: ...
    def __getattr__(self, name: str) -> Any: ...

class Controller:
    state: np.ndarray
    info: np.ndarray
    def __init__(self, model: Model, controller: str, state: Any, use_filter: bool) -> None: ...
    def step(self, l: Any, ld: Any, command: Any, out: np.ndarray | None = None) -> np.ndarray: ...
