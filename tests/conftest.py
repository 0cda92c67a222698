"""Shared fixtures: the paper platform, seeded random states across its workspace, libmb as built."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

import motionbase as mb
from motionbase import _kernels
from motionbase.core.libmb import Libmb, packaged

SEED = 20261213

# hypothesis: "ci" (the default, `make test`) runs every case; "dev" (`make test-fast`) a tenth.
# Both are seeded: a failure reproduces. Pick with HYPOTHESIS_PROFILE=dev.
settings.register_profile(
    "ci", derandomize=True, deadline=None, database=None, max_examples=100, suppress_health_check=list(HealthCheck)
)
settings.register_profile("dev", settings.get_profile("ci"), max_examples=10)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def hypothesis_scale() -> float:
    """Share of the full number of cases the loaded profile runs (1 for ci)."""
    return settings.default.max_examples / 100


@pytest.fixture(scope="session")
def params() -> mb.Params:
    return mb.Params.preset("paper")


@pytest.fixture(scope="session")
def p(params) -> np.ndarray:
    """The flat kernel parameter vector of the paper platform."""
    return params.vector(_kernels.PARAM_LAYOUT)


@pytest.fixture(scope="session")
def platform(params) -> mb.Platform:
    return mb.Platform(params)


@pytest.fixture(scope="session")
def plant(params) -> mb.Plant:
    return mb.Plant(params)


@pytest.fixture(scope="session")
def model():
    """The CasADi model factory (interpreted)."""
    from model.factory import Model

    return Model()


@pytest.fixture(scope="session")
def libmb() -> Libmb:
    """libmb as the package was built with it: the archive, its headers, the compiler and its flags.

    No test compiles libmb's sources: the C tests link this archive. ``MOTIONBASE_LIBMB`` names another
    build's folder instead (``make sanitize`` passes its sanitized one, whose flags the programs then take).
    """
    folder = os.environ.get("MOTIONBASE_LIBMB")
    built = Libmb.load(folder) if folder else packaged()
    if shutil.which(built.cc[0]) is None:
        pytest.skip(f"needs {built.cc[0]}, the C compiler libmb was built with")
    return built


def c_program(libmb: Libmb, sources: Iterable[Path], exe: Path, include: Iterable[Path] = ()) -> Path:
    """Compile the C ``sources`` into ``exe``, linking libmb's archive, with its flags and -Werror."""
    command = libmb.program(sources, exe, ["-Werror", *(f"-I{folder}" for folder in include)])
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, " ".join(command) + "\n" + done.stderr
    return exe


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(SEED)


def random_poses(params: mb.Params, rng: np.random.Generator, n: int) -> np.ndarray:
    """Poses drawn uniformly from the declared workspace box."""
    w = params.workspace
    low = np.array([w.heave[0], w.roll[0], w.pitch[0]])
    high = np.array([w.heave[1], w.roll[1], w.pitch[1]])
    return rng.uniform(low, high, size=(n, 3))


def random_states(params: mb.Params, rng: np.random.Generator, n: int):
    """Poses, rates (0.5 m/s, 1 rad/s) and accelerations (5 m/s², 10 rad/s²)."""
    x = random_poses(params, rng, n)
    xd = rng.normal(size=(n, 3)) * [0.5, 1.0, 1.0]
    xdd = rng.normal(size=(n, 3)) * [5.0, 10.0, 10.0]
    return x, xd, xdd


def rel_diff(a, b) -> float:
    """max |a − b| / max |b|: a relative difference robust to zero entries."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def write_live_config(params, path):
    """The live runner's configuration for ``params`` as tests/test_mb_live.c reads it: numbers, one a line.

    The washout's and the MPC's (its grid and braking bounds at the end): the test runs both cueings.
    """
    import numpy as np

    from motionbase.apps import live

    cfg = live.runner_config(params, live.Settings(record_hz=1000.0, cueing="mpc"))

    def numbers(key: str) -> np.ndarray:
        return np.frombuffer(cfg[key], dtype=np.float64)

    head = [cfg["n"], cfg["every"], *numbers("scalars"), cfg["washout_periods"], cfg["ramp_periods"]]
    head += [cfg["end_periods"], cfg["decimate"]]
    keys = ("p", "plant_state", "phi", "f1", "f2", "phi_j", "f1_j", "f2_j", "outputs", "low", "high")
    tail = [cfg["step_periods"], cfg["sample_every"], *numbers("brake_rate")]
    tail += [*numbers("jerk_bound"), *numbers("acceleration_bound")]
    np.savetxt(
        path,
        np.concatenate([np.array(head, dtype=np.float64)] + [numbers(k) for k in keys] + [np.array(tail)]),
        fmt="%.17g",
    )
    return path


def one_line_error(capsys, argv: list[str], *named: str, code: int = 2) -> str:
    """Run the CLI: exit ``code``, one line on stderr naming each of ``named``, no traceback."""
    from motionbase.apps.cli import main
    from motionbase.core import guards

    assert main(argv) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert len(err) < guards.MAX_MESSAGE + 40, err
    for name in named:
        assert name in err, err
    return err
