"""Dynamics: M SPD, Lagrange (SymPy) = structured = Kane (CasADi) = Newton-Euler, energy, massless legs, errata."""

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import motionbase as mb
from tests.conftest import random_states, rel_diff

LEVELS = {"controller": {}, "motors": {"rotors": True}, "plant": {"rotors": True, "legs": True}}


def _casadi_level(model, level):
    return {"controller": model.controller_model, "motors": model.motor_model, "plant": model.plant_model}[level]


@pytest.mark.parametrize("level", LEVELS)
def test_mass_matrix_symmetric_positive_definite(model, params, p, level):
    x, _, _ = random_states(params, np.random.default_rng(1), 1000)
    M = np.array([np.array(_casadi_level(model, level).mass_matrix(xi, p)) for xi in x])
    assert np.max(np.abs(M - M.transpose(0, 2, 1))) <= 1e-12 * np.max(np.abs(M))
    assert np.min(np.linalg.eigvalsh(M)) > 0


@pytest.mark.slow  # SymPy derives and lambdifies each level: 2-15 s
@pytest.mark.parametrize("level", LEVELS)
def test_lagrange_equals_structured(model, params, p, level):
    """Two derivations from one geometry: SymPy's Lagrange equations and the kernels' structured form."""
    from model.lagrange import derive, lambdify

    d = derive(**LEVELS[level])
    reference = lambdify(d, d.M, d.V, d.G, d.F)
    dyn = _casadi_level(model, level)
    worst = 0.0
    for x, xd, _ in zip(*random_states(params, np.random.default_rng(2), 50)):
        M, V, G, F = reference(x, xd, p)
        ours = [dyn.mass_matrix(x, p), dyn.velocity_terms(x, xd, p), dyn.gravity(x, p), dyn.friction(x, xd, p)]
        worst = max(worst, *(rel_diff(np.array(a), b) for a, b in zip(ours, [M, V, G, F])))
    assert worst < 1e-12


def _asymmetric(p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The preset's parameters made generic: a full inertia tensor, the CoM off every axis, joints
    and leg masses moved. The preset is symmetric (diagonal I_c, CoM on z, legs vertical at
    neutral), which could hide a wrong term that vanishes there."""
    from model.layout import PARAM_OFFSETS

    q = p.copy()

    def at(key):
        offset, shape = PARAM_OFFSETS[key]
        return slice(offset, offset + int(np.prod(shape)))

    inertia = q[at("payload.inertia")].reshape(3, 3)
    twist = rng.normal(scale=0.3, size=(3, 3))
    q[at("payload.inertia")] = (inertia + 0.2 * np.trace(inertia) * (twist @ twist.T) / 3).ravel()
    q[at("payload.com_offset")] += rng.normal(scale=0.2, size=3)
    for key in ("geometry.platform_joints", "geometry.base_joints"):
        q[at(key)] += rng.normal(scale=0.05, size=9)
    masses = ("legs.cylinder_mass", "legs.rod_mass", "legs.cylinder_com", "legs.rod_com", "synchronizer.inertia_mass")
    for key in masses:
        q[at(key)] *= rng.uniform(0.5, 1.5)
    return q


@pytest.mark.parametrize("generic", [False, True], ids=["preset", "randomised"])
@pytest.mark.parametrize("level", LEVELS)
def test_structured_equals_kane(model, params, p, level, generic):
    """The kernels' form (rigid-body kinematics written out) against Kane's (automatic differentiation)."""
    from model.factory import dynamics

    rng = np.random.default_rng(7)
    q = _asymmetric(p, rng) if generic else p
    kane = dynamics(**{"rotors": False, "legs": False, **LEVELS[level]}, form="kane")
    ours = _casadi_level(model, level)
    worst = 0.0
    for x, xd, _ in zip(*random_states(params, rng, 200)):
        for name, args in (("mass_matrix", (x, q)), ("velocity_terms", (x, xd, q)), ("gravity", (x, q))):
            a, b = (np.array(getattr(d, name)(*args)) for d in (ours, kane))
            worst = max(worst, rel_diff(a, b))
        worst = max(worst, rel_diff(np.array(ours.friction(x, xd, q)), np.array(kane.friction(x, xd, q))))
    assert worst < 1e-12


def test_structured_leg_kinematics_equal_differentiated(model, params, p):
    """l, J and J̇ẋ written out equal ∂l/∂x and the directional derivative of J ẋ from the geometry."""
    import casadi as ca

    from model.geometry import CASADI, Parameters, Pose

    x, xd, ps = ca.SX.sym("x", 3), ca.SX.sym("xd", 3), ca.SX.sym("p", len(p))
    pose = Pose(x, Parameters.casadi(ps), CASADI)
    J = pose.jacobian()
    differentiated = ca.Function("d", [x, xd, ps], [pose.leg_lengths(), J, ca.jtimes(J @ xd, x, xd)])
    for x0, xd0, _ in zip(*random_states(params, np.random.default_rng(8), 100)):
        l, J0, Jdot_xd = (np.array(v) for v in differentiated(x0, xd0, p))
        assert rel_diff(np.array(model.l(x0, p)), l) < 1e-14
        assert rel_diff(np.array(model.J(x0, p)), J0) < 1e-13
        assert rel_diff(np.array(model.Jdot_xd(x0, xd0, p)), Jdot_xd) < 1e-12


def test_plant_step_converges_at_fourth_order(params):
    """Runge–Kutta–Nyström 4 (mb_plant_step): over 0.2 s from a moving state with the voltages held,
    halving the step cuts the error at least 2⁴-fold, against a step 256 times finer.

    The Coulomb laws' tanh is widened to 0.1 m/s: at 1 mm/s a leg rate's sign change is sharper
    than these steps resolve, and any scheme's order drops there (RK4's as this one's,
    docs/performance.md)."""
    smooth = params.replace(**{"legs.coulomb_smoothing": 0.1, "pneumatic.coulomb_smoothing": 0.1})
    plant = mb.Plant(smooth)
    state = plant.state_for(np.array([0.05, 0.1, -0.08]), np.array([0.1, -0.3, 0.2]), np.array([0.5, -1.0, 1.0]))
    v = np.array([100.0, -50.0, 80.0])

    def advance(h):
        s = state.copy()
        for _ in range(int(round(0.2 / h))):
            s = plant.step(s, v, h)
        return s[:3]

    reference = advance(1.6e-3 / 256)
    errors = [np.max(np.abs(advance(h) - reference)) for h in (1.6e-3, 8e-4)]
    print(f"plant step errors at h = 1.6 ms, 0.8 ms: {errors[0]:.3g}, {errors[1]:.3g} m")
    assert errors[0] > 1e-12  # above rounding, so that the ratio means something
    assert errors[0] / errors[1] >= 2**4


def test_plant_step_later_stages_angles(params):
    """Stages 2 to 4 take stage 1's sines and cosines moved by angle addition (trig.near): a step
    matches the same Runge–Kutta–Nyström step on mb_plant_rhs, which evaluates sin and cos at every
    stage, and a rotation beyond trig.NEAR per step gives NaN, not an angle the series misses."""
    from model import trig

    plant, h = mb.Plant(params), 1e-4
    v = np.array([100.0, -50.0, 80.0])

    def f(position, rates):
        return plant.rhs(np.concatenate([position, rates]), v)[3:]

    for rate in (0.5, -40.0, 0.99 * trig.NEAR / h):
        state = plant.state_for(np.array([0.05, 0.1, -0.08]), np.array([0.1, rate, -rate / 2]), np.zeros(3))
        x, rates = state[:3], state[3:]
        f1 = f(x, rates)
        middle = x + h / 2 * rates[:3] + h**2 / 8 * f1[:3]
        f2 = f(middle, rates + h / 2 * f1)
        f3 = f(middle, rates + h / 2 * f2)
        f4 = f(x + h * rates[:3] + h**2 / 2 * f3[:3], rates + h * f3)
        expected = np.concatenate(
            [x + h * rates[:3] + h**2 / 6 * (f1[:3] + f2[:3] + f3[:3]), rates + h / 6 * (f1 + 2 * f2 + 2 * f3 + f4)]
        )
        stepped = plant.step(state, v, h)
        assert np.max(np.abs(stepped - expected) / (1 + np.abs(expected))) < 1e-13, rate
    fast = plant.state_for(np.zeros(3), np.array([0.0, 1.01 * trig.NEAR / h, 0.0]), np.zeros(3))
    with pytest.raises(ValueError, match="non-finite state_next .*a rotation faster than the step resolves"):
        plant.step(fast, np.zeros(3), h)


def test_newton_euler_equals_lagrange(model, params, p):
    from model.newton_euler import newton_euler_acceleration

    ne = newton_euler_acceleration()
    rng = np.random.default_rng(3)
    worst = 0.0
    for x, xd, _ in zip(*random_states(params, rng, 1000)):
        F_a = rng.normal(12e3, 5e3, size=3)
        worst = max(worst, rel_diff(np.array(ne(x, xd, F_a, p)[0]), np.array(model.forward_dynamics(x, xd, F_a, p))))
    print(f"Newton-Euler vs Lagrange: max relative difference in xdd {worst:.2e}")
    assert worst < 1e-10


def _frictionless(params):
    return params.replace(
        **{
            "legs.viscous": 0.0,
            "legs.coulomb": 0.0,
            "pneumatic.damping": 0.0,
            "pneumatic.coulomb": 0.0,
            "motor.viscous": 0.0,
        }
    )


def test_energy_conserved_without_friction_and_current(model, params):
    """Complete plant, currents held at zero, no friction: T + U constant over 1 s."""
    frictionless = _frictionless(params)
    plant = mb.Plant(frictionless)
    p = frictionless.vector(mb._kernels.PARAM_LAYOUT)

    def mechanics(_t, y):
        return plant.rhs(np.concatenate([y, np.zeros(3)]), np.zeros(3))[:6]

    y0 = np.array([0.05, 0.1, -0.08, 0.3, -0.6, 0.5])
    sol = solve_ivp(mechanics, (0.0, 1.0), y0, method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True)
    assert sol.success
    energy = np.array(
        [float(model.plant_energy(np.concatenate([sol.sol(t), np.zeros(3)]), p)) for t in np.linspace(0, 1, 51)]
    )
    kinetic0 = energy[0] - float(model.plant_energy(np.concatenate([y0[:3], np.zeros(6)]), p))
    drift = np.max(np.abs(energy - energy[0]))
    print(f"energy drift over 1 s: {drift / abs(energy[0]):.2e} of E, {drift / kinetic0:.2e} of T(0)")
    assert drift < 1e-8 * abs(energy[0])
    assert drift < 1e-8 * kinetic0


def test_massless_legs_plant_is_the_controller_model(params):
    """With the legs' masses zero, the plant's ẍ is what the controller model's inverse dynamics inverts."""
    massless = params.replace(
        **{"legs.cylinder_mass": 0.0, "legs.rod_mass": 0.0, "legs.cylinder_inertia": 0.0, "legs.rod_inertia": 0.0}
    )
    plant, platform = mb.Plant(massless), mb.Platform(massless)
    rng = np.random.default_rng(4)
    worst = 0.0
    for x, xd, _ in zip(*random_states(params, rng, 200)):
        current = rng.normal(20.0, 30.0, size=3)
        xdd = plant.rhs(np.concatenate([x, xd, current]), np.zeros(3))[3:6]
        i, _ = platform.motor_inverse_dynamics(x, xd, xdd)
        worst = max(worst, rel_diff(i, current))
    assert worst < 1e-10
    # and the legs do matter in the complete plant
    state = np.concatenate([x, xd, current])
    assert rel_diff(mb.Plant(params).rhs(state, np.zeros(3))[3:6], plant.rhs(state, np.zeros(3))[3:6]) > 1e-3


# -- errata of docs/conventions.md §4, checked -------------------------------------------------------------


def test_erratum_1_angular_velocity_map():
    """ω^m from Rᵀ Ṙ is [φ̇, θ̇ cos φ, −θ̇ sin φ], not A.3a's [φ̇, θ̇, −θ̇ tan φ]."""
    from model.geometry import SYMPY, body_rates
    from model.lagrange import coordinates

    x, xd = coordinates()
    omega = sp.simplify(body_rates(x, xd, SYMPY))
    phi, phid, thetad = x[1], xd[1], xd[2]
    assert sp.simplify(omega - sp.Matrix([phid, thetad * sp.cos(phi), -thetad * sp.sin(phi)])) == sp.zeros(3, 1)


def test_erratum_2_motor_inertia(model, platform, params, p):
    """Eq. 8: the rotors add Jᵀ diag(J_m r²) J (symmetric), not Jᵀ diag(J_m r²) J⁻¹."""
    x = np.array([0.1, 0.2, -0.1])
    J = platform.jacobian(x)
    reflected = params.motor.rotor_inertia * params.motor.screw_ratio**2
    added = np.array(model.motor_model.mass_matrix(x, p)) - platform.mass_matrix(x)
    assert rel_diff(added, reflected * J.T @ J) < 1e-12
    assert rel_diff(added, reflected * J.T @ np.linalg.inv(J)) > 0.1


def test_erratum_3_joint_space_bias(platform, params, rng):
    """Eq. 5: M* l̈ + V* + G* = F_a holds with V* = J⁻ᵀ (V − M J⁻¹ J̇ ẋ), not J⁻ᵀ (V − M J̇ ẋ)."""
    for x, xd, xdd in zip(*random_states(params, rng, 20)):
        J, M = platform.jacobian(x), platform.mass_matrix(x)
        jdot_xd = platform.jacobian_rate(x, xd)
        lddot = J @ xdd + jdot_xd
        bias = platform.bias(x, xd)  # V + G + F_fr
        M_star = np.linalg.solve(J.T, M) @ np.linalg.inv(J)
        exact = M_star @ lddot + np.linalg.solve(J.T, bias - M @ np.linalg.solve(J, jdot_xd))
        printed = M_star @ lddot + np.linalg.solve(J.T, bias - M @ jdot_xd)
        F_a = platform.leg_forces(x, xd, xdd)
        assert rel_diff(exact, F_a) < 1e-12
    assert rel_diff(printed, F_a) > 1e-6


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rotation(phi, theta):
    """R = Ry(θ) Rx(φ) (docs/conventions.md §2)."""
    c, s = np.cos, np.sin
    Ry = np.array([[c(theta), 0.0, s(theta)], [0.0, 1.0, 0.0], [-s(theta), 0.0, c(theta)]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, c(phi), -s(phi)], [0.0, s(phi), c(phi)]])
    return Ry @ Rx


def _body_rate_map(phi, printed):
    """J_ω of A.3a as printed, or the exact map of erratum 1."""
    if printed:
        return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -np.tan(phi)]])
    return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, np.cos(phi)], [0.0, 0.0, -np.sin(phi)]])


def _printed_a4a(params, phi, theta, printed=True):
    """A.4a as printed, with A.3a-b: one Newton row (A.2a) and rows x, y of the Euler equation (A.1)."""
    m, M_sync = params.payload.mass, params.synchronizer.inertia_mass
    I_c, d = np.array(params.payload.inertia), np.array(params.payload.com_offset)
    R, J_w = _rotation(phi, theta), _body_rate_map(phi, printed)
    D_m, D = _skew(d), _skew(R @ d)  # D̃^m in deck axes, D̃ in {I}
    J_c = np.vstack([-(R @ D_m @ J_w)[:2], [1.0, 0.0, 0.0]])  # A.3b
    newton = (m + M_sync) * np.array([1.0, 0.0, 0.0]) + M_sync * (R @ D_m @ J_w)[2]
    euler = (m * D @ J_c + R @ I_c @ J_w)[:2]
    return np.vstack([newton, euler])


def _mass_matrix_in_com_height(platform, params, x_com):
    """Our M in the appendix's coordinate [z_c, φ, θ], z_c the CoM's height: Tᵀ M T, T = ∂[z_p, φ, θ]/∂x_com."""
    z_c, phi, theta = x_com
    d = np.array(params.payload.com_offset)
    c, s = np.cos, np.sin
    T = np.eye(3)  # z_p = z_c − (R d)_z
    T[0, 1] = -np.array([0.0, c(phi) * c(theta), -s(phi) * c(theta)]) @ d
    T[0, 2] = -np.array([-c(theta), -s(phi) * s(theta), -c(phi) * s(theta)]) @ d
    M = platform.mass_matrix(np.array([z_c - (_rotation(phi, theta) @ d)[2], phi, theta]))
    return T.T @ M @ T


def test_erratum_7_printed_a4a_is_not_symmetric(params):
    """A.4a as printed stacks a Newton row and two Euler rows: not the (symmetric) generalized mass matrix.

    Not only because of erratum 1: with the exact body-rate map it is still not symmetric.
    """
    for printed in (True, False):
        A = _printed_a4a(params, 0.2, -0.1, printed=printed)
        asymmetry = np.max(np.abs(A - A.T)) / np.max(np.abs(A))
        print(f"A.4a {'as printed' if printed else 'with the exact map'}: max |A - Aᵀ| / max |A| = {asymmetry:.3g}")
        assert asymmetry > 1e-2


def test_a2a_newton_row_is_right_in_the_appendix_coordinate(platform, params, rng):
    """Errata 8 and 12: with z the CoM's height, A.2a's row (m + M_sync, M_sync [0 0 1] R D̃^m J_ω) is exact.

    Our mass matrix, derived in p's z, transformed into the appendix's coordinate has A.4a's first row
    (with erratum 1's exact map); its Euler rows it does not have (erratum 7).
    """
    for _ in range(20):
        x_com = rng.uniform([-0.2, -0.35, -0.25], [0.2, 0.35, 0.25])
        M = _mass_matrix_in_com_height(platform, params, x_com)
        A = _printed_a4a(params, x_com[1], x_com[2], printed=False)
        assert rel_diff(A[0], M[0]) < 1e-12
        assert rel_diff(A[1:], M[1:]) > 1e-3
    assert abs(M[0, 1]) > 1.0  # the coupling is there to be checked


def test_erratum_14_back_emf_opposes_the_supply(plant, platform, params, rng):
    """L_a di/dt = v − R_a i − K_b r l̇ (eq. 7), not eq. 8's + K_b r l̇."""
    m = params.motor
    for x, xd, _ in zip(*random_states(params, rng, 20)):
        current, v = rng.normal(0.0, 20.0, 3), rng.normal(0.0, 100.0, 3)
        di = plant.rhs(np.concatenate([x, xd, current]), v)[6:]
        ld = platform.jacobian(x) @ xd
        expected = (v - m.resistance * current - m.back_emf * m.screw_ratio * ld) / m.inductance
        assert rel_diff(di, expected) < 1e-12


def test_erratum_17_motor_viscous_torque(model, platform, params, p, rng):
    """The motor's viscous torque is b ω_m = b r l̇: at the leg b r² l̇ (eq. 7's b l̇ has the wrong units)."""
    m = params.motor
    for x, xd, _ in zip(*random_states(params, rng, 20)):
        J = platform.jacobian(x)
        added = np.array(model.motor_model.friction(x, xd, p) - model.controller_model.friction(x, xd, p)).ravel()
        assert rel_diff(added, J.T @ (m.viscous * m.screw_ratio**2 * (J @ xd))) < 1e-12


@pytest.mark.parametrize("level", LEVELS)
def test_friction_dissipates(model, params, p, rng, level):
    """Errata 4 and 15: F_fr stands beside M ẍ and opposes the motion, so ẋᵀ F_fr > 0 for ẋ ≠ 0."""
    dyn = _casadi_level(model, level)
    for x, xd, _ in zip(*random_states(params, rng, 50)):
        assert float(xd @ np.array(dyn.friction(x, xd, p)).ravel()) > 0


def test_erratum_6_and_9_static_leg_loads(platform, params):
    """At neutral the legs carry (m + m_sync) g − F_const, shared equally (legs vertical, CoM over p)."""
    weight = (params.payload.mass + params.synchronizer.gravity_mass) * params.gravity
    F = platform.leg_forces(np.zeros(3), np.zeros(3), np.zeros(3))
    assert np.allclose(F, (weight - params.pneumatic.force) / 3, rtol=1e-12)
    balanced = mb.Platform(params.replace(**{"pneumatic.force": weight}))
    assert np.max(np.abs(balanced.leg_forces(np.zeros(3), np.zeros(3), np.zeros(3)))) < 1e-9
