"""The FMI 2.0 FMUs (motionbase.outputs.fmu) in FMPy, a real importer, against mb.simulate: the same C code.

The FMUs are exported once per module (an export compiles the wrapper alone and links the
package's libmb archive, the one mb.simulate runs). Equality is checked to 1e-12 and is in fact
bit for bit: FMPy hands the FMU the rows mb.simulate evaluates, the plant starts from the same
numbers, and the same kernels run.
"""

from __future__ import annotations

import ctypes
import re
import subprocess
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.model_description import read_build_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

import motionbase as mb  # noqa: E402
from motionbase import _kernels  # noqa: E402
from motionbase.apps.cli import main  # noqa: E402
from motionbase.core.result import SensorFault  # noqa: E402
from motionbase.outputs import fmu  # noqa: E402

TOLERANCE = 1e-12
STATUS = _kernels.STATUS_BITS
PARKED = _kernels.MODES.index("parked")


@pytest.fixture(scope="module")
def fmus(params, tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("fmu")
    return {part: fmu.export_fmu(params, part, folder / f"{part}.fmu") for part in fmu.PARTS}


class Slave:
    """An FMU instance through FMPy's FMI 2.0 API, its log messages kept."""

    def __init__(self, path: Path, start_values: dict | None = None, name: str = "instance"):
        self.md = fmpy.read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []
        self.unzipped = fmpy.extract(str(path))
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.unzipped,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )

        def log(component, instance, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        # no FMPy logger proxy (one global for every instance): the FMU passes its messages whole
        self.callbacks = callbacks  # kept alive as long as the instance
        self.fmu.instantiate(callbacks=callbacks)
        self.fmu.setupExperiment(startTime=0.0)
        self.set(start_values or {})

    def set(self, values: dict) -> None:
        for name, value in values.items():
            kind = self.types[name]
            if kind == "Real":
                self.fmu.setReal([self.vr[name]], [float(value)])
            elif kind == "Integer":
                self.fmu.setInteger([self.vr[name]], [int(value)])
            else:
                self.fmu.setBoolean([self.vr[name]], [bool(value)])

    def reals(self, names: list[str]) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def integer(self, name: str) -> int:
        return int(self.fmu.getInteger([self.vr[name]])[0])

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s >= 3]


def names(prefix: str) -> list[str]:
    return [f"{prefix}[{k}]" for k in (1, 2, 3)]


POSE = ["z", "phi", "theta"]
RATES = ["z_rate", "phi_rate", "theta_rate"]


def worst(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b))) if a.size else 0.0


# -- the files ------------------------------------------------------------------------------------


@pytest.mark.parametrize("part", fmu.PARTS)
def test_fmus_validate_clean_and_carry_their_sources(fmus, part):
    path = fmus[part]
    assert validate_fmu(str(path)) == []  # schema, names, model structure, units, start values
    identifier = fmu.MODEL_IDENTIFIERS[part]
    with zipfile.ZipFile(path) as z:
        files = set(z.namelist())
        description = ET.fromstring(z.read("modelDescription.xml"))
    assert f"binaries/linux64/{identifier}.so" in files
    listed = [f.get("name") for f in description.findall("CoSimulation/SourceFiles/File")]
    # the wrapper, then libmb's loop: the kernels, both builds, and the runtime (and no runner, no MPC)
    assert listed[0] == "mb_fmu.c" and {"mb_runtime.c", "mb_kernels.c", "mb_kernels_v3.c"} <= set(listed)
    assert not {"mb_live.c", "mb_mpc.c", "mb_live.h", "mb_mpc.h"} & {Path(f).name for f in files}
    for name in (*listed, "mb_runtime.h", "mb_kernels.h", "mb_layout.h", "mb_fmi2.h", fmu.CONFIG):
        assert f"sources/{name}" in files, name
    # buildDescription.xml against the FMI 3.0 schema FMPy ships
    configurations = read_build_description(str(path), validate=True)
    assert configurations[0].sourceFileSets[0].sourceFiles == listed
    md = fmpy.read_model_description(str(path))
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == identifier
    # the binary exports the FMI 2.0 functions and nothing else, and needs only libc and libm
    with zipfile.ZipFile(path) as z:
        binary = Path(fmpy.extract(str(path))) / "binaries" / "linux64" / f"{identifier}.so"
        header = z.read("sources/mb_fmi2.h").decode()
    declared = set(re.findall(r"^#define (fmi2\w+) MB_FMI2\(", header, re.M))
    exported = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True).stdout
    assert {line.split()[-1] for line in exported.splitlines() if line.strip()} == declared
    assert len(declared) == 34  # the common functions and co-simulation's (FMI 2.0, 2.1 and 4.2)
    needed = subprocess.run(["ldd", str(binary)], capture_output=True, text=True).stdout
    assert {Path(line.split()[0]).name.split(".so")[0] for line in needed.splitlines()} <= {
        "linux-vdso", "libm", "libc", "ld-linux-x86-64"
    }  # fmt: skip
    assert float(md.defaultExperiment.stepSize) == 1e-4


def test_parameters_are_the_platform_with_units_and_descriptions(fmus, params):
    md = fmpy.read_model_description(str(fmus["closed-loop"]))
    variables = {v.name: v for v in md.modelVariables}
    p = params.vector(_kernels.PARAM_LAYOUT)
    platform = [v for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"][: len(p)]
    assert [float(v.start) for v in platform] == [float(x) for x in p]  # inf (no drive limit) included
    assert all(v.variability == "fixed" and v.description for v in platform)
    assert variables["payload.mass"].unit == "kg" and float(variables["payload.mass"].start) == 4000.0
    assert variables["payload.inertia[2,2]"].unit == "kg.m2"
    assert variables["motor.resistance"].unit == "Ohm"
    assert variables["safety.velocity[1]"].unit == "m/s" and variables["safety.velocity[2]"].unit == "rad/s"
    assert variables["workspace.roll[1]"].unit == "rad" and "low" in variables["workspace.roll[1]"].description
    assert "Appendix B" in variables["payload.mass"].description
    assert variables["limits.voltage"].start in ("INF", "inf") or float(variables["limits.voltage"].start) == np.inf
    units = {u.name: u for u in md.unitDefinitions}
    assert units["N.s/m"].baseUnit.kg == 1 and units["N.s/m"].baseUnit.s == -1
    assert variables["controller"].type == "Integer" and variables["park"].causality == "input"


def test_the_same_export_gives_the_same_file(fmus, params, tmp_path):
    again = fmu.export_fmu(params, "controller", tmp_path / "controller.fmu")
    assert again.read_bytes() == fmus["controller"].read_bytes()


def test_export_refuses_bad_arguments(params, tmp_path):
    with pytest.raises(fmu.FMUError, match="part must be one of closed-loop, plant, controller, got 'plnt'"):
        fmu.export_fmu(params, "plnt", tmp_path / "x.fmu")
    with pytest.raises(fmu.FMUError, match=r"must end in \.fmu"):
        fmu.export_fmu(params, "plant", tmp_path / "x.zip")
    with pytest.raises(fmu.FMUError, match="does not exist"):
        fmu.export_fmu(params, "plant", tmp_path / "nowhere" / "x.fmu")
    with pytest.raises(fmu.FMUError, match="params must be a motionbase Params"):
        fmu.export_fmu({"payload": 1}, "plant", tmp_path / "x.fmu")


def test_export_names_a_missing_compiler(params, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-here")
    with pytest.raises(fmu.FMUError, match="no C compiler 'no-such-compiler-here'"):
        fmu.export_fmu(params, "plant", tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()


@pytest.mark.parametrize("part", [1, 2, 3])
def test_the_wrapper_compiles_without_warnings(fmus, part, libmb, tmp_path):
    """C99, -Wall -Wextra -Wpedantic clean for each of the three parts, with libmb's compiler and flags."""
    with zipfile.ZipFile(fmus["plant"]) as z:
        z.extractall(tmp_path)
    config = tmp_path / "sources" / fmu.CONFIG
    config.write_text(config.read_text().replace("#define MB_FMU_PART 2", f"#define MB_FMU_PART {part}"))
    result = subprocess.run(
        [*libmb.cc, *libmb.cflags, "-Wpedantic", "-Werror", "-c", "-I", str(tmp_path / "sources"),
         str(tmp_path / "sources" / "mb_fmu.c"), "-o", str(tmp_path / "mb_fmu.o")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr


# -- the closed loop ------------------------------------------------------------------------------


def test_closed_loop_in_fmpy_equals_simulate_through_unpark_run_and_park(fmus, params):
    """FMPy's simulate_fmu, the user's path: the paper scenario, parked at the end by the park input."""
    rate = params.control.rate_hz
    duration = 0.5
    reference = mb.simulate(params, "paper", duration=duration, park=True)
    N = len(reference.t)
    # mb.simulate's periods of the command (the unpark, then the scenario), evaluated at k / rate; then the
    # last row held while the loop parks (its park at the first period after them)
    duration += reference.scenario.starts[-1]  # the unpark's duration, as mb.simulate adds it
    periods = int(round(duration * rate))
    assert N > periods + 0.1 * rate  # the park ran past the scenario
    rows = reference.scenario.command(np.arange(periods) / rate)
    rows = np.vstack([rows, np.repeat(rows[-1:], N + 1 - periods, axis=0)])
    park = np.arange(N + 1) >= periods
    signals = fmu.command_signals(rows, rate, park)
    started = time.perf_counter()
    result = fmpy.simulate_fmu(
        str(fmus["closed-loop"]), stop_time=N / rate, output_interval=1 / rate, input=signals, validate=True
    )
    elapsed = time.perf_counter() - started
    assert len(result) == N + 1
    state = np.column_stack([result[k] for k in POSE + RATES + names("current")])
    assert worst(state[:N], np.hstack([reference.x, reference.xd, reference.i])) <= TOLERANCE
    assert worst(np.column_stack([result[k] for k in names("leg_length")])[:N], reference.l) <= TOLERANCE
    # the period's values at t_k are those of the period that ended there: mb.simulate's row k - 1
    assert worst(np.column_stack([result[k] for k in names("voltage")])[1:], reference.v) <= TOLERANCE
    assert worst(np.column_stack([result[k] for k in names("force")])[1:], reference.F_a) <= TOLERANCE
    assert np.array_equal(result["status"][1:], reference.status.astype(int))
    assert worst(np.column_stack([result[f"governed.{a}"] for a in POSE])[1:], reference.x_cmd) <= TOLERANCE
    # it parked: the request, the stop, and verified rest at safety.park_pose
    assert result["mode"][-1] == PARKED and result["status"][-1] & STATUS["parked"]
    assert np.any(result["status"] & STATUS["stopping"])
    assert worst(state[-1, :3], params.safety.park_pose) < 1e-4
    print(f"\nclosed loop in FMPy: {N} periods ({N / rate:.3f} s) in {elapsed:.3f} s")


@pytest.mark.parametrize(
    ("settings", "options"),
    [
        ({}, {}),
        ({"controller": 1}, {"space": "joint"}),
        ({"controller": 2}, {"controller": "pd"}),
        ({"derivative_filter": False}, {"derivatives": "exact"}),
    ],
    ids=["operational", "joint", "pd", "exact-derivatives"],
)
def test_closed_loop_from_the_papers_start_equals_simulate(fmus, params, settings, options):
    """start_on_command: the governed command starts where mb.simulate starts it (the paper's initial error);
    each controller and the command's exact derivatives as mb.simulate's options choose them."""
    rate = params.control.rate_hz
    reference = mb.simulate(params, "paper", duration=0.3, **options)
    N = len(reference.t)
    rows = reference.scenario.command(np.arange(N) / rate)
    before = reference.scenario.command(np.array([-1 / rate]))[0]
    slave = Slave(fmus["closed-loop"], {"start_on_command": True, **settings})
    slave.fmu.enterInitializationMode()
    slave.fmu.setReal([slave.vr[k] for k in fmu.COMMAND_INPUTS], list(before))
    slave.fmu.exitInitializationMode()
    state, period = np.empty((N, 12)), np.empty((N, 6))
    status = np.empty(N, dtype=int)
    for k in range(N):
        state[k] = slave.reals(POSE + RATES + names("current") + names("leg_length"))
        slave.fmu.setReal([slave.vr[c] for c in fmu.COMMAND_INPUTS], list(rows[k]))
        slave.fmu.doStep(k / rate, 1 / rate)
        period[k] = slave.reals(names("voltage") + names("force"))
        status[k] = slave.integer("status")
    slave.close()
    assert worst(state, np.hstack([reference.x, reference.xd, reference.i, reference.l])) <= TOLERANCE
    assert worst(period, np.hstack([reference.v, reference.F_a])) <= TOLERANCE
    assert np.array_equal(status, reference.status.astype(int))
    assert reference.error[0, 0] > 0.1  # the paper's start: 0.2 m off the command


def test_a_pose_only_command_is_tracked_with_differentiate_command(fmus, params):
    """The pose alone (as a Simulink signal often is): differenced in the FMU, the paper is tracked as with
    its exact derivatives; left at 0, the governor takes each pose as a target at rest and lags."""
    rate = params.control.rate_hz
    reference = mb.simulate(params, "paper", duration=2.0, park=True)
    unpark = reference.scenario.starts[-1]
    n = int(round((2.0 + unpark) * rate))
    rows = reference.scenario.command(np.arange(n) / rate)
    late = int(round((unpark + 0.5) * rate))  # half a second into the scenario
    errors = {}
    for differentiate in (False, True):
        result = fmpy.simulate_fmu(
            str(fmus["closed-loop"]),
            stop_time=(n - 1) / rate,
            output_interval=1 / rate,
            input=fmu.command_signals(rows[:, :3], rate),
            start_values={"differentiate_command": differentiate},
        )
        x = np.column_stack([result[a] for a in POSE])
        errors[differentiate] = np.abs(x[late:n] - rows[late:, :3]).max(axis=0)
    exact = np.abs(reference.x[late:n] - rows[late:, :3]).max(axis=0)
    assert np.all(errors[True] < 1.5 * exact + 1e-5), (errors[True], exact)
    assert np.all(errors[False] > 10 * errors[True])


def test_a_coarser_step_runs_whole_periods_on_held_inputs(fmus, params):
    """A step of 10 periods equals 10 steps of one with the same inputs held."""
    rate = params.control.rate_hz
    command = [0.03, 0.05, -0.04, 0, 0, 0, 0, 0, 0]
    outputs = POSE + names("current") + names("voltage") + ["governed.z"]
    runs = []
    for periods in (1, 10):
        slave = Slave(fmus["closed-loop"])
        slave.fmu.enterInitializationMode()
        slave.fmu.exitInitializationMode()
        slave.fmu.setReal([slave.vr[c] for c in fmu.COMMAND_INPUTS], command)
        rows = []
        for k in range(0, 10_000, periods):
            slave.fmu.doStep(k / rate, periods / rate)
            if (k + periods) % 10 == 0:
                rows.append(slave.reals(outputs))
        runs.append(np.array(rows))
        slave.close()
    assert np.array_equal(runs[0], runs[1])
    assert abs(runs[1][-1, 0] - 0.03) < 1e-3  # it went there


def test_a_park_request_mid_run_stops_and_parks(fmus, params):
    """The park input during the run: brake to rest, park at safety.park_pose, stay parked."""
    rate = params.control.rate_hz
    slave = Slave(fmus["closed-loop"])
    slave.fmu.setDebugLogging(True, ["logEvents"])
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()
    slave.fmu.setReal([slave.vr[c] for c in fmu.COMMAND_INPUTS], [0.05, 0.1, 0.05, 0, 0, 0, 0, 0, 0])
    slave.fmu.doStep(0.0, 0.5)
    assert slave.integer("mode") == 0
    slave.set({"park": True})
    k, stopped = int(0.5 * rate), None
    while slave.integer("mode") != PARKED and k < 20 * rate:
        slave.fmu.doStep(k / rate, 0.01)
        k += 100
        if stopped is None and slave.integer("status") & (STATUS["stopping"] | STATUS["parking"]):
            stopped = k
    assert slave.integer("mode") == PARKED and stopped is not None
    assert worst(slave.reals(POSE), params.safety.park_pose) < 1e-4
    slave.set({"park": False})  # the loop stays parked: a park is not undone
    slave.fmu.doStep(k / rate, 0.1)
    assert slave.integer("mode") == PARKED
    events = [m for _, category, m in slave.messages if category == "logEvents"]
    assert any("a park was requested" in m for m in events) and any("parked, verified at rest" in m for m in events)
    slave.close()


# -- the plant and the controller, co-simulated -----------------------------------------------------


def test_plant_and_controller_cosimulated_equal_simulate_through_a_sensor_fault(fmus, params):
    """The controller FMU on the plant FMU: leg 2's reading lost for 1 ms, a controlled stop, then the park."""
    rate = params.control.rate_hz
    duration, lost = 0.4, SensorFault(leg=2, start=0.2, duration=0.001)
    reference = mb.simulate(params, "paper", duration=duration, sensor_faults=[lost])
    assert reference.fault is not None and reference.fault["parked"]
    N, n = len(reference.t), int(round(duration * rate))
    rows = reference.scenario.command(np.arange(n) / rate)
    rows = np.vstack([rows, np.repeat(rows[-1:], N - n, axis=0)])  # the last row held while it parks
    faults = np.zeros((N, 6))
    lost.add_to(faults[:n], rate)
    before = reference.scenario.command(np.array([-1 / rate]))[0]

    plant = Slave(fmus["plant"], name="plant")
    controller = Slave(fmus["controller"], {"start_on_command": True}, name="controller")
    sensors = names("leg_length") + names("leg_rate")
    for slave in (plant, controller):
        slave.fmu.enterInitializationMode()
    controller.fmu.setReal([controller.vr[s] for s in sensors], list(plant.reals(sensors)))
    controller.fmu.setReal([controller.vr[c] for c in fmu.COMMAND_INPUTS], list(before))
    for slave in (plant, controller):
        slave.fmu.exitInitializationMode()
    state, voltage, x_hat = np.empty((N, 9)), np.empty((N, 3)), np.empty((N, 3))
    status = np.empty(N, dtype=int)
    for k in range(N):
        t = k / rate
        state[k] = plant.reals(POSE + RATES + names("current"))
        readings = plant.reals(sensors) + faults[k]  # NaN: the lost reading
        controller.fmu.setReal([controller.vr[s] for s in sensors], list(readings))
        controller.fmu.setReal([controller.vr[c] for c in fmu.COMMAND_INPUTS], list(rows[k]))
        voltage[k] = controller.reals(names("voltage"))  # direct feedthrough: this period's, from these readings
        status[k] = controller.integer("status")
        x_hat[k] = controller.reals([f"estimate.{a}" for a in POSE])
        plant.fmu.setReal([plant.vr[v] for v in names("voltage")], list(voltage[k]))
        plant.fmu.doStep(t, 1 / rate)
        controller.fmu.doStep(t, 1 / rate)
    assert controller.integer("mode") == PARKED
    warnings = [m for s, _, m in controller.messages if s == 1]
    assert len(warnings) == 1 and "leg_length[2] is NaN: a lost reading" in warnings[0]  # once, not per period
    for slave in (plant, controller):
        slave.close()
    assert worst(state, np.hstack([reference.x, reference.xd, reference.i])) <= TOLERANCE
    assert worst(voltage, reference.v) <= TOLERANCE
    assert worst(x_hat, reference.x_hat) <= TOLERANCE
    assert np.array_equal(status, reference.status.astype(int))
    k = int(round(lost.start * rate))
    assert status[k] & STATUS["sensor_fault"] and status[k] & STATUS["stopping"]


def test_plant_in_fmpy_equals_the_plant_kernel(fmus, params):
    """The plant FMU under constant voltages equals Plant.step from the same start, period by period."""
    rate = params.control.rate_hz
    plant = mb.Plant(params)
    v = np.array([20.0, -15.0, 5.0])
    N = 500
    signals = np.zeros(N + 1, dtype=[("time", float)] + [(name, float) for name in names("voltage")])
    signals["time"] = np.arange(N + 1) * (1 / rate)
    for k, name in enumerate(names("voltage")):
        signals[name] = v[k]
    result = fmpy.simulate_fmu(str(fmus["plant"]), stop_time=N / rate, output_interval=1 / rate, input=signals)
    state = plant.equilibrium(np.zeros(3))
    expected = [state]
    for _ in range(N):
        state = plant.step(state, v, 1 / rate)  # substeps = 1 in the paper's preset
        expected.append(state)
    got = np.column_stack([result[k] for k in POSE + RATES + names("current")])
    assert worst(got, np.array(expected)) <= TOLERANCE
    lengths, rates = plant.outputs(expected[-1], v)[:2]
    assert worst([result[k][-1] for k in names("leg_length")], lengths) <= TOLERANCE
    assert worst([result[k][-1] for k in names("leg_rate")], rates) <= TOLERANCE


def test_parameters_are_tunable_at_instantiation(fmus, params):
    """A heavier payload set at instantiation runs as mb.simulate with that payload.

    The start currents are then the FMU's own equilibrium (a 3x3 solve in C, not NumPy's), equal to
    an ulp (3.6e-15 A of 16 A here); the run stays within 1e-12 of mb.simulate's.
    """
    rate = params.control.rate_hz
    heavy = params.replace(**{"payload.mass": 4400.0})
    reference = mb.simulate(heavy, "paper", duration=0.2)
    N = len(reference.t)
    rows = reference.scenario.command(np.arange(N) / rate)
    before = reference.scenario.command(np.array([-1 / rate]))[0]
    slave = Slave(fmus["closed-loop"], {"payload.mass": 4400.0, "start_on_command": True})
    slave.fmu.enterInitializationMode()
    slave.fmu.setReal([slave.vr[c] for c in fmu.COMMAND_INPUTS], list(before))
    slave.fmu.exitInitializationMode()
    start = slave.reals(names("current"))
    state = np.empty((N, 9))
    for k in range(N):
        state[k] = slave.reals(POSE + RATES + names("current"))
        slave.fmu.setReal([slave.vr[c] for c in fmu.COMMAND_INPUTS], list(rows[k]))
        slave.fmu.doStep(k / rate, 1 / rate)
    slave.close()
    assert worst(start, reference.i[0]) <= 1e-13 * np.abs(reference.i[0]).max()  # the C solve: to an ulp
    assert worst(state[:, :6], np.hstack([reference.x, reference.xd])) <= TOLERANCE
    assert worst(state[:, 6:], reference.i) <= TOLERANCE
    assert not np.allclose(reference.i[0], mb.simulate(params, "paper", duration=1e-3).i[0])  # it is heavier


# -- hostile calls -----------------------------------------------------------------------------------


def started(path: Path, values: dict | None = None) -> Slave:
    slave = Slave(path, values)
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()
    return slave


def refused(call, status: int = 3) -> FMICallException:
    with pytest.raises(FMICallException) as error:
        call()
    assert error.value.status == status
    return error.value


@pytest.mark.parametrize("part", fmu.PARTS)
def test_a_step_finer_than_the_period_is_refused_and_the_fmu_goes_on(fmus, params, part):
    slave = started(fmus[part])
    refused(lambda: slave.fmu.doStep(0.0, 0.5e-4))
    assert "finer than the control period 0.0001 s" in slave.errors()[-1]
    refused(lambda: slave.fmu.doStep(0.0, 1.5e-4))
    assert "not a whole number of control periods" in slave.errors()[-1]
    refused(lambda: slave.fmu.doStep(0.1, 1e-4))
    assert "is not this FMU's time" in slave.errors()[-1]
    refused(lambda: slave.fmu.doStep(0.0, float("nan")))
    slave.fmu.doStep(0.0, 1e-4)  # a whole period still runs
    slave.fmu.doStep(1e-4, 1e-3)
    slave.close()


def test_fmpy_refuses_to_run_finer_than_the_period_with_the_fmus_message(fmus, capsys):
    with pytest.raises(FMICallException) as error:
        fmpy.simulate_fmu(str(fmus["closed-loop"]), stop_time=0.01, output_interval=5e-5)
    assert error.value.status == 3 and "fmi2DoStep" in str(error.value)
    printed = capsys.readouterr().out  # FMPy's own logger prints the FMU's message
    assert "[ERROR] fmi2DoStep: the communication step 5.0000000000000002e-05 s is finer than the control period" in (
        printed
    )


def test_a_nan_voltage_into_the_plant_is_refused(fmus):
    slave = started(fmus["plant"])
    refused(lambda: slave.fmu.setReal([slave.vr["voltage[2]"]], [float("nan")]))
    assert "input voltage[2] must be a finite voltage, got nan" in slave.errors()[-1]
    refused(lambda: slave.fmu.setReal([slave.vr["voltage[1]"]], [float("inf")]))
    slave.fmu.doStep(0.0, 1e-3)
    assert np.all(np.isfinite(slave.reals(POSE + names("current"))))
    slave.close()


def test_a_nan_command_is_replaced_with_a_warning(fmus):
    """libmb keeps the last finite command: a warning, the status says so, the platform stays put."""
    slave = started(fmus["closed-loop"])
    slave.fmu.doStep(0.0, 0.05)
    status = slave.fmu.fmi2SetReal(slave.fmu.component, (ctypes.c_uint * 1)(slave.vr["command.phi"]), 1,
                                   (ctypes.c_double * 1)(float("nan")))  # fmt: skip
    assert status == 1  # fmi2Warning
    slave.fmu.doStep(0.05, 1e-4)
    assert slave.integer("status") & STATUS["command_invalid"]
    slave.fmu.doStep(0.05 + 1e-4, 0.05)
    assert np.all(np.isfinite(slave.reals(POSE + names("voltage")))) and worst(slave.reals(POSE), [0, 0, 0]) < 1e-3
    assert "command.phi is NaN: an invalid command" in [m for s, _, m in slave.messages if s == 1][0]
    slave.close()


def test_bad_parameters_and_calls_are_refused_with_their_names(fmus):
    slave = Slave(fmus["closed-loop"])
    refused(lambda: slave.fmu.setReal([slave.vr["payload.mass"]], [float("nan")]))
    assert "parameter payload.mass cannot be NaN" in slave.errors()[-1]
    refused(lambda: slave.fmu.setReal([10_000], [1.0]))
    assert "no variable has value reference 10000" in slave.errors()[-1]
    refused(lambda: slave.fmu.setInteger([slave.vr["payload.mass"]], [1]))
    assert "payload.mass (value reference 1) is a Real" in slave.errors()[-1]
    refused(lambda: slave.fmu.setReal([slave.vr["z"]], [1.0]))
    assert "z is an output" in slave.errors()[-1]
    slave.set({"control.rate_hz": 0.0})
    slave.fmu.enterInitializationMode()
    refused(lambda: slave.fmu.exitInitializationMode())
    assert "parameter control.rate_hz is refused: p[59] control.rate_hz = 0: must be > 0" in slave.errors()[-1]
    refused(lambda: slave.fmu.doStep(0.0, 1e-4))  # in its error state until reset
    slave.fmu.reset()
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()
    refused(lambda: slave.fmu.setReal([slave.vr["payload.mass"]], [4200.0]))
    assert "payload.mass is a parameter fixed at initialization" in slave.errors()[-1]
    slave.fmu.doStep(0.0, 1e-4)
    slave.close()
    bad = Slave(fmus["plant"], {"simulation.substeps": 0})
    bad.fmu.enterInitializationMode()
    refused(lambda: bad.fmu.exitInitializationMode())
    assert "simulation.substeps must be 1 to 10000, got 0" in bad.errors()[-1]


# what Params refuses, the FMU refuses at its start with libmb's words (mb_params_describe), the same check
REFUSED_AT_START = [
    ({"payload.mass": -4000.0}, "p[1] payload.mass = -4000: must be > 0"),
    ({"payload.mass": float("inf")}, "p[1] payload.mass = inf: must be finite"),
    ({"legs.viscous": -1.0}, "p[40] legs.viscous = -1: must be >= 0"),
    ({"workspace.roll[1]": 0.1}, "p[64] workspace.roll = [0.1, 0.383972]: must be [low, high] with low < 0 < high"),
    ({"payload.inertia[1,2]": 10.0}, "p[3] payload.inertia[0][1] = 10: must be symmetric, [1][0] is 0"),
    ({"payload.inertia[2,2]": -5667.0}, "p[2] payload.inertia: must be positive definite, its eigenvalues are -5667"),
    ({"control.filter_hz": 6000.0}, "p[58] control.filter_hz = 6000 Hz: must be below 0.5 times control.rate_hz"),
    ({"safety.park_pose[2]": 0.5}, "p[79] safety.park_pose[1] = 0.5: outside the declared workspace"),
    ({"geometry.leg_length_min": 3.5}, "p[32] geometry.leg_length_min = 3.5 m: must be below geometry.leg_length_max"),
    ({"limits.voltage": 0.0}, "p[60] limits.voltage = 0: must be > 0"),
    # a workspace the legs cannot reach: they would run to 1.58 m against the 1.6 m end of their stroke
    ({"workspace.heave[2]": 0.9}, "p[62..67] workspace: the pose z, phi, theta = 0.34, -0.383972, -0.296706 needs"),
]


@pytest.mark.parametrize(("values", "message"), REFUSED_AT_START)
def test_a_platform_params_would_refuse_is_refused_at_start(fmus, params, values, message):
    """Every part refuses it at fmi2ExitInitializationMode, naming the variable, with libmb's message."""
    name = next(iter(values))
    named = f"<dict>: ({re.escape(name.split('[')[0])}|workspace):"  # the key, or the workspace as a whole
    with pytest.raises(mb.ParameterError, match=named):  # the same platform in Python
        mb.Params.from_dict(_changed(params.to_dict(), values))
    p = params.vector(_kernels.PARAM_LAYOUT)
    for part in fmu.PARTS:
        slave = Slave(fmus[part], values)
        for variable, value in values.items():
            p[slave.vr[variable]] = value  # the platform's parameters come first, in the order of p
        problem = _kernels.check_params(p)
        slave.fmu.enterInitializationMode()
        refused(lambda slave=slave: slave.fmu.exitInitializationMode())
        assert message in slave.errors()[-1] and slave.errors()[-1].endswith(f"is refused: {problem[4]}")
        assert slave.errors()[-1].startswith("parameter ")


def test_a_start_pose_outside_the_workspace_is_refused(fmus):
    """The plant starts at rest at start.*: 5 m away is no pose of the platform (and none of its legs)."""
    for part in ("closed-loop", "plant"):
        slave = Slave(fmus[part], {"start.z": 5.0})
        slave.fmu.enterInitializationMode()
        refused(lambda slave=slave: slave.fmu.exitInitializationMode())
        assert "parameter start.z = 5 is outside the declared workspace [-0.22, 0.22]" in slave.errors()[-1]
        slave = Slave(fmus[part], {"start.theta": -0.25})  # inside: it starts there
        slave.fmu.enterInitializationMode()
        slave.fmu.exitInitializationMode()
        assert abs(slave.reals(["theta"])[0] + 0.25) < 1e-12
        slave.close()


def _changed(data: dict, values: dict) -> dict:
    """A platform's nested mapping with FMU-named entries changed (``a.b[i,j]`` is row i, column j)."""
    import copy

    data = copy.deepcopy(data)
    for name, value in values.items():
        key, _, index = name.partition("[")
        section, _, field = key.rpartition(".")
        table = data[section] if section else data
        if not index:
            table[field] = value
            continue
        place = [int(i) - 1 for i in index.rstrip("]").split(",")]
        target = table[field]
        for i in place[:-1]:
            target = target[i]
        target[place[-1]] = value
    return data


def test_outputs_wait_for_initialization_and_follow_it(fmus, params):
    slave = Slave(fmus["controller"])
    refused(lambda: slave.fmu.getReal([slave.vr["voltage[1]"]]))
    assert "outputs are available from fmi2EnterInitializationMode on" in slave.errors()[-1]
    slave.fmu.enterInitializationMode()
    at_rest = slave.reals(names("voltage"))  # the set-up from the start values: neutral, at rest
    slave.set({"leg_length[1]": float(slave.md.modelVariables[slave.vr["leg_length[1]"]].start) - 0.05})
    moved = slave.reals(names("voltage"))  # set up again from the changed reading
    assert np.all(np.isfinite(at_rest)) and not np.array_equal(at_rest, moved)
    slave.fmu.exitInitializationMode()
    assert np.array_equal(slave.reals(names("voltage")), moved)
    slave.close()


def test_command_signals_refuses_bad_rows():
    with pytest.raises(ValueError, match=r"rows must be \(N, 9\) or \(N, 3\), got shape \(4, 5\)"):
        fmu.command_signals(np.zeros((4, 5)), 1e4)
    with pytest.raises(ValueError, match="rate_hz must be > 0, got 0"):
        fmu.command_signals(np.zeros((4, 3)), 0.0)
    with pytest.raises(ValueError, match=r"park must be \(4,\), got shape \(3,\)"):
        fmu.command_signals(np.zeros((4, 3)), 1e4, park=[0, 1, 0])
    signals = fmu.command_signals(np.ones((4, 3)), 1e4, park=[0, 0, 1, 1])
    assert list(signals["time"]) == [k * (1 / 1e4) for k in range(4)] and signals["command.z_rate"].sum() == 0


def test_the_controller_refuses_readings_no_pose_has(fmus):
    slave = Slave(fmus["controller"], {"leg_length[1]": 10.0})
    slave.fmu.enterInitializationMode()
    refused(lambda: slave.fmu.exitInitializationMode())
    assert "the supervised loop cannot start: the leg readings at the start" in slave.errors()[-1]
    assert "l = 10, " in slave.errors()[-1]


def test_a_diverging_plant_is_an_error_not_a_crash(fmus):
    slave = started(fmus["plant"])
    slave.set({"voltage[1]": 1e306, "voltage[2]": -1e306})
    refused(lambda: slave.fmu.doStep(0.0, 0.01))
    assert "the plant's state went non-finite" in slave.errors()[-1]
    refused(lambda: slave.fmu.doStep(0.0, 1e-4))
    assert "error state" in slave.errors()[-1]


def test_a_wrong_guid_is_refused(fmus):
    md = fmpy.read_model_description(str(fmus["plant"]))
    instance = FMU2Slave(
        guid="{00000000-0000-0000-0000-000000000000}",
        unzipDirectory=fmpy.extract(str(fmus["plant"])),
        modelIdentifier=md.coSimulation.modelIdentifier,
    )
    with pytest.raises(Exception, match="Failed to instantiate"):
        instance.instantiate()


def test_fmu_states_restore_and_serialize(fmus, params):
    slave = started(fmus["closed-loop"])
    slave.fmu.setReal([slave.vr[c] for c in fmu.COMMAND_INPUTS], [0.05, 0, 0, 0, 0, 0, 0, 0, 0])
    slave.fmu.doStep(0.0, 0.01)
    saved = slave.fmu.getFMUstate()
    slave.fmu.doStep(0.01, 0.01)
    first = slave.reals(POSE + names("voltage"))
    serialized = slave.fmu.serializeFMUstate(saved)
    slave.fmu.setFMUstate(saved)
    slave.fmu.doStep(0.01, 0.01)
    assert np.array_equal(slave.reals(POSE + names("voltage")), first)
    restored = slave.fmu.deSerializeFMUstate(serialized)
    slave.fmu.setFMUstate(restored)
    slave.fmu.doStep(0.01, 0.01)
    assert np.array_equal(slave.reals(POSE + names("voltage")), first)
    slave.fmu.freeFMUstate(saved)
    slave.fmu.freeFMUstate(restored)
    slave.close()


# -- from its sources ---------------------------------------------------------------------------------


@pytest.mark.heavy
@pytest.mark.slow
def test_fmpy_builds_the_plant_from_its_sources_alone(fmus, params, tmp_path):
    """An importer compiles the FMU from sources/ (FMPy's CMake build): the same results."""
    from fmpy.build import build_platform_binary

    with zipfile.ZipFile(fmus["plant"]) as z:
        z.extractall(tmp_path)
    binary = tmp_path / "binaries" / "linux64" / "motionbase_plant.so"
    binary.unlink()
    build_platform_binary(str(tmp_path))
    assert binary.is_file()
    rate = params.control.rate_hz
    signals = np.zeros(2, dtype=[("time", float), ("voltage[1]", float)])
    signals["time"] = [0.0, 1.0]
    signals["voltage[1]"] = 10.0
    rebuilt = fmpy.simulate_fmu(str(tmp_path), stop_time=0.05, output_interval=1 / rate, input=signals)
    shipped = fmpy.simulate_fmu(str(fmus["plant"]), stop_time=0.05, output_interval=1 / rate, input=signals)
    for name in POSE + names("current"):
        assert worst(rebuilt[name], shipped[name]) <= TOLERANCE


def test_the_export_command(tmp_path, capsys):
    """``motionbase export fmu``: the file, its part and its counts; bad options in one line."""
    heavier = tmp_path / "heavier.toml"
    heavier.write_text('extends = "paper"\n\n[payload]\nmass = 4200.0\n')
    argv = ["export", "fmu", "--params", str(heavier), "--part", "plant", "--out", str(tmp_path / "p.fmu")]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "p.fmu: plant FMU (FMI 2.0 co-simulation, linux64), 85 parameters, 3 inputs, 18 outputs, step 0.0001 s" in (
        printed
    )
    md = fmpy.read_model_description(str(tmp_path / "p.fmu"))
    assert float(next(v.start for v in md.modelVariables if v.name == "payload.mass")) == 4200.0
    assert main(["export", "fmu", "--part", "everything", "--out", "x.fmu"]) == 2
    assert "--part" in capsys.readouterr().err
    assert main(["export", "fmu", "--preset", "nope", "--out", str(tmp_path / "x.fmu")]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err
