"""Kinematics: J and J̇ẋ against finite differences, FK∘IK, unreachable lengths, symmetry."""

import numpy as np
import pytest

import motionbase as mb
from tests.conftest import random_poses, rel_diff

SWAP_LEGS_1_2 = [1, 0, 2]
MIRROR = np.array([1.0, -1.0, 1.0])  # reflection y -> −y maps φ to −φ


def test_neutral_lengths(platform, params):
    a, b = np.array(params.geometry.platform_joints), np.array(params.geometry.base_joints)
    assert np.allclose(platform.leg_lengths(np.zeros(3)), np.linalg.norm(a - b, axis=1), rtol=1e-15)


def test_jacobian_against_central_differences(platform, params, rng):
    h = 1e-6
    worst = 0.0
    for x in random_poses(params, rng, 200):
        J = platform.jacobian(x)
        fd = np.column_stack(
            [(platform.leg_lengths(x + h * e) - platform.leg_lengths(x - h * e)) / (2 * h) for e in np.eye(3)]
        )
        worst = max(worst, rel_diff(J, fd))
    assert worst < 1e-7


def test_jacobian_rate_against_differences_of_J(platform, params, rng):
    h = 1e-6
    worst = 0.0
    for x in random_poses(params, rng, 200):
        xd = rng.normal(size=3)
        fd = (platform.jacobian(x + h * xd) - platform.jacobian(x - h * xd)) / (2 * h) @ xd
        worst = max(worst, rel_diff(platform.jacobian_rate(x, xd), fd))
    assert worst < 1e-7


def test_forward_of_inverse_kinematics(platform, params, rng):
    x = random_poses(params, rng, 1000)
    back = platform.forward_kinematics(platform.leg_lengths(x))
    assert np.max(np.abs(back - x)) < 1e-10


def test_out_of_stroke_is_reported(platform):
    with pytest.raises(mb.WorkspaceError, match="outside the stroke"):
        platform.forward_kinematics([1.0, 2.2, 2.2])
    with pytest.raises(ValueError, match="NaN"):
        platform.forward_kinematics([np.nan, 2.2, 2.2])


def test_never_returns_a_wrong_pose(platform, params, rng):
    """Any lengths within the strokes: a pose with those lengths, or WorkspaceError."""
    g = params.geometry
    lengths = rng.uniform(g.leg_length_min, g.leg_length_max, size=(300, 3))
    rejected = 0
    for l in lengths:
        try:
            x = platform.forward_kinematics(l)
        except mb.WorkspaceError:
            rejected += 1
            continue
        assert np.max(np.abs(platform.leg_lengths(x) - l)) < 1e-9
    assert 0 < rejected < len(lengths)  # both outcomes occur in the stroke box


def test_mirror_symmetry(platform, params, rng):
    """The platform is symmetric about its x-z plane: legs 1 and 2 swap under φ -> −φ."""
    for x in random_poses(params, rng, 100):
        assert np.allclose(platform.leg_lengths(MIRROR * x), platform.leg_lengths(x)[SWAP_LEGS_1_2], rtol=1e-14)
        S = np.diag(MIRROR)
        assert np.allclose(platform.mass_matrix(MIRROR * x), S @ platform.mass_matrix(x) @ S, rtol=1e-13, atol=1e-9)
