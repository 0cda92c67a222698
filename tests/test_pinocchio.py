"""Our M, G and leg forces against Pinocchio building the same mechanism (1000 states)."""

import numpy as np
import pytest

from tests.conftest import random_states, rel_diff

pytest.importorskip("pinocchio")
from tests.pinocchio_model import PinocchioPlatform  # noqa: E402

N = 1000
TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def engine(params):
    return PinocchioPlatform(params)


@pytest.fixture(scope="module")
def states(params):
    return random_states(params, np.random.default_rng(7), N)


def test_mass_matrix(platform, engine, states):
    x = states[0]
    ours = platform.mass_matrix(x)
    theirs = np.array([engine.mass_matrix(xi) for xi in x])
    worst = max(rel_diff(a, b) for a, b in zip(ours, theirs))
    print(f"M: max relative difference {worst:.2e}")
    assert worst < TOLERANCE


def test_gravity(platform, engine, states):
    x = states[0]
    ours = platform.bias(x, np.zeros_like(x))  # V(x, 0) = 0 and F_fr(0) = 0
    theirs = np.array([engine.gravity(xi) for xi in x])
    worst = max(rel_diff(a, b) for a, b in zip(ours, theirs))
    print(f"G: max relative difference {worst:.2e}")
    assert worst < TOLERANCE


def test_leg_kinematics(platform, engine, states):
    x = states[0]
    lengths, J = zip(*(engine.leg_geometry(xi) for xi in x))
    assert rel_diff(platform.leg_lengths(x), np.array(lengths)) < TOLERANCE
    worst = max(rel_diff(a, b) for a, b in zip(platform.jacobian(x), J))
    assert worst < TOLERANCE


def test_leg_forces(platform, engine, states):
    x, xd, xdd = states
    ours = platform.leg_forces(x, xd, xdd)
    theirs = np.array([engine.leg_forces(*s) for s in zip(x, xd, xdd)])
    worst = max(rel_diff(a, b) for a, b in zip(ours, theirs))
    print(f"F_a: max relative difference {worst:.2e}")
    assert worst < TOLERANCE
