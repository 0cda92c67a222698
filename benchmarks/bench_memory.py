"""Peak memory of long runs: the paper scenario for 60 s, 600 s and an hour, each in a fresh process.

In memory, a run grows with its recorded rows only: the commands are evaluated chunk by
chunk, and runs longer than a minute are recorded at ``simulation.record_hz`` (1 kHz), so
600 s keep 600,000 rows of 44 numbers (211 MB). Streamed (``record_to=``), the rows go to
``.npy`` files chunk by chunk and memory does not grow with the run's length at all.
"""

from __future__ import annotations

import subprocess
import sys

from common import save

RUN = """
import resource, tempfile, time
import motionbase as mb
with tempfile.TemporaryDirectory() as folder:
    start = time.perf_counter()
    mb.simulate(mb.Params.preset("paper"), "paper", duration={duration}, record_to=folder if {stream} else None)
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, time.perf_counter() - start)
"""


def peak(duration: float, stream: bool = False) -> tuple[float, float]:
    """Peak resident memory (bytes) of a fresh process running the scenario, and the run's wall time (s)."""
    script = RUN.format(duration=duration, stream=stream)
    out = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True)
    memory, wall = out.stdout.split()
    return float(memory), float(wall)


def main() -> None:
    baseline, _ = peak(0.001)  # the interpreter, numpy and motionbase imported
    rows = {}
    for duration, stream in ((60.0, False), (600.0, False), (600.0, True), (3600.0, True)):
        memory, wall = peak(duration, stream)
        how = ", streamed to .npy" if stream else ""
        rows[f"paper scenario, {duration:g} s{how}: peak memory (MB)"] = memory / 1e6
        rows[f"paper scenario, {duration:g} s{how}: real-time factor"] = duration / wall
    rows["imports alone: peak memory (MB)"] = baseline / 1e6
    for name, value in rows.items():
        print(f"{name:<48} {value:10.1f}")
    print("target: a 600 s run under 500 MB, an hour's run possible")
    save("memory", rows)


if __name__ == "__main__":
    main()
