"""The platform as an FMI 2.0 co-simulation FMU, built from the same generated kernels and libmb.

``export_fmu(params, part, out_path)`` writes a Functional Mock-up Unit of one of three parts
(docs/fmi.md):

``closed-loop``
    libmb's supervised loop on the complete plant, as :func:`motionbase.simulate` runs it: the raw
    command (pose, and optionally its rates and accelerations) and a park request in; the pose,
    leg lengths, currents, voltages, forces and the status word out.
``plant``
    the complete plant alone: three motor voltages in; leg lengths and rates (the sensors), the
    pose and the currents out, for a controller of one's own.
``controller``
    the supervised loop alone: leg lengths and rates and the raw command in; voltages and the
    status word out, for a plant of one's own (Simscape, a test rig).

The FMU carries its C sources (``sources/``: the wrapper ``mb_fmu.c``, libmb, the generated
kernels, listed in ``modelDescription.xml`` and ``sources/buildDescription.xml``) and a
``binaries/linux64`` library: the wrapper compiled at export and linked with the package's libmb
archive (:mod:`motionbase.outputs.fmu_build`).
The platform's parameters are FMI parameters, fixed at initialisation, with their units and
descriptions from :mod:`motionbase.core.params`; the start values are the given platform's. The
communication step is the control period ``1 / control.rate_hz`` or a whole number of periods.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import platform as host
import shutil
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from motionbase import _kernels
from motionbase.core import libmb
from motionbase.core.params import KINDS, MAX_COUNT, SECTIONS, Params
from motionbase.core.platform import Plant
from motionbase.core.version import __version__
from motionbase.outputs import fmu_build
from motionbase.outputs.fmu_build import FMUError

PARTS = ("closed-loop", "plant", "controller")
PART_CODES = {"closed-loop": 1, "plant": 2, "controller": 3}  # MB_FMU_CLOSED_LOOP, _PLANT, _CONTROLLER in mb_fmu.c
MODEL_IDENTIFIERS = {part: "motionbase_" + part.replace("-", "_") for part in PARTS}
CONTROLLER_KINDS = ("operational", "joint", "pd")  # mb_controller_kind
AXES = ("z", "phi", "theta")
AXIS_UNITS = ("m", "rad", "rad")
CONFIG = "mb_fmu_config.h"  # the part and its variables, written at export (sources/)

# FMI units of the parameter file's unit strings: name and SI base-unit exponents (FMI 2.0, 2.2.2)
UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "rad": {"rad": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "A": {"A": 1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "Hz": {"s": -1},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m/s3": {"m": 1, "s": -3},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad/s3": {"rad": 1, "s": -3},
    "rad/m": {"rad": 1, "m": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m/A": {"kg": 1, "m": 2, "s": -2, "A": -1},
    "V.s/rad": {"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
}
# the parameter file's units (motionbase.core.params) as FMI unit names, per entry where they differ by axis
PARAM_UNITS: dict[str, tuple[str | None, ...]] = {
    "m/s^2": ("m/s2",),
    "kg": ("kg",),
    "kg m^2": ("kg.m2",),
    "m": ("m",),
    "N": ("N",),
    "N s/m": ("N.s/m",),
    "m/s": ("m/s",),
    "N m/A": ("N.m/A",),
    "ohm": ("Ohm",),
    "H": ("H",),
    "V s/rad": ("V.s/rad",),
    "N m s/rad": ("N.m.s/rad",),
    "rad/m": ("rad/m",),
    "rad/s": ("rad/s",),
    "rad": ("rad",),
    "-": (None,),
    "Hz": ("Hz",),
    "V": ("V",),
    "A": ("A",),
    "s": ("s",),
    "m/s, rad/s": ("m/s", "rad/s", "rad/s"),
    "m/s^2, rad/s^2": ("m/s2", "rad/s2", "rad/s2"),
    "m/s^3, rad/s^3": ("m/s3", "rad/s3", "rad/s3"),
    "m, rad": ("m", "rad", "rad"),
}
LOG_CATEGORIES = {
    "logEvents": "a controlled stop starts (and why), the platform is verified parked (with debug logging on)",
    "logStatusWarning": "an input that libmb replaces: a NaN reading (a lost sensor) or a NaN command",
    "logStatusError": "a refused call: a step finer than the control period, a bad parameter or input, a divergence",
}


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable: its value reference is its position in the part's list."""

    name: str
    type: str  # Real, Integer or Boolean
    causality: str  # parameter, input or output
    slot: str  # where mb_fmu.c keeps it (SLOT_*)
    index: int
    start: float
    description: str
    unit: str | None = None
    variability: str | None = None  # default: fixed parameters, continuous Reals, discrete others
    feedthrough: bool = False  # an output computed from the inputs at the same communication point
    minimum: float | None = None  # modelDescription's min, where the kind gives one (libmb checks it all at start)

    @property
    def fmi_variability(self) -> str:
        """The FMI variability: as given, else fixed parameters, continuous Reals and discrete others."""
        if self.variability is not None:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"


def export_fmu(params: Params, part: str = "closed-loop", out_path: str | os.PathLike[str] = "motionbase.fmu") -> Path:
    """Write an FMI 2.0 co-simulation FMU of the platform ``params``.

    Parameters
    ----------
    params : Params
        The platform: the start values of the FMU's parameters (every entry of the kernels'
        parameter vector, and ``simulation.substeps``, ``safety.after_stop``).
    part : {"closed-loop", "plant", "controller"}
        What the FMU simulates (module docstring, docs/fmi.md).
    out_path : str or path
        The ``.fmu`` file to write; its folder must exist. An existing file is replaced.

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    FMUError
        A wrong part, platform or path, libmb's sources not found, or the C compiler failing (its
        output in the message).
    """
    if not isinstance(params, Params):
        raise FMUError(f"export_fmu: params must be a motionbase Params, got {type(params).__name__}")
    if part not in PARTS:
        raise FMUError(f"export_fmu: part must be one of {', '.join(PARTS)}, got {part!r}")
    out = Path(out_path)
    if out.suffix != ".fmu":
        raise FMUError(f"export_fmu: {out} must end in .fmu")
    if not out.parent.is_dir():
        raise FMUError(f"export_fmu: the folder {out.parent} does not exist")
    if out.is_dir():
        raise FMUError(f"export_fmu: {out} is a folder")
    variables = part_variables(params, part)
    try:
        library = libmb.packaged()
    except FileNotFoundError as missing:
        raise FMUError(f"export_fmu: {missing}") from None
    sources = fmu_build.sources(library)
    compiled = fmu_build.compiled(sources)
    config = _config_header(params, part, variables)
    guid = _guid(config, sources)
    config = config.replace("@GUID@", guid)
    description = model_description(params, part, variables, guid, compiled)
    with tempfile.TemporaryDirectory(prefix="motionbase-fmu-") as folder:
        root = Path(folder)
        (root / "sources").mkdir()
        for name, path in sources.items():
            shutil.copyfile(path, root / "sources" / name)
        (root / "sources" / CONFIG).write_text(config)
        (root / "sources" / "buildDescription.xml").write_text(build_description(part, compiled))
        (root / "modelDescription.xml").write_text(description)
        binary = root / "binaries" / platform_name() / f"{MODEL_IDENTIFIERS[part]}{_suffix()}"
        binary.parent.mkdir(parents=True)
        fmu_build.link_binary(library, root / "sources", binary)
        partial = out.with_name(f".{out.name}.partial")
        try:
            with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as fmu:
                for path in sorted(root.rglob("*")):
                    if path.is_file():  # fixed dates: the same export gives the same file
                        entry = zipfile.ZipInfo(path.relative_to(root).as_posix(), date_time=(2026, 1, 1, 0, 0, 0))
                        entry.compress_type = zipfile.ZIP_DEFLATED
                        entry.external_attr = 0o644 << 16
                        fmu.writestr(entry, path.read_bytes())
            os.replace(partial, out)
        finally:
            partial.unlink(missing_ok=True)
    return out


# -- the variables -------------------------------------------------------------------------------


def part_variables(params: Params, part: str) -> list[Variable]:
    """The FMU's variables, in value-reference order: parameters, inputs, outputs."""
    if part not in PARTS:
        raise FMUError(f"part must be one of {', '.join(PARTS)}, got {part!r}")
    out = _platform_parameters(params)
    plant, loop = part in ("closed-loop", "plant"), part in ("closed-loop", "controller")
    # the controller's outputs are the present period's (direct feedthrough); the others', the last period's
    direct = part == "controller"
    period = "the present period's" if direct else "the last period's"
    if plant:
        out += [
            Variable(
                f"start.{axis}",
                "Real",
                "parameter",
                "START_POSE",
                k,
                0.0,
                f"the plant starts at rest at this pose ({axis}), held by its motor currents "
                "(mb.simulate's start='neutral' is 0)",
                unit,
            )
            for k, (axis, unit) in enumerate(zip(AXES, AXIS_UNITS))
        ]
        out.append(
            Variable(
                "simulation.substeps",
                "Integer",
                "parameter",
                "SUBSTEPS",
                0,
                params.simulation.substeps,
                "Runge-Kutta-Nystrom 4 steps of the plant per control period",
            )
        )
    if loop:
        out += [
            Variable(
                "controller",
                "Integer",
                "parameter",
                "CONTROLLER",
                0,
                0,
                "the controller: 0 computed torque in operational space (Fig. 2a), 1 in joint space (Fig. 2b), "
                "2 the PD baseline",
            ),
            Variable(
                "derivative_filter",
                "Boolean",
                "parameter",
                "USE_FILTER",
                0,
                1,
                "true: the command's derivatives from the paper's derivative filter (control.filter_hz); "
                "false: the command's rate and acceleration inputs",
            ),
            Variable(
                "stop_on_fault",
                "Boolean",
                "parameter",
                "STOP_ON_FAULT",
                0,
                1,
                "a fault (a lost reading, no pose, drives saturated beyond safety.saturation_time) starts a "
                "controlled stop (docs/safety.md)",
            ),
            Variable(
                "hold_after_stop",
                "Boolean",
                "parameter",
                "HOLD_AFTER_STOP",
                0,
                int(params.safety.after_stop == "hold"),
                "safety.after_stop: true holds where a fault's stop ends, false parks at safety.park_pose",
            ),
            Variable(
                "start_on_command",
                "Boolean",
                "parameter",
                "START_ON_COMMAND",
                0,
                0,
                "false: the governed command starts at rest at the estimated pose (the platform does not jump); "
                "true: at the command inputs set at initialization (mb.simulate's paper start)",
            ),
            Variable(
                "differentiate_command",
                "Boolean",
                "parameter",
                "DIFFERENTIATE",
                0,
                0,
                "true: the command's rate and acceleration are backward differences of its pose inputs, period by "
                "period (for a pose-only command; the rate and acceleration inputs are then ignored); false: as input",
            ),
        ]
    # inputs
    if part == "plant":
        out += [
            Variable(f"voltage[{k + 1}]", "Real", "input", "VOLTAGE_IN", k, 0.0, f"motor voltage of leg {k + 1}", "V")
            for k in range(3)
        ]
    if part == "controller":
        lengths = np.asarray(_kernels.Model(params.vector(_kernels.PARAM_LAYOUT)).leg_lengths(np.zeros(3)))
        out += [
            Variable(
                f"leg_length[{k + 1}]",
                "Real",
                "input",
                "SENSOR",
                k,
                float(lengths[k]),
                f"leg {k + 1}'s length from its encoder (NaN: the reading is lost)",
                "m",
            )
            for k in range(3)
        ]
        out += [
            Variable(
                f"leg_rate[{k + 1}]",
                "Real",
                "input",
                "SENSOR",
                3 + k,
                0.0,
                f"leg {k + 1}'s rate from its tachometer (NaN: the reading is lost)",
                "m/s",
            )
            for k in range(3)
        ]
    if loop:
        out += _command_inputs()
        out.append(
            Variable(
                "park",
                "Boolean",
                "input",
                "PARK",
                0,
                0,
                "true: brake to rest and park at safety.park_pose (mb_loop_park; the loop stays parked)",
            )
        )
    # outputs
    if plant:
        out += _pose_outputs()
        out += [
            Variable(f"current[{k + 1}]", "Real", "output", "STATE", 6 + k, 0.0, f"motor current of leg {k + 1}", "A")
            for k in range(3)
        ]
        out += [
            Variable(f"leg_length[{k + 1}]", "Real", "output", "LENGTHS", k, 0.0, f"leg {k + 1}'s length", "m")
            for k in range(3)
        ]
        out += [
            Variable(f"leg_rate[{k + 1}]", "Real", "output", "RATES", k, 0.0, f"leg {k + 1}'s rate", "m/s")
            for k in range(3)
        ]
    if loop:
        out += [
            Variable(
                f"voltage[{k + 1}]",
                "Real",
                "output",
                "VOLTAGE",
                k,
                0.0,
                f"{period} motor voltage of leg {k + 1}, held over the period",
                "V",
                "discrete",
                direct,
            )
            for k in range(3)
        ]
    if plant:
        out += [
            Variable(
                f"force[{k + 1}]",
                "Real",
                "output",
                "FORCE",
                k,
                0.0,
                f"leg {k + 1}'s actuator force at the screw (eq. 7) at the start of the last period",
                "N",
                "discrete",
                False,
            )
            for k in range(3)
        ]
    if loop:
        bits = ", ".join(f"{bit} {name}" for name, bit in _kernels.STATUS_BITS.items())
        modes = ", ".join(f"{k} {name}" for k, name in enumerate(_kernels.MODES))
        out += [
            Variable(
                "status", "Integer", "output", "STATUS", 0, 0, f"{period} status bits: {bits}", None, None, direct
            ),
            Variable(
                "mode",
                "Integer",
                "output",
                "MODE",
                0,
                0,
                f"the supervisor's mode after {'the present' if direct else 'the last'} period: {modes}",
                None,
                None,
                direct,
            ),
        ]
        out += [
            Variable(
                f"governed.{name}",
                "Real",
                "output",
                "GOVERNED",
                k,
                0.0,
                f"{period} governed command, which the controller follows: {name}",
                unit,
                "discrete",
                direct,
            )
            for k, (name, unit) in enumerate(_command_names())
        ]
        out += [
            Variable(
                f"estimate.{axis}",
                "Real",
                "output",
                "ESTIMATE",
                k,
                0.0,
                f"{period} pose estimate of the controller (forward kinematics of the readings): {axis}",
                unit,
                "discrete",
                direct,
            )
            for k, (axis, unit) in enumerate(zip(AXES, AXIS_UNITS))
        ]
    return out


def _command_names() -> list[tuple[str, str]]:
    rates = [f"{axis}_rate" for axis in AXES]
    accelerations = [f"{axis}_acceleration" for axis in AXES]
    units = [*AXIS_UNITS, "m/s", "rad/s", "rad/s", "m/s2", "rad/s2", "rad/s2"]
    return list(zip([*AXES, *rates, *accelerations], units))


def _command_inputs() -> list[Variable]:
    out = []
    for k, (name, unit) in enumerate(_command_names()):
        what = (
            "the raw command's pose, governed inside the workspace and [safety] by libmb"
            if k < 3
            else "the raw command's derivative, which the governor's check that the command is a trajectory "
            "within [safety] uses (and the controller, with derivative_filter = false); with a pose alone, set "
            "differentiate_command instead of leaving it 0 (the governor would take each pose as a target at rest)"
        )
        out.append(Variable(f"command.{name}", "Real", "input", "COMMAND", k, 0.0, f"{what}: {name}", unit))
    return out


def _pose_outputs() -> list[Variable]:
    out = [
        Variable(axis, "Real", "output", "STATE", k, 0.0, f"the plant's pose: {axis}", unit)
        for k, (axis, unit) in enumerate(zip(AXES, AXIS_UNITS))
    ]
    out += [
        Variable(f"{axis}_rate", "Real", "output", "STATE", 3 + k, 0.0, f"the plant's rate: {axis}", unit + "/s")
        for k, (axis, unit) in enumerate(zip(AXES, AXIS_UNITS))
    ]
    return out


def _platform_parameters(params: Params) -> list[Variable]:
    """The kernels' parameter vector (``_kernels.PARAM_LAYOUT``), one Real parameter per entry."""
    values = params.vector(_kernels.PARAM_LAYOUT)
    out: list[Variable] = []
    for key, rows, cols in _kernels.PARAM_LAYOUT:
        symbol, unit, source, summary, kind = _field(key)
        units = PARAM_UNITS.get(unit)
        if units is None:
            raise FMUError(f"internal: no FMI unit for {key}'s unit {unit!r}")
        axis_units = key.startswith("workspace.")
        for j in range(rows * cols):
            if rows * cols == 1:
                name, where = key, ""
            elif cols == 1:
                name, where = f"{key}[{j + 1}]", _entry(key, j)
            else:
                name, where = f"{key}[{j // cols + 1},{j % cols + 1}]", _entry(key, j, cols)
            entry_unit = units[j] if len(units) > 1 else units[0]
            if axis_units:
                entry_unit = AXIS_UNITS[("heave", "roll", "pitch").index(key.split(".")[1])]
            description = f"{symbol}{where}: {source}. {summary}"
            out.append(
                Variable(
                    name,
                    "Real",
                    "parameter",
                    "P",
                    len(out),
                    float(values[len(out)]),
                    description,
                    entry_unit,
                    minimum=KINDS[kind].minimum,
                )
            )
    return out


def _entry(key: str, j: int, cols: int = 1) -> str:
    """Which entry of a vector or matrix, in words."""
    if cols > 1:
        if key.startswith("geometry."):
            return f", leg {j // cols + 1}, {'xyz'[j % cols]}"
        return f", row {j // cols + 1}, column {j % cols + 1}"
    if key.startswith("workspace."):
        return ", low" if j == 0 else ", high"
    if key.startswith("safety."):
        return f", {AXES[j]}"
    return f", {'xyz'[j]}"


def _field(key: str) -> tuple[str, str, str, str, str]:
    """A parameter's symbol, unit, source, its section's summary and its kind, from motionbase.core.params."""
    section, _, name = key.rpartition(".")
    cls: Any = SECTIONS[section] if section else Params
    for f in dataclasses.fields(cls):
        if f.name == name:
            doc = (cls.__doc__ or "").strip().splitlines()[0] if section else "Gravity, z down."
            kind = "positive" if not section else f.metadata["kind"]
            return f.metadata["symbol"], f.metadata["unit"], f.metadata["source"], doc, kind
    raise FMUError(f"internal: {key} is not a parameter of motionbase.core.params")


# -- modelDescription.xml ------------------------------------------------------------------------


def _number(value: float) -> str:
    if math.isinf(value):
        return "INF" if value > 0 else "-INF"
    return repr(float(value))


def model_description(params: Params, part: str, variables: list[Variable], guid: str, compiled: list[str]) -> str:
    """``modelDescription.xml`` of the part (FMI 2.0, co-simulation); ``compiled``: its C files to compile."""
    period = 1.0 / params.control.rate_hz
    names = {"closed-loop": "closed loop", "plant": "plant", "controller": "supervised controller"}
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": f"motionbase {names[part]}",
            "guid": guid,
            "description": _DESCRIPTIONS[part],
            "generationTool": f"motionbase {__version__}",
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        },
    )
    cs = ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": MODEL_IDENTIFIERS[part],
            "needsExecutionTool": "false",
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0",
            "canRunAsynchronuously": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "false",
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        },
    )
    files = ET.SubElement(cs, "SourceFiles")
    for name in compiled:
        ET.SubElement(files, "File", {"name": name})
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted({v.unit for v in variables if v.unit is not None}):
        unit = ET.SubElement(units, "Unit", {"name": name})
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
    categories = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        ET.SubElement(categories, "Category", {"name": name, "description": text})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": "10.0", "stepSize": _number(period)})
    model_variables = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        attributes = {"name": v.name, "valueReference": str(vr), "description": v.description}
        attributes["causality"] = v.causality
        attributes["variability"] = v.fmi_variability
        if v.causality == "parameter":
            attributes["initial"] = "exact"
        element = ET.SubElement(model_variables, "ScalarVariable", attributes)
        typed: dict[str, str] = {}
        if v.causality != "output":
            if v.type == "Real":
                typed["start"] = _number(v.start)
            elif v.type == "Boolean":
                typed["start"] = "true" if v.start else "false"
            else:
                typed["start"] = str(int(v.start))
        if v.unit is not None:
            typed["unit"] = v.unit
        if v.minimum is not None:
            typed["min"] = _number(v.minimum)
        if v.name == "controller":
            typed.update(min="0", max=str(len(CONTROLLER_KINDS) - 1))
        if v.name == "simulation.substeps":
            typed.update(min="1", max=str(MAX_COUNT))
        ET.SubElement(element, v.type, typed)
    structure = ET.SubElement(root, "ModelStructure")
    inputs = " ".join(str(vr + 1) for vr, v in enumerate(variables) if v.causality == "input")
    outputs = ET.SubElement(structure, "Outputs")
    for vr, v in enumerate(variables):
        if v.causality == "output":
            ET.SubElement(outputs, "Unknown", {"index": str(vr + 1), "dependencies": inputs if v.feedthrough else ""})
    initial = ET.SubElement(structure, "InitialUnknowns")
    for vr, v in enumerate(variables):
        if v.causality == "output":
            ET.SubElement(initial, "Unknown", {"index": str(vr + 1)})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


_DESCRIPTIONS = {
    "closed-loop": "libmb's supervised loop (governor, sensor checks, computed-torque control, controlled stop and "
    "park) on the complete plant of the 3-DoF heave-roll-pitch platform, one period per control period",
    "plant": "the complete plant of the 3-DoF heave-roll-pitch platform (payload, legs, DC motors, friction): "
    "motor voltages in, leg sensors and pose out",
    "controller": "libmb's supervised control loop of the 3-DoF heave-roll-pitch platform: leg sensors and the raw "
    "command in, motor voltages out",
}


def build_description(part: str, compiled: list[str]) -> str:
    """``sources/buildDescription.xml`` (the FMI 3.0 format, which FMI 2.0.4 admits beside SourceFiles)."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": MODEL_IDENTIFIERS[part]})
    files = ET.SubElement(config, "SourceFileSet", {"language": "C99", "compilerOptions": "-fno-math-errno"})
    for name in compiled:
        ET.SubElement(files, "SourceFile", {"name": name})
    ET.SubElement(config, "Library", {"name": "m"})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


# -- the configuration header and the platform ---------------------------------------------------


def _config_header(params: Params, part: str, variables: list[Variable]) -> str:
    """``mb_fmu_config.h``: the part, the GUID (filled in later) and the table of variables."""

    def start(value: float) -> str:
        if math.isinf(value):
            return "INFINITY" if value > 0 else "-INFINITY"
        return repr(float(value))

    start_state = Plant(params).equilibrium(np.zeros(3))  # the start pose's default (part_variables)
    type_names = {"Real": "REAL", "Integer": "INTEGER", "Boolean": "BOOLEAN"}
    rows = [
        f"    X({type_names[v.type]}, {v.slot}, {v.index}, {start(v.start)}) /* {vr}: {v.name} */"
        for vr, v in enumerate(variables)
    ]
    names = ",\n".join(f'    "{v.name}"' for v in variables)
    return (
        "/* Written by motionbase.outputs.fmu.export_fmu: this FMU's part and variables. Do not edit; export anew. */\n"
        "#ifndef MB_FMU_CONFIG_H\n#define MB_FMU_CONFIG_H\n\n"
        f"#define MB_FMU_PART {PART_CODES[part]} /* {part} */\n"
        '#define MB_FMU_GUID "@GUID@"\n\n'
        "/* X(type, slot, index, start): value reference = position */\n"
        "#define MB_FMU_VARIABLES(X) \\\n" + " \\\n".join(rows) + "\n\n"
        f"static const char *const MB_FMU_NAMES[] = {{\n{names}\n}};\n\n"
        "/* the plant's start state for the exported parameters and start pose (Plant.equilibrium) */\n"
        f"#define MB_FMU_START_STATE {{{', '.join(repr(float(v)) for v in start_state)}}}\n\n"
        "#endif /* MB_FMU_CONFIG_H */\n"
    )


def _guid(config: str, sources: dict[str, Path]) -> str:
    """A GUID from everything that makes the FMU: the same export gives the same GUID."""
    digest = hashlib.sha256(config.encode())
    for name in sorted(sources):
        digest.update(name.encode() + b"\0" + sources[name].read_bytes())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=4)) + "}"


def platform_name() -> str:
    """The FMI 2.0 platform folder of this machine (only linux64 is built and tested here)."""
    system, machine = host.system(), host.machine().lower()
    bits = "64" if machine in ("x86_64", "amd64", "aarch64", "arm64") else "32"
    return {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}.get(system, system.lower()) + bits


def _suffix() -> str:
    return {"Darwin": ".dylib", "Windows": ".dll"}.get(host.system(), ".so")


# -- driving the FMUs from FMPy ------------------------------------------------------------------

COMMAND_INPUTS = tuple(f"command.{name}" for name, _ in _command_names())


def command_signals(rows: Any, rate_hz: float, park: Any = None) -> np.ndarray:
    """The command rows as FMPy's ``input`` of a closed-loop (or controller) FMU: a structured array.

    Parameters
    ----------
    rows : array_like
        (N, 9) rows [x_c, ẋ_c, ẍ_c] at the control periods k / rate_hz (a scenario's
        ``command(np.arange(N) / rate_hz)``), or (N, 3) poses alone (rates and accelerations 0).
    rate_hz : float
        ``control.rate_hz``: row k is at t = k · (1 / rate_hz), FMPy's own grid of that step, so
        that FMPy hands the FMU row k exactly at period k.
    park : array_like of bool, optional
        (N,) the park request per row.

    Returns
    -------
    numpy.ndarray
        Fields ``time``, the ``command.*`` inputs and, with ``park``, ``park``.
    """
    rows = np.asarray(rows, dtype=np.float64)
    if rows.ndim != 2 or rows.shape[1] not in (3, 9) or len(rows) < 1:
        raise ValueError(f"command_signals: rows must be (N, 9) or (N, 3), got shape {rows.shape}")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"command_signals: rate_hz must be > 0, got {rate_hz}")
    fields: list[tuple[str, Any]] = [("time", np.float64)] + [(name, np.float64) for name in COMMAND_INPUTS]
    if park is not None:
        park = np.asarray(park, dtype=bool)
        if park.shape != (len(rows),):
            raise ValueError(f"command_signals: park must be ({len(rows)},), got shape {park.shape}")
        fields.append(("park", np.bool_))
    out = np.zeros(len(rows), dtype=fields)
    out["time"] = np.arange(len(rows)) * (1.0 / rate_hz)
    for k in range(rows.shape[1]):
        out[COMMAND_INPUTS[k]] = rows[:, k]
    if park is not None:
        out["park"] = park
    return out
