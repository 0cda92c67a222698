"""Type stubs of the binding src/motionbase/_live.c (the live runner, src/libmb/mb_live.h)."""

from typing import Any

ROW_WIDTH: int
INPUT: int
LOSS: int
END: int
QUEUE: int
WASHOUT: int
MPC: int
STEP_WIDTH: int
STEPS: int
STEP_MPC: int
STEP_LATE: int
STEP_REJECTED: int
STEP_BRAKE: int
STEP_START: int

class Runner:
    period: int
    done: bool
    failed: bool
    mode: int
    start_ns: int
    def __init__(self, config: dict[str, Any]) -> None: ...
    def push(self, kind: int, seq: int, period: int, u0: float, u1: float, u2: float, u3: float, u4: float) -> bool: ...
    def drain(self) -> tuple[bytes, bytes]: ...
    def push_jerks(self, period: int, j0: float, j1: float, j2: float) -> bool: ...
    def drain_steps(self) -> bytes: ...
    def run_until(self, period: int) -> int: ...
    def start(self) -> None: ...
    def stop(self) -> None: ...
    def stats(self) -> dict[str, Any]: ...
