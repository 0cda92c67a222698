"""Solve time per step of the model-predictive cueing in C, against the washout's cost per step, one process.

On JSBSim's c172x take-off (scripts/c1723.xml, 60 s) on the realistic preset: the MPC at 20 Hz
with a 2.5 s horizon, the vehicle's input held (live) and previewed (a recorded flight). Per MPC
step, the three axes' solves as timed in C around ``mb_mpc_solve`` (CLOCK_MONOTONIC, the
binding's own overhead excluded; wall, which includes any preemption on a shared machine, and the
thread's CPU time): median, 99.9th percentile and worst; the iterations, the
failed solves and the fallbacks. Beside it the washout's cost for the same 50 ms of flight
(``Washout.run`` over the flight and its command on the 1 kHz grid, per MPC step: its 50 grid
steps of the filters, in Python).
Prints the figures and merges them into results.json (section ``mpc``). Not a test.
"""

from __future__ import annotations

import time

import numpy as np
from common import machine, save

from motionbase.core.params import Params
from motionbase.studies import cueing, flight, mpc


def main() -> None:
    params = Params.preset("realistic")
    record = flight.from_jsbsim("c172x", "scripts/c1723.xml", 60.0)
    planner = mpc.Mpc.from_params(params)
    washout = cueing.Washout.from_params(params)
    steps = int(np.ceil(record.duration * planner.settings.rate_hz - 1e-9))
    grid = np.arange(int(round(record.duration * params.cueing.rate_hz)) + 1) / params.cueing.rate_hz
    walls = []
    for _ in range(3):
        start = time.perf_counter()
        washout.run(record).command(grid)  # the run is lazy (cueing.Grid): its command on the grid computes it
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
    save("mpc", out)


if __name__ == "__main__":
    main()
