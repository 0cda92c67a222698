"""bode() as python-control objects: named FRDs that control.bandwidth, margins and bode_plot take; bode.csv."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motionbase.apps.cli import main
from motionbase.core.axes import POSE_NAMES
from motionbase.studies import frequency as fr

control = pytest.importorskip("control")


@pytest.fixture(scope="module")
def result(params):
    return fr.bode(params, [100.0])


def test_responses_are_named_frequency_response_data(result):
    assert set(result.responses) == {(100.0, a, s) for a in ("z", "phi", "theta") for s in fr.SOURCES}
    for (f, axis, source), system in result.responses.items():
        assert isinstance(system, control.FrequencyResponseData)
        assert system.input_labels == [f"{axis}_cmd"] and system.output_labels == [axis]
        assert system.name == f"{source}, {f:g} Hz, {axis}"


def test_control_bandwidth_is_the_table_s(result, params):
    for row in result.rows:
        get = result.responses.__getitem__
        key = (row.filter_hz, row.axis)
        assert control.bandwidth(get((*key, "model"))) == pytest.approx(row.model_bandwidth, rel=1e-12)
        assert control.bandwidth(get((*key, "sampled"))) == pytest.approx(row.sampled_bandwidth, rel=1e-12)
        assert control.bandwidth(get((*key, "simulation"))) == pytest.approx(row.measured_bandwidth, rel=1e-9)
    # and the FRD's own gain agrees with the transfer function it samples
    model = result.responses[(100.0, "z", "model")]
    tf = fr.model_tf(params)
    h = np.asarray(control.frequency_response(tf, model.omega).complex).ravel()
    assert np.max(np.abs(model.complex.ravel() - h)) < 1e-12
    assert control.bandwidth(model) == pytest.approx(control.bandwidth(tf), rel=1e-3)  # python-control's own


def test_margins_and_bode_plot_take_them(result):
    from matplotlib.figure import Figure

    measured = result.responses[(100.0, "phi", "simulation")]
    gm, pm, *_ = control.stability_margins(measured)
    assert math.isfinite(pm)
    fig = Figure()
    ax = fig.subplots(2, 1)
    plot = control.bode_plot([result.responses[(100.0, "phi", s)] for s in fr.SOURCES], Hz=True, ax=ax)
    names = [line.get_label() for line in plot.lines[0, 0]]
    assert names[:3] == [f"{s}, 100 Hz, phi" for s in fr.SOURCES] and ax[1].get_xlabel() == "Frequency [Hz]"
    rows, curves = result  # the old unpacking still works
    assert rows is result.rows and set(curves) == set(result.responses)


def test_mimo_responses_hold_the_couplings(result, params):
    assert set(result.mimo) == {(100.0, s) for s in fr.MIMO_SOURCES}
    for (f, source), system in result.mimo.items():
        assert isinstance(system, control.FrequencyResponseData)
        assert (system.noutputs, system.ninputs) == (3, 3) and system.name == f"{source}, {f:g} Hz"
        assert system.input_labels == ["z_cmd", "phi_cmd", "theta_cmd"] and system.output_labels == [
            "z",
            "phi",
            "theta",
        ]
    measured = result.mimo[(100.0, "simulation")]
    for k, axis in enumerate(("z", "phi", "theta")):  # the diagonal is the SISO measurement
        diagonal = np.asarray(measured.complex)[k, k]
        siso = np.asarray(result.responses[(100.0, axis, "simulation")].complex).ravel()  # via dB and degrees
        assert np.allclose(diagonal, siso, rtol=1e-12, atol=0)
    model = np.asarray(result.mimo[(100.0, "model")].complex)
    assert np.all(model[~np.eye(3, dtype=bool)] == 0)
    linear = np.asarray(result.mimo[(100.0, "linear")].complex)
    assert np.allclose(linear[:, :, 0], np.eye(3), atol=1e-4)  # 1 rad/s: follows the command
    # at neutral the loop is decoupled by symmetry: the linear off-diagonal is rounding, the measured second order
    assert np.max(np.abs(linear[~np.eye(3, dtype=bool)])) < 1e-10
    assert 0 < np.max(np.abs(np.asarray(measured.complex)[~np.eye(3, dtype=bool)])) < 1e-4
    couplings = fr.cross_couplings(measured, fr.coupling_scale(params))
    assert len(couplings) == 6 and couplings[0]["relative"] >= couplings[-1]["relative"]
    for row in result.rows:
        assert row.linear_bandwidth == pytest.approx(row.measured_bandwidth, rel=0.02)


def test_parallel_runs_use_every_core(monkeypatch, params):
    seen = []

    class Pool:
        def __init__(self, max_workers):
            seen.append(max_workers)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def map(self, function, jobs):
            return map(function, jobs)

    monkeypatch.setattr(fr, "ThreadPoolExecutor", Pool)
    monkeypatch.setattr(fr, "cores", lambda: 7)
    monkeypatch.setattr(fr, "measure", lambda params, **job: job["axis"])
    assert fr.measure_all(params, [{"axis": "z"}, {"axis": "phi"}]) == ["z", "phi"]
    assert fr.measure_all(params, [{"axis": "z"}], workers=3) == ["z"]
    assert seen == [7, 3]


@pytest.mark.slow  # measures the nonlinear plant on three axes
def test_bode_csv_has_every_curve_in_hz(tmp_path, capsys, params):
    assert main(["bode", "--filter-hz", "100", "--hz", "--out", str(tmp_path)]) == 0
    lines = (tmp_path / "bode.csv").read_text().splitlines()
    assert lines[0] == "filter_hz,axis,source,frequency_hz,mag_db,phase_deg"
    rows = [line.split(",") for line in lines[1:]]
    sampled = np.array([float(r[3]) for r in rows if r[1] == "z" and r[2] == "sampled"])
    assert np.allclose(sampled, fr.model_grid() / (2 * np.pi), rtol=1e-9)
    couplings = (tmp_path / "coupling.csv").read_text().splitlines()
    assert couplings[0] == "filter_hz,output,input,source,frequency_hz,mag_db,phase_deg"
    pairs = {tuple(line.split(",")[1:4]) for line in couplings[1:]}
    assert pairs == {(o, f"{i}_cmd", s) for o in POSE_NAMES for i in POSE_NAMES for s in ("linear", "simulation")}
    printed = capsys.readouterr().out
    assert "largest cross-coupling" in printed
    grid = fr.model_grid()
    bandwidth_hz = fr.bandwidth(grid, fr.response(fr.model_tf(params), grid)[0]) / (2 * np.pi)
    assert f"{bandwidth_hz:.0f} Hz" in printed
