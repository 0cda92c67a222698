"""The kernels' sin and cos (model/trig.py) against NumPy's, which are glibc's, correctly rounded."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from model import trig

x = ca.SX.sym("x")
SIN_COS = ca.Function("sin_cos", [x], ca.cse(list(trig.sin_cos(x))))


def evaluate(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sine, cosine = SIN_COS.map(len(values))(values)
    return np.array(sine).ravel(), np.array(cosine).ravel()


def test_within_one_ulp_of_glibc_over_the_range():
    rng = np.random.default_rng(7)
    values = np.concatenate(
        [
            rng.uniform(-1.0, 1.0, 20_000),  # where the platform's angles are
            rng.uniform(-10.0, 10.0, 20_000),
            rng.uniform(-trig.RANGE, trig.RANGE, 20_000),
            np.arange(-64, 65) * np.pi / 4,  # the reduction's and the quadrants' edges
            np.arange(-64, 65) * np.pi / 4 + 1e-9,
            np.nextafter(np.arange(1, 65) * np.pi / 4, 0.0),
            [0.0, -0.0, 5e-324, 1e-300, 1e-8, -trig.RANGE, trig.RANGE],
        ]
    )
    sine, cosine = evaluate(values)
    for name, got, exact in (("sin", sine, np.sin(values)), ("cos", cosine, np.cos(values))):
        error = np.abs(got - exact)
        away_from_zeros = np.abs(exact) >= 2.0**-20
        ulp = error[away_from_zeros] / np.spacing(np.abs(exact[away_from_zeros]))
        print(f"{name}: {ulp.max():.1f} ulp, {error.max():.1e} absolute")
        assert ulp.max() <= 1.0
        assert error.max() <= 1.2e-16


def test_exact_at_zero():
    """sin ±0 = 0 (as +0: the quadrant's choice adds 0) and cos ±0 = 1."""
    sine, cosine = evaluate(np.array([0.0, -0.0]))
    assert list(sine) == [0.0, 0.0] and list(cosine) == [1.0, 1.0]


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf, np.nextafter(trig.RANGE, np.inf), -1e6, 1e300])
def test_beyond_the_range_is_nan(value):
    sine, cosine = evaluate(np.array([value]))
    assert np.isnan(sine[0]) and np.isnan(cosine[0])


def test_the_kernels_call_no_trigonometry_from_libm():
    source = (Path(__file__).resolve().parents[1] / "generated/mb_kernels.c").read_text().replace(" ", "")
    for name in ("sin", "cos", "sincos"):
        assert f"={name}(" not in source, f"generated/mb_kernels.c calls {name}"


def test_derivatives_are_cos_and_minus_sin():
    """Kane's form and the references differentiate through them (automatic differentiation): the
    polynomials' derivatives are not minimax themselves, and come within a few ulp (5e-16 here)."""
    sine, cosine = trig.sin_cos(x)
    derivative = ca.Function("d", [x], [ca.jacobian(sine, x), ca.jacobian(cosine, x)])
    values = np.random.default_rng(3).uniform(-20.0, 20.0, 2_000)
    d_sine, d_cosine = (np.array(v).ravel() for v in derivative.map(len(values))(values))
    assert np.max(np.abs(d_sine - np.cos(values))) <= 1e-15
    assert np.max(np.abs(d_cosine + np.sin(values))) <= 1e-15


def test_near_adds_small_angles_to_rounding():
    """The controller's estimate and the plant's later stages: sin and cos of a + δ from a's, |δ| ≤ NEAR."""
    a, delta = ca.SX.sym("a"), ca.SX.sym("delta")
    near = ca.Function("near", [a, delta], list(trig.near(ca.sin(a), ca.cos(a), delta)))
    rng = np.random.default_rng(11)
    angles = rng.uniform(-1.0, 1.0, 5_000)
    steps = trig.NEAR * rng.uniform(-1.0, 1.0, 5_000)
    sine, cosine = (np.array(v).ravel() for v in near.map(len(angles))(angles, steps))
    assert np.max(np.abs(sine - np.sin(angles + steps))) <= 2.3e-16
    assert np.max(np.abs(cosine - np.cos(angles + steps))) <= 2.3e-16
