"""Platform parameters: nested frozen dataclasses mirroring the TOML schema of docs/conventions.md §5.

Every field documents its symbol, unit and source (the paper's equation or appendix, or
"chosen" with the reason). Construction validates: a wrong type, shape, a NaN, or a
non-physical value raises :class:`ParameterError` naming the key (and the file, when the
values came from one).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import reprlib
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar, dataclass_transform

import numpy as np

from motionbase import _kernels
from motionbase.core import files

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


# bounds every value of a platform lies in (SI units): beyond them a value is a typo or an attack,
# and the kernels overflow (a 1e200 rad/s natural frequency, a 1e308 kg payload)
MAX_MAGNITUDE = 1e9
MIN_POSITIVE = 1e-9
MAX_COUNT = 10_000  # integrator substeps per control period: 1 is the paper's, 10,000 is 1 MHz at 100 Hz
MAX_NESTING = 8  # a TOML value nested deeper is not a platform's (and recursion must not blow up)
MAX_REPR = 80  # characters of a bad value quoted in an error message


@dataclass(frozen=True)
class Kind:
    """How the values of one kind are checked.

    The numeric kinds are checked by libmb's ``mb_param_entry_check`` (``src/libmb/``), through the
    binding here and on a target without Python: ``make codegen`` writes them, from this table,
    into ``generated/mb_layout.h``. Each value must be finite (``inf`` too where ``unlimited``),
    of the ``sign`` given, at most ``MAX_MAGNITUDE`` and at least ``least`` in magnitude; then the
    ``structure`` of the whole entry holds.
    """

    text: str  # what a value must be, for messages
    shape: tuple[int, ...] = ()
    sign: str = ""  # "> 0", ">= 0", or "" (either sign)
    least: float = 0.0  # the smallest value allowed (0: no bound beyond the sign)
    unlimited: bool = False  # inf stands for "no limit"
    structure: str = ""  # "range": low < 0 < high; "inertia": a rigid body's (symmetric, positive definite, triangle)
    numeric: bool = True  # False: checked here alone (no such value is in the kernels' vector)

    @property
    def minimum(self) -> float | None:
        """The smallest value a parameter of this kind may take (FMI's ``min``), None where any sign is allowed."""
        if self.least > 0:
            return self.least
        return {"> 0": math.ulp(0.0), ">= 0": 0.0}.get(self.sign)


# kinds of values: how each is checked
KINDS = {
    "positive": Kind("> 0", sign="> 0", least=MIN_POSITIVE),
    "nonnegative": Kind(">= 0", sign=">= 0"),
    "real": Kind("finite"),
    "limit": Kind("> 0, or inf for none", sign="> 0", unlimited=True),
    "count": Kind("integer >= 1", numeric=False),
    "vector": Kind("3 finite numbers", (3,)),
    "matrix": Kind("3x3 finite numbers", (3, 3)),
    "inertia": Kind(
        "3x3 symmetric positive definite, each principal moment at most the sum of the other two",
        (3, 3),
        structure="inertia",
    ),
    "range": Kind("[low, high] with low < 0 < high", (2,), structure="range"),
    "phases": Kind("3 finite numbers", (3,)),
    "positive_vector": Kind("3 numbers > 0", (3,), sign="> 0", least=MIN_POSITIVE),
    "stop_action": Kind('"park" or "hold"', numeric=False),
}
STOP_ACTIONS = ("park", "hold")

# the checks across keys (libmb's mb_params_check; generated/mb_layout.h has them from here)
INERTIA_TOLERANCE = 1e-12  # relative: a symmetric inertia, and a principal moment at the sum of the others
MIN_JOINT_DISTANCE = 1e-3  # m: two legs' joints closer than this are one joint
NEUTRAL_CONDITION = 1e6  # the condition number of J at neutral beyond which J is singular
WORKSPACE_CONDITION = 1e3  # the largest condition number of J accepted over the declared workspace
SCALED_CONDITION = 25.0  # likewise with rotations as arcs at the mean leg length (the paper's: 5)
WORKSPACE_GRID = 5  # poses per axis of the workspace box checked (5^3, its corners, faces and centre among them)
NYQUIST_SHARE = 0.1  # control.natural_frequency below this share of the control rate's Nyquist frequency (rad/s)
FILTER_SHARE = 0.5  # control.filter_hz below this share of control.rate_hz


def _known_kind(kind: str) -> None:
    """Kinds are a closed set: an unknown one is a programming error, not a user's."""
    if kind not in KINDS:
        raise LookupError(f"unknown parameter kind {kind!r}{_nearest(kind, KINDS)}; kinds: {', '.join(KINDS)}")


def _shape_of(kind: str) -> tuple[int, ...]:
    return KINDS[kind].shape


class _Section:
    """Common checks of one TOML table; subclasses are frozen dataclasses."""

    section: ClassVar[str]

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            key = f"{self.section}.{f.name}" if self.section else f.name
            object.__setattr__(self, f.name, _check_value(key, getattr(self, f.name), f.metadata["kind"]))


def _check_value(key: str, value: Any, kind: str) -> Any:
    """Validate one value against its kind; return it as floats and tuples.

    The type and the shape are checked here, the numbers by libmb's check of the kind
    (``_kernels.check_entry``): the code that checks the parameter vector in C.
    """
    _known_kind(kind)
    shape = _shape_of(kind)
    if isinstance(value, np.ndarray):  # from the API: checked as the lists a file would hold
        value = value.tolist()
    if kind == "stop_action":
        if not isinstance(value, str) or value not in STOP_ACTIONS:
            raise ParameterError(f"{key}: must be {KINDS[kind].text}, got {_short(value)}")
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
        raise ParameterError(f"{key}: must be {KINDS[kind].text}, got {_short(value)}") from None
    if array.shape != shape:
        raise ParameterError(f"{key}: must be {_wanted(shape)}, got shape {array.shape}: {_short(value)}")
    problem = _kernels.check_entry(kind, array.ravel())
    if problem is not None:
        raise ParameterError(f"{key}: {_entry_reason(kind, problem)}, got {_short(value)}")
    if shape == ():
        return float(array)
    if len(shape) == 1:
        return tuple(float(v) for v in array)
    return tuple(tuple(float(v) for v in row) for row in array)


def _entry_reason(kind: str, problem: tuple[str, int, tuple[float, ...]]) -> str:
    """What libmb's check of one entry reports (``_kernels.check_entry``), in words."""
    name, _, detail = problem
    if name == "not_positive" and KINDS[kind].unlimited:
        return "must be > 0 (inf for no limit)"
    if name == "not_rigid":
        moments = ", ".join(f"{m:.6g}" for m in detail[:3])
        return f"must be a rigid body's, each principal moment at most the sum of the other two: they are {moments}"
    return {
        "not_finite": "must be finite",
        "not_positive": "must be > 0",
        "negative": "must be >= 0",
        "too_large": f"must be at most {MAX_MAGNITUDE:g} in magnitude (SI units)",
        "too_small": f"must be at least {MIN_POSITIVE:g} (SI units)",
        "range_order": f"must be {KINDS['range'].text}",
        "not_symmetric": "must be symmetric",
        "not_positive_definite": "must be positive definite",
    }[name]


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
    inertia: Matrix = param("I_c^m", "kg m^2", "Appendix B; about the CoM, deck axes", "inertia")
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
        # the checks across keys are libmb's, on the kernels' vector: what mb_loop_init and the FMU refuse
        problem = _kernels.check_params(self.vector(_kernels.PARAM_LAYOUT))
        if problem is not None:
            raise ParameterError(_platform_reason(problem))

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


def _platform_reason(problem: tuple[str, str, int, tuple[float, ...], str]) -> str:
    """What libmb's check across keys reports (``_kernels.check_params``), in words, starting with the key."""
    name, key, element, d, _ = problem
    if name not in _ACROSS_KEYS:  # one entry: its own check (Params checked it already, a vector built by hand)
        return f"{key}: {_entry_reason(kind_of(key), (name, element, d))}"
    pose = [round(v, 4) for v in d[:3]]
    joints = "geometry.platform_joints, geometry.base_joints"
    if name == "stroke_order":
        return f"geometry.leg_length_min: {d[0]} m must be below leg_length_max ({d[1]} m)"
    if name == "shared_joint":
        return (
            f"{key}: legs {d[0]:.0f} and {d[1]:.0f} share a joint ({d[2]:.3g} m apart, at least {d[3]} m): the leg "
            "Jacobian is singular"
        )
    if name == "neutral_outside_stroke":
        return f"{key}: leg {d[0]:.0f} is {d[1]:.4g} m long at neutral, outside the stroke [{d[2]}, {d[3]}] m"
    if name == "singular_at_neutral":
        return f"{key}: the Jacobian J = dl/dx is singular at neutral (condition {d[0]:.3g})"
    if name == "workspace_outside_stroke":
        return (
            f"workspace: the pose z, phi, theta = {pose} needs leg lengths {[round(v, 4) for v in d[3:6]]} m, "
            f"outside the stroke [{d[6]}, {d[7]}] m"
        )
    if name == "ill_conditioned":
        return (
            f"{joints}: J = dl/dx is ill-conditioned in the workspace, at z, phi, theta = {pose} (condition "
            f"{d[3]:.3g}, the limit is {d[4]:g})"
        )
    if name == "joints_too_close":
        return (
            f"{joints}: the joints are too close together for the legs' {d[5]:.3g} m: J = dl/dx (rotations as arcs "
            f"at that length) has condition {d[3]:.3g} at z, phi, theta = {pose}, the limit is {d[4]:g}"
        )
    if name == "park_outside_workspace":
        return (
            f"safety.park_pose: {('z', 'phi', 'theta')[element]} = {d[0]} is outside the declared workspace "
            f"[{d[1]}, {d[2]}]"
        )
    if name == "natural_frequency_too_high":
        return (
            f"control.natural_frequency: {d[0]:g} rad/s must be below a tenth of the control rate's Nyquist "
            f"frequency ({d[1]:g} rad/s)"
        )
    return f"control.filter_hz: {d[0]} Hz must be below half of control.rate_hz ({d[1]} Hz)"  # filter_too_high


# libmb's checks across keys (the others are an entry's own: _entry_reason)
_ACROSS_KEYS = (
    "stroke_order",
    "shared_joint",
    "neutral_outside_stroke",
    "singular_at_neutral",
    "workspace_outside_stroke",
    "ill_conditioned",
    "joints_too_close",
    "park_outside_workspace",
    "natural_frequency_too_high",
    "filter_too_high",
)


def _field_of(key: str) -> Any:
    """The dataclass field of a parameter key (``payload.mass``, ``payload.com_offset[2]``)."""
    section, _, name = key.partition("[")[0].rpartition(".")
    owner = SECTIONS[section] if section in SECTIONS else Params if not section else None
    for field_ in dataclasses.fields(owner) if owner is not None else ():  # type: ignore[arg-type]
        if field_.name == name:
            return field_
    raise LookupError(f"{key}: no such parameter of motionbase.Params")


def unit_of(key: str) -> str:
    """The unit of a parameter key (``payload.mass``, ``payload.com_offset[2]``), from its field's documentation."""
    return str(_field_of(key).metadata["unit"])


def kind_of(key: str) -> str:
    """The kind (:data:`KINDS`) of a parameter key: the range its values must lie in."""
    return str(_field_of(key).metadata["kind"])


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
