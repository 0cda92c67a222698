"""The controller step per call: from Python (mb.Controller.step) and from a plain C loop.

The C figure comes from benchmarks/bench_loop.c, compiled here with the extension's flags
and run on the paper scenario's commands; it is the floor the Python path is measured
against, and the closed loop's cost per control period without Python.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from common import ROOT, print_table, save, time_per_call

import motionbase as mb
from motionbase.controller import initial_state
from motionbase.scenarios import paper

FLAGS = ["-O3", "-std=c99", "-fno-math-errno"]  # as setup.py builds the extension
PERIODS = 100_000  # 10 s of the paper scenario at 10 kHz


def c_loop(params: mb.Params) -> dict[str, float]:
    """Compile and run bench_loop.c; its ns per controller step and per closed-loop period."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        return {}
    platform, plant = mb.Platform(params), mb.Plant(params)
    t = np.arange(PERIODS) / params.control.rate_hz
    commands = paper(params).command(t)
    state = plant.equilibrium(np.zeros(3))
    cstate = initial_state(platform, "operational", state[:3], state[3:6], commands[0], on_trajectory=False)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "input.txt"
        numbers = np.concatenate([params.vector(mb._kernels.PARAM_LAYOUT), state, cstate, commands.ravel()])
        np.savetxt(data, numbers, fmt="%.17g")
        exe = Path(tmp) / "bench_loop"
        sources = [str(ROOT / "benchmarks/bench_loop.c"), str(ROOT / "generated/mb_kernels.c")]
        subprocess.run([compiler, *FLAGS, f"-I{ROOT / 'generated'}", *sources, "-lm", "-o", str(exe)], check=True)
        output = subprocess.run([str(exe), str(data), str(PERIODS)], check=True, capture_output=True, text=True).stdout
    values = dict(line.split() for line in output.splitlines())
    return {key: float(value) * 1e-9 for key, value in values.items() if key.endswith("_ns")}


def main() -> None:
    params = mb.Params.preset("paper")
    platform = mb.Platform(params)
    x = np.array([0.1, 0.15, -0.1])
    l, ld = platform.leg_lengths(x), platform.jacobian(x) @ np.array([0.2, -0.5, 0.4])
    command = np.concatenate([x + 1e-4, [0.2, -0.5, 0.4], [3.0, -8.0, 6.0]])
    controller = mb.Controller(params, l, ld, command, on_trajectory=True)
    v = np.empty(3)
    cstate, use_filter = controller.state, np.ones(1)
    candidates = {
        "mb.Controller.step(out=) from Python": lambda: controller.step(l, ld, command, out=v),
        "mb.Controller.step from Python": lambda: controller.step(l, ld, command),
        "generic kernel call, state passed in": lambda: platform._model.controller_step(
            l, ld, command, use_filter, cstate
        ),
    }
    times = time_per_call(candidates, calls=5000)
    loop = c_loop(params)
    if loop:
        times["controller step from a C loop (bench_loop.c)"] = loop["controller_step_ns"]
        times["whole period from C: sensors, controller, RK4"] = loop["period_ns"]
    rows = print_table("controller step, one call", times, reference="mb.Controller.step(out=) from Python")
    print("targets: <= 1 µs from Python, <= 0.3 µs from C")
    save("controller", rows)


if __name__ == "__main__":
    main()
