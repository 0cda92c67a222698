"""Platform parameters: nested frozen dataclasses mirroring the TOML schema of docs/conventions.md §5.

Every field documents its symbol, unit and source (the paper's equation or appendix, or
"chosen" with the reason). Construction validates: a wrong type, shape, a NaN, or a
non-physical value raises :class:`ParameterError` naming the key (and the file, when the
values came from one).
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
import reprlib
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar, dataclass_transform

import numpy as np

from motionbase.core import files
from motionbase.core.axes import POSE_NAMES

Vector = tuple[float, float, float]
Matrix = tuple[Vector, Vector, Vector]
Range = tuple[float, float]


class ParameterError(ValueError):
    """A parameter file or value is wrong; the message names the key and the file."""


def param(symbol: str, unit: str, source: str, kind: str = "positive") -> Any:
    """A documented field; ``kind``, one of :data:`KINDS`, is the physical range the value must lie in."""
    _known_kind(kind)  # a misspelt kind would validate nothing: fail where the field is declared
    return field(metadata={"symbol": symbol, "unit": unit, "source": source, "kind": kind})


@dataclass_transform(frozen_default=True, field_specifiers=(field, param))
def section(cls: type) -> type:
    """A frozen dataclass whose fields are declared with :func:`param`."""
    return dataclass(frozen=True)(cls)


# kinds of values: how each is checked
KINDS = {
    "positive": "> 0",
    "nonnegative": ">= 0",
    "real": "finite",
    "limit": "> 0, or inf for none",
    "count": "integer >= 1",
    "vector": "3 finite numbers",
    "matrix": "3x3 finite numbers",
    "spd": "3x3 symmetric positive definite",
    "range": "[low, high] with low < 0 < high",
    "phases": "3 finite numbers",
    "positive_vector": "3 numbers > 0",
    "stop_action": '"park" or "hold"',
}
STOP_ACTIONS = ("park", "hold")


def _known_kind(kind: str) -> None:
    """Kinds are a closed set: an unknown one is a programming error, not a user's."""
    if kind not in KINDS:
        raise LookupError(f"unknown parameter kind {kind!r}{_nearest(kind, KINDS)}; kinds: {', '.join(KINDS)}")


def _shape_of(kind: str) -> tuple[int, ...]:
    return {
        "vector": (3,),
        "phases": (3,),
        "positive_vector": (3,),
        "matrix": (3, 3),
        "spd": (3, 3),
        "range": (2,),
    }.get(kind, ())


class _Section:
    """Common checks of one TOML table; subclasses are frozen dataclasses."""

    section: ClassVar[str]

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            key = f"{self.section}.{f.name}" if self.section else f.name
            object.__setattr__(self, f.name, _check_value(key, getattr(self, f.name), f.metadata["kind"]))


def _check_value(key: str, value: Any, kind: str) -> Any:
    """Validate one value against its kind; return it as floats and tuples."""
    _known_kind(kind)
    shape = _shape_of(kind)
    if isinstance(value, np.ndarray):  # from the API: checked as the lists a file would hold
        value = value.tolist()
    if kind == "stop_action":
        if not isinstance(value, str) or value not in STOP_ACTIONS:
            raise ParameterError(f"{key}: must be {KINDS[kind]}, got {_short(value)}")
        return value
    if kind == "count":
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ParameterError(f"{key}: must be an integer >= 1, got {_short(value)}")
        if value > MAX_COUNT:
            raise ParameterError(f"{key}: must be at most {MAX_COUNT}, got {_short(value)}")
        return value
    if _depth(value) > len(shape):
        raise ParameterError(f"{key}: must be {_wanted(shape)}, got lists nested deeper: {_short(value)}")
    if _has_non_number(value):
        raise ParameterError(f"{key}: must be {'a number' if shape == () else 'numbers'}, got {_short(value)}")
    try:
        array = np.asarray(value, dtype=np.float64)
    except OverflowError:
        raise ParameterError(f"{key}: an integer too large for a float: {_short(value)}") from None
    except (TypeError, ValueError):
        raise ParameterError(f"{key}: must be {KINDS[kind]}, got {_short(value)}") from None
    if array.shape != shape:
        raise ParameterError(f"{key}: must be {_wanted(shape)}, got shape {array.shape}: {_short(value)}")
    if np.isnan(array).any() or (kind != "limit" and np.isinf(array).any()):
        raise ParameterError(f"{key}: must be finite, got {_short(value)}")
    if kind in ("positive", "positive_vector") and not np.all(array > 0):
        raise ParameterError(f"{key}: must be > 0, got {_short(value)}")
    if kind == "nonnegative" and not array >= 0:
        raise ParameterError(f"{key}: must be >= 0, got {_short(value)}")
    if kind == "limit" and not array > 0:
        raise ParameterError(f"{key}: must be > 0 (inf for no limit), got {_short(value)}")
    finite = array[np.isfinite(array)]
    if np.any(np.abs(finite) > MAX_MAGNITUDE):
        raise ParameterError(f"{key}: must be at most {MAX_MAGNITUDE:g} in magnitude (SI units), got {_short(value)}")
    if kind in ("positive", "positive_vector") and np.any(array < MIN_POSITIVE):
        raise ParameterError(f"{key}: must be at least {MIN_POSITIVE:g} (SI units), got {_short(value)}")
    if kind == "range" and not array[0] < 0 < array[1]:
        raise ParameterError(f"{key}: must be [low, high] with low < 0 < high, got {_short(value)}")
    if kind == "spd":
        if not np.allclose(array, array.T, rtol=1e-12, atol=0):
            raise ParameterError(f"{key}: must be symmetric, got {_short(value)}")
        if np.linalg.eigvalsh(array).min() <= 0:
            raise ParameterError(f"{key}: must be positive definite, got {_short(value)}")
    if shape == ():
        return float(array)
    if len(shape) == 1:
        return tuple(float(v) for v in array)
    return tuple(tuple(float(v) for v in row) for row in array)


# bounds every value of a platform lies in (SI units): beyond them a value is a typo or an attack,
# and the kernels overflow (a 1e200 rad/s natural frequency, a 1e308 kg payload)
MAX_MAGNITUDE = 1e9
MIN_POSITIVE = 1e-9
MAX_COUNT = 10_000  # integrator substeps per control period: 1 is the paper's, 10,000 is 1 MHz at 100 Hz
MAX_NESTING = 8  # a TOML value nested deeper is not a platform's (and recursion must not blow up)
MAX_REPR = 80  # characters of a bad value quoted in an error message


def _wanted(shape: tuple[int, ...]) -> str:
    return "a number" if shape == () else f"shape {shape}"


def _short(value: Any) -> str:
    """A bad value for an error message: its repr, cut to ``MAX_REPR`` characters."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"an integer of {len(str(abs(value)))} digits"
    shortened = reprlib.Repr()
    shortened.maxlevel, shortened.maxlist, shortened.maxtuple = 3, 6, 6
    shortened.maxstring = shortened.maxother = shortened.maxlong = 40
    try:
        text = shortened.repr(value)
    except (RecursionError, ValueError):
        text = f"<{type(value).__name__}>"
    return text if len(text) <= MAX_REPR else text[: MAX_REPR - 3] + "..."


def _depth(value: Any) -> int:
    """How deep lists and tuples nest in ``value`` (0 for a scalar), without recursion."""
    depth, level = 0, [value]
    while depth <= MAX_NESTING:
        nested = [item for item in level if isinstance(item, (list, tuple))]
        if not nested:
            break
        depth += 1
        level = [v for item in nested for v in item]
    return depth


def _has_non_number(value: Any) -> bool:
    """Booleans and strings convert to floats in NumPy; in a parameter file they are mistakes."""
    if isinstance(value, (bool, str)):
        return True
    if isinstance(value, (list, tuple)):
        return any(_has_non_number(v) for v in value)
    return False


@section
class Payload(_Section):
    """The payload: cockpit, pilot and deck as one rigid body (Appendix B)."""

    section: ClassVar[str] = "payload"
    mass: float = param("m", "kg", "Appendix B")
    inertia: Matrix = param("I_c^m", "kg m^2", "Appendix B; about the CoM, deck axes", "spd")
    com_offset: Vector = param("d^m", "m", "Appendix B; from p to the CoM, deck axes", "vector")


@section
class Geometry(_Section):
    """Joint positions and leg strokes (docs/conventions.md §2)."""

    section: ClassVar[str] = "geometry"
    platform_joints: Matrix = param("a_i^m", "m", "Appendix B; deck joints, one row per leg", "matrix")
    base_joints: Matrix = param("b_i", "m", "chosen: below the deck joints, legs vertical at neutral", "matrix")
    leg_length_min: float = param("l_min", "m", "chosen: retracted length = stroke + 0.2 m")
    leg_length_max: float = param("l_max", "m", "chosen: 1.4 m stroke covers the workspace")


@section
class Synchronizer(_Section):
    """The scissor synchronizer, which holds p on a vertical line (Appendix A)."""

    section: ClassVar[str] = "synchronizer"
    inertia_mass: float = param("M_sync", "kg", "Appendix B; equivalent mass for inertia", "nonnegative")
    gravity_mass: float = param("m_sync", "kg", "Appendix B; equivalent mass for gravity", "nonnegative")


@section
class Pneumatic(_Section):
    """The vertical pneumatic actuator under p (A.2b)."""

    section: ClassVar[str] = "pneumatic"
    force: float = param("F_const", "N", "Appendix B (4 kN as printed; erratum 9)", "nonnegative")
    damping: float = param("b_pnum", "N s/m", "Appendix B", "nonnegative")
    coulomb: float = param("f_k0", "N", "chosen: seal friction, 1 % of the 40 kN static load", "nonnegative")
    coulomb_smoothing: float = param("v_s", "m/s", "chosen: sgn(v) ~ tanh(v/v_s) for the integrator")


@section
class Legs(_Section):
    """The three ball-screw legs: cylinder pivoting at b_i, rod sliding in it (docs/conventions.md §3)."""

    section: ClassVar[str] = "legs"
    viscous: float = param("b", "N s/m", "chosen: seals and guides of eq. 6", "nonnegative")
    coulomb: float = param("f_k0", "N", "chosen: ball-screw preload and seals of eq. 6", "nonnegative")
    coulomb_smoothing: float = param("v_s", "m/s", "chosen: sgn(v) ~ tanh(v/v_s) for the integrator")
    cylinder_mass: float = param("m_cyl", "kg", "chosen: 60 % of a leg; legs are 13 % of m", "nonnegative")
    rod_mass: float = param("m_rod", "kg", "chosen: 40 % of a leg; legs are 13 % of m", "nonnegative")
    cylinder_com: float = param("c_cyl", "m", "chosen: from b_i along n_i, motor end low", "nonnegative")
    rod_com: float = param("c_rod", "m", "chosen: from u_i along -n_i, mid-rod", "nonnegative")
    cylinder_inertia: float = param("I_cyl", "kg m^2", "chosen: slender tube m L^2/12, L = 1.6 m", "nonnegative")
    rod_inertia: float = param("I_rod", "kg m^2", "chosen: slender tube m L^2/12, L = 1.5 m", "nonnegative")


@section
class Motor(_Section):
    """The permanent-magnet DC servomotor and ball screw of each leg (eq. 7)."""

    section: ClassVar[str] = "motor"
    torque_constant: float = param("K_a", "N m/A", "Appendix B")
    resistance: float = param("R_a", "ohm", "Appendix B")
    inductance: float = param("L_a", "H", "Appendix B")
    back_emf: float = param("K_b", "V s/rad", "Appendix B")
    rotor_inertia: float = param("J_m", "kg m^2", "Appendix B", "nonnegative")
    viscous: float = param("b", "N m s/rad", "Appendix B", "nonnegative")
    screw_ratio: float = param("r", "rad/m", "Appendix B: 2 pi / 5 mm lead")


@section
class Control(_Section):
    """The model-based controller (eq. 9-13) and its derivative filter."""

    section: ClassVar[str] = "control"
    natural_frequency: float = param("omega", "rad/s", "section 4: K_p = 3364 = omega^2")
    damping_ratio: float = param("zeta", "-", "section 4: critical damping, K_d = 116 = 2 zeta omega")
    filter_hz: float = param("f_f", "Hz", "section 4 and Fig. 5: derivative filter at 100 Hz (or 200)")
    rate_hz: float = param("f_s", "Hz", "chosen: 10 kHz, 37x the electrical pole R_a/L_a (271 Hz)")


@section
class Limits(_Section):
    """Drive limits on the motor voltage and current magnitudes (inf: none)."""

    section: ClassVar[str] = "limits"
    voltage: float = param("v_max", "V", "chosen: the paper has none", "limit")
    current: float = param("i_max", "A", "chosen: the paper has none", "limit")


@section
class Simulation(_Section):
    """How the closed loop is integrated."""

    section: ClassVar[str] = "simulation"
    substeps: int = param("n", "-", "chosen: Runge–Kutta–Nyström 4 steps of the plant per control period", "count")
    record_hz: float = param("f_rec", "Hz", "chosen: rate of the written time series")


@section
class Workspace(_Section):
    """The declared workspace: poses the platform must reach with J well-conditioned."""

    section: ClassVar[str] = "workspace"
    heave: Range = param("z", "m", "chosen: the paper trajectory with 10 % margin", "range")
    roll: Range = param("phi", "rad", "chosen: the paper trajectory with 10 % margin", "range")
    pitch: Range = param("theta", "rad", "chosen: the paper trajectory with 13 % margin", "range")


@section
class Safety(_Section):
    """Bounds of the moves motionbase plans itself: park, unpark and the stop after a fault."""

    section: ClassVar[str] = "safety"
    velocity: Vector = param("v_max", "m/s, rad/s", "chosen: per axis z, phi, theta", "positive_vector")
    acceleration: Vector = param("a_max", "m/s^2, rad/s^2", "chosen: per axis", "positive_vector")
    jerk: Vector = param("j_max", "m/s^3, rad/s^3", "chosen: per axis, no step reaches the legs", "positive_vector")
    saturation_time: float = param("t_sat", "s", "chosen: continuous drive saturation that counts as a fault")
    park_pose: Vector = param("x_park", "m, rad", "chosen: where the platform rests after a stop, at the end", "vector")
    after_stop: str = param("-", "-", "chosen: after a controlled stop, return to park_pose or hold", "stop_action")


@section
class Trajectory(_Section):
    """The command of eq. 14: z_c1 + z_c0 sin(w1 t + phi1), phi_c0 sin(w2 t + phi2), ..."""

    section: ClassVar[str] = "trajectory"
    heave_offset: float = param("z_c1", "m", "chosen: 0, the neutral pose (not given)", "real")
    heave_amplitude: float = param("z_c0", "m", "section 4", "nonnegative")
    roll_amplitude: float = param("phi_c0", "rad", "section 4: 20 deg", "nonnegative")
    pitch_amplitude: float = param("theta_c0", "rad", "section 4: 15 deg", "nonnegative")
    heave_frequency: float = param("omega_1", "rad/s", "section 4", "nonnegative")
    attitude_frequency: float = param("omega_2", "rad/s", "section 4", "nonnegative")
    phases: Vector = param("phi_1..3", "rad", "section 4: pi/2, pi/6, pi/3", "phases")


@section
class Cueing(_Section):
    """Motion cueing: classical washout for heave, roll and pitch with tilt coordination (docs/cueing.md)."""

    section: ClassVar[str] = "cueing"
    head_position: Vector = param("h", "m", "chosen: the seated pilot's head, from p in deck axes", "vector")
    rate_hz: float = param("f_c", "Hz", "chosen: the filters' grid, as fast as the fastest input (1 kHz)")
    input_hz: float = param("f_in", "Hz", "chosen: input pre-filter, critically damped, under the loop's bandwidth")
    heave_scale: float = param("k_z", "-", "chosen: share of fz + g cued in heave", "nonnegative")
    heave_limit: float = param("a_z,max", "m/s^2", "chosen: the scaled heave input is limited smoothly to it")
    heave_break: float = param("omega_z", "rad/s", "chosen: heave high-pass, second-order part")
    heave_damping: float = param("zeta_z", "-", "chosen: damping of the heave high-pass")
    heave_washout: float = param("omega_zb", "rad/s", "chosen: heave high-pass, first-order part (returns to neutral)")
    roll_scale: float = param("k_p", "-", "chosen: share of p cued in roll", "nonnegative")
    roll_break: float = param("omega_p", "rad/s", "chosen: roll high-pass, second order")
    pitch_scale: float = param("k_q", "-", "chosen: share of q cued in pitch", "nonnegative")
    pitch_break: float = param("omega_q", "rad/s", "chosen: pitch high-pass, second order")
    rotation_damping: float = param("zeta_pq", "-", "chosen: damping of the roll and pitch high-passes")
    rate_limit: float = param("w_max", "rad/s", "chosen: the scaled p and q are limited smoothly to it")
    tilt_scale: float = param("k_t", "-", "chosen: share of fx, fy cued by tilt", "nonnegative")
    tilt_break: float = param("omega_t", "rad/s", "chosen: tilt low-pass, critically damped second order")
    tilt_max: float = param("beta_max", "rad", "chosen: largest tilt; with tilt_break it bounds the tilt rate")
    tilt_rate_threshold: float = param("beta_dot_max", "rad/s", "Groen & Bles 2004: about 3 deg/s is not felt")
    tilt_acceleration_threshold: float = param("beta_ddot_max", "rad/s^2", "chosen: bound on the tilt's acceleration")
    margin: float = param("m_w", "-", "chosen: share of the workspace kept free at each end", "nonnegative")
    soft_knee: float = param("k_s", "-", "chosen: share of the usable range where the smooth limiting starts")


SECTIONS: dict[str, type[_Section]] = {
    cls.section: cls
    for cls in (
        Payload,
        Geometry,
        Synchronizer,
        Pneumatic,
        Legs,
        Motor,
        Control,
        Limits,
        Simulation,
        Workspace,
        Safety,
        Trajectory,
        Cueing,
    )
}


@section
class Params:
    """All parameters of one platform; ``Params.preset("paper")`` or ``Params.from_toml(path)``."""

    gravity: float = param("g", "m/s^2", "standard gravity; z points down")
    payload: Payload = field(metadata={"kind": "section"})
    geometry: Geometry = field(metadata={"kind": "section"})
    synchronizer: Synchronizer = field(metadata={"kind": "section"})
    pneumatic: Pneumatic = field(metadata={"kind": "section"})
    legs: Legs = field(metadata={"kind": "section"})
    motor: Motor = field(metadata={"kind": "section"})
    control: Control = field(metadata={"kind": "section"})
    limits: Limits = field(metadata={"kind": "section"})
    simulation: Simulation = field(metadata={"kind": "section"})
    workspace: Workspace = field(metadata={"kind": "section"})
    safety: Safety = field(metadata={"kind": "section"})
    trajectory: Trajectory = field(metadata={"kind": "section"})
    cueing: Cueing = field(metadata={"kind": "section"})

    def __post_init__(self) -> None:
        object.__setattr__(self, "gravity", _check_value("gravity", self.gravity, "positive"))
        for name, cls in SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"{name}: must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        self._check_geometry()
        w, park = self.workspace, self.safety.park_pose
        for axis, value, (low, high) in zip(POSE_NAMES, park, (w.heave, w.roll, w.pitch)):
            if not low <= value <= high:
                raise ParameterError(
                    f"safety.park_pose: {axis} = {value} is outside the declared workspace [{low}, {high}]"
                )
        if not self.control.natural_frequency < math.pi * self.control.rate_hz / 10:
            raise ParameterError(
                f"control.natural_frequency: {self.control.natural_frequency:g} rad/s must be below a tenth of "
                f"the control rate's Nyquist frequency ({math.pi * self.control.rate_hz / 10:g} rad/s)"
            )
        if not self.control.filter_hz < self.control.rate_hz / 2:
            raise ParameterError(
                f"control.filter_hz: {self.control.filter_hz} Hz must be below half of control.rate_hz "
                f"({self.control.rate_hz} Hz)"
            )

    def _check_geometry(self) -> None:
        """Strokes cover neutral, J is far from singular there and the workspace is reachable.

        Once per geometry and workspace: ``replace`` and batches change other keys far more often.
        """
        if (self.geometry, self.workspace) in _GEOMETRIES_CHECKED:
            return
        g = self.geometry
        if not g.leg_length_min < g.leg_length_max:
            raise ParameterError(
                f"geometry.leg_length_min: {g.leg_length_min} m must be below leg_length_max ({g.leg_length_max} m)"
            )
        a, b = np.array(g.platform_joints), np.array(g.base_joints)
        for key, joints in (("platform_joints", a), ("base_joints", b)):
            for i, j in itertools.combinations(range(3), 2):
                apart = float(np.linalg.norm(joints[i] - joints[j]))
                if apart < MIN_JOINT_DISTANCE:
                    raise ParameterError(
                        f"geometry.{key}: legs {i + 1} and {j + 1} share a joint ({apart:.3g} m apart, at least "
                        f"{MIN_JOINT_DISTANCE} m): the leg Jacobian is singular"
                    )
        legs = a - b  # u_i − b_i at neutral (p = 0, R = I)
        lengths = np.linalg.norm(legs, axis=1)
        for i, length in enumerate(lengths):
            if not g.leg_length_min <= length <= g.leg_length_max:
                raise ParameterError(
                    f"geometry.base_joints: leg {i + 1} is {length:.4g} m long at neutral, outside the stroke "
                    f"[{g.leg_length_min}, {g.leg_length_max}] m"
                )
        condition = float(_conditions(a, b, np.zeros((1, 3)))[0])
        if not condition < 1e6:
            raise ParameterError(
                f"geometry.base_joints: the Jacobian J = dl/dx is singular at neutral (condition {condition:.3g})"
            )
        self._check_workspace(a, b)
        if len(_GEOMETRIES_CHECKED) >= 1024:
            _GEOMETRIES_CHECKED.clear()
        _GEOMETRIES_CHECKED.add((self.geometry, self.workspace))

    def _check_workspace(self, a: np.ndarray, b: np.ndarray) -> None:
        """Every pose of the declared workspace box is reachable within the strokes, J well-conditioned."""
        w, g = self.workspace, self.geometry
        poses = np.array(list(itertools.product(*(np.linspace(lo, hi, 5) for lo, hi in (w.heave, w.roll, w.pitch)))))
        lengths = _leg_lengths(a, b, poses)
        outside = (lengths.min(axis=1) < g.leg_length_min) | (lengths.max(axis=1) > g.leg_length_max)
        if outside.any():
            k = int(np.argmax(outside))
            raise ParameterError(
                f"workspace: the pose z, phi, theta = {np.round(poses[k], 4).tolist()} needs leg lengths "
                f"{np.round(lengths[k], 4).tolist()} m, outside the stroke [{g.leg_length_min}, {g.leg_length_max}] m"
            )
        condition = _conditions(a, b, poses)
        if not np.all(condition < WORKSPACE_CONDITION):
            k = int(np.argmax(~(condition < WORKSPACE_CONDITION)))
            raise ParameterError(
                f"geometry.platform_joints, geometry.base_joints: J = dl/dx is ill-conditioned in the workspace, at "
                f"z, phi, theta = {np.round(poses[k], 4).tolist()} (condition {condition[k]:.3g}, the limit is "
                f"{WORKSPACE_CONDITION:g})"
            )
        # in consistent units (a rotation as the arc at the mean leg length): joints close together
        # need forces without bound for a moment, whatever the units make of the plain condition
        length = float(np.mean(np.linalg.norm(a - b, axis=1)))
        scaled = _conditions(a, b, poses, scale=np.array([1.0, 1.0 / length, 1.0 / length]))
        if not np.all(scaled < SCALED_CONDITION):
            k = int(np.argmax(~(scaled < SCALED_CONDITION)))
            raise ParameterError(
                f"geometry.platform_joints, geometry.base_joints: the joints are too close together for the legs' "
                f"{length:.3g} m: J = dl/dx (rotations as arcs at that length) has condition {scaled[k]:.3g} at "
                f"z, phi, theta = {np.round(poses[k], 4).tolist()}, the limit is {SCALED_CONDITION:g}"
            )

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> Params:
        """Build from the nested mapping of a TOML file; errors name ``source`` and the key."""
        try:
            return cls._from_dict(data)
        except ParameterError as error:
            raise ParameterError(f"{source}: {error}") from None

    @classmethod
    def _from_dict(cls, data: dict[str, Any]) -> Params:
        if not isinstance(data, dict):
            raise ParameterError(f"expected a table of sections, got {type(data).__name__}")
        top = {"gravity"} | set(SECTIONS)
        fields = {name: {f.name for f in dataclasses.fields(cls)} for name, cls in SECTIONS.items()}  # type: ignore[arg-type]
        # unknown keys first: a typo also shows up as a missing key, and the typo is the news
        _check_unknown("", data, top)
        for name, table in data.items():
            if name in SECTIONS and isinstance(table, dict):
                _check_unknown(name, table, fields[name])
        _check_missing("", data, top)
        kwargs: dict[str, Any] = {"gravity": data["gravity"]}
        for name, section_cls in SECTIONS.items():
            table = data[name]
            if not isinstance(table, dict):
                raise ParameterError(f"{name}: must be a table [{name}], got {table!r}")
            _check_missing(name, table, fields[name])
            kwargs[name] = section_cls(**table)
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path: str | Path) -> Params:
        """Read a platform file; errors name the file and the key.

        A file may start with ``extends = "paper"`` (a preset) or ``extends = "base.toml"`` (a
        path relative to the file) and give only what differs: tables merge key by key, any
        other value replaces the base's. An error names the file that set the key.
        """
        path = Path(path)
        data, origins = _read_extending(path, ())
        try:
            return cls._from_dict(data)
        except ParameterError as error:
            origin = origins.get(str(error).split(":", 1)[0], path)
            via = "" if origin == path else f" (extended by {path})"
            raise ParameterError(f"{origin}: {error}{via}") from None

    @classmethod
    def preset(cls, name: str) -> Params:
        """A platform file shipped with motionbase, e.g. ``"paper"``."""
        names = preset_names()
        if name not in names:
            hint = _nearest(name, names)
            raise ParameterError(f"unknown preset {name!r}{hint}; presets: {', '.join(names)}")
        with resources.as_file(resources.files("motionbase") / "presets" / f"{name}.toml") as path:
            return cls.from_toml(path)

    # -- export ------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The nested mapping of the TOML file (tuples as lists)."""

        def plain(value: Any) -> Any:
            return [plain(v) for v in value] if isinstance(value, tuple) else value

        out: dict[str, Any] = {"gravity": self.gravity}
        for name in SECTIONS:
            section = getattr(self, name)
            out[name] = {f.name: plain(getattr(section, f.name)) for f in dataclasses.fields(section)}
        return out

    def to_toml(self) -> str:
        """The parameters as a TOML document that ``from_toml`` reads back identically."""

        def literal(value: Any) -> str:
            if isinstance(value, list):
                return "[" + ", ".join(literal(v) for v in value) + "]"
            if isinstance(value, float) and math.isinf(value):
                return "inf" if value > 0 else "-inf"
            return repr(value)

        data = self.to_dict()
        lines = [f"gravity = {literal(data.pop('gravity'))}"]
        for name, table in data.items():
            lines += ["", f"[{name}]"] + [f"{key} = {literal(value)}" for key, value in table.items()]
        return "\n".join(lines) + "\n"

    def get(self, key: str) -> Any:
        """The value at a dotted key, e.g. ``params.get("motor.resistance")``."""
        value: Any = self
        for part in key.split("."):
            value = getattr(value, part)
        return value

    def replace(self, **changes: Any) -> Params:
        """A copy with dotted keys changed, e.g. ``params.replace(**{"payload.mass": 4200.0})``.

        Only the sections that change are built again, and so checked again; the others are
        frozen and were checked when this platform was, and the checks across sections run as
        for any platform. Errors name the key: the caller knows where the change came from.
        """
        keys = _all_keys()
        top: dict[str, Any] = {}
        tables: dict[str, dict[str, Any]] = {}
        for key, value in changes.items():
            if key not in keys:  # also a key one level too deep ("payload.mass.x") or a section
                raise ParameterError(f"{key}: unknown key{_nearest(key, keys)}")
            name, _, inner = key.partition(".")
            if inner:
                tables.setdefault(name, {})[inner] = value
            else:
                top[name] = value
        sections = {name: dataclasses.replace(getattr(self, name), **table) for name, table in tables.items()}
        return dataclasses.replace(self, **top, **sections)

    def vector(self, layout: tuple[tuple[str, int, int], ...]) -> np.ndarray:
        """The flat kernel parameter vector in ``layout`` order (matrices row by row)."""
        values: list[float] = []
        for key, _, _ in layout:
            value = self.get(key)  # a float, or tuples of floats (checked when the section was built)
            if not isinstance(value, tuple):
                values.append(value)
            elif isinstance(value[0], tuple):
                values.extend(v for row in value for v in row)
            else:
                values.extend(value)
        return np.array(values, dtype=np.float64)


WORKSPACE_CONDITION = 1e3  # the largest condition number of J accepted over the declared workspace
SCALED_CONDITION = 25.0  # likewise with rotations as arcs at the mean leg length (the paper's: 5)
MIN_JOINT_DISTANCE = 1e-3  # m: two legs' joints closer than this are one joint
_GEOMETRIES_CHECKED: set[tuple[Geometry, Workspace]] = set()  # (geometry, workspace) pairs that passed


def _leg_lengths(a: np.ndarray, b: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """|p + R a_i − b_i| for poses (N, 3), R = Ry(θ) Rx(φ) (docs/conventions.md §2): validation needs no kernels."""
    z, phi, theta = poses.T
    cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    zero = np.zeros_like(z)
    R = np.stack(
        [np.stack([ct, sp * st, cp * st], -1), np.stack([zero, cp, -sp], -1), np.stack([-st, sp * ct, cp * ct], -1)], 1
    )
    pivot = np.stack([zero, zero, z], -1)
    deck = pivot[:, None, :] + np.einsum("nij,kj->nki", R, a)
    return np.linalg.norm(deck - b[None], axis=2)


def _conditions(
    a: np.ndarray, b: np.ndarray, poses: np.ndarray, h: float = 1e-6, scale: np.ndarray | None = None
) -> np.ndarray:
    """Condition numbers of J = ∂l/∂x at poses (N, 3), by central differences (columns times ``scale``)."""
    J = np.stack(
        [(_leg_lengths(a, b, poses + h * e) - _leg_lengths(a, b, poses - h * e)) / (2 * h) for e in np.eye(3)], -1
    )
    if scale is not None:
        J = J * scale
    with np.errstate(all="ignore"):
        return np.nan_to_num(np.linalg.cond(J), nan=np.inf, posinf=np.inf)


def unit_of(key: str) -> str:
    """The unit of a parameter key (``payload.mass``, ``payload.com_offset[2]``), from its field's documentation."""
    section, _, name = key.partition("[")[0].rpartition(".")
    owner = SECTIONS[section] if section in SECTIONS else Params if not section else None
    for field_ in dataclasses.fields(owner) if owner is not None else ():  # type: ignore[arg-type]
        if field_.name == name:
            return str(field_.metadata["unit"])
    raise LookupError(f"{key}: no such parameter of motionbase.Params")


def _all_keys() -> list[str]:
    keys = ["gravity"]
    for name, cls in SECTIONS.items():
        keys += [f"{name}.{f.name}" for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    return keys


def _nearest(name: str, candidates: Any) -> str:
    match = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {match[0]!r}?)" if match else ""


def _check_unknown(section: str, table: dict[str, Any], allowed: set[str]) -> None:
    prefix = f"{section}." if section else ""
    for key in table:
        if key not in allowed:
            raise ParameterError(f"{prefix}{key}: unknown key{_nearest(key, allowed)}")


def _check_missing(section: str, table: dict[str, Any], allowed: set[str]) -> None:
    prefix = f"{section}." if section else ""
    for key in sorted(allowed - set(table)):
        raise ParameterError(f"{prefix}{key}: missing")


MAX_FILE_BYTES = 1 << 20  # a platform file is a few kB; a larger one is not one (or is /dev/zero)


def _read_toml(path: Path) -> dict[str, Any]:
    """A platform file's tables: a regular UTF-8 file of at most ``MAX_FILE_BYTES``, else ParameterError."""
    try:  # a FIFO or /dev/zero is refused, not waited on or read forever
        text = files.read_text(path, MAX_FILE_BYTES)
    except OSError as error:
        raise ParameterError(f"{path}: cannot read: {error.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ParameterError(f"{path}: not valid TOML: {error}") from None
    except RecursionError:
        raise ParameterError(f"{path}: not valid TOML: arrays or tables nested too deep") from None
    deep = _deep_key(data)
    if deep is not None:
        raise ParameterError(f"{path}: {deep}: nested deeper than {MAX_NESTING} levels")
    return data


def _deep_key(data: dict[str, Any]) -> str | None:
    """The first key whose tables and lists nest deeper than ``MAX_NESTING``, if any (no recursion)."""
    level: list[tuple[str, Any]] = list(data.items())
    for _ in range(MAX_NESTING):
        inner: list[tuple[str, Any]] = []
        for key, value in level:
            if isinstance(value, dict):
                inner += [(f"{key}.{k}", v) for k, v in value.items()]
            elif isinstance(value, list):
                inner += [(key, v) for v in value]
        if not inner:
            return None
        level = inner
    return level[0][0]


def _read_extending(path: Path, chain: tuple[Path, ...]) -> tuple[dict[str, Any], dict[str, Path]]:
    """The file's tables merged over those of the file it ``extends``, and the file each key came from."""
    data = _read_toml(path)
    origins = {key: path for key in data}
    origins.update({f"{key}.{k}": path for key, table in data.items() if isinstance(table, dict) for k in table})
    if "extends" not in data:
        return data, origins
    base = data.pop("extends")
    if not isinstance(base, str) or not base:
        raise ParameterError(f"{path}: extends: must be a preset name or a path to a TOML file, got {base!r}")
    if base.endswith(".toml") or "/" in base or "\\" in base:
        base_path = path.parent / base
    elif base in preset_names():
        base_path = Path(str(resources.files("motionbase") / "presets" / f"{base}.toml"))
    else:
        hint = _nearest(base, preset_names())
        raise ParameterError(
            f"{path}: extends: no preset {base!r}{hint}; presets: {', '.join(preset_names())} (or a path to a .toml)"
        )
    seen = (*chain, path.resolve())
    if base_path.resolve() in seen:
        cycle = " -> ".join(str(p) for p in (*seen, base_path.resolve()))
        raise ParameterError(f"{path}: extends: a cycle: {cycle}")
    base_data, base_origins = _read_extending(base_path, seen)
    return _merge(base_data, data), {**base_origins, **origins}


def _merge(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``changes`` over it, table by table."""
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def preset_names() -> list[str]:
    """The platform files shipped in ``motionbase/presets``."""
    folder = resources.files("motionbase") / "presets"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))
