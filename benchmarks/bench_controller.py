"""The supervised step per call: from Python (mb.Controller.step) and from a plain C loop.

The C figures come from benchmarks/bench_loop.c (libmb's streaming interface), linked here with
the archive the extension links (motionbase.core.libmb) and run on the paper scenario's commands: the controller kernel
alone, the supervised step (mb_loop_step: checks, governor, controller), and the whole period
with the plant's integrator step. They are the floor the Python path is measured against.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from common import ROOT, print_table, save, time_per_call

import motionbase as mb
from motionbase.core import libmb
from motionbase.core.scenarios import paper

PERIODS = 100_000  # 10 s of the paper scenario at 10 kHz


def c_loop(params: mb.Params) -> dict[str, float]:
    """Compile bench_loop.c, linking libmb, and run it; its ns per controller step and per closed-loop period."""
    library = libmb.packaged()
    if shutil.which(library.cc[0]) is None:
        return {}
    plant = mb.Plant(params)
    t = np.arange(-1, PERIODS) / params.control.rate_hz
    commands = paper(params).command(t)  # the first row: the governed command's start, at -T
    state = plant.equilibrium(np.zeros(3))
    p = params.vector(mb._kernels.PARAM_LAYOUT)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "input.txt"
        np.savetxt(data, np.concatenate([p, p, state, commands.ravel()]), fmt="%.17g")
        exe = Path(tmp) / "bench_loop"
        subprocess.run(library.program([ROOT / "benchmarks/bench_loop.c"], exe), check=True)
        output = subprocess.run([str(exe), str(data), str(PERIODS)], check=True, capture_output=True, text=True).stdout
    values = dict(line.split() for line in output.splitlines())
    return {key: float(value) * 1e-9 for key, value in values.items() if key.endswith("_ns")}


def main() -> None:
    params = mb.Params.preset("paper")
    platform = mb.Platform(params)
    x = np.array([0.1, 0.15, -0.1])
    l, ld = platform.leg_lengths(x), platform.jacobian(x) @ np.array([0.2, -0.5, 0.4])
    # a command at rest, 0.1 mm off: the governor passes it (the common case), the controller acts
    command = np.concatenate([x + 1e-4, np.zeros(6)])
    controller = mb.Controller(params, l, ld, command)  # the supervised loop
    v = np.empty(3)
    cstate, use_filter = controller.state, np.ones(1)
    candidates = {
        "mb.Controller.step(out=) from Python": lambda: controller.step(l, ld, command, out=v),
        "mb.Controller.step from Python": lambda: controller.step(l, ld, command),
        "controller kernel alone, state passed in": lambda: platform._model.controller_step(
            l, ld, command, use_filter, cstate
        ),
    }
    times = time_per_call(candidates, calls=5000)
    loop = c_loop(params)
    if loop:
        times["controller kernel from a C loop (bench_loop.c)"] = loop["controller_step_ns"]
        times["supervised step from C (mb_loop_step)"] = loop["loop_step_ns"]
        times["whole period from C: sensors, mb_loop_step, plant step"] = loop["period_ns"]
    rows = print_table("controller step, one call", times, reference="mb.Controller.step(out=) from Python")
    print("targets: <= 1 µs from Python, <= 0.2 µs for the controller kernel from C (issue 14)")
    save("controller", rows)


if __name__ == "__main__":
    main()
