"""The objective motion cueing test: the fit against known linear systems, the washout against its transfer functions,
the closed loop against the washout at low frequency, the files and the command line."""

import json

import numpy as np
import pytest

import motionbase as mb
from motionbase.apps.cli import main
from motionbase.outputs import omct_files
from motionbase.studies import omct
from motionbase.studies.flight import MOTION_CHANNELS
from motionbase.studies.washout import Washout


@pytest.fixture(scope="module")
def realistic() -> mb.Params:
    return mb.Params.preset("realistic")


def close(measured: complex, expected: complex, rel: float) -> bool:
    return abs(measured - expected) <= rel * abs(expected)


# -- the measurement method against known linear systems ----------------------------------------


def test_phasor_recovers_a_known_second_order_system_with_offset_and_harmonic():
    from scipy import signal

    wn, zeta, omega = 3.0, 0.3, 2.0
    system = signal.TransferFunction([wn**2], [1.0, 2 * zeta * wn, wn**2])
    t = np.arange(0, 40.0, 1e-3)
    u = 0.7 * np.sin(omega * t)
    _, y, _ = signal.lsim(system, u, t)
    y = y - 9.81 + 0.05 * np.sin(3 * omega * t + 0.4)  # an offset (as fz's −g) and a harmonic (a nonlinearity's)
    keep = t >= 20.0  # the transient (decay 0.9 /s) is gone; the window is not a whole number of samples per period
    h = omct.phasor(t[keep], y[keep], omega) / omct.phasor(t[keep], u[keep], omega)
    expected = wn**2 / ((1j * omega) ** 2 + 2 * zeta * wn * 1j * omega + wn**2)
    assert close(h, expected, 1e-3)


def test_phasor_convention_is_re_y_exp_iwt():
    t = np.linspace(0, 10, 10001)
    y = 2.0 * np.cos(1.3 * t + 0.5)
    assert close(omct.phasor(t, y, 1.3), 2.0 * np.exp(0.5j), 1e-9)


# -- the washout alone against its own transfer functions ---------------------------------------


def test_model_matches_the_washout_filters_written_out(realistic):
    """washout_model against the transfer functions of docs/cueing.md, by hand, at 1 rad/s."""
    c, g = realistic.cueing, realistic.gravity
    s = 1j
    w_in = 2 * np.pi * c.input_hz
    pre = (w_in / (s + w_in)) ** 3
    pitch = c.pitch_scale * pre * s**2 / (s**2 + 2 * c.rotation_damping * c.pitch_break * s + c.pitch_break**2)
    heave_poly = (s + c.heave_washout) * (s**2 + 2 * c.heave_damping * c.heave_break * s + c.heave_break**2)
    heave = c.heave_scale * pre * s**3 / heave_poly
    tilt = c.tilt_scale * (c.tilt_break / (s + c.tilt_break)) ** 3
    hz = c.head_position[2]  # the head above the pivot: fx = g θ + h_z θ̈ to first order
    model = omct.washout_model(realistic, np.array([1.0]))
    assert close(model["pitch"][0], pitch, 1e-9)
    assert close(model["roll"][0], pitch * c.roll_scale / c.pitch_scale, 1e-9)  # the same filters in the presets
    assert close(model["heave"][0], heave, 1e-9)
    assert close(model["surge"][0], tilt * (1 + hz * s**2 / g), 1e-9)
    assert close(model["surge to pitch"][0], s * tilt / g, 1e-9)
    assert close(model["pitch to surge"][0], (g + hz * s**2) * pitch / s, 1e-9)
    assert close(model["sway to roll"][0], -s * tilt / g, 1e-9)


def test_default_washout_meets_the_rotational_targets_at_1_rad_s(realistic):
    """Issue 24's targets for the pitch and roll tests, on the washout's transfer function (the chain follows it).

    The measured chain agrees with the model to 2 % and 2° (test_closed_loop_follows_the_washout_at_low_frequency),
    and the OMCT's amplitude passes the rate limiter's linear range, so the model's answer is the chain's.
    """
    model = omct.washout_model(realistic, np.array([omct.REFERENCE_OMEGA]))
    for name in ("pitch", "roll"):
        gain, phase = abs(model[name][0]), np.degrees(np.angle(model[name][0]))
        target = omct.TARGETS[name]
        assert gain >= target["gain_min"] and abs(phase) <= target["phase_abs_max"], (name, gain, phase)
        assert gain == pytest.approx(0.551, abs=5e-4) and phase == pytest.approx(35.0, abs=0.1)  # docs/cueing.md
    c = realistic.cueing
    for scale in (c.pitch_scale, c.roll_scale):  # the test's rate, scaled, inside the limiter's identity range
        assert scale * omct.AMPLITUDES["q"] <= c.soft_knee * c.rate_limit
    # the price, the pitch's false surge force (gravity through the angle): 6.1 m/s² per rad/s at 1 rad/s
    assert abs(model["pitch to surge"][0]) == pytest.approx(6.06, abs=0.01)
    # heave's phase is not met, by construction within [safety] (docs/cueing.md)
    assert abs(np.degrees(np.angle(model["heave"][0]))) > omct.TARGETS["heave"]["phase_abs_max"]


@pytest.mark.parametrize(
    ("channel", "amplitude"),
    [("q", 0.05), ("p", 0.05), ("fz", 0.5), ("fx", 0.05), ("fy", 0.05)],
)
def test_washout_alone_measures_its_transfer_functions(realistic, channel, amplitude):
    omega_ = np.array([0.4, 1.0, 2.5])
    model = omct.washout_model(realistic, omega_)
    washout = Washout.from_params(realistic)
    for k, w in enumerate(omega_):
        run = omct.measure(realistic, channel, w, amplitude=amplitude, closed_loop=False, washout=washout)
        assert not run.tilt_rate_limited and run.limiter_share == 0.0
        for t in omct.TESTS:
            if t.applies and t.input == channel:
                assert close(run.response[t.output], model[t.name][k], 2e-3), (t.name, w)


def test_the_tilt_rate_limit_lowers_the_gain_of_a_fast_large_surge(realistic):
    """0.5 m/s² at 2.5 rad/s asks for a tilt rate of 7°/s: limited to 3°/s, the gain falls below the linear one."""
    run = omct.measure(realistic, "fx", 2.5, amplitude=0.5, closed_loop=False)
    linear = omct.washout_model(realistic, np.array([2.5]))["surge"][0]
    assert run.tilt_rate_limited
    assert abs(run.response["fx"]) < 0.8 * abs(linear)
    # the tilt's rate at the head never passes the 3°/s threshold (the rate limit's purpose)
    assert abs(run.response["q"]) * 0.5 <= realistic.cueing.tilt_rate_threshold * 1.3


# -- the whole chain ----------------------------------------------------------------------------


@pytest.mark.parametrize("channel", ["q", "fz"])
def test_closed_loop_follows_the_washout_at_low_frequency(realistic, channel):
    omega_ = np.array([0.4, 1.0])
    model = omct.washout_model(realistic, omega_)
    for k, w in enumerate(omega_):
        run = omct.measure(realistic, channel, w)
        assert run.governor_share == 0.0
        for t in omct.TESTS:
            if t.applies and t.input == channel:
                h, m = run.response[t.output], model[t.name][k]
                assert abs(abs(h) / abs(m) - 1) < 0.02, (t.name, w, abs(h), abs(m))
                assert abs(np.degrees(np.angle(h / m))) < 2.0, (t.name, w)


def test_tests_and_rows(realistic, monkeypatch):
    monkeypatch.setattr(omct, "SETTLE", 4.0)
    monkeypatch.setattr(omct, "WINDOW", 2.0)
    result = omct.omct(realistic, omega=np.array([1.0, 4.0]), closed_loop=False, workers=2)
    assert [t.number for t in omct.TESTS] == list(range(1, 11))
    assert not omct.by_name("yaw").applies and "not applicable" in omct.by_name("yaw").note
    assert "r" not in omct.applicable_inputs()
    rows = result.rows()
    assert len(rows) == 9 * 2 and {r["test"] for r in rows} == {t.name for t in omct.TESTS if t.applies}
    assert all(r["input"] in MOTION_CHANNELS and r["output"] in MOTION_CHANNELS for r in rows)
    assert all(-180.0 < r["phase_deg"] <= 180.0 for r in rows)
    assert np.all(np.isnan(result.response("yaw")))
    summary = result.summary()
    assert summary["reference_boundaries"] is None
    assert set(summary["targets"]) == {"pitch", "roll", "heave"}
    table = omct_files.format_table(result)
    assert "yaw" in table and "not applicable" in table and "target pitch" in table


def test_cli_writes_the_files(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(omct, "FREQUENCIES", np.array([1.0, 6.3]))
    monkeypatch.setattr(omct, "SETTLE", 3.0)
    monkeypatch.setattr(omct, "WINDOW", 2.0)
    out = tmp_path / "omct"
    assert main(["omct", "--preset", "realistic", "--out", str(out)]) == 0
    lines = (out / "omct.csv").read_text().splitlines()
    assert lines[0] == "test,input,output,omega_rad_s,gain,phase_deg"
    assert len(lines) == 1 + 9 * 2
    summary = json.loads((out / "summary.json").read_text())
    assert summary["closed_loop"] and summary["provenance"]["platform"] == {"preset": "realistic"}
    assert (out / "omct.png").stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "target heave" in printed and "wrote" in printed
    assert main(["omct", "--cueing", "optimum", "--out", str(out)]) == 2  # the floor is not a cueing that runs live
    assert main(["omct", "--out", ""]) == 2
    assert "--out: must name a folder" in capsys.readouterr().err


def test_mpc_measured_like_the_washout_its_rotation_within_the_tilt_threshold(realistic):
    """--cueing mpc: the MPC (input held) through the same measurement; its rotation never passes 3°/s."""
    run = omct.measure(realistic, "q", 1.0, cueing="mpc", closed_loop=False)
    assert not run.tilt_rate_limited and run.limiter_share == 0.0  # no washout stage, no limiter: the QP's constraints
    # the MPC bounds the platform's rotation rate by the tilt threshold: the fundamental of a signal bounded by
    # R is at most 4 R / π (a square wave's)
    assert abs(run.response["q"]) * omct.AMPLITUDES["q"] <= 4 / np.pi * realistic.cueing.tilt_rate_threshold
    with pytest.raises(ValueError, match="cueing must be one of washout, mpc"):
        omct.measure(realistic, "q", 1.0, cueing="optimum")


def test_cli_runs_the_mpc(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(omct, "FREQUENCIES", np.array([1.0]))
    monkeypatch.setattr(omct, "SETTLE", 3.0)
    monkeypatch.setattr(omct, "WINDOW", 2.0)
    out = tmp_path / "omct"
    assert main(["omct", "--cueing", "mpc", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cueing"] == "mpc" and summary["closed_loop"] and summary["governor_share_max"] == 0.0
    assert all("washout_model" not in t for t in summary["tests"])  # the washout's transfer function is not the MPC's
    assert len((out / "omct.csv").read_text().splitlines()) == 1 + 9
    assert "cueing mpc" in capsys.readouterr().out


@pytest.mark.heavy
@pytest.mark.slow
def test_full_omct_of_the_default_washout(realistic):
    """The standard's twelve frequencies, the whole chain: near the washout's transfer functions where it is linear."""
    result = omct.omct(realistic)
    assert (
        len(result.omega) == 12
        and result.omega[0] == pytest.approx(0.1)
        and result.omega[-1] == pytest.approx(15.85, 1e-3)
    )
    summary = result.summary()
    assert summary["governor_share_max"] == 0.0 and summary["limiter_share_max"] == 0.0
    linear = result.omega <= 2.6  # the closed loop's lag and the head's lever arm stay small below it
    for name in ("pitch", "roll", "heave", "pitch to surge", "roll to sway"):
        h, m = result.response(name)[linear], result.model[name][linear]
        assert np.all(np.abs(np.abs(h) / np.abs(m) - 1) < 0.03), name
        assert np.all(np.abs(np.degrees(np.angle(h / m))) < 3.0), name
    # the targets read at 1 rad/s: pitch and roll met by the whole chain, heave not (docs/cueing.md)
    targets = result.targets()
    for name in ("pitch", "roll", "heave"):
        gain, phase = result.at(name)
        assert targets[name]["gain"] == gain and targets[name]["phase_deg"] == phase
    assert targets["pitch"]["met"] and targets["roll"]["met"] and not targets["heave"]["met"]
