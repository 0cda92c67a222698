"""Peak memory of long runs: the paper scenario for 60 s and 600 s, each in a fresh process.

Memory must not grow with a run's length but for the recorded rows: the commands are
evaluated chunk by chunk, and runs longer than a minute are recorded at
``simulation.record_hz`` (1 kHz), so 600 s keep 600,000 rows of 44 numbers (211 MB).
"""

from __future__ import annotations

import subprocess
import sys

from common import save

RUN = """
import resource, time
import motionbase as mb
start = time.perf_counter()
mb.simulate(mb.Params.preset("paper"), "paper", duration={duration})
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, time.perf_counter() - start)
"""


def peak(duration: float) -> tuple[float, float]:
    """Peak resident memory (bytes) of a fresh process running the scenario, and the run's wall time (s)."""
    out = subprocess.run([sys.executable, "-c", RUN.format(duration=duration)], check=True, capture_output=True)
    memory, wall = out.stdout.split()
    return float(memory), float(wall)


def main() -> None:
    baseline, _ = peak(0.001)  # the interpreter, numpy and motionbase imported
    rows = {}
    for duration in (60.0, 600.0):
        memory, wall = peak(duration)
        rows[f"paper scenario, {duration:g} s: peak memory (MB)"] = memory / 1e6
        rows[f"paper scenario, {duration:g} s: real-time factor"] = duration / wall
    rows["imports alone: peak memory (MB)"] = baseline / 1e6
    for name, value in rows.items():
        print(f"{name:<48} {value:10.1f}")
    print("target: a 600 s run under 500 MB")
    save("memory", rows)


if __name__ == "__main__":
    main()
