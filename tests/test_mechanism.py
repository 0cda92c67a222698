"""A mechanism's description and its derivation (issue 33): the checks, the presets, the kinematics, the invariants."""

from __future__ import annotations

import ctypes
import difflib
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from motionbase.core import mechanism as description
from motionbase.core.mechanism import MechanismError

ca = pytest.importorskip("casadi")
from model import mechanism as derivation  # noqa: E402
from model import presets  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "src" / "motionbase" / "presets" / "mechanisms"
NAMES = ("hexapod", "rotary-hexapod")
N = 400
SEED = 20261213


@pytest.fixture(scope="module", params=NAMES)
def built(request):
    mech = description.load(PRESETS / f"{request.param}.toml")
    return mech, derivation.MechanismModel(mech)


def random_states(mech, rng, n=N):
    """x uniform in the declared workspace, ẋ up to 0.3 m/s and 0.5 rad/s, ẍ up to 3 m/s² and 5 rad/s²."""
    low, high = np.array(mech.workspace).T
    translation = np.array([c in description.TRANSLATIONS for c in mech.coordinates])
    rate = np.where(translation, 0.3, 0.5)
    acceleration = np.where(translation, 3.0, 5.0)
    return (
        rng.uniform(low, high, (n, mech.n)),
        rng.uniform(-rate, rate, (n, mech.n)),
        rng.uniform(-acceleration, acceleration, (n, mech.n)),
    )


def evaluate(function, *args):
    """A CasADi function over rows of arguments (its inputs' last is p, shared): outputs as arrays (n, ...)."""
    n = len(args[0])
    batch = function.map(n)
    outputs = batch(*(np.asarray(a).T for a in args[:-1]), np.tile(args[-1][:, None], (1, n)))
    outputs = outputs if isinstance(outputs, tuple) else (outputs,)
    return [np.array(o).T for o in outputs]


# -- the description's checks ---------------------------------------------------------------


def copy_preset(tmp_path, name="hexapod", toml=None, urdf=None):
    """The preset's files in ``tmp_path``, edited by ``toml`` and ``urdf`` (functions of the text)."""
    for suffix, edit in ((".toml", toml), (".urdf", urdf)):
        text = (PRESETS / f"{name}{suffix}").read_text()
        (tmp_path / f"{name}{suffix}").write_text(edit(text) if edit else text)
    return tmp_path / f"{name}.toml"


def refused(path) -> str:
    with pytest.raises(MechanismError) as error:
        description.load(path)
    message = str(error.value)
    assert "\n" not in message and message.startswith(str(path)), message
    return message


def test_presets_load_and_their_neutral_pose_is_the_urdf_zero():
    for name in NAMES:
        mech = description.load(PRESETS / f"{name}.toml")
        assert (mech.n, mech.m, len(mech.coordinate_names)) == (6, 6, 24)
        assert np.max(np.abs(mech.neutral)) < 1e-12  # the URDFs are written with every joint 0 at neutral


def test_a_closure_naming_a_missing_link(tmp_path):
    path = copy_preset(tmp_path, toml=lambda t: t.replace('link = "leg3_rod"', 'link = "leg3_rd"'))
    message = refused(path)
    assert "mechanism.closure[2].link: 'leg3_rd' is not a link of hexapod.urdf (did you mean 'leg3_rod'?)" in message


def test_an_actuated_joint_that_is_not_a_joint(tmp_path):
    path = copy_preset(
        tmp_path, toml=lambda t: t.replace('"leg5_slide"]', '"leg5_slid"]').replace('"leg6_slide"]', '"leg6_slid"]')
    )
    message = refused(path)
    assert "mechanism.actuated[5]: 'leg6_slid' is not a joint of hexapod.urdf (did you mean 'leg6_slide'?)" in message


def test_an_actuated_joint_that_cannot_be_driven(tmp_path):
    path = copy_preset(tmp_path, toml=lambda t: t.replace('"leg6_slide"]', '"top_float"]'))
    assert "mechanism.actuated[5]: joint 'top_float' of hexapod.urdf is floating" in refused(path)


def test_a_platform_without_inertia(tmp_path):
    def massless_top(text):
        start = text.index('<link name="top">')
        end = text.index("</link>", start) + len("</link>")
        return text[:start] + '<link name="top"/>' + text[end:]

    message = refused(copy_preset(tmp_path, urdf=massless_top))
    assert "mechanism.platform: link 'top' of hexapod.urdf has no mass (<inertial>)" in message


def test_a_loop_that_leaves_joints_undetermined(tmp_path):
    """A universal joint whose two axes coincide: the leg's closure is one equation short at neutral."""

    def parallel_axes(text):
        start = text.index('<joint name="leg2_uy"')
        end = text.index("</joint>", start)
        return (
            text[:start]
            + text[start:end].replace('<axis xyz="0.0 1.0 0.0"/>', '<axis xyz="1.0 0.0 0.0"/>')
            + text[end:]
        )

    message = refused(copy_preset(tmp_path, urdf=parallel_axes))
    assert "leave 1 of the 24 joint coordinates of hexapod.urdf undetermined at the neutral pose" in message
    assert "rank 23 of the constraint Jacobian" in message and "leg2_u" in message


def test_too_few_closures(tmp_path):
    def drop_last_closure(text):
        return text[: text.rindex("[[mechanism.closure]]")]

    message = refused(copy_preset(tmp_path, toml=drop_last_closure))
    assert "5 closures (3 equations each) and 6 coordinates give 21 equations for the 24 joint coordinates" in message


def test_an_ill_conditioned_actuator_jacobian(tmp_path, monkeypatch):
    """Legs vertical at neutral (base joints under the platform's): J cannot move the platform sideways."""
    monkeypatch.setitem(presets.HEXAPOD, "base_radius", (1.2, "test"))
    monkeypatch.setitem(presets.HEXAPOD, "base_half_angle", (np.radians(30), "test"))
    monkeypatch.setitem(presets.HEXAPOD, "platform_half_angle", (np.radians(30), "test"))
    (tmp_path / "hexapod.urdf").write_text(presets.hexapod_urdf())
    toml = (PRESETS / "hexapod.toml").read_text()
    toml = toml[: toml.index(presets.MARKER)] + presets.hexapod_closures()
    (tmp_path / "hexapod.toml").write_text(toml)
    message = refused(tmp_path / "hexapod.toml")
    assert "mechanism.actuated: the actuator Jacobian J (q̇_a = J ẋ) is ill-conditioned in the workspace" in message
    assert "x, y, z, roll, pitch, yaw = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]" in message


def test_a_workspace_beyond_the_strokes(tmp_path):
    path = copy_preset(tmp_path, toml=lambda t: t.replace("z = [-0.1, 0.1]", "z = [-0.1, 0.3]"))
    message = refused(path)
    assert re.search(
        r"workspace: the pose x, y, z, roll, pitch, yaw = \[.*\] needs leg\d_slide = -?0\.\d+, outside its "
        r"<limit> \[-0\.35, 0\.35\] in hexapod\.urdf",
        message,
    ), message


def test_unknown_keys_and_bad_values(tmp_path):
    path = copy_preset(tmp_path, toml=lambda t: t.replace("platform = ", "platfrom = "))
    assert "mechanism.platfrom: unknown key (did you mean 'platform'?)" in refused(path)
    path = copy_preset(tmp_path, toml=lambda t: t.replace('"yaw"]', '"yawn"]'))
    assert "mechanism.coordinates[5]: 'yawn' is not a coordinate (did you mean 'yaw'?)" in refused(path)
    path = copy_preset(tmp_path, toml=lambda t: t.replace("viscous = 400.0", "viscous = [400.0, 400.0]"))
    assert "actuators.viscous: 2 values for 6 actuated joints" in refused(path)
    path = copy_preset(tmp_path, toml=lambda t: t.replace("yaw = [-0.1, 0.1]", "yaw = [0.1, 0.2]"))
    assert "workspace.yaw: must be [low, high] with low < 0 < high" in refused(path)
    path = copy_preset(tmp_path, urdf=lambda t: t.replace("</robot>", ""))
    assert "mechanism.urdf: hexapod.urdf is not a valid URDF" in refused(path)


def test_the_presets_are_what_model_presets_writes():
    for path, text in presets.files().items():
        committed = path.read_text()
        if committed != text:
            diff = "".join(list(difflib.unified_diff(committed.splitlines(True), text.splitlines(True)))[:40])
            pytest.fail(f"{path} is stale: run `python -m model.presets`\n{diff}")


# -- kinematics ------------------------------------------------------------------------------


def test_inverse_kinematics_closes_every_loop_and_equals_newton(built, monkeypatch):
    """The closed forms against the core's Newton on the whole constraint system, and against the
    derivation's own Newton legs (the fallback for a leg without a closed form)."""
    mech, model = built
    assert {leg.form for leg in model.legs} == {"ups" if mech.name == "hexapod" else "rus"}
    p = mech.parameter_vector()
    x = random_states(mech, np.random.default_rng(SEED))[0]
    _, q = evaluate(model.inverse_kinematics, x, p)
    worst_closure = 0.0
    for xi, qi in zip(x[:50], q):
        value, _ = description.constraints(mech, qi)
        worst_closure = max(worst_closure, float(np.max(np.abs(value - np.concatenate([np.zeros(18), xi])))))
    monkeypatch.setattr(derivation, "_closed_form", lambda *args: ("newton", (0.0, 0.0)))
    newton = derivation.MechanismModel(mech)
    assert {leg.form for leg in newton.legs} == {"newton"}
    _, q_newton = evaluate(newton.inverse_kinematics, x, p)
    worst = float(np.max(np.abs(q - q_newton)))
    print(f"{mech.name}: closures' residual {worst_closure:.1e}, closed form vs Newton {worst:.1e}")
    assert worst_closure < 1e-12 and worst < 1e-12


def test_forward_kinematics_of_inverse_kinematics(built):
    """FK(IK(x)) = x to 1e-12 in its 4 Newton steps from a pose 1 cm and 10 mrad away, unflagged."""
    mech, model = built
    p = mech.parameter_vector()
    rng = np.random.default_rng(SEED + 1)
    x = random_states(mech, rng)[0]
    q_a, _ = evaluate(model.inverse_kinematics, x, p)
    guess = x + rng.uniform(-0.01, 0.01, x.shape)
    found, residual, condition = evaluate(model.forward_kinematics, q_a, guess, p)
    error = float(np.max(np.abs(found - x)))
    print(
        f"{mech.name}: |FK(IK(x)) - x| {error:.1e}, residual {np.max(residual):.1e}, "
        f"condition <= {np.max(condition):.3g}"
    )
    assert error < 1e-12 and np.max(residual) < 1e-12
    assert not np.any(derivation.flagged(residual, condition))


def test_forward_kinematics_flags_a_pose_near_a_singularity():
    """The rotary hexapod at a crank's dead centre (rod and crank in line): flagged, not returned silently."""
    mech = description.load(PRESETS / "rotary-hexapod.toml")
    model = derivation.MechanismModel(mech)
    p = mech.parameter_vector()
    corner = np.array([-0.05, -0.05, -0.05, 0.05, -0.05, 0.05])  # a corner beyond the box: leg 5 folds past it
    low, high = 1.0, 2.0
    for _ in range(50):  # bisect for the fold along the path from neutral: beyond it the closed form is NaN
        middle = (low + high) / 2
        reached = np.all(np.isfinite(evaluate(model.inverse_kinematics, (corner * middle)[None], p)[0]))
        low, high = (middle, high) if reached else (low, middle)
    near = corner * low
    q_a, _ = evaluate(model.inverse_kinematics, near[None], p)
    _, residual, condition = evaluate(model.forward_kinematics, q_a, near[None], p)  # from the pose itself
    print(f"at the fold: condition {condition[0, 0]:.3g}, residual {residual[0, 0]:.1e}")
    assert condition[0, 0] > derivation.SINGULAR_CONDITION and derivation.flagged(residual, condition)[0]
    _, residual, condition = evaluate(model.forward_kinematics, q_a, near[None] - 0.002, p)  # from 2 mm away
    print(f"from 2 mm away: condition {condition[0, 0]:.3g}, residual {residual[0, 0]:.1e}")
    assert derivation.flagged(residual, condition)[0]


# -- dynamics --------------------------------------------------------------------------------


def test_mass_matrix_is_symmetric_positive_definite(built):
    mech, model = built
    p = mech.parameter_vector()
    x = random_states(mech, np.random.default_rng(SEED + 3))[0]
    M = evaluate(model.mass_matrix, x, p)[0].reshape(-1, mech.n, mech.n)
    asymmetry = float(np.max(np.abs(M - np.transpose(M, (0, 2, 1)))) / np.max(np.abs(M)))
    smallest = float(np.min(np.linalg.eigvalsh(M)))
    print(f"{mech.name}: M asymmetry {asymmetry:.1e}, smallest eigenvalue {smallest:.3g}")
    assert asymmetry < 1e-12 and smallest > 0


def test_inverse_and_forward_dynamics_agree(built):
    """u = J⁻ᵀ (M ẍ + V + G) + F_fr from the kernels' parts, and ẍ(x, ẋ, u(x, ẋ, ẍ)) = ẍ."""
    mech, model = built
    p = mech.parameter_vector()
    x, xd, xdd = random_states(mech, np.random.default_rng(SEED + 4))
    (u,) = evaluate(model.inverse_dynamics, x, xd, xdd, p)
    M = evaluate(model.mass_matrix, x, p)[0].reshape(-1, mech.n, mech.n)
    (V,), (G,) = evaluate(model.velocity_terms, x, xd, p), evaluate(model.gravity, x, p)
    J = evaluate(model.jacobian, x, p)[0].reshape(-1, mech.m, mech.n)
    rates = np.einsum("kij,kj->ki", J, xd)
    act = mech.actuators
    friction = np.array(act.viscous) * rates + np.array(act.coulomb) * np.tanh(rates / act.coulomb_smoothing)
    tau = np.einsum("kij,kj->ki", M, xdd) + V + G
    parts = np.linalg.solve(np.transpose(J, (0, 2, 1)), tau[..., None])[..., 0] + friction
    (back,) = evaluate(model.forward_dynamics, x, xd, u, p)
    print(f"{mech.name}: parts {np.max(np.abs(u - parts)) / np.max(np.abs(u)):.1e}, ẍ {np.max(np.abs(back - xdd)):.1e}")
    assert np.max(np.abs(u - parts)) < 1e-11 * np.max(np.abs(u))
    assert np.max(np.abs(back - xdd)) < 1e-9 * np.max(np.abs(xdd))


# N/m or N m/rad per actuator: neutral stable, a few hertz (the rotary cranks under 500 N m/rad are not: gravity
# pulls the platform off neutral faster than the springs hold it)
SPRINGS = {"hexapod": 2e5, "rotary-hexapod": 1000.0}


@pytest.mark.slow
def test_energy_is_conserved_without_friction_and_drives(built):
    """10 s of free motion about neutral, each actuator a conservative spring on its joint.

    u = u_0 − k (q_a − q_a(0)), with u_0 the efforts that hold the platform at rest at neutral, is
    −∂V_s/∂q_a of V_s = ½ k |q_a − q_a(0)|² − u_0ᵀ q_a; without friction E = T + U + V_s is constant.
    """
    from scipy.integrate import solve_ivp

    mech, model = built
    p = mech.parameter_vector()
    layout = mech.parameter_layout()
    offsets = np.cumsum([0] + [int(np.prod(shape)) for _, shape in layout])
    for k, (key, _) in enumerate(layout):
        if key in ("actuators.viscous", "actuators.coulomb"):
            p[offsets[k] : offsets[k + 1]] = 0.0
    zero = np.zeros(mech.n)
    u0 = np.array(model.inverse_dynamics(zero, zero, zero, p)).ravel()
    q0 = np.array(model.inverse_kinematics(zero, p)[0]).ravel()
    stiffness = SPRINGS[mech.name]
    q_a, fd, energy = model.q_a, model.forward_dynamics, model.energy

    def efforts(x):
        return u0 - stiffness * (np.array(q_a(x, p)).ravel() - q0)

    def rhs(_, state):
        x, xd = state[: mech.n], state[mech.n :]
        return np.concatenate([xd, np.array(fd(x, xd, efforts(x), p)).ravel()])

    def total(state):
        x, xd = state[: mech.n], state[mech.n :]
        q = np.array(q_a(x, p)).ravel()
        return float(energy(x, xd, p)) + stiffness * np.sum((q - q0) ** 2) / 2 - u0 @ q

    start = np.concatenate([zero, 0.5 * np.array([m[1] for m in mech.workspace])])  # ẋ(0): half the box per second
    run = solve_ivp(rhs, (0.0, 10.0), start, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=False)
    energies = np.array([total(s) for s in run.y.T])
    kinetic = float(energy(zero, start[mech.n :], p) - energy(zero, zero, p))
    drift = float(np.max(np.abs(energies - energies[0])))
    excursion = np.max(np.abs(run.y[: mech.n]), axis=1)
    print(
        f"{mech.name}: energy drift over 10 s {drift:.2e} J = {drift / kinetic:.1e} of T(0) ({kinetic:.3g} J), "
        f"{run.t.size} steps, excursion {np.round(excursion, 4).tolist()}"
    )
    assert np.all(excursion <= np.array([m[1] for m in mech.workspace]) * 2)  # it stayed about neutral
    assert drift < 1e-8 * kinetic


# -- the generated C -------------------------------------------------------------------------


@pytest.mark.slow  # CasADi and the selects on two mechanisms, 9 s
@pytest.mark.parametrize("name", NAMES)
def test_generated_mechanism_code_is_current(tmp_path, name):
    from codegen.mechanism import generate

    for fresh in generate(PRESETS / f"{name}.toml", tmp_path):
        committed = ROOT / "generated" / name / fresh.name
        assert committed.exists(), f"{committed} is missing: run `python -m codegen.mechanism`"
        if fresh.read_bytes() != committed.read_bytes():
            new, old = fresh.read_text(), committed.read_text()
            diff = "".join(list(difflib.unified_diff(old.splitlines(True), new.splitlines(True)))[:40])
            pytest.fail(f"{committed} is stale: run `python -m codegen.mechanism`\n{diff}")
        assert b"Do not edit" in fresh.read_bytes() and str(tmp_path).encode() not in fresh.read_bytes()


@pytest.mark.slow  # gcc on 2.3 MB of C
@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_generated_mechanism_c_compiles_strictly_and_equals_casadi(tmp_path):
    """The hexapod's kernels under -std=c99 -Wall -Wextra -Werror, every kernel exported, and the compiled
    inverse dynamics equal to the interpreted CasADi function on 400 states."""
    mech = description.load(PRESETS / "hexapod.toml")
    model = derivation.MechanismModel(mech)
    source = ROOT / "generated/hexapod/mb_hexapod_kernels.c"
    library = tmp_path / "libhexapod.so"
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-fPIC", "-shared"]
    result = subprocess.run(["gcc", *flags, str(source), "-o", str(library), "-lm"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    symbols = subprocess.run(["nm", "-D", "--defined-only", str(library)], capture_output=True, text=True).stdout
    for f in model.kernels():
        assert re.search(rf"\bT {f.name()}\n", symbols), f"{f.name()} not exported"
    lib = ctypes.CDLL(str(library))
    p = mech.parameter_vector()
    x, xd, xdd = random_states(mech, np.random.default_rng(SEED + 5))
    (theirs,) = evaluate(model.inverse_dynamics, x, xd, xdd, p)
    pointer = ctypes.POINTER(ctypes.c_double)
    work = np.zeros(model.inverse_dynamics.sz_w())
    out = np.zeros(mech.m)
    worst = 0.0
    for k in range(len(x)):
        inputs = [np.ascontiguousarray(a) for a in (x[k], xd[k], xdd[k], p)]
        arg = (pointer * 4)(*(a.ctypes.data_as(pointer) for a in inputs))
        res = (pointer * 1)(out.ctypes.data_as(pointer))
        assert lib.mb_hexapod_inverse_dynamics(arg, res, None, work.ctypes.data_as(pointer), 0) == 0
        worst = max(worst, float(np.max(np.abs(out - theirs[k])) / np.max(np.abs(theirs[k]))))
    print(f"compiled vs CasADi: {worst:.1e}")
    assert worst < 1e-12
