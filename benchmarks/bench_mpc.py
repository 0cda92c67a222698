"""Solve time per step of the model-predictive cueing in C, against the washout's cost per step, one process.

On JSBSim's c172x take-off (scripts/c1723.xml, 60 s) on the realistic preset: the MPC at 20 Hz
with a 2.5 s horizon, the vehicle's input held (live) and previewed (a recorded flight). Per MPC
step, the three axes' solves as timed in C around ``mb_mpc_solve`` (CLOCK_MONOTONIC, the
binding's own overhead excluded; wall, which includes any preemption on a shared machine, and the
thread's CPU time): median, 99.9th percentile and worst; the iterations, the
failed solves and the fallbacks. Beside it the washout's cost for the same 50 ms of flight
(``Washout.run`` over the flight and its command on the 1 kHz grid, per MPC step: its 50 grid
steps of the filters, in Python).

The whole step (``mb_mpc_step``: the perception, the reference, the three solves, the fallbacks,
the warm start, the safety filter, the tilts' f_z drop) against its solves alone: as timed in C
(the step's own clocks around all of it, wall and CPU, over its three solves' per step: paired,
so a step's load falls on both) and as a Python caller sees it (perf_counter around
``MpcStepper.step``: the binding's conversions and the GIL's release and reacquisition too,
over the solves' median); and the step in Python it replaced (tests/mpc_reference.py: the same
solves in C, the rest in numpy, the GIL held around them), interleaved step by step with the C
step, as their ratio per step. Prints the figures and merges them into results.json (section
``mpc``). Not a test.
"""

from __future__ import annotations

import time

import numpy as np
from common import machine, save

from motionbase.core.params import Params
from motionbase.studies import flight, mpc
from motionbase.studies.washout import Washout
from tests.mpc_reference import ReferenceStepper


def stepped(
    planner: mpc.Mpc, inputs: np.ndarray, ref: np.ndarray | None
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """The C stepper and the Python one over the flight's inputs (as Mpc.run), interleaved step by step.

    Returns the C stepper's records (MpcStepper.records) and the seconds per step of each
    (perf_counter around ``step``): interleaved, the machine's load falls on both alike.
    """
    K, N = len(inputs) - 1, planner.settings.horizon
    c_stepper, python = planner.stepper(inputs[0]), ReferenceStepper(planner, inputs[0])
    seconds = np.zeros((2, K))
    for k in range(K):
        future = None if ref is None else ref[np.minimum(np.arange(k + 1, k + N + 1), K)]
        for which, stepper in enumerate((c_stepper, python)):
            start = time.perf_counter()
            stepper.step(inputs[k], future)
            seconds[which, k] = time.perf_counter() - start
    return c_stepper.records(), seconds[0], seconds[1]


def main() -> None:
    params = Params.preset("realistic")
    record = flight.from_jsbsim("c172x", "scripts/c1723.xml", 60.0)
    planner = mpc.Mpc.from_params(params)
    washout = Washout.from_params(params)
    steps = int(np.ceil(record.duration * planner.settings.rate_hz - 1e-9))
    grid = np.arange(int(round(record.duration * params.cueing.rate_hz)) + 1) / params.cueing.rate_hz
    walls = []
    for _ in range(3):
        start = time.perf_counter()
        washout.run(record).command(grid)  # the run is lazy (Grid): its command on the grid computes it
        walls.append(time.perf_counter() - start)
    washout_step = min(walls) / steps
    out: dict[str, object] = {"machine": machine(), "washout_per_step_s": washout_step, "steps": steps}
    for preview in (False, True):
        command = planner.run(record, preview=preview)
        st = command.stats
        step = st["step_seconds"]
        cpu = st["step_cpu_seconds"]
        name = "preview" if preview else "hold"
        out[name] = {
            "median_s": step["median"],
            "p999_s": step["p999"],
            "max_s": step["max"],
            "cpu_median_s": cpu["median"],
            "cpu_p999_s": cpu["p999"],
            "cpu_max_s": cpu["max"],
            "median_vs_washout": step["median"] / washout_step,
            "max_vs_washout": step["max"] / washout_step,
            "iterations_median": st["iterations_median"],
            "iterations_max": st["iterations_max"],
            "solves": st["solves"],
            "failed": st["failed"],
            "fallbacks": st["fallbacks"],
        }
        print(
            f"mpc ({name}): a step's solves in C median {1e6 * step['median']:.0f} us, 99.9 % "
            f"{1e6 * step['p999']:.0f} us, worst {1e6 * step['max']:.0f} us ({step['median'] / washout_step:.2f}x and "
            f"{step['max'] / washout_step:.2f}x the washout's {1e6 * washout_step:.0f} us per 50 ms step); "
            f"CPU time median {1e6 * cpu['median']:.0f} us, 99.9 % {1e6 * cpu['p999']:.0f} us, worst "
            f"{1e6 * cpu['max']:.0f} us; iterations median {st['iterations_median']:g}, max {st['iterations_max']}; "
            f"{st['failed']} of "
            f"{st['solves']} solves failed, {st['fallbacks']} fallbacks"
        )
        _, inputs = planner.vehicle_inputs(record)
        records, called, python = stepped(planner, inputs, planner.reference(inputs) if preview else None)
        # per step, the whole step over its three solves: paired, a step's load falls on both
        wall = records["step_seconds"] / records["seconds"].sum(axis=1)
        cpu = records["step_cpu_seconds"] / records["cpu_seconds"].sum(axis=1)
        solves = float(np.median(records["seconds"].sum(axis=1)))
        out[name].update(
            {
                "whole_step_median_s": float(np.median(records["step_seconds"])),
                "whole_step_p999_s": float(np.quantile(records["step_seconds"], 0.999)),
                "whole_step_vs_solves_median": float(np.median(wall)),
                "whole_step_vs_solves_cpu_median": float(np.median(cpu)),
                "called_step_median_s": float(np.median(called)),
                "called_step_vs_solves": float(np.median(called)) / solves,
                "python_step_median_s": float(np.median(python)),
                "python_step_vs_c_step": float(np.median(python / called)),
            }
        )
        print(
            f"mpc ({name}): the whole step in C median {1e6 * np.median(records['step_seconds']):.0f} us, 99.9 % "
            f"{1e6 * np.quantile(records['step_seconds'], 0.999):.0f} us; per step over its three solves "
            f"{np.median(wall):.3f}x wall, {np.median(cpu):.3f}x CPU (median); called from Python "
            f"{1e6 * np.median(called):.0f} us, {np.median(called) / solves:.3f}x the solves' median; the step in "
            f"Python (tests/mpc_reference.py, interleaved) {1e6 * np.median(python):.0f} us, "
            f"{np.median(python / called):.2f}x the C step (median per step)"
        )
    save("mpc", out)


if __name__ == "__main__":
    main()
