"""The studies' state-space realisation equals scipy.signal.tf2ss bit for bit, and spares its import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

import motionbase as mb
from motionbase.studies import perception, washout
from motionbase.studies.realisation import controller_canonical


def _scipy(num, den):
    a, b, c, d = signal.tf2ss(num, den)
    assert np.all(d == 0)
    return a, b[:, 0], c[0]


def _same(ours, theirs) -> None:
    for x, y in zip(ours, theirs, strict=True):
        assert x.shape == y.shape and np.array_equal(x, y), (x, y)


@pytest.mark.parametrize("preset", ["paper", "realistic"])
def test_the_washout_channels_realise_as_scipy_does(preset):
    c = mb.Params.preset(preset).cueing
    for num, den in washout._channel_tfs(c):
        _same(controller_canonical(num, den), _scipy(num, den))


def test_the_perception_models_realise_as_scipy_does():
    for num, den in (perception.otolith_tf(), perception.canal_tf()):
        _same(controller_canonical(num, den), _scipy(num, den))


def test_random_strictly_proper_transfer_functions(rng):
    for order in range(1, 8):
        for _ in range(20):
            den = rng.normal(size=order + 1) * 10.0 ** rng.uniform(-3, 3)
            num = rng.normal(size=rng.integers(1, order + 1))
            _same(controller_canonical(num, den), _scipy(num, den))
    # leading zeros: SciPy drops numerator coefficients below 1e-14 (with a warning) and denominator zeros
    with pytest.warns(signal.BadCoefficients):
        theirs = _scipy([1e-15, 0.0, 2.0, 3.0], [0.0, 2.0, 1.0, 4.0, 5.0])
    _same(controller_canonical([1e-15, 0.0, 2.0, 3.0], [0.0, 2.0, 1.0, 4.0, 5.0]), theirs)


@pytest.mark.parametrize(
    "num, den, match",
    [
        ([1.0, 2.0], [1.0, 3.0], "strictly proper"),
        ([1.0], [0.0, 0.0], "nonzero"),
        ([1.0, 0.0, 0.0], [1.0, 1.0], "strictly"),
    ],
)
def test_what_is_not_strictly_proper_is_refused(num, den, match):
    with pytest.raises(ValueError, match=match):
        controller_canonical(num, den)


def test_a_washout_and_an_mpc_are_built_without_scipy_signal():
    run = (
        "import sys, motionbase as mb\n"
        "from motionbase.studies import mpc, washout\n"
        "p = mb.Params.preset('realistic')\n"
        "washout.Washout.from_params(p); mpc.Mpc.from_params(p)\n"
        "print('scipy.signal' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", run], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
