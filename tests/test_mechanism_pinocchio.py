"""The hexapod's and rotary hexapod's efforts, J and M against Pinocchio building the same URDF (issue 33).

400 seeded random states in each declared workspace; Pinocchio's side is tests/pinocchio_mechanism.py
(its RNEA, its frames' Jacobians and classical accelerations, the closures' forces solved with the
efforts), ours the CasADi functions the kernels are generated from.
"""

import numpy as np
import pytest

from motionbase.core import mechanism as description

pytest.importorskip("pinocchio")
pytest.importorskip("casadi")
from model.mechanism import MechanismModel  # noqa: E402
from tests.pinocchio_mechanism import PinocchioMechanism  # noqa: E402
from tests.test_mechanism import NAMES, PRESETS, SEED, evaluate, random_states  # noqa: E402

TOLERANCE = 1e-9


@pytest.fixture(scope="module", params=NAMES)
def pair(request):
    mech = description.load(PRESETS / f"{request.param}.toml")
    return mech, MechanismModel(mech), PinocchioMechanism(mech)


def relative(ours, theirs):
    """The largest difference over the states, each relative to that state's largest entry."""
    ours, theirs = (np.asarray(a).reshape(len(a), -1) for a in (ours, theirs))
    return float(np.max(np.max(np.abs(ours - theirs), axis=1) / np.max(np.abs(theirs), axis=1)))


@pytest.mark.slow  # Pinocchio's closures by Newton on 400 states, a few seconds
def test_efforts_jacobian_and_mass_matrix_equal_pinocchio(pair):
    mech, model, engine = pair
    p = mech.parameter_vector()
    x, xd, xdd = random_states(mech, np.random.default_rng(SEED + 10))
    (u,) = evaluate(model.inverse_dynamics, x, xd, xdd, p)
    J = evaluate(model.jacobian, x, p)[0].reshape(-1, mech.m, mech.n)
    M = evaluate(model.mass_matrix, x, p)[0].reshape(-1, mech.n, mech.n)
    theirs_u = [engine.efforts(*s) for s in zip(x, xd, xdd)]
    theirs_J = [engine.jacobian(xi) for xi in x]
    theirs_M = [engine.mass_matrix(xi) for xi in x]
    worst = {"u": relative(u, theirs_u), "J": relative(J, theirs_J), "M": relative(M, theirs_M)}
    print(f"{mech.name} against Pinocchio, {len(x)} states: " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
    assert max(worst.values()) < TOLERANCE
