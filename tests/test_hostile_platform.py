"""Hostile input round 4, kinds 1 and 2 of issue 37: the platform never leaves its limits unrefused, nothing crashes.

Kind 1. A parameter no platform has is refused by ``Params``, by the FMU at its start and by
``mb_loop_init`` in a C program (``tests/test_libmb.c --init``, a deployer's edited vector), each naming
it: the one check is libmb's ``mb_params_check``. Every command that runs the loop ends as
``simulate`` does, exit 3 naming the fault when the stop is not verified parked. A flight beyond any
vehicle's is refused where flights are checked, and the optimum's command never leaves its bounds.
Kind 2. A serialized FMU state corrupted anywhere is refused, or runs as a valid state: never a crash.
"""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import motionbase as mb
from motionbase import _kernels
from motionbase.apps.cli import common, main
from motionbase.studies import flight, mpc, omct
from tests.conftest import c_program
from tests.test_hostile import _flight_file
from tests.test_libmb import ROOT, write_vector

fmpy = pytest.importorskip("fmpy")
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from motionbase.outputs import fmu  # noqa: E402
from tests.test_fmu import Slave, _changed, refused  # noqa: E402

PARAMS = mb.Params.preset("paper")

# the bad parameters, as FMU variables (the platform's come first, in the order of p: the value
# reference is the index), and the key Params names
BAD = {
    "payload mass -4000": ({"payload.mass": -4000.0}, "payload.mass"),
    "payload mass 0": ({"payload.mass": 0.0}, "payload.mass"),
    "rate_hz 0": ({"control.rate_hz": 0.0}, "control.rate_hz"),
    "rate_hz -10000": ({"control.rate_hz": -10000.0}, "control.rate_hz"),
    "voltage limit 0": ({"limits.voltage": 0.0}, "limits.voltage"),
    "voltage limit -50": ({"limits.voltage": -50.0}, "limits.voltage"),
    "negative safety velocity": ({"safety.velocity[2]": -0.5}, "safety.velocity"),
    "inverted workspace": ({"workspace.heave[1]": 0.22, "workspace.heave[2]": -0.22}, "workspace.heave"),
    "park pose outside the workspace": ({"safety.park_pose[1]": 0.5}, "safety.park_pose"),
    "asymmetric inertia": ({"payload.inertia[1,2]": 10.0}, "payload.inertia"),
    "resistance 0": ({"motor.resistance": 0.0}, "motor.resistance"),
    "workspace beyond the strokes": ({"workspace.heave[2]": 0.9}, "workspace"),
    "indefinite inertia": ({"payload.inertia[2,2]": -5667.0}, "payload.inertia"),
    "inertia no rigid body has": ({"payload.inertia[3,3]": 20000.0}, "payload.inertia"),
}
NAMES = {v.name: k for k, v in enumerate(fmu.part_variables(PARAMS, "closed-loop")) if v.slot == "P"}


def _changed_vector(values: dict[str, float]) -> np.ndarray:
    p = PARAMS.vector(_kernels.PARAM_LAYOUT)
    for name, value in values.items():
        p[NAMES[name]] = value
    return p


@pytest.fixture(scope="module")
def closed_loop_fmu(tmp_path_factory) -> Path:
    return fmu.export_fmu(PARAMS, "closed-loop", tmp_path_factory.mktemp("fmu") / "closed-loop.fmu")


@pytest.fixture(scope="module")
def init_vector(libmb, tmp_path_factory) -> Path:
    return c_program(libmb, [ROOT / "tests" / "test_libmb.c"], tmp_path_factory.mktemp("c") / "test_libmb")


def what_params_says(values: dict[str, float]) -> str:
    with pytest.raises(mb.ParameterError) as error:
        mb.Params.from_dict(_changed(PARAMS.to_dict(), values))
    return str(error.value)


def what_the_fmu_says(path: Path, values: dict[str, float]) -> str:
    slave = Slave(path, values)
    slave.fmu.enterInitializationMode()
    refused(lambda: slave.fmu.exitInitializationMode())
    slave.fmu.freeInstance()
    return slave.errors()[-1]


def what_mb_loop_init_says(exe: Path, folder: Path, values: dict[str, float]) -> tuple[int, str]:
    plant = write_vector(folder / "plant.txt", PARAMS)
    edited = folder / "edited.txt"
    np.savetxt(edited, _changed_vector(values), fmt="%.17g")
    out = subprocess.run(
        [str(exe), "--init", str(plant), str(edited)], capture_output=True, text=True, check=True
    ).stdout
    code, _, message = out.strip().partition(": ")[2].partition(" ")
    return int(code), message


# -- kind 1: one check, the same words in Python, the FMU and C ---------------------------------------


@pytest.mark.parametrize("case", sorted(BAD))
def test_params_the_fmu_and_mb_loop_init_refuse_it_naming_it(case, closed_loop_fmu, init_vector, tmp_path):
    values, key = BAD[case]
    said = what_params_says(values)
    assert said.startswith(f"<dict>: {key}"), said
    code, message = what_mb_loop_init_says(init_vector, tmp_path, values)
    assert code == -4 and key in message, message  # MB_ERROR_PARAMS, naming p[index] and the key
    reported = _kernels.check_params(_changed_vector(values))  # the binding's is the same check
    assert message == reported[4] and message.startswith("p[") and reported[1].startswith(key), message
    logged = what_the_fmu_says(closed_loop_fmu, values)
    assert logged.startswith("parameter ") and logged.endswith(f" is refused: {message}"), logged


def test_a_start_pose_5_m_away_is_refused(closed_loop_fmu):
    """No platform parameter: the start. The FMU's plant, libmb's start on the command, simulate's: each refuses."""
    logged = what_the_fmu_says(closed_loop_fmu, {"start.z": 5.0})
    assert (
        logged
        == "parameter start.z = 5 is outside the declared workspace [-0.22, 0.22] (workspace.heave[1] and the next)"
    )
    five = PARAMS.replace(**{"trajectory.heave_offset": 4.8})  # the paper's command (0.2 m at t = 0), 5 m down
    with pytest.raises(ValueError, match="the command starts at z = 5, outside the workspace"):
        mb.simulate(five, "paper", start="on-trajectory", duration=0.01)
    loop = _kernels.Loop
    model = _kernels.Model(PARAMS.vector(_kernels.PARAM_LAYOUT))
    l0 = model.leg_lengths(np.zeros(3))
    with pytest.raises(ValueError, match="outside the workspace on a start on it"):
        loop(model, "operational", l0, np.zeros(3), np.array([5.0, 0, 0, 0, 0, 0, 0, 0, 0]), on_trajectory=True)
    with pytest.raises(ValueError, match="no pose|outside the strokes|have no pose"):
        loop(model, "operational", model.leg_lengths(np.array([-5.0, 0, 0])), np.zeros(3))  # 5 m up


def test_the_binding_refuses_a_vector_params_would_refuse():
    """A vector built by hand (no Params) reaches libmb's check all the same: Loop and Run refuse to start."""
    model = _kernels.Model(_changed_vector({"payload.mass": -4000.0}))
    l0 = model.leg_lengths(np.zeros(3))
    with pytest.raises(ValueError, match=r"Loop: the parameters are no platform's: p\[1\] payload.mass = -4000"):
        _kernels.Loop(model, "operational", l0, np.zeros(3))
    with pytest.raises(ValueError, match=r"simulate: the parameters are no platform's: p\[1\] payload.mass"):
        _kernels.Run(model, "operational", np.zeros(9), None, True, 1)


def test_every_problem_has_words_in_python_and_c():
    """Each problem libmb reports is put in words by Params (the message starts with its key) and by C."""
    edits = {
        "not_finite": {"payload.mass": float("nan")},
        "not_positive": {"payload.mass": -1.0},
        "negative": {"legs.viscous": -1.0},
        "too_large": {"payload.mass": 1e12},
        "too_small": {"payload.mass": 1e-12},
        "range_order": {"workspace.roll[1]": 0.1},
        "not_symmetric": {"payload.inertia[1,2]": 10.0},
        "not_positive_definite": {"payload.inertia[2,2]": -5667.0},
        "not_rigid": {"payload.inertia[3,3]": 20000.0},
        "stroke_order": {"geometry.leg_length_min": 3.5},
        "shared_joint": {f"geometry.base_joints[2,{k}]": PARAMS.geometry.base_joints[0][k - 1] for k in (1, 2, 3)},
        "neutral_outside_stroke": {"geometry.leg_length_max": 2.0},
        "singular_at_neutral": {
            f"geometry.base_joints[{r},1]": PARAMS.geometry.platform_joints[r - 1][0] + 2.2 for r in (1, 2, 3)
        }
        | {f"geometry.base_joints[{r},3]": PARAMS.geometry.platform_joints[r - 1][2] for r in (1, 2, 3)},
        "workspace_outside_stroke": {"workspace.heave[2]": 0.9},
        "park_outside_workspace": {"safety.park_pose[2]": 0.5},
        "natural_frequency_too_high": {"control.natural_frequency": 4000.0},
        "filter_too_high": {"control.filter_hz": 6000.0},
    }
    missing = set(_kernels.PARAM_PROBLEMS) - {"ok", "ill_conditioned", "joints_too_close"} - set(edits)
    assert not missing  # the two conditioning problems: test_hostile_api's singular geometries
    for problem, values in edits.items():
        vector = _changed_vector(values)
        reported = _kernels.check_params(vector)
        assert reported is not None and reported[0] == problem, (problem, reported)
        assert reported[4].startswith("p[") and "problem" not in reported[4], reported[4]
        said = what_params_says(values)
        assert said.startswith(f"<dict>: {reported[1].split('.')[0]}"), (problem, said)


# -- kind 1: every command that runs the loop ends as simulate does -----------------------------------


def _weak(tmp_path: Path) -> Path:
    """The realistic platform on a 50 V / 5 A drive: it cannot hold its payload, saturates, and never parks."""
    path = tmp_path / "weak.toml"
    path.write_text('extends = "realistic"\n[limits]\nvoltage = 50.0\ncurrent = 5.0\n')
    return path


def test_simulate_exits_3_naming_the_fault(tmp_path, capsys):
    argv = ["simulate", "--params", str(_weak(tmp_path)), "--duration", "0.1", "--out", str(tmp_path / "o")]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert (
        "simulate paper: a fault (saturation_fault) at 0.05 s started a controlled stop: the platform was not " in err
    )
    assert "verified parked (exit 3; docs/safety.md)" in err


@pytest.mark.slow  # a cued flight and its stop, 10 s of the loop with the perception and the figures
def test_cue_exits_3_naming_the_fault(tmp_path, capsys):
    flights = [_flight_file(tmp_path / "one.csv", seconds=0.5), _flight_file(tmp_path / "two.csv", seconds=0.5)]
    argv = ["cue", "--params", str(_weak(tmp_path)), "--input", *map(str, flights), "--out", str(tmp_path / "o")]
    assert main(argv) == 3
    err = capsys.readouterr().err
    for name in ("one", "two"):
        assert f"cue {name}: a fault (saturation_fault) at 0.05 s started a controlled stop" in err


def test_batch_and_sweep_exit_3_naming_the_run_and_the_fault(tmp_path, capsys):
    weak = _weak(tmp_path)
    argv = ["batch", "--params", str(weak), "--runs", "1", "--duration", "0.1", "--out", str(tmp_path / "b")]
    assert main(argv) == 3
    assert "batch run 0: a fault (saturation_fault) at" in capsys.readouterr().err
    spec = tmp_path / "sweep.toml"
    spec.write_text(
        f'[sweep]\nbase = "{weak}"\n[scenario]\nname = "paper"\nduration = 0.1\n'
        "[grid]\n'payload.mass' = [3900.0, 4000.0]\n"
    )
    assert main(["sweep", str(spec), "--out", str(tmp_path / "s"), "--no-progress"]) == 3
    err = capsys.readouterr().err
    assert "sweep run 0: a fault (saturation_fault)" in err and "sweep run 1: a fault (saturation_fault)" in err
    # a platform that holds itself ends verified: exit 0
    assert main(["batch", "--runs", "1", "--duration", "0.05", "--out", str(tmp_path / "ok")]) == 0


def test_an_omct_run_keeps_its_fault(tmp_path):
    """Each run of the OMCT records the fault that stopped it (at 1 kHz: the same chain, a tenth of the periods)."""
    weak = mb.Params.from_toml(_weak(tmp_path)).replace(**{"control.rate_hz": 1000.0})
    run = omct.measure(weak, "fz", 10.0)
    assert run.fault is not None and "saturation_fault" in run.fault["status"] and not run.fault["parked"]


def test_omct_exits_3_naming_the_run_and_the_fault(tmp_path, capsys, monkeypatch):
    fault = {"time": 0.05, "status": ["saturation_fault"], "parked": False}
    runs = {("fz", 10.0): omct.Run("fz", 10.0, 1.0, {}, 0.0, False, 0.0, (0.0, 0.0, 0.0), fault)}
    command = sys.modules["motionbase.apps.cli.omct"]
    monkeypatch.setattr(command.omct, "omct", lambda params, **options: SimpleNamespace(runs=runs))
    monkeypatch.setattr(command.omct_files, "write_outputs", lambda result, folder, provenance: [])
    monkeypatch.setattr(command.omct_files, "format_table", lambda result: "")
    assert main(["omct", "--out", str(tmp_path / "o")]) == 3
    assert "omct fz at 10 rad/s: a fault (saturation_fault) at 0.05 s started a controlled stop" in (
        capsys.readouterr().err
    )
    runs[("fz", 10.0)] = omct.Run("fz", 10.0, 1.0, {}, 0.0, False, 0.0, (0.0, 0.0, 0.0), {**fault, "parked": True})
    assert main(["omct", "--out", str(tmp_path / "p")]) == 0


def test_a_live_session_and_its_replay_name_the_faults_they_saw():
    """Their summaries keep no fault record: the faults are named from the status bits seen."""
    events = {"saturation_fault": {"first": 1.25, "periods": 7, "time": 7e-4}, "voltage_limited": {"first": 1.0}}
    summary = {"parked": False, "events": events, "park": True}
    assert common.stop_problem(summary) == "asked to park at the end (faults seen: saturation_fault from 1.25 s)"
    assert common.stop_problem({**summary, "parked": True}) is None
    assert common.park_verdict({"live session": common.stop_problem(summary)}) == common.EXIT_UNVERIFIED


def test_a_sweep_row_names_its_fault():
    row = {"stop.verified": 0.0, "fault.status": float(_kernels.STATUS_SENSOR_FAULT), "fault.time": 0.8}
    assert common.row_stop_problem(row) == "a fault (sensor_fault) at 0.8 s started a controlled stop"
    assert common.row_stop_problem({**row, "stop.verified": 1.0}) is None
    assert common.row_stop_problem({**row, "stop.verified": float("nan")}) is None  # none needed, or the run failed
    assert common.row_stop_problem({**row, "fault.status": float("nan")}) == "asked to park at the end"


# -- kind 1: a flight beyond any vehicle's, and the optimum's bounds -----------------------------------


@pytest.mark.parametrize("column, value", [(3, 1e300), (5, -1e300), (1, 2e4), (6, 5e3)])
def test_a_flight_beyond_any_vehicle_is_refused_whatever_the_convention(tmp_path, capsys, column, value):
    path = _flight_file(tmp_path / "huge.csv")
    rows = np.loadtxt(path, delimiter=",", skiprows=1)
    rows[10, column] = value
    np.savetxt(path, rows, delimiter=",", header="t,fx,fy,fz,p,q,r", comments="", fmt="%.17g")
    argv = ["cue", "--input", str(path), "--cueing", "optimum", "--any-convention", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "huge.csv: row 12: a" in err and "beyond any vehicle's record in any convention" in err
    assert not (tmp_path / "o").exists()


def test_the_optimum_refuses_a_command_beyond_its_bounds(monkeypatch):
    """A solve that fails (garbage jerks) gives no command beyond the workspace: refused."""
    params = mb.Params.preset("realistic")
    t = np.arange(0, 4, 0.02)
    record = flight.Flight("f", t, np.column_stack([2 * np.sin(t), 0 * t, -9.81 + 0 * t]), np.zeros((len(t), 3)))
    command = mpc.optimum(params, record)  # solved: within its bounds
    pose = command.command(np.arange(0, 4, 0.01))[:, :3]
    w = params.workspace
    assert np.all(np.abs(pose) <= [w.heave[1], w.roll[1], w.pitch[1]])

    def failed(model, st, s0, ref, sparse, clarabel):
        return np.full(len(ref), model.bounds[3]), "NumericalError"  # full jerk all the way: metres off

    monkeypatch.setattr(mpc, "_full_qp", failed)
    with pytest.raises(ValueError, match=r"optimum: f: the heave QP \(NumericalError\) gives a command .* refused"):
        mpc.optimum(params, record)


# -- kind 2: a restored FMU state is checked as a fresh one ---------------------------------------------


def corrupt_every_word(path: str, part: str, values: str = "all") -> None:
    """Corrupt each 4-byte word (as int32: 10^6, -1) and 8-byte word (as double: NaN, 1e300) of a
    serialized state of the FMU at ``path``; deserialize it, and where accepted set it and run a
    period. Prints "BAD ..." for an accepted state that runs to non-finite outputs, "DONE ..." at the
    end; a crash ends the process (run it in a subprocess)."""
    md = fmpy.read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(path), modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate(callbacks=None)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    period = float(md.defaultExperiment.stepSize)
    slave.setReal([vr["voltage[1]" if part == "plant" else "command.z"]], [1.0 if part == "plant" else 0.05])
    slave.doStep(0.0, 100 * period)
    saved = slave.getFMUstate()
    data = bytes(slave.serializeFMUstate(saved))
    refused = accepted = 0
    patterns = [(4, "<i", v) for v in (1_000_000, -1)] + [(8, "<d", v) for v in (float("nan"), 1e300)]
    if values == "ints":
        patterns = patterns[:1]
    for width, form, value in patterns:
        for offset in range(0, len(data) - width + 1, width):
            bad = data[:offset] + struct.pack(form, value) + data[offset + width :]
            try:
                state = slave.deSerializeFMUstate(bad)
            except FMICallException:
                refused += 1
                continue
            accepted += 1
            try:
                slave.setFMUstate(state)
            except FMICallException:
                print(f"BAD {offset}: deserialized, then refused by fmi2SetFMUstate", flush=True)
                continue
            finally:
                slave.freeFMUstate(state)
            try:
                slave.doStep(100 * period, period)
                got = np.array(slave.getReal(outputs))
            except FMICallException:
                got = np.zeros(1)  # refused at run time (a phase that does not step): no crash
            if not np.all(np.isfinite(got)):
                print(f"BAD {offset}: {form} {value} accepted, then non-finite outputs", flush=True)
            slave.setFMUstate(saved)
    print(f"DONE {len(data)} bytes: {refused} refused, {accepted} accepted", flush=True)


def _corrupted(path: Path, part: str, values: str) -> str:
    call = f"corrupt_every_word({str(path)!r}, {part!r}, {values!r})"
    script = f"from tests.test_hostile_platform import corrupt_every_word; {call}"
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=1800)
    assert run.returncode == 0, f"the FMU crashed (status {run.returncode}) on a corrupted state:\n{run.stdout[-2000:]}"
    assert "BAD" not in run.stdout, run.stdout
    assert "DONE" in run.stdout
    return run.stdout + run.stderr


def test_a_period_index_of_a_million_is_refused_not_a_crash(closed_loop_fmu):
    """Every 4-byte word of a serialized closed-loop state set to 10^6 (the issue's period index among them)."""
    printed = _corrupted(closed_loop_fmu, "closed-loop", "ints")
    assert "not a state this FMU can be in: its set-up flags" in printed  # the present period's index


@pytest.mark.slow  # 18,000 corrupted states per part
@pytest.mark.parametrize("part", fmu.PARTS)
def test_every_word_of_a_serialized_state_corrupted(part, tmp_path):
    path = fmu.export_fmu(PARAMS, part, tmp_path / f"{part}.fmu")
    printed = _corrupted(path, part, "all")
    assert "not a state this FMU can be in: its parameters (libmb's check)" in printed


def test_many_unverified_runs_are_counted_not_listed(capsys):
    problems = {f"sweep run {k}": "a fault (saturation_fault) at 0.05 s started a controlled stop" for k in range(25)}
    assert common.park_verdict({**problems, "sweep run 25": None}) == common.EXIT_UNVERIFIED
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == common.MAX_UNVERIFIED_LINES + 1 and lines[-1] == (
        f"motionbase: and {25 - common.MAX_UNVERIFIED_LINES} more runs not verified parked"
    )
    assert common.park_verdict({"sweep run 0": None}) == 0 and capsys.readouterr().err == ""
