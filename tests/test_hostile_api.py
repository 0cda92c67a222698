"""Hostile input for cue, the Python API past ``simulate``, geometry and units (issue 27, kinds 5-8).

Options that mean nothing are refused; a flight in another convention (z up, g, degrees) is
refused with the reason; every public function checks its arguments at the boundary with a
ValueError or TypeError naming the argument; Platform and Plant pickle as their Params; a
singular or ill-conditioned geometry is refused naming its keys; degrees typed for radians warn.
"""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

import motionbase as mb
from motionbase.apps import live
from motionbase.apps.cli import main
from motionbase.core.params import ParameterError
from motionbase.core.platform import Plant
from motionbase.outputs import view
from motionbase.studies import cueing, flight
from motionbase.studies.tune import tune
from motionbase.studies.washout import Washout
from tests.conftest import one_line_error

REALISTIC = mb.Params.preset("realistic")
PAPER = mb.Params.preset("paper")


def _flight(tmp_path, f=(0.0, 0.0, -9.81), omega=(0.0, 0.0, 0.0), n=200, name="flight.csv"):
    t = np.arange(n) / 50.0
    record = flight.Flight(
        name, t, np.tile(np.array(f, dtype=float), (n, 1)), np.tile(np.array(omega, dtype=float), (n, 1))
    )
    path = tmp_path / name
    flight.write_csv(record, path)
    return path


# -- 5. cue: options and inputs that mean nothing ---------------------------------------------------


@pytest.mark.parametrize(
    "extra, named",
    [(["--script", "scripts/c1723.xml"], "--script"), (["--evaluations", "10"], "--evaluations")],
)
def test_cue_options_that_mean_nothing(tmp_path, capsys, extra, named):
    path = _flight(tmp_path)
    one_line_error(capsys, ["cue", "--input", str(path), "--out", str(tmp_path / "o"), *extra], named)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "f, omega, reason",
    [
        ((0.0, 0.0, 9.81), (0.0, 0.0, 0.0), "z up"),
        ((0.0, 0.0, -1.0), (0.0, 0.0, 0.0), "in g"),
        ((0.0, 0.0, -9.81), (20.0, 5.0, 0.0), "degrees"),
        ((1e3, 0.0, -9.81), (0.0, 0.0, 0.0), "beyond any pilot"),  # 1e300: no vehicle's (test_hostile_platform)
    ],
)
def test_a_flight_in_another_convention_is_refused_with_the_reason(tmp_path, capsys, f, omega, reason):
    path = _flight(tmp_path, f, omega)
    one_line_error(capsys, ["cue", "--input", str(path), "--out", str(tmp_path / "o")], "flight.csv", reason)
    assert not (tmp_path / "o").exists()


def test_a_flight_at_rest_meets_the_conventions():
    t = np.arange(100) / 50.0
    still = flight.Flight("still", t, np.tile([0.0, 0.0, -9.81], (100, 1)), np.zeros((100, 3)))
    assert flight.convention_problem(still) is None


# -- 6. the Python API past simulate ------------------------------------------------------------------


def test_washout_from_a_dict_is_a_type_error():
    with pytest.raises(TypeError, match="params"):
        Washout.from_params(REALISTIC.to_dict())  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "f, omega, named",
    [
        (np.zeros((4, 2)), np.zeros((4, 3)), "f"),
        (np.zeros(3), np.zeros((1, 3)), "f"),
        (np.zeros((4, 3)), np.zeros((3, 3)), "omega"),
    ],
)
def test_washout_inputs_shapes_are_checked(f, omega, named):
    washout = Washout.from_params(REALISTIC)
    with pytest.raises(ValueError, match=named):
        washout.inputs(f, omega)


def test_cue_of_a_string_is_a_type_error():
    with pytest.raises(TypeError, match="flight"):
        cueing.cue(REALISTIC, "flight")  # type: ignore[arg-type]


def test_tuning_refuses_what_it_cannot_honour():
    """tune of no flight or of a string, and a tuned cue into one on_chunk writer: named errors, before any work."""
    t = np.arange(101) / 50
    record = flight.Flight("still", t, np.tile([0.0, 0.0, -9.81], (101, 1)), np.zeros((101, 3)))
    for flights in ([], ["flight"], [record, "flight"]):
        with pytest.raises(TypeError, match="flights"):
            tune(REALISTIC, flights)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="on_chunk: not with tune_washout"):
        cueing.cue(REALISTIC, record, tune_washout=True, on_chunk=print)  # type: ignore[arg-type]


@pytest.mark.parametrize("fps", [0, -1.0, math.nan, math.inf])
def test_a_view_at_no_frames_per_second_is_refused(fps):
    result = mb.simulate(PAPER, "paper", duration=0.05)
    with pytest.raises(ValueError, match="fps"):
        view.figure(result, fps=fps)


def test_frame_indices_of_nothing():
    with pytest.raises(ValueError, match="t: expected a non-empty"):
        view.frame_indices(np.array([]))


def test_a_judge_of_a_bogus_protocol_names_it():
    with pytest.raises(live.LiveError, match="--protocol"):
        live.Judge(live.Settings(protocol="bogus"))


@pytest.mark.parametrize("model", [mb.Platform, Plant])
@pytest.mark.parametrize("clone", [lambda x: pickle.loads(pickle.dumps(x)), copy.deepcopy, copy.copy])
def test_platform_and_plant_pickle_as_their_params(model, clone):
    original = model(PAPER)
    again = clone(original)
    assert type(again) is model and again.params == original.params
    if model is mb.Platform:
        x = np.array([0.01, 0.02, -0.03])
        assert np.array_equal(again.leg_lengths(x), original.leg_lengths(x))


# -- 7. singular geometry -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "a, b, named",
    [
        (
            [[-0.66, -0.74, 0.61], [-0.66, -0.74, 0.61], [1.32, 0.0, 0.61]],
            [[-0.66, -0.74, 2.81], [-0.66, 0.74, 2.81], [1.32, 0.0, 2.81]],
            "geometry.platform_joints: legs 1 and 2 share a joint",
        ),
        (
            [[-0.66, 0.0, 0.61], [0.0, 0.0, 0.61], [1.32, 0.0, 0.61]],
            [[-0.66, 0.0, 2.81], [0.0, 0.0, 2.81], [1.32, 0.0, 2.81]],
            "geometry.base_joints",
        ),
        (
            [[-0.05, -0.05, 0.61], [-0.05, 0.05, 0.61], [0.05, 0.0, 0.61]],
            [[-0.05, -0.05, 2.81], [-0.05, 0.05, 2.81], [0.05, 0.0, 2.81]],
            "geometry.platform_joints, geometry.base_joints: the joints are too close",
        ),
    ],
    ids=["one joint", "collinear", "0.1 m apart"],
)
def test_singular_geometry_is_refused_naming_the_keys(a, b, named):
    with pytest.raises(ParameterError, match=named):
        PAPER.replace(**{"geometry.platform_joints": a, "geometry.base_joints": b})


def test_the_presets_geometry_is_well_conditioned():
    for name in ("paper", "realistic"):
        mb.Params.preset(name)  # passes the same check


# -- 8. a unit slip -------------------------------------------------------------------------------


def test_degrees_typed_for_radians_warn(tmp_path, capsys):
    argv = ["simulate", "--scenario", "step", "--axis", "phi", "--amplitude", "10", "--duration", "0.2"]
    main([*argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert "did you mean degrees" in err and "workspace" in err, err


def test_a_plausible_amplitude_does_not_warn(tmp_path, capsys):
    argv = ["simulate", "--scenario", "step", "--axis", "phi", "--amplitude", "0.1", "--duration", "0.2"]
    main([*argv, "--out", str(tmp_path / "o")])
    assert "did you mean" not in capsys.readouterr().err


def test_a_step_from_rest_prints_no_relative_error_of_nothing(tmp_path, capsys):
    argv = ["simulate", "--scenario", "step", "--axis", "z", "--amplitude", "0.05", "--duration", "0.4"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    z = next(line for line in out.splitlines() if line.startswith("z "))
    assert "%" not in z, z  # e(0) ~ 0: no ratio
    assert "step z" in out and "rise" in out  # the step's own metrics


# -- friction -------------------------------------------------------------------------------------


def test_the_repr_of_a_result_is_one_line():
    text = repr(mb.simulate(PAPER, "paper", duration=0.05))
    assert "\n" not in text and len(text) < 200 and "rows" in text, text


def test_a_jsbsim_script_without_its_initialisation_file_is_one_line(tmp_path, capsys):
    jsbsim = pytest.importorskip("jsbsim")
    from pathlib import Path

    text = (Path(jsbsim.get_default_root_dir()) / "scripts" / "c1723.xml").read_text()
    script = tmp_path / "bad.xml"
    script.write_text(text.replace('initialize="reset00"', 'initialize="nowhere_init"'))
    argv = ["cue", "--jsbsim", "c172x", "--script", str(script), "--duration", "1", "--out", str(tmp_path / "o")]
    one_line_error(capsys, argv, "bad.xml", "could not load")


def test_summary_record_hz_is_the_files_rate(tmp_path):
    import json

    assert main(["simulate", "--duration", "0.2", "--out", str(tmp_path / "o")]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    t = np.loadtxt(tmp_path / "o" / "timeseries.csv", delimiter=",", skiprows=1, usecols=0)
    assert summary["record_hz"] == pytest.approx(1.0 / np.median(np.diff(t)), rel=1e-6)


def test_a_start_up_spike_gets_a_symlog_axis():
    import matplotlib

    matplotlib.use("Agg")
    from motionbase.outputs import plots

    result = mb.simulate(PAPER, "paper", duration=0.5)  # the paper's unlimited drives: a spike at the start
    fig = plots.actuator_figure(result)
    scales = [a.get_yscale() for a in fig.axes[:12]]
    assert "symlog" in scales, scales
