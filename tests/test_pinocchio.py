"""Our M, G and leg forces against Pinocchio building the same mechanism (1000 states)."""

import numpy as np
import pytest

from tests.conftest import random_states, rel_diff

pytest.importorskip("pinocchio")
from tests.pinocchio_model import PinocchioPlatform  # noqa: E402

N = 1000
TOLERANCE = 1e-9


def worst_row(ours, theirs) -> float:
    """The largest relative difference over pairs of rows (one per state)."""
    return max(rel_diff(a, b) for a, b in zip(ours, theirs))


@pytest.fixture(scope="module")
def engine(params):
    return PinocchioPlatform(params)


@pytest.fixture(scope="module")
def states(params):
    return random_states(params, np.random.default_rng(7), N)


def test_mass_matrix(platform, engine, states):
    x = states[0]
    ours = platform.mass_matrix(x)
    worst = worst_row(ours, [engine.mass_matrix(xi) for xi in x])
    print(f"M: max relative difference {worst:.2e}")
    assert worst < TOLERANCE


def test_gravity(platform, engine, states):
    x = states[0]
    ours = platform.bias(x, np.zeros_like(x))  # V(x, 0) = 0 and F_fr(0) = 0
    worst = worst_row(ours, [engine.gravity(xi) for xi in x])
    print(f"G: max relative difference {worst:.2e}")
    assert worst < TOLERANCE


def test_leg_kinematics(platform, engine, states):
    x = states[0]
    lengths, J = zip(*(engine.leg_geometry(xi) for xi in x))
    assert rel_diff(platform.leg_lengths(x), np.array(lengths)) < TOLERANCE
    assert worst_row(platform.jacobian(x), J) < TOLERANCE


def test_leg_forces(platform, engine, states):
    x, xd, xdd = states
    ours = platform.leg_forces(x, xd, xdd)
    worst = worst_row(ours, [engine.leg_forces(*s) for s in zip(x, xd, xdd)])
    print(f"F_a: max relative difference {worst:.2e}")
    assert worst < TOLERANCE


def test_legs_energy(params, p, model, states):
    """The complete plant's legs against Pinocchio building each leg as a chain of its own.

    Kinetic and potential energy of our plant less those of the model with motors (the legs' share
    of our Kane bodies) = Σ_i T_i and Σ_i U_i of three Pinocchio chains, whose joint rates come
    from central differences of their coordinates along ẋ.
    """
    from tests.pinocchio_model import PinocchioLeg

    legs = [PinocchioLeg(params, i) for i in range(3)]
    a, b = np.array(params.geometry.platform_joints), np.array(params.geometry.base_joints)
    h = 1e-6

    def deck_joints(x):
        c, s = np.cos, np.sin
        z, phi, theta = x
        Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
        Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
        return np.array([0, 0, z]) + a @ (Ry @ Rx).T

    def legs_share(x, xd):
        plant, motors = model.plant_model.energy, model.motor_model.energy
        total = float(plant(x, xd, p)) - float(motors(x, xd, p))
        potential = float(plant(x, 0 * xd, p)) - float(motors(x, 0 * xd, p))
        return total - potential, potential

    worst = {"kinetic": 0.0, "potential": 0.0}
    for x, xd in list(zip(states[0], states[1]))[:200]:
        kinetic, potential = legs_share(x, xd)
        theirs = np.zeros(2)
        for i, leg in enumerate(legs):
            q = leg.coordinates(deck_joints(x)[i], b[i])
            ahead, behind = (leg.coordinates(deck_joints(x + s * h * xd)[i], b[i]) for s in (1, -1))
            theirs += leg.energies(q, (ahead - behind) / (2 * h))
        worst["kinetic"] = max(worst["kinetic"], abs(kinetic - theirs[0]) / abs(theirs[0]))
        worst["potential"] = max(worst["potential"], abs(potential - theirs[1]) / abs(theirs[1]))
    print(f"legs' energy: max relative difference {worst}")
    assert worst["kinetic"] < 1e-7 and worst["potential"] < 1e-12
