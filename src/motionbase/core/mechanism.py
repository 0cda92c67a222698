"""A parallel mechanism's description: a URDF and the ``[mechanism]`` table of a parameter file.

The exchange format of docs/mechanisms.md (issue 33): the URDF gives the links (with their inertia)
and the joints as a tree rooted at the base link; the parameter file names the moving platform,
its coordinates, the actuated joints and the closures that shut the loops (a point of one link
held to a point of another: a ball joint). :func:`load` parses both (the URDF with yourdfpy,
imported only here: it brings trimesh) and checks the description; a bad one raises
:class:`MechanismError`, one line naming the file and the element.

The checks that need kinematics (the neutral pose closes, the closures and the coordinates
determine every joint there, the actuator Jacobian is well conditioned over the declared
workspace) run on the tree kinematics below, written once over an :class:`Algebra`: NumPy here,
CasADi in ``model/mechanism.py``, which derives the dynamics from the same functions.

Frames (docs/conventions.md §2): the base link's frame is the base frame, x forward, y right,
z down, gravity +g along z; the coordinates are the platform link's frame in it, position in m
and R = Rz(yaw) Ry(pitch) Rx(roll); x = 0 is the neutral pose.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np

from motionbase.core.files import read_text
from motionbase.core.params import (
    SCALED_CONDITION,
    WORKSPACE_CONDITION,
    ParameterError,
    _check_value,
    _nearest,
    _read_toml,
    _short,
)

COORDINATES = ("x", "y", "z", "roll", "pitch", "yaw")  # the platform's pose, in this order of names
TRANSLATIONS = ("x", "y", "z")
WORKSPACE_ALIASES = {"heave": "z"}  # the paper's [workspace] names (roll and pitch are the same)
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating")
MECHANISM_KEYS = ("urdf", "platform", "coordinates", "actuated", "closure")
CLOSURE_KEYS = ("link", "point", "to", "to_point")
ACTUATOR_KEYS = ("viscous", "coulomb", "coulomb_smoothing")
COULOMB_SMOOTHING = 1e-3  # m/s or rad/s: sgn(v) ~ tanh(v / v_s), the paper's *.coulomb_smoothing
NEUTRAL_TOLERANCE = 1e-12  # m: the closures' residual at which a pose counts as closed
NEWTON_ITERATIONS = 50  # of the validation's Newton solves, which converge in a handful
CONTINUATION_STEPS = 4  # steps along the path from neutral to a checked pose
MAX_URDF_BYTES = 1 << 22  # a mechanism's URDF is tens of kB; a larger one is not one
RANK_TOLERANCE = 1e-9  # singular values of the constraint Jacobian below this times the largest are zero
# a floating joint's six coordinates, in the order of its motions: translations along the parent's
# axes, then R = Rz(yaw) Ry(pitch) Rx(roll)
FLOATING: tuple[tuple[str, str, tuple[float, float, float]], ...] = (
    ("x", "prismatic", (1.0, 0.0, 0.0)),
    ("y", "prismatic", (0.0, 1.0, 0.0)),
    ("z", "prismatic", (0.0, 0.0, 1.0)),
    ("yaw", "revolute", (0.0, 0.0, 1.0)),
    ("pitch", "revolute", (0.0, 1.0, 0.0)),
    ("roll", "revolute", (1.0, 0.0, 0.0)),
)

Vector = tuple[float, float, float]
Matrix = tuple[Vector, Vector, Vector]


class MechanismError(ParameterError):
    """A mechanism's description is wrong; the message names the file and the element."""


@dataclass(frozen=True)
class Inertial:
    """A link's mass, centre of mass and inertia about it, in the link's frame (URDF ``<inertial>``)."""

    mass: float  # kg
    com: Vector  # m, link frame
    inertia: Matrix  # kg m², about the CoM, link axes


@dataclass(frozen=True)
class Link:
    """A URDF link; ``inertial`` is None for a massless link (one without ``<inertial>``)."""

    name: str
    inertial: Inertial | None


@dataclass(frozen=True)
class Limit:
    """A joint's ``<limit>``: its range (m or rad), effort (N or N m) and speed (m/s or rad/s)."""

    lower: float
    upper: float
    effort: float
    velocity: float


@dataclass(frozen=True)
class Joint:
    """A URDF joint: its child frame is the parent's moved by the origin, then by the motion along ``axis``."""

    name: str
    type: str
    parent: str
    child: str
    xyz: Vector  # origin, m, in the parent link's frame
    rotation: Matrix  # origin's rotation, from rpy: Rz(y) Ry(p) Rx(r)
    axis: Vector  # unit, in the joint's frame
    limit: Limit | None


@dataclass(frozen=True)
class Closure:
    """A ball joint closing a loop: ``point`` of ``link`` held to ``to_point`` of ``to`` (each in its link's frame)."""

    link: str
    point: Vector
    to: str
    to_point: Vector


@dataclass(frozen=True)
class Actuators:
    """Friction at each actuated joint, in ``actuated`` order: F = b q̇ + f tanh(q̇ / v_s) (eq. 6's form)."""

    viscous: tuple[float, ...]  # N s/m or N m s/rad
    coulomb: tuple[float, ...]  # N or N m
    coulomb_smoothing: float  # v_s, m/s or rad/s


@dataclass(frozen=True)
class Motion:
    """One elementary step of the kinematic tree, which makes frame ``frame`` from frame ``parent``.

    The parent frame moved by the origin (``xyz``, ``rotation``), then by the motion ``kind`` along
    ``axis`` by joint coordinate ``index``. A URDF joint is one step (a floating joint six: x, y,
    z, yaw, pitch, roll); ``kind`` "fixed" has no coordinate (index -1).
    """

    name: str  # the joint's name; a floating joint's steps are "joint.x", ..., "joint.roll"
    joint: str
    kind: str  # "fixed", "revolute" or "prismatic"
    parent: int  # frame indices; frame 0 is the base link's
    frame: int
    xyz: Vector
    rotation: Matrix
    axis: Vector
    index: int  # joint coordinate, or -1


@dataclass(frozen=True)
class Mechanism:
    """A checked description: the tree (links, joints, their motions), closures, coordinates and actuators.

    ``motions`` are in topological order (each after the motion that makes its parent frame) and number
    the joint coordinates q (``coordinate_names``); ``frames[link]`` is the frame of each link.
    """

    source: Path  # the parameter file
    urdf: Path
    name: str  # the file's stem: "hexapod"
    gravity: float
    base: str
    platform: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    motions: tuple[Motion, ...]
    frames: dict[str, int]
    closures: tuple[Closure, ...]
    coordinates: tuple[str, ...]
    actuated: tuple[str, ...]
    actuators: Actuators
    workspace: tuple[tuple[float, float], ...]  # per coordinate, in ``coordinates`` order
    neutral: tuple[float, ...]  # q at x = 0

    @property
    def n(self) -> int:
        """The number of coordinates of the platform."""
        return len(self.coordinates)

    @property
    def m(self) -> int:
        """The number of actuated joints."""
        return len(self.actuated)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """The joint coordinates q, in tree order."""
        return tuple(step.name for step in self.motions if step.index >= 0)

    @property
    def actuated_indices(self) -> tuple[int, ...]:
        """The index in q of each actuated joint."""
        names = self.coordinate_names
        return tuple(names.index(name) for name in self.actuated)

    def link(self, name: str) -> Link:
        """The link called ``name``."""
        return next(link for link in self.links if link.name == name)

    def joint(self, name: str) -> Joint:
        """The joint called ``name``."""
        return next(joint for joint in self.joints if joint.name == name)

    def limits(self) -> tuple[Limit, ...]:
        """The actuated joints' ``<limit>``, in ``actuated`` order."""
        return tuple(self.joint(name).limit for name in self.actuated)  # type: ignore[misc]

    def parameter_layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        """The run-time parameter vector's entries (key, shape): gravity, every link's inertia, friction."""
        layout: list[tuple[str, tuple[int, ...]]] = [("gravity", ())]
        for link in self.links:
            if link.inertial is not None:
                layout += [(f"{link.name}.mass", ()), (f"{link.name}.com", (3,)), (f"{link.name}.inertia", (3, 3))]
        layout += [("actuators.viscous", (self.m,)), ("actuators.coulomb", (self.m,))]
        return (*layout, ("actuators.coulomb_smoothing", ()))

    def parameter_vector(self) -> np.ndarray:
        """The flat float64 vector of ``parameter_layout`` (matrices row by row)."""
        values: list[float] = [self.gravity]
        for link in self.links:
            if link.inertial is not None:
                i = link.inertial
                values += [i.mass, *i.com, *(v for row in i.inertia for v in row)]
        a = self.actuators
        values += [*a.viscous, *a.coulomb, a.coulomb_smoothing]
        return np.array(values, dtype=np.float64)


# -- the tree's kinematics, over any algebra ---------------------------------------------------


@dataclass(frozen=True)
class Algebra:
    """The few operations the kinematics needs from NumPy or CasADi: vectors are 3x1 or (3,), ``@`` multiplies."""

    vector: Callable[[Sequence[Any]], Any]
    columns: Callable[[Sequence[Any]], Any]  # a 3x3 matrix from its three columns
    const: Callable[[Any], Any]  # a NumPy constant as the algebra's
    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]


NUMPY = Algebra(
    vector=lambda items: np.array(items, dtype=float),
    columns=lambda columns: np.stack(columns, axis=1),
    const=np.asarray,
    sin=np.sin,
    cos=np.cos,
)


def cross(a: Any, b: Any, alg: Algebra) -> Any:
    """The cross product a × b of two 3-vectors."""
    return alg.vector([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def dot(a: Any, b: Any) -> Any:
    """The scalar product of two 3-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def axis_rotation(axis: Vector, c: Any, s: Any, alg: Algebra) -> Any:
    """Rodrigues' R = c I + s [a]× + (1 − c) a aᵀ about the unit ``axis``, from c = cos q and s = sin q."""
    x, y, z = axis
    t = 1 - c
    rows = [
        [c + t * x * x, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, c + t * y * y, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, c + t * z * z],
    ]
    return alg.columns([alg.vector([rows[0][j], rows[1][j], rows[2][j]]) for j in range(3)])


@dataclass
class Frames:
    """Every frame's rotation and origin in the base frame, and each moving step's axis in it."""

    rotations: list[Any]
    origins: list[Any]
    axes: dict[int, Any]  # coordinate index -> the axis in the base frame


def joint_trig(mech: Mechanism, q: Sequence[Any] | np.ndarray, alg: Algebra) -> list[Any]:
    """Per coordinate: (cos q, sin q) for a revolute one, q itself for a prismatic one."""
    kinds = {step.index: step.kind for step in mech.motions if step.index >= 0}
    return [(alg.cos(q[i]), alg.sin(q[i])) if kinds[i] == "revolute" else q[i] for i in range(len(q))]


def frames(mech: Mechanism, values: Sequence[Any], alg: Algebra) -> Frames:
    """The tree's frames at the joint values ``values`` (as :func:`joint_trig` gives them)."""
    n_frames = 1 + len(mech.motions)
    rotations: list[Any] = [None] * n_frames
    origins: list[Any] = [None] * n_frames
    rotations[0], origins[0] = alg.const(np.eye(3)), alg.vector([0.0, 0.0, 0.0])
    axes = {}
    for step in mech.motions:
        R_in, p_in = rotations[step.parent], origins[step.parent]
        R = R_in @ alg.const(np.array(step.rotation))
        p = p_in + R_in @ alg.const(np.array(step.xyz))
        if step.kind != "fixed":
            axis = R @ alg.const(np.array(step.axis))
            axes[step.index] = axis
            if step.kind == "revolute":
                c, s = values[step.index]
                R = R @ axis_rotation(step.axis, c, s, alg)
            else:
                p = p + axis * values[step.index]
        rotations[step.frame], origins[step.frame] = R, p
    return Frames(rotations, origins, axes)


def ancestors(mech: Mechanism) -> list[list[Motion]]:
    """Per frame: the moving steps on its path from the base, base first."""
    chains: list[list[Motion]] = [[] for _ in range(1 + len(mech.motions))]
    for step in mech.motions:
        chains[step.frame] = chains[step.parent] + ([step] if step.kind != "fixed" else [])
    return chains


def point_jacobian(mech: Mechanism, f: Frames, frame: int, point_w: Any, alg: Algebra) -> dict[int, Any]:
    """∂(point)/∂q_i per coordinate on the frame's path: a × (point − anchor) for a revolute, a for a prismatic."""
    columns = {}
    for step in ancestors(mech)[frame]:
        axis = f.axes[step.index]
        if step.kind == "revolute":
            columns[step.index] = cross(axis, point_w - f.origins[step.frame], alg)
        else:
            columns[step.index] = axis
    return columns


def angular_jacobian(mech: Mechanism, f: Frames, frame: int) -> dict[int, Any]:
    """∂ω/∂q̇_i of a frame, per revolute coordinate on its path: the axis in the base frame."""
    return {step.index: f.axes[step.index] for step in ancestors(mech)[frame] if step.kind == "revolute"}


def closure_points(mech: Mechanism, f: Frames, closure: Closure, alg: Algebra) -> tuple[Any, Any]:
    """The two points a closure holds together, in the base frame."""
    a, b = mech.frames[closure.link], mech.frames[closure.to]
    u = f.origins[a] + f.rotations[a] @ alg.const(np.array(closure.point))
    w = f.origins[b] + f.rotations[b] @ alg.const(np.array(closure.to_point))
    return u, w


# -- numerical kinematics for the checks -------------------------------------------------------


def euler_angles(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def euler_rate_map(rpy: np.ndarray) -> np.ndarray:
    """E with ω = E [roll, pitch, yaw]˙ (base frame) for R = Rz(yaw) Ry(pitch) Rx(roll)."""
    roll, pitch, yaw = rpy
    cz, sz, cy, sy = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    return np.array([[cz * cy, -sz, 0.0], [sz * cy, cz, 0.0], [-sy, 0.0, 1.0]])


def constraints(mech: Mechanism, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Φ(q) (the closures, 3 rows each) and the platform's coordinates χ(q), with their Jacobians.

    Returns ([Φ; χ], [Φ_q; χ_q]): the system Ψ(q, x) = [Φ(q); χ(q) − x] = 0 that determines q from x.
    """
    f = frames(mech, joint_trig(mech, q, NUMPY), NUMPY)
    N = len(q)
    rows, jacobian = [], []
    for closure in mech.closures:
        u, w = closure_points(mech, f, closure, NUMPY)
        block = np.zeros((3, N))
        for i, column in point_jacobian(mech, f, mech.frames[closure.link], u, NUMPY).items():
            block[:, i] += column
        for i, column in point_jacobian(mech, f, mech.frames[closure.to], w, NUMPY).items():
            block[:, i] -= column
        rows.append(u - w)
        jacobian.append(block)
    top = mech.frames[mech.platform]
    position = np.zeros((3, N))
    for i, column in point_jacobian(mech, f, top, f.origins[top], NUMPY).items():
        position[:, i] = column
    omega = np.zeros((3, N))
    for i, column in angular_jacobian(mech, f, top).items():
        omega[:, i] = column
    rpy = euler_angles(f.rotations[top])
    pose = dict(zip(COORDINATES, [*f.origins[top], *rpy]))
    pose_jacobian = dict(zip(COORDINATES, [*position, *np.linalg.solve(euler_rate_map(rpy), omega)]))
    rows.append(np.array([pose[c] for c in mech.coordinates]))
    jacobian.append(np.array([pose_jacobian[c] for c in mech.coordinates]).reshape(mech.n, N))
    return np.concatenate(rows), np.concatenate(jacobian)


def solve_pose(mech: Mechanism, x: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, float]:
    """Q with Ψ(q, x) = 0 by Newton from ``guess``; returns q and the residual max |Ψ|."""
    q = np.array(guess, dtype=float)
    target = np.concatenate([np.zeros(3 * len(mech.closures)), x])
    residual = math.inf
    for _ in range(NEWTON_ITERATIONS):
        value, jacobian = constraints(mech, q)
        error = value - target
        residual = float(np.max(np.abs(error)))
        if residual < NEUTRAL_TOLERANCE:
            break
        q = q - np.linalg.lstsq(jacobian, error, rcond=None)[0]
    return q, residual


def reach(mech: Mechanism, x: np.ndarray, steps: int = CONTINUATION_STEPS) -> tuple[np.ndarray, float]:
    """Q at ``x`` on the neutral pose's branch: Newton along the straight path from x = 0, in ``steps`` steps.

    From neutral straight to a far corner Newton may land on another assembly of the loops (a crank
    flipped over its rod) or not converge; each step's start is the last one's solution.
    """
    q, residual = np.array(mech.neutral), 0.0
    for k in range(1, steps + 1):
        q, residual = solve_pose(mech, x * k / steps, q)
        if not residual < NEUTRAL_TOLERANCE:
            break
    return q, residual


def actuator_jacobian(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """J with q̇_a = J ẋ at a closed pose q: G = Ψ_q⁻¹ [0; I] (implicit function theorem), its actuated rows."""
    _, jacobian = constraints(mech, q)
    rhs = np.zeros((jacobian.shape[0], mech.n))
    rhs[-mech.n :] = np.eye(mech.n)
    G = np.linalg.solve(jacobian, rhs)
    return G[list(mech.actuated_indices)]


# -- parsing -----------------------------------------------------------------------------------


def load(path: str | Path) -> Mechanism:
    """Read a mechanism's parameter file and its URDF, and check them.

    Parameters
    ----------
    path : str or Path
        A TOML file with ``gravity``, ``[mechanism]``, ``[actuators]`` and ``[workspace]``
        (docs/mechanisms.md); its other tables are left to the rest of the toolchain.

    Returns
    -------
    Mechanism
        The frozen description, its neutral pose solved.

    Raises
    ------
    MechanismError
        One line naming the file and the element that is wrong.
    """
    path = Path(path)
    data = _read_toml(path)
    try:
        return _build(path, data)
    except MechanismError as error:
        raise MechanismError(f"{path}: {error}") from None
    except ParameterError as error:  # a value's check (_check_value) names the key only
        raise MechanismError(f"{path}: {error}") from None


def _build(path: Path, data: dict[str, Any]) -> Mechanism:
    table = _table(data, "mechanism")
    _unknown("mechanism", table, MECHANISM_KEYS)
    for key in MECHANISM_KEYS:
        if key not in table:
            raise MechanismError(f"mechanism.{key}: missing")
    urdf_name = table["urdf"]
    if not isinstance(urdf_name, str) or not urdf_name:
        raise MechanismError(f"mechanism.urdf: must be a path to a URDF file, got {_short(urdf_name)}")
    urdf = path.parent / urdf_name
    links, joints = _read_urdf(urdf)
    where = urdf.name
    link_names = [link.name for link in links]
    joint_names = [joint.name for joint in joints]

    base, motions, frame_of = _tree(links, joints, where)
    platform = _name_of(table["platform"], link_names, "mechanism.platform", "link", where)
    if platform == base:
        raise MechanismError(f"mechanism.platform: {platform!r} is the base link of {where}, which does not move")

    coordinates = _names(table["coordinates"], "mechanism.coordinates")
    for k, name in enumerate(coordinates):
        if name not in COORDINATES:
            raise MechanismError(
                f"mechanism.coordinates[{k}]: {name!r} is not a coordinate{_nearest(name, COORDINATES)}; "
                f"coordinates: {', '.join(COORDINATES)}"
            )
    actuated = _names(table["actuated"], "mechanism.actuated")
    by_name = {joint.name: joint for joint in joints}
    for k, name in enumerate(actuated):
        _name_of(name, joint_names, f"mechanism.actuated[{k}]", "joint", where)
        joint = by_name[name]
        if joint.type not in ("revolute", "continuous", "prismatic"):
            raise MechanismError(
                f"mechanism.actuated[{k}]: joint {name!r} of {where} is {joint.type}; an actuated joint is "
                "revolute or prismatic"
            )
        if joint.limit is None:
            raise MechanismError(
                f"mechanism.actuated[{k}]: joint {name!r} of {where} has no <limit>: its range, effort and "
                "velocity are the actuator's"
            )
    if len(actuated) != len(coordinates):
        raise MechanismError(
            f"mechanism.actuated: {len(actuated)} actuated joints for {len(coordinates)} coordinates; this "
            "toolchain takes as many actuators as coordinates (not redundant, not underactuated)"
        )

    closures = _closures(table["closure"], link_names, where)
    actuators = _actuators(data, len(actuated))
    workspace = _workspace(data, coordinates)
    gravity = _check_value("gravity", data["gravity"], "positive") if "gravity" in data else None
    if gravity is None:
        raise MechanismError("gravity: missing (m/s², along +z: the base frame's z points down)")

    platform_link = next(link for link in links if link.name == platform)
    if platform_link.inertial is None or platform_link.inertial.mass <= 0:
        raise MechanismError(
            f"mechanism.platform: link {platform!r} of {where} has no mass (<inertial>); the platform carries "
            "the payload, and its dynamics need its mass and inertia"
        )
    if np.linalg.eigvalsh(np.array(platform_link.inertial.inertia)).min() <= 0:
        raise MechanismError(
            f"mechanism.platform: link {platform!r} of {where} has an inertia that is not positive definite"
        )

    mech = Mechanism(
        source=path,
        urdf=urdf,
        name=path.stem,
        gravity=gravity,
        base=base,
        platform=platform,
        links=links,
        joints=joints,
        motions=motions,
        frames=frame_of,
        closures=closures,
        coordinates=coordinates,
        actuated=actuated,
        actuators=actuators,
        workspace=workspace,
        neutral=(),
    )
    neutral = _neutral(mech)
    mech = Mechanism(**{**mech.__dict__, "neutral": tuple(float(v) for v in neutral)})
    _check_workspace(mech)
    return mech


def _table(data: dict[str, Any], name: str) -> dict[str, Any]:
    if name not in data:
        raise MechanismError(f"[{name}]: missing")
    table = data[name]
    if not isinstance(table, dict):
        raise MechanismError(f"{name}: must be a table [{name}], got {_short(table)}")
    return table


def _unknown(prefix: str, table: dict[str, Any], allowed: Sequence[str]) -> None:
    for key in table:
        if key not in allowed:
            raise MechanismError(f"{prefix}.{key}: unknown key{_nearest(key, allowed)}")


def _names(value: Any, key: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise MechanismError(f"{key}: must be a list of names, got {_short(value)}")
    for k, name in enumerate(value):
        if name in value[:k]:
            raise MechanismError(f"{key}[{k}]: {name!r} is named twice")
    return tuple(value)


def _name_of(value: Any, names: list[str], key: str, kind: str, where: str) -> str:
    if not isinstance(value, str) or value not in names:
        hint = _nearest(value, names) if isinstance(value, str) else ""
        raise MechanismError(f"{key}: {_short(value)} is not a {kind} of {where}{hint}")
    return value


def _read_urdf(urdf: Path) -> tuple[tuple[Link, ...], tuple[Joint, ...]]:
    """The links and joints of a URDF file, parsed by yourdfpy (meshes not loaded)."""
    import yourdfpy  # brings trimesh: only when a description is read

    if not urdf.is_file():
        raise MechanismError(f"mechanism.urdf: no file {urdf}")
    try:  # yourdfpy recovers from broken XML (and logs it): a truncated file must not pass for a URDF
        ElementTree.fromstring(read_text(urdf, MAX_URDF_BYTES))
        parsed = yourdfpy.URDF.load(str(urdf), build_scene_graph=False, load_meshes=False)
    except OSError as error:
        raise MechanismError(f"mechanism.urdf: cannot read {urdf}: {error.strerror}") from None
    except Exception as error:  # the XML parser's and yourdfpy's errors: any is a file that is not a URDF
        raise MechanismError(
            f"mechanism.urdf: {urdf.name} is not a valid URDF: {' '.join(str(error).split())}"
        ) from None
    problems: list[Any] = []

    def collect(errors: list[Any]) -> bool:
        problems.extend(errors)
        return not errors

    if not parsed.validate(collect):
        raise MechanismError(f"mechanism.urdf: {urdf.name} is not a valid URDF: {' '.join(str(problems[0]).split())}")
    robot = parsed.robot
    links = []
    for link in robot.links:
        inertial = link.inertial
        if inertial is None or inertial.mass is None:
            links.append(Link(link.name, None))
            continue
        origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, dtype=float)
        R = origin[:3, :3]
        inertia = R @ np.asarray(inertial.inertia, dtype=float) @ R.T  # the URDF's inertial frame to link axes
        mass = float(inertial.mass)
        if not (math.isfinite(mass) and mass >= 0) or not np.all(np.isfinite(inertia)):
            raise MechanismError(f"link {link.name!r} of {urdf.name}: <inertial> must be finite, mass >= 0")
        principal = np.linalg.eigvalsh((inertia + inertia.T) / 2)
        if principal.min() < -1e-12 * max(1.0, principal.max()) or any(
            principal[i] > principal[(i + 1) % 3] + principal[(i + 2) % 3] + 1e-9 * principal.max() for i in range(3)
        ):
            raise MechanismError(
                f"link {link.name!r} of {urdf.name}: <inertia> is not a rigid body's (principal moments "
                f"{np.round(principal, 6).tolist()} must be >= 0 and obey the triangle inequality)"
            )
        links.append(Link(link.name, Inertial(mass, _vec(origin[:3, 3]), _mat(inertia))))
    joints = []
    for joint in robot.joints:
        if joint.type not in JOINT_TYPES:
            raise MechanismError(
                f"joint {joint.name!r} of {urdf.name}: type {joint.type!r} is not one of {', '.join(JOINT_TYPES)}"
            )
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
        axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, dtype=float)
        if joint.type in ("revolute", "continuous", "prismatic"):
            length = float(np.linalg.norm(axis))
            if not length > 0:
                raise MechanismError(f"joint {joint.name!r} of {urdf.name}: <axis> is zero")
            axis = axis / length
        limit = None
        if joint.limit is not None and joint.type in ("revolute", "prismatic"):
            limit = _limit(joint.name, joint.limit, urdf.name)
        joints.append(
            Joint(
                joint.name,
                "revolute" if joint.type == "continuous" else joint.type,
                joint.parent,
                joint.child,
                _vec(origin[:3, 3]),
                _mat(origin[:3, :3]),
                _vec(axis),
                limit,
            )
        )
    return tuple(links), tuple(joints)


def _limit(name: str, limit: Any, where: str) -> Limit:
    values = [limit.lower, limit.upper, limit.effort, limit.velocity]
    if any(v is None for v in values):
        raise MechanismError(f"joint {name!r} of {where}: <limit> needs lower, upper, effort and velocity")
    lower, upper, effort, velocity = (float(v) for v in values)
    if not (math.isfinite(lower) and math.isfinite(upper) and lower < upper):
        raise MechanismError(f"joint {name!r} of {where}: <limit> lower {lower:g} must be below upper {upper:g}")
    if not (effort > 0 and velocity > 0):
        raise MechanismError(f"joint {name!r} of {where}: <limit> effort and velocity must be > 0")
    return Limit(lower, upper, effort, velocity)


def _vec(v: Any) -> Vector:
    return (float(v[0]), float(v[1]), float(v[2]))


def _mat(m: Any) -> Matrix:
    return (_vec(m[0]), _vec(m[1]), _vec(m[2]))


def _tree(
    links: tuple[Link, ...], joints: tuple[Joint, ...], where: str
) -> tuple[str, tuple[Motion, ...], dict[str, int]]:
    """The base link, the motions in topological order and each link's frame; the URDF must be a tree."""
    names = [link.name for link in links]
    parent_of: dict[str, Joint] = {}
    for joint in joints:
        for end in (joint.parent, joint.child):
            if end not in names:
                raise MechanismError(f"joint {joint.name!r} of {where}: no link {end!r}{_nearest(end, names)}")
        if joint.child in parent_of:
            raise MechanismError(
                f"joint {joint.name!r} of {where}: link {joint.child!r} already has a parent joint "
                f"({parent_of[joint.child].name!r}); a URDF is a tree, loops close in [[mechanism.closure]]"
            )
        parent_of[joint.child] = joint
    roots = [name for name in names if name not in parent_of]
    if len(roots) != 1:
        raise MechanismError(f"{where}: the links form {len(roots)} trees ({', '.join(roots) or 'a cycle'}), not one")
    base = roots[0]
    motions: list[Motion] = []
    frame_of = {base: 0}
    index = 0
    todo = [base]
    while todo:  # breadth first, each link's joints in file order: the order of q is the file's
        link = todo.pop(0)
        for joint in (j for j in joints if j.parent == link):
            parent = frame_of[link]
            steps: list[tuple[str, str, tuple[float, ...]]]
            if joint.type == "floating":
                steps = [(f"{joint.name}.{c}", kind, axis) for c, kind, axis in FLOATING]
            else:
                steps = [(joint.name, joint.type, joint.axis)]
            for k, (name, kind, axis) in enumerate(steps):
                first = k == 0
                frame = 1 + len(motions)
                motions.append(
                    Motion(
                        name=name,
                        joint=joint.name,
                        kind=kind,
                        parent=parent,
                        frame=frame,
                        xyz=joint.xyz if first else (0.0, 0.0, 0.0),
                        rotation=joint.rotation if first else _mat(np.eye(3)),
                        axis=_vec(axis),
                        index=-1 if kind == "fixed" else index,
                    )
                )
                index += kind != "fixed"
                parent = frame
            frame_of[joint.child] = parent
            todo.append(joint.child)
    return base, tuple(motions), frame_of


def _closures(value: Any, link_names: list[str], where: str) -> tuple[Closure, ...]:
    if not isinstance(value, list) or not all(isinstance(c, dict) for c in value):
        raise MechanismError("mechanism.closure: must be [[mechanism.closure]] tables")
    closures = []
    for k, table in enumerate(value):
        key = f"mechanism.closure[{k}]"
        _unknown(key, table, CLOSURE_KEYS)
        for name in CLOSURE_KEYS:
            if name not in table:
                raise MechanismError(f"{key}.{name}: missing")
        link = _name_of(table["link"], link_names, f"{key}.link", "link", where)
        to = _name_of(table["to"], link_names, f"{key}.to", "link", where)
        if link == to:
            raise MechanismError(f"{key}: link and to are both {link!r}; a closure joins two links")
        point = _check_value(f"{key}.point", table["point"], "vector")
        to_point = _check_value(f"{key}.to_point", table["to_point"], "vector")
        closures.append(Closure(link, point, to, to_point))
    return tuple(closures)


def _actuators(data: dict[str, Any], m: int) -> Actuators:
    table = _table(data, "actuators")
    _unknown("actuators", table, ACTUATOR_KEYS)
    values = {}
    for key in ("viscous", "coulomb"):
        if key not in table:
            raise MechanismError(f"actuators.{key}: missing (a number for all actuated joints, or one each)")
        value = table[key]
        items = value if isinstance(value, list) else [value] * m
        if len(items) != m:
            raise MechanismError(f"actuators.{key}: {len(items)} values for {m} actuated joints")
        values[key] = tuple(_check_value(f"actuators.{key}[{k}]", v, "nonnegative") for k, v in enumerate(items))
    smoothing = _check_value(
        "actuators.coulomb_smoothing", table.get("coulomb_smoothing", COULOMB_SMOOTHING), "positive"
    )
    return Actuators(values["viscous"], values["coulomb"], smoothing)


def _workspace(data: dict[str, Any], coordinates: tuple[str, ...]) -> tuple[tuple[float, float], ...]:
    table = _table(data, "workspace")
    ranges: dict[str, tuple[float, float]] = {}
    for key, value in table.items():
        name = WORKSPACE_ALIASES.get(key, key)
        if name not in coordinates:
            raise MechanismError(
                f"workspace.{key}: not one of the coordinates{_nearest(key, coordinates)} ({', '.join(coordinates)})"
            )
        if name in ranges:
            raise MechanismError(f"workspace.{key}: {name} is given twice")
        ranges[name] = _check_value(f"workspace.{key}", value, "range")
    for name in coordinates:
        if name not in ranges:
            raise MechanismError(f"workspace.{name}: missing (a range [low, high] per coordinate)")
    return tuple(ranges[name] for name in coordinates)


# -- the checks on the kinematics --------------------------------------------------------------


def _neutral(mech: Mechanism) -> np.ndarray:
    """Q at x = 0 by Newton from q = 0; the closures and the coordinates must determine it."""
    N = len(mech.coordinate_names)
    rows = 3 * len(mech.closures) + mech.n
    if rows != N:
        many = "few" if rows < N else "many"
        raise MechanismError(
            f"mechanism.closure: {len(mech.closures)} closures (3 equations each) and {mech.n} coordinates give "
            f"{rows} equations for the {N} joint coordinates of {mech.urdf.name}: too {many} to determine them"
        )
    q, residual = solve_pose(mech, np.zeros(mech.n), np.zeros(N))
    value, jacobian = constraints(mech, q)
    if not residual < NEUTRAL_TOLERANCE:
        worst = int(np.argmax(np.abs(value[: 3 * len(mech.closures)]))) // 3 if mech.closures else 0
        raise MechanismError(
            f"mechanism.closure[{worst}]: the loops do not close at the neutral pose x = 0 (residual "
            f"{residual:.3g} m after Newton from the URDF's zero): check its point and to_point"
        )
    singular = np.linalg.svd(jacobian, compute_uv=False)
    rank = int(np.sum(singular > RANK_TOLERANCE * singular[0]))
    if rank < N:
        free = np.linalg.svd(jacobian)[2][-1]
        names = [mech.coordinate_names[i] for i in np.argsort(-np.abs(free))[:3] if abs(free[i]) > 1e-6]
        raise MechanismError(
            f"mechanism.closure: the closures and the coordinates {', '.join(mech.coordinates)} leave "
            f"{N - rank} of the {N} joint coordinates of {mech.urdf.name} undetermined at the neutral pose "
            f"(rank {rank} of the constraint Jacobian); free: {', '.join(names)}"
        )
    return q


def workspace_poses(mech: Mechanism) -> np.ndarray:
    """The poses the checks visit: every corner of the declared box, the centre of each face, neutral."""
    low, high = (np.array([r[k] for r in mech.workspace]) for k in (0, 1))
    corners = np.array(list(itertools.product(*zip(low, high))))
    faces = [np.where(np.arange(mech.n) == i, bound[i], 0.0) for i in range(mech.n) for bound in (low, high)]
    return np.vstack([np.zeros((1, mech.n)), faces, corners])


def scales(mech: Mechanism) -> tuple[np.ndarray, np.ndarray]:
    """Row and column scales that make J dimensionless: rotations as arcs, cranks as their arms.

    A rotation's column is divided by the platform's radius (the mean distance of its closure
    points from its origin); a revolute actuator's row times its arm at neutral: the distance
    from its axis to the next joint of its leg (a crank's length), or to the closure point. Then
    J relates metres to metres, and its condition number says how far the joints are from a
    singular layout, whatever the units.
    """
    f = frames(mech, joint_trig(mech, mech.neutral, NUMPY), NUMPY)
    top = mech.frames[mech.platform]
    radii = [float(np.linalg.norm(closure_points(mech, f, c, NUMPY)[1] - f.origins[top])) for c in mech.closures]
    radius = float(np.mean(radii)) if radii and np.mean(radii) > 0 else 1.0
    columns = np.array([1.0 if c in TRANSLATIONS else 1.0 / radius for c in mech.coordinates])
    rows = np.ones(mech.m)
    steps = {step.name: step for step in mech.motions}
    chains = ancestors(mech)
    for k, name in enumerate(mech.actuated):
        step = steps[name]
        if step.kind != "revolute":
            continue
        axis, anchor = f.axes[step.index], f.origins[step.frame]
        arms = []
        for closure in mech.closures:
            chain = chains[mech.frames[closure.link]]
            if step not in chain:
                continue
            after = chain[chain.index(step) + 1 :]  # the joint the arm carries, else the closure point
            r = (f.origins[after[0].frame] if after else closure_points(mech, f, closure, NUMPY)[0]) - anchor
            arms.append(float(np.linalg.norm(r - axis * (axis @ r))))
        rows[k] = max(arms) if arms and max(arms) > 0 else 1.0
    return rows, columns


def _check_workspace(mech: Mechanism) -> None:
    """Every checked pose closes within the actuators' ranges, with J far from singular."""
    rows, columns = scales(mech)
    limits = mech.limits()
    for x in workspace_poses(mech):
        pose = ", ".join(mech.coordinates) + " = " + str(np.round(x, 4).tolist())
        q, residual = reach(mech, x)
        if not residual < NEUTRAL_TOLERANCE:
            raise MechanismError(f"workspace: the pose {pose} cannot be reached: the loops do not close there")
        for name, i, limit in zip(mech.actuated, mech.actuated_indices, limits):
            if not limit.lower <= q[i] <= limit.upper:
                raise MechanismError(
                    f"workspace: the pose {pose} needs {name} = {q[i]:.4g}, outside its <limit> "
                    f"[{limit.lower:g}, {limit.upper:g}] in {mech.urdf.name}"
                )
        J = actuator_jacobian(mech, q)
        with np.errstate(all="ignore"):
            plain = float(np.linalg.cond(J))
            scaled = float(np.linalg.cond(rows[:, None] * J * columns[None, :]))
        if not plain < WORKSPACE_CONDITION or not scaled < SCALED_CONDITION:
            raise MechanismError(
                f"mechanism.actuated: the actuator Jacobian J (q̇_a = J ẋ) is ill-conditioned in the workspace, at "
                f"{pose} (condition {plain:.3g}, {scaled:.3g} with rotations as arcs; the limits are "
                f"{WORKSPACE_CONDITION:g} and {SCALED_CONDITION:g})"
            )
