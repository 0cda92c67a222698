"""libmb without Python, and the hidden-state check: the C example's run equals the binding's, bit for bit.

``tests/test_libmb.c`` exercises the supervisor's paths (lost reading, readings no pose has,
saturation, stop, park and hold, the governor at the limits, NaN and 1e300 commands) as a plain C
program; ``benchmarks/bench_loop.c`` is the deployment example, driving the same library through
its streaming interface. Both link the archive the package was built with (the ``libmb`` fixture),
with its flags and -Werror.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

import motionbase as mb
from motionbase import _kernels
from motionbase.core.scenarios import paper
from tests.conftest import c_program

ROOT = Path(__file__).resolve().parents[1]


def write_vector(path: Path, params: mb.Params) -> Path:
    np.savetxt(path, params.vector(_kernels.PARAM_LAYOUT), fmt="%.17g")
    return path


def test_supervisor_paths_in_c(libmb, tmp_path):
    """`make sanitize` runs this on its sanitized archive: the same program under ASan and UBSan."""
    exe = c_program(libmb, [ROOT / "tests/test_libmb.c"], tmp_path / "test_libmb")
    args = [write_vector(tmp_path / f"{name}.txt", mb.Params.preset(name)) for name in ("paper", "realistic")]
    run = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, timeout=600)
    print(run.stdout)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip().splitlines()[-1].endswith(" 0 failed")


@pytest.mark.slow
def test_c_example_equals_the_binding_bit_for_bit(libmb, tmp_path, params):
    """The plant 10 % heavier than the controller's model: the C example, started from the same
    sensors and fed the same commands, gives the same states, voltages and statuses as simulate."""
    heavy = params.replace(**{"payload.mass": 1.1 * params.payload.mass})
    duration, rate = 10.0, params.control.rate_hz
    result = mb.simulate(params, "paper", plant_params=heavy, duration=duration)
    n = len(result.t)
    command = paper(params)
    commands = command.command(np.arange(n) / rate)
    start = command.command(np.array([-1 / rate]))[0]
    state = mb.Plant(heavy).equilibrium(np.zeros(3))
    numbers = [
        params.vector(_kernels.PARAM_LAYOUT),
        heavy.vector(_kernels.PARAM_LAYOUT),
        state,
        start,
        commands.ravel(),
    ]
    data = tmp_path / "input.txt"
    np.savetxt(data, np.concatenate(numbers), fmt="%.17g")
    exe = c_program(libmb, [ROOT / "benchmarks/bench_loop.c"], tmp_path / "bench_loop")
    trace = tmp_path / "trace.bin"
    subprocess.run([str(exe), str(data), str(n), str(trace)], check=True, capture_output=True, timeout=600)
    rows = np.fromfile(trace, dtype=np.float64).reshape(n, _kernels.STATE_SIZE + 4)
    assert np.array_equal(rows[:, :3], result.x) and np.array_equal(rows[:, 3:6], result.xd)
    assert np.array_equal(rows[:, 6:9], result.i)
    assert np.array_equal(rows[:, 9:12], result.v)
    assert np.array_equal(rows[:, 12], result.status)
    assert np.max(np.abs(result.error[result.t >= 0.3])) < 1e-3  # and it tracks, 10 % off the model
