"""Hostile and careless input, and interrupted runs: a clear error every time, and nothing lost.

One test (or a family) per kind of failure of issue 13: exceptions that became tracebacks,
special files, errors that did not name their cause, options silently ignored, negative
numbers as values, results that were not results, byte orders and odd dtypes, outputs that
were not atomic, interrupts, and the API's edges. The property tests at the end grow the
suite of ``test_fuzz.py`` to unwritable outputs, interrupts, byte orders, huge and tiny
magnitudes and special files.
"""

from __future__ import annotations

import copy
import errno
import json
import math
import os
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import motionbase as mb
from motionbase.apps.cli import build_parser, common, main
from motionbase.core import guards
from motionbase.core.params import MAX_REPR, _all_keys
from motionbase.core.result import SensorFault
from motionbase.core.scenarios import make
from motionbase.outputs import plots, staging
from motionbase.studies import frequency
from tests.conftest import hypothesis_scale, one_line_error

ROOT = Path(__file__).resolve().parents[1]
SIMULATE = sys.modules["motionbase.apps.cli.simulate"]  # the subcommand, whose simulate is patched
PARAMS = mb.Params.preset("paper")
PLATFORM = mb.Platform(PARAMS)
BUILT = next((ROOT / "src" / "motionbase").glob("_kernels*.so"), None)
# the binding's checks of byte order, dtypes and aliasing are in _kernels.c: a build older than
# the source lacks them (the C loop's owner rebuilds it; `make venv`)
stale_binding = pytest.mark.skipif(
    BUILT is None or BUILT.stat().st_mtime < (ROOT / "src" / "motionbase" / "_kernels.c").stat().st_mtime,
    reason="the built extension predates src/motionbase/_kernels.c: rebuild it (make venv)",
)
HOSTILE = settings(derandomize=True, deadline=None, database=None, suppress_health_check=list(HealthCheck))


def cases(n: int) -> settings:
    return settings(HOSTILE, max_examples=max(2, round(n * hypothesis_scale())))


def _file(tmp_path: Path, text: str | bytes, name: str = "platform.toml") -> Path:
    path = tmp_path / name
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)  # type: ignore[operator]
    return path


def _extends(tmp_path: Path, table: str, line: str) -> Path:
    return _file(tmp_path, f'extends = "paper"\n[{table}]\n{line}\n')


# -- 1. exceptions that became tracebacks ---------------------------------------------------------


def test_a_400_digit_integer_is_named(tmp_path, capsys):
    path = _extends(tmp_path, "payload", f"mass = {10**400}")
    one_line_error(capsys, ["simulate", "--params", str(path), "--out", str(tmp_path / "o")], str(path), "payload.mass")


def test_substeps_beyond_any_run(tmp_path, capsys):
    path = _extends(tmp_path, "simulation", "substeps = 1099511627776")
    one_line_error(capsys, ["simulate", "--params", str(path), "--out", "o"], "simulation.substeps: must be at most")


def test_a_sensor_fault_at_1e308_s(capsys):
    one_line_error(capsys, ["simulate", "--sensor-fault", "2,1e308,1", "--out", "o"], "--sensor-fault", "1e308")


def test_a_diverging_loop_names_the_file(tmp_path, capsys):
    path = _extends(tmp_path, "motor", "inductance = 1e-8")
    out = tmp_path / "o"
    one_line_error(capsys, ["simulate", "--params", str(path), "--duration", "0.05", "--out", str(out)], str(path))
    assert not out.exists()


def test_zero_control_periods(capsys):
    one_line_error(capsys, ["simulate", "--duration", "1e-9", "--out", "o"], "--duration 1e-09", "control period")


def test_a_run_too_large_for_memory_names_the_options(monkeypatch, capsys):
    def huge(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(SIMULATE, "simulate", huge)
    one_line_error(capsys, ["simulate", "--duration", "1e6", "--out", "o"], "--duration 1e6", "not enough memory")


@pytest.mark.parametrize(
    "error", [RecursionError(), OverflowError("int too large"), IndexError("index 0"), ZeroDivisionError()]
)
def test_unexpected_kinds_are_one_line(monkeypatch, capsys, error):
    def fails(*args, **kwargs):
        raise error

    monkeypatch.setattr(SIMULATE, "simulate", fails)
    one_line_error(capsys, ["simulate", "--duration", "0.1", "--out", "o"], "motionbase simulate --duration 0.1")


def test_duration_1e300(capsys):
    one_line_error(capsys, ["simulate", "--duration", "1e300", "--out", "o"], "--duration 1e+300", "too many")


def test_a_batch_of_a_billion_runs(capsys):
    one_line_error(capsys, ["batch", "--runs", "1000000000", "--out", "o"], "--runs must be 1 to 1,000,000")


def test_arrays_nested_5000_deep(tmp_path, capsys):
    path = _extends(tmp_path, "payload", "com_offset = " + "[" * 5000 + "0" + "]" * 5000)
    one_line_error(capsys, ["simulate", "--params", str(path), "--out", "o"], str(path), "nested too deep")


def test_nesting_in_a_dict_is_bounded():
    data = copy.deepcopy(PARAMS.to_dict())
    deep: list = [0.0]
    for _ in range(20):
        deep = [deep]
    data["payload"]["com_offset"] = deep
    with pytest.raises(mb.ParameterError, match="payload.com_offset: must be shape"):
        mb.Params.from_dict(data)


# -- 2. special files: no hang, a size cap ----------------------------------------------------------


@pytest.mark.parametrize("special", ["fifo", "/dev/zero", "folder", "/dev/null"])
def test_only_regular_files_are_read(tmp_path, special):
    if special == "fifo":
        path = tmp_path / "fifo"
        os.mkfifo(path)  # no writer: an open without O_NONBLOCK would block forever
    elif special == "folder":
        path = tmp_path
    else:
        path = Path(special)
    with pytest.raises(mb.ParameterError, match="not a regular file") as error:
        mb.Params.from_toml(path)
    assert str(path) in str(error.value)


def test_a_large_file_is_refused(tmp_path):
    path = _file(tmp_path, "# padding\n" * 200_000)
    with pytest.raises(mb.ParameterError, match="larger than"):
        mb.Params.from_toml(path)


def test_a_symlink_to_a_fifo(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "link.toml").symlink_to(tmp_path / "fifo")
    with pytest.raises(mb.ParameterError, match="not a regular file"):
        mb.Params.from_toml(tmp_path / "link.toml")


# -- 3. errors that name their cause ----------------------------------------------------------------


def test_non_utf8_is_a_parameter_error_naming_the_file(tmp_path):
    path = _file(tmp_path, b'extends = "paper"\n[payload]\nmass = "\xff"\n')
    with pytest.raises(mb.ParameterError, match="not UTF-8: byte 0xff at line 3") as error:
        mb.Params.from_toml(path)
    assert str(path) in str(error.value)


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("payload.mass", 1e308, "payload.mass: must be at most 1e+09"),
        ("payload.mass", 18446744073709551616, "payload.mass: must be at most 1e+09"),
        ("payload.mass", "800", "payload.mass: must be a number, got '800'"),
        ("payload.com_offset", ["0", "0", "-0.61"], "payload.com_offset: must be numbers"),
        ("control.natural_frequency", 1e200, "control.natural_frequency: must be at most"),
        ("control.natural_frequency", 5000.0, "control.natural_frequency: 5000 rad/s must be below"),
        ("motor.inductance", 1e-12, "motor.inductance: must be at least 1e-09"),
        ("legs.viscous", -1e300, "legs.viscous: must be >= 0"),
        ("limits.voltage", 1e300, "limits.voltage: must be at most"),
        ("safety.after_stop", ["park"], "safety.after_stop: must be"),
    ],
)
def test_values_no_platform_has(key, value, message):
    with pytest.raises(mb.ParameterError) as error:
        PARAMS.replace(**{key: value})
    assert message in str(error.value)


def test_an_error_never_echoes_a_huge_value():
    with pytest.raises(mb.ParameterError) as error:
        PARAMS.replace(**{"payload.com_offset": np.zeros(1_000_000)})
    assert len(str(error.value)) < 2 * MAX_REPR and "shape (1000000,)" in str(error.value)
    with pytest.raises(mb.ParameterError) as error:
        PARAMS.replace(**{"payload.mass": "x" * 100_000})
    assert len(str(error.value)) < 2 * MAX_REPR


def test_filter_hz_names_the_option_not_an_internal_name(capsys):
    err = one_line_error(
        capsys, ["simulate", "--filter-hz", "6000", "--out", "o"], "--filter-hz 6000: control.filter_hz"
    )
    assert "<replace>" not in err


# -- 4. options silently ignored or changed ------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, named",
    [
        (["--axis", "phi"], "--axis: not used by --scenario paper"),
        (["--amplitude", "0.1"], "--amplitude: not used by --scenario paper"),
        (["--scenario", "step", "--frequency", "2"], "--frequency: not used by --scenario step"),
        (["--sensor-fault", "2,5,1", "--duration", "0.1"], "--sensor-fault 2,5,1: starts at 5 s, after the end"),
        (["--sensor-fault", "2,-1,1"], "--sensor-fault"),
    ],
)
def test_ignored_options_are_errors(capsys, argv, named):
    one_line_error(capsys, ["simulate", *argv, "--out", "o"], named)


@pytest.mark.parametrize("command", ["simulate", "bode", "batch", "cue", "sweep"])
def test_an_empty_out_is_an_error(capsys, command):
    extra = ["x.toml"] if command == "sweep" else []
    one_line_error(capsys, [command, *extra, "--out", ""], "--out: must name a folder")


def test_a_clipped_mass_spread_is_warned(tmp_path, capsys):
    assert main(["batch", "--runs", "2", "--duration", "0.05", "--mass-spread", "2", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "warning: --mass-spread 2: the mass factor is clipped to 0.5-1.5" in err


# -- 5. negative numbers as option values -----------------------------------------------------------


def test_negative_numbers_are_values():
    parser = build_parser()
    assert parser.parse_args(["bode", "--at", "-0.1,0,0", "--out", "x"]).at == (-0.1, 0.0, 0.0)
    assert parser.parse_args(["simulate", "--amplitude", "-1e-3", "--out", "x"]).amplitude == -1e-3
    assert parser.parse_args(["simulate", "--sensor-fault", "1,0,1,-0.01", "--out", "x"]).sensor_fault[0].value == -0.01
    with pytest.raises(common.UsageError, match="must be finite"):
        parser.parse_args(["simulate", "--amplitude", "-inf", "--out", "x"])


def test_a_negative_step(tmp_path):
    out = tmp_path / "o"
    argv = ["simulate", "--scenario", "step", "--amplitude", "-0.01", "--duration", "0.2", "--out", str(out)]
    assert main(argv) == 0
    table = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert np.all(table[:, 4] <= 0) and table[-1, 4] < -0.009  # z_cmd: the governed step, down


# -- 6. results that are not results ------------------------------------------------------------


def test_bode_outside_the_workspace(capsys):
    one_line_error(capsys, ["bode", "--at", "0.3,0,0", "--out", "o"], "--at: z = 0.3 is outside the declared workspace")


def test_the_survey_uses_the_files_workspace():
    small = PARAMS.replace(
        **{"workspace.heave": [-0.05, 0.05], "workspace.roll": [-0.1, 0.1], "workspace.pitch": [-0.1, 0.1]}
    )
    points = frequency.survey_points(small)
    assert len(points) == 7
    for pose in points.values():
        frequency.check_pose(small, pose)  # inside
    assert max(abs(p[0]) for p in points.values()) == pytest.approx(0.7 * 0.05)
    with pytest.raises(ValueError, match="at: phi = 0.2 is outside"):
        frequency.measure(small, "z", at=(0.0, 0.2, 0.0))


def test_strict_json():
    text = guards.strict_json({"a": {"b": math.inf, "c": [1.0, math.nan]}, "d": None})

    def refuse(constant):
        raise AssertionError(f"{constant} is not JSON")

    data = json.loads(text, parse_constant=refuse)
    assert data["a"] == {"b": None, "c": [1.0, None]}
    assert data["non_finite"] == ["a.b = inf", "a.c[1] = nan"]


def test_summary_json_is_strict(tmp_path, monkeypatch):
    summarise = mb.Result.summary

    def with_inf(self):
        return {**summarise(self), "max_fk_residual": math.inf}

    monkeypatch.setattr(mb.Result, "summary", with_inf)
    assert main(["simulate", "--duration", "0.05", "--out", str(tmp_path / "o")]) == 0
    data = json.loads((tmp_path / "o" / "summary.json").read_text(), parse_constant=lambda c: 1 / 0)
    assert data["max_fk_residual"] is None and data["non_finite"] == ["max_fk_residual = inf"]


def test_a_short_batch_prints_no_none(tmp_path, capsys):
    assert main(["batch", "--runs", "2", "--duration", "0.05", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "peak |e| after 0.1 s, z    : - (no run reached 0.1 s" in out


# -- 7. byte order and odd dtypes ----------------------------------------------------------------------


@stale_binding
@pytest.mark.parametrize("dtype", [">f8", ">f4", ">i8", "<f4", "<i4", "u1"])
def test_other_byte_orders_and_dtypes_are_converted(dtype):
    x = np.array([0.1, 0.05, -0.05]) if "i" not in dtype and "u" not in dtype else np.array([0, 0, 0])
    native = PLATFORM.leg_lengths(x.astype(np.float64).astype(dtype).astype(np.float64))
    assert np.array_equal(PLATFORM.leg_lengths(x.astype(dtype)), native)


@stale_binding
def test_big_endian_into_the_controller():
    l = PLATFORM.leg_lengths(np.zeros(3))
    a, b = (mb.Controller(PARAMS, l, np.zeros(3)) for _ in range(2))
    assert np.array_equal(
        a.step(l.astype(">f8"), np.zeros(3, ">f8"), np.zeros(9, ">f8")), b.step(l, np.zeros(3), np.zeros(9))
    )


@stale_binding
def test_big_endian_out_is_refused():
    out = np.empty(3, ">f8")
    with pytest.raises(TypeError, match="native byte order"):
        PLATFORM.leg_lengths(np.zeros(3), out=out)
    controller = mb.Controller(PARAMS, PLATFORM.leg_lengths(np.zeros(3)), np.zeros(3))
    with pytest.raises(TypeError, match="native float64"):
        controller.step(PLATFORM.leg_lengths(np.zeros(3)), np.zeros(3), np.zeros(9), out=out)


@stale_binding
def test_float128_is_refused_clearly():
    with pytest.raises(TypeError, match=r"leg_lengths: x must be float64 or a dtype that converts to it exactly"):
        PLATFORM.leg_lengths(np.zeros(3, dtype=np.longdouble))


# -- 8. atomic outputs --------------------------------------------------------------------------------


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    """A good simulate run's folder, and its files."""
    out = tmp_path_factory.mktemp("good") / "run"
    assert main(["simulate", "--duration", "0.1", "--out", str(out)]) == 0
    return out, _snapshot(out)


def _fail_at(monkeypatch, target: str, error: BaseException) -> None:
    def fails(*args, **kwargs):
        raise error

    monkeypatch.setattr(target, fails)


@pytest.mark.parametrize(
    "target, error, name",
    [
        ("motionbase.outputs.plots.error_figure", OSError(errno.ENOSPC, "No space left on device"), "fig4_error.png"),
        ("motionbase.outputs.tables.write_timeseries", OSError(errno.EFBIG, "File too large"), "timeseries.csv"),
        ("motionbase.outputs.plots.response_figure", OSError(errno.EIO, "Input/output error"), "fig3_response.png"),
    ],
)
def test_a_failed_write_names_the_file_and_keeps_the_earlier_run(good_run, monkeypatch, capsys, target, error, name):
    out, before = good_run
    _fail_at(monkeypatch, target, error)
    err = one_line_error(capsys, ["simulate", "--duration", "0.05", "--out", str(out)], f"{out / name}: cannot write")
    assert error.strerror in err
    assert _snapshot(out) == before
    assert [p.name for p in out.parent.iterdir()] == ["run"]  # no temporary folder left behind


def test_ctrl_c_while_writing_exits_130_and_keeps_the_earlier_run(good_run, monkeypatch, capsys):
    out, before = good_run
    _fail_at(monkeypatch, "motionbase.outputs.plots.error_figure", KeyboardInterrupt())
    err = one_line_error(capsys, ["simulate", "--duration", "0.05", "--out", str(out)], "interrupted", code=130)
    assert "no outputs written" in err
    assert _snapshot(out) == before and [p.name for p in out.parent.iterdir()] == ["run"]


def test_a_new_folder_appears_whole_or_not_at_all(tmp_path, monkeypatch, capsys):
    _fail_at(monkeypatch, "motionbase.outputs.plots.error_figure", OSError(errno.ENOSPC, "No space left on device"))
    assert main(["simulate", "--duration", "0.05", "--out", str(tmp_path / "new")]) == 2
    assert list(tmp_path.iterdir()) == []


def test_other_files_in_the_folder_are_kept(good_run, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["simulate", "--duration", "0.05", "--out", str(out)]) == 0
    assert (out / "notes.txt").read_text() == "mine" and set(good_run[1]) <= {p.name for p in out.iterdir()}


def test_batch_is_staged(tmp_path, monkeypatch, capsys):
    out = tmp_path / "batch"
    assert main(["batch", "--runs", "2", "--duration", "0.05", "--out", str(out)]) == 0
    before = _snapshot(out)
    _fail_at(monkeypatch, "motionbase.outputs.sweep_files.figure", OSError(errno.ENOSPC, "No space left on device"))
    capsys.readouterr()
    assert main(["batch", "--runs", "3", "--duration", "0.05", "--out", str(out)]) == 2
    last = capsys.readouterr().err.splitlines()[-1]  # after the progress bar
    assert last == f"motionbase: error: {out}: cannot write: No space left on device"
    assert _snapshot(out) == before and [p.name for p in tmp_path.iterdir()] == ["batch"]


def test_bode_is_staged(tmp_path, monkeypatch, capsys):
    out = tmp_path / "bode"
    out.mkdir()
    (out / "bode.csv").write_text("an earlier run\n")
    monkeypatch.setattr(frequency, "bode", lambda *args, **kwargs: ([], {}))
    _fail_at(monkeypatch, "motionbase.outputs.plots.bode_figure", OSError(errno.EFBIG, "File too large"))
    one_line_error(capsys, ["bode", "--out", str(out)], f"{out / 'bode.png'}: cannot write: File too large")
    assert (out / "bode.csv").read_text() == "an earlier run\n"


@pytest.mark.slow  # a fresh interpreter under a file-size limit
def test_a_file_size_limit_names_the_file(tmp_path):
    out = tmp_path / "o"
    script = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))\n"
        "from motionbase.apps.cli import main\n"
        f"sys.exit(main(['simulate', '--duration', '0.5', '--out', {str(out)!r}]))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "timeseries.csv: cannot write: File too large" in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()


# -- 10. the API's edges -------------------------------------------------------------------------------


@pytest.mark.parametrize("key", ["nosuch.mass", "payload.mass.x", "payload", "gravity.x", ""])
def test_replace_names_unknown_keys(key):
    with pytest.raises(mb.ParameterError, match="unknown key") as error:
        PARAMS.replace(**{key: 1.0})
    assert str(error.value).startswith(f"{key}: ")


@pytest.mark.parametrize(
    "args, kwargs, kind, named",
    [
        ((PARAMS, 42), {}, TypeError, "scenario must be a name"),
        (("paper",), {}, TypeError, "params must be a motionbase.Params"),
        ((PARAMS, "circle"), {}, ValueError, "unknown scenario 'circle'; choose one of"),
        ((PARAMS,), {"sensor_faults": [(2, 0, 0.01)]}, TypeError, "sensor_faults[0] must be a SensorFault"),
        ((PARAMS,), {"sensor_faults": "2,0,1"}, TypeError, "sensor_faults must be a list"),
        ((PARAMS,), {"duration": "1"}, TypeError, "duration must be a number"),
        ((PARAMS,), {"duration": 1e300}, ValueError, "control periods"),
        ((PARAMS,), {"rate_hz": math.nan}, ValueError, "rate_hz must be a finite number > 0"),
        ((PARAMS,), {"substeps": 1.5}, TypeError, "substeps must be an integer"),
        ((PARAMS,), {"plant_params": "realistic"}, TypeError, "plant_params must be a motionbase.Params"),
        ((PARAMS,), {"record_hz": -1.0}, ValueError, "record_hz must be a finite number > 0"),
        ((PARAMS,), {"duration": 1.0, "sensor_faults": [SensorFault(2, 5.0, 1.0)]}, ValueError, "outside the run"),
        ((PARAMS,), {"sensor_faults": [SensorFault(4, 0.0, 1.0)]}, ValueError, "sensor_faults[0].leg"),
        ((PARAMS,), {"sensor_faults": [SensorFault(1, 0.0, 1.0, math.inf)]}, ValueError, "sensor_faults[0].value"),
    ],
)
def test_simulate_arguments_are_checked(args, kwargs, kind, named):
    with pytest.raises(kind) as error:
        guards.check_simulate_arguments(*args, **kwargs)
    assert named in str(error.value)


def test_check_simulate_arguments_accepts_what_simulate_takes():
    guards.check_simulate_arguments(PARAMS, "paper", duration=2.0, sensor_faults=[SensorFault(2, 0.8, 0.001)])
    sine = make("sine", PARAMS)
    guards.check_simulate_arguments(PARAMS, sine, duration=1, rate_hz=1000, substeps=2, record_hz=100, park=True)


def test_a_string_step():
    plant = mb.Plant(PARAMS)
    with pytest.raises(TypeError, match="h must be a number"):
        plant.step(plant.equilibrium(np.zeros(3)), np.zeros(3), "0.1")


def test_a_controller_command_of_three():
    l = PLATFORM.leg_lengths(np.zeros(3))
    with pytest.raises(ValueError, match=r"command must have shape \(9,\)"):
        mb.Controller(PARAMS, l, np.zeros(3), np.zeros(3))


@stale_binding
def test_aliased_outputs_are_refused():
    o = np.empty(3)
    x = np.array([0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"out \(v\) shares memory with out \(i\)"):
        PLATFORM.motor_inverse_dynamics(x, x, x, out=(o, o))
    with pytest.raises(ValueError, match="shares memory with the input x"):
        PLATFORM.leg_lengths(x, out=x)
    rows = np.empty((2, 3))  # two rows of one array do not overlap
    PLATFORM.motor_inverse_dynamics(x, x, x, out=(rows[0], rows[1]))


@pytest.mark.parametrize("clone", [copy.copy, copy.deepcopy])
def test_a_controller_cannot_be_copied(clone):
    controller = mb.Controller(PARAMS, PLATFORM.leg_lengths(np.zeros(3)), np.zeros(3))
    with pytest.raises(TypeError, match="make a new Controller"):
        clone(controller)


# -- property tests: the new kinds, generated ---------------------------------------------------------

KEYS = [k for k in _all_keys() if k not in ("safety.after_stop",)]
magnitudes = st.one_of(
    st.integers(-400, 400).map(lambda k: 10**k if k >= 0 else 10.0**k),
    st.integers(-400, 400).map(lambda k: -(10**k) if k >= 0 else -(10.0**k)),
    st.integers(0, 1200).map(lambda bits: 2**bits),
    st.sampled_from([5e-324, 1e-308, 1.7976931348623157e308, -0.0]),
)


@cases(400)
@given(st.sampled_from(KEYS), magnitudes, st.booleans())
def test_huge_and_tiny_magnitudes(key, magnitude, as_list):
    value = [magnitude] * 3 if as_list else magnitude
    try:
        PARAMS.replace(**{key: value})
    except mb.ParameterError as error:
        message = str(error)
        assert message.split(":")[0] in set(_all_keys()) | {"workspace"}, message
        assert len(message) < 4 * MAX_REPR, message


SPECIAL = ["fifo", "/dev/zero", "/dev/null", "/dev/urandom", "folder", "link to fifo", "bytes"]


@cases(60)
@given(st.sampled_from(SPECIAL), st.binary(max_size=300))
def test_special_files(kind, content):
    with tempfile.TemporaryDirectory() as folder:
        base = Path(folder)
        path = base / "p.toml"
        if kind in ("fifo", "link to fifo"):
            os.mkfifo(base / "fifo")
            path = base / "fifo" if kind == "fifo" else path
            if kind == "link to fifo":
                path.symlink_to(base / "fifo")
        elif kind == "folder":
            path = base
        elif kind == "bytes":
            path.write_bytes(content)
        else:
            path = Path(kind)
        try:
            mb.Params.from_toml(path)
        except mb.ParameterError as error:
            assert str(error).startswith(f"{path}: ") and "\n" not in str(error)
            if kind not in ("bytes",):
                assert stat.S_ISREG(os.stat(path).st_mode) is False


@stale_binding
@cases(300)
@given(
    st.sampled_from([">f8", "<f8", ">f4", "<f4", ">i4", "<i8", ">u2"]),
    st.lists(st.floats(-0.1, 0.1), min_size=3, max_size=3),
    st.sampled_from(["leg_lengths", "jacobian", "mass_matrix", "forward_kinematics"]),
    st.booleans(),
)
def test_byte_orders(dtype, values, method, batch):
    """Any byte order and real dtype reads as the same numbers in native float64."""
    x = np.array(values if dtype[1] == "f" else [0, 0, 0], dtype=np.float64)
    x = np.tile(x, (2, 1)) if batch else x
    if method == "forward_kinematics":  # lengths, in a float dtype of that byte order
        x = PLATFORM.leg_lengths(x)
        dtype = dtype if dtype[1] == "f" else f"{dtype[0]}f8"
    hostile = x.astype(dtype)
    f = getattr(PLATFORM, method)
    assert np.array_equal(f(hostile), f(hostile.astype(np.float64)))


@pytest.fixture(scope="module")
def one_result():
    return mb.simulate(PARAMS, duration=0.05)


OUTPUTS = ["timeseries.csv", "summary.json", "params.toml", "fig3_response.png", "fig4_error.png"]


@cases(40)
@given(
    st.sampled_from(OUTPUTS),
    st.sampled_from([errno.ENOSPC, errno.EFBIG, errno.EIO, errno.EACCES, None]),
    st.booleans(),
)
def test_unwritable_outputs_and_interrupts(one_result, name, code, earlier):
    """A write of any output fails (a full disk, a size limit, Ctrl-C): exit 2 or 130, --out as it was."""
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "run"
        if earlier:
            out.mkdir()
            (out / "summary.json").write_text("{}\n")
        before = _snapshot(out) if earlier else None
        real_write = staging.Outputs.write

        def write(self, output, writer):
            if output != name:
                return real_write(self, output, lambda path: path.write_bytes(b"x"))  # fast stand-ins
            if code is None:
                raise KeyboardInterrupt
            return real_write(self, output, lambda path: (_ for _ in ()).throw(OSError(code, os.strerror(code))))

        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(staging.Outputs, "write", write)
            patch.setattr(SIMULATE, "simulate", lambda *a, **k: one_result)
            status = main(["simulate", "--duration", "0.05", "--out", str(out)])
        assert status == (130 if code is None else 2)
        assert (_snapshot(out) if earlier else out.exists()) == (before if earlier else False)
        assert [p.name for p in Path(folder).iterdir()] == (["run"] if earlier else [])


def test_plots_are_real_figures(tmp_path, one_result):
    """The stand-ins above replace the figures; here the real ones write PNGs through the stage."""
    with staging.staged(tmp_path / "o") as out:
        out.write("fig3_response.png", lambda path: plots.response_figure(one_result, path))
    assert (tmp_path / "o" / "fig3_response.png").read_bytes()[:4] == b"\x89PNG"


def test_view_is_staged(good_run, tmp_path, monkeypatch, capsys):
    out, before = good_run
    page = tmp_path / "page.html"
    assert main(["view", str(out), "--out", str(page)]) == 0
    assert page.read_bytes().startswith(b"<html") or b"<html" in page.read_bytes()[:200]
    written = page.read_bytes()
    _fail_at(monkeypatch, "motionbase.outputs.view.screenshots", KeyboardInterrupt())
    assert main(["view", str(out), "--out", str(page), "--screenshot", "0.05"]) == 130
    assert page.read_bytes() == written and [p.name for p in tmp_path.iterdir()] == ["page.html"]
    assert _snapshot(out) == before


@pytest.mark.slow  # a fresh interpreter, interrupted
def test_ctrl_c_during_a_long_run(tmp_path):
    """SIGINT 6 s into a 1200 s run: exit 130 soon, one line, no output folder (the loop polls for it).

    6 s: past the interpreter's imports on a loaded machine, inside the loop (1200 s of the paper
    scenario take some 12 s). The child gets SIGINT's default disposition, whatever this process
    inherited: a shell's background job starts with SIGINT ignored, and Python keeps it so.
    """
    import signal
    import time

    out = tmp_path / "o"
    argv = [sys.executable, "-m", "motionbase", "simulate", "--duration", "1200", "--out", str(out)]
    process = subprocess.Popen(
        argv, stderr=subprocess.PIPE, text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)
    )
    time.sleep(6.0)
    sent = time.monotonic()
    process.send_signal(signal.SIGINT)
    err = process.communicate(timeout=60)[1]
    assert process.returncode == 130 and time.monotonic() - sent < 5.0
    assert err == "motionbase: interrupted; no outputs written\n"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["sweep", "cue"])
@pytest.mark.parametrize("special", ["fifo", "/dev/zero"])
def test_every_reader_refuses_special_files(tmp_path, capsys, command, special):
    path = tmp_path / "fifo" if special == "fifo" else Path(special)
    if special == "fifo":
        os.mkfifo(path)
    argv = ["sweep", str(path)] if command == "sweep" else ["cue", "--input", str(path)]
    one_line_error(capsys, [*argv, "--out", str(tmp_path / "o")], f"{path}: cannot read: not a regular file")


def test_a_sweep_file_that_is_not_utf8(tmp_path, capsys):
    path = _file(tmp_path, b"[sweep]\nseed = \xfe\n", "sweep.toml")
    one_line_error(capsys, ["sweep", str(path), "--out", str(tmp_path / "o")], f"{path}: cannot read: not UTF-8")


@pytest.mark.parametrize(
    "argv, named",
    [
        (["simulate", "--scenario", "sine", "--frequency", "1e308"], "frequency: at most 100000 rad/s"),
        (["simulate", "--scenario", "step", "--amplitude", "1e308"], "amplitude: at most 100"),
        (["batch", "--com-spread", "1e308"], "--com-spread must be 0 to 1"),
        (["batch", "--mass-spread", "nan"], "--mass-spread must be 0 to 10"),
        (["batch", "--duration", "1e300"], "--duration 1e+300: 1e+304 control periods per run"),
        (["batch", "--seed", str(10**30)], "--seed must be 0 to 2^63 - 1"),
        (["simulate", "--rate-hz", "1e-300"], "--rate-hz 1e-300: control.rate_hz: must be at least"),
        (["simulate", "--rate-hz", "5"], "--rate-hz 5: control.natural_frequency"),
        (["bode", "--filter-hz", "100", "1e308"], "--filter-hz 1e+308: control.filter_hz"),
        (["simulate", "--out", "/dev/null"], "/dev/null: exists and is not a folder"),
    ],
)
def test_more_out_of_range_options(capsys, argv, named):
    one_line_error(capsys, [*argv, *([] if "--out" in argv else ["--out", "o"])], named)


def test_a_step_too_short_to_rise(tmp_path):
    """A step run that ends before the response rises through 90 %: a result, without step metrics."""
    out = tmp_path / "o"
    argv = ["simulate", "--scenario", "step", "--amplitude", "-0.01", "--duration", "0.1", "--out", str(out)]
    assert main(argv) == 0
    assert "step_response" not in json.loads((out / "summary.json").read_text())


def test_a_flight_record_that_is_not_utf8(tmp_path, capsys):
    path = _file(tmp_path, b"t,fx,fy,fz,p,q,r\xff\n0,0,0,-9.81,0,0,0\n", "flight.csv")
    one_line_error(capsys, ["cue", "--input", str(path), "--out", str(tmp_path / "o")], f"{path}: not UTF-8: byte 0xff")


SIMULATE_OPTIONS = [
    "--duration",
    "--rate-hz",
    "--filter-hz",
    "--amplitude",
    "--frequency",
    "--sensor-fault",
    "--axis",
    "--scenario",
    "--start",
    "--space",
    "--controller",
    "--preset",
    "--params",
]
HOSTILE_VALUES = st.one_of(
    st.sampled_from(
        ["-0.01", "-1e-300", "1e308", "-1e308", "nan", "inf", "-inf", "", "-", "--", "0", "-0", "1e-320", "1" * 400]
        + ["0x10", "1,2", "-0.1,0,0", "2,1e308,1", "1,0,1e-300", "3,0.01,1e9", "\x00", "é", " 1", "1_000", "step"]
        + ["sine", "phi", "joint", "pd", "on-trajectory", "/dev/zero", "/", "paper", "realistic"]
    ),
    st.text(max_size=6),
)


@cases(150)
@given(st.lists(st.tuples(st.sampled_from(SIMULATE_OPTIONS), HOSTILE_VALUES), max_size=4))
def test_hostile_option_values(one_result, pairs):
    """Any option with any hostile value: exit 0 or 2, and on 2 one line naming something given."""
    import contextlib
    import io

    def checked(params, scenario="paper", **kwargs):  # the checks of simulate without its run
        guards.check_simulate_arguments(
            params, scenario, **{k: kwargs[k] for k in ("duration", "sensor_faults", "park")}
        )
        make(scenario, params, **{k: kwargs[k] for k in ("axis", "amplitude", "frequency") if k in kwargs})
        return one_result

    argv = ["simulate", *[item for pair in pairs for item in pair]]
    with tempfile.TemporaryDirectory() as folder, pytest.MonkeyPatch.context() as patch:
        patch.setattr(SIMULATE, "simulate", checked)
        patch.setattr(staging.Outputs, "write", lambda self, name, write: (self.stage / name).write_bytes(b"x"))
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            status = main([*argv, "--out", str(Path(folder) / "o")])
    assert status in (0, 2), (argv, err.getvalue())
    lines = err.getvalue().splitlines()
    if status == 2:
        assert len(lines) == 1 and lines[0].startswith("motionbase: error: "), (argv, lines)
        assert len(lines[0]) < guards.MAX_MESSAGE + 40


# -- cue: several flights, tuning (issue 27, kind 5) -------------------------------------------------


def _flight_file(path: Path, fz: float = -9.81, seconds: float = 2.0) -> Path:
    t = np.arange(int(seconds * 50) + 1) / 50
    rows = np.column_stack([t, 0.2 * np.sin(t), 0 * t, fz + 0 * t, 0 * t, 0 * t, 0 * t])
    np.savetxt(path, rows, delimiter=",", header="t,fx,fy,fz,p,q,r", comments="", fmt="%.10g")
    return path


@pytest.mark.parametrize(
    "case, named",
    [
        ("missing", "nowhere.csv: cannot read"),
        ("z up", "up.csv: the specific force's median z is +9.81"),
        ("same name", "--input: two flights named 'a'"),
        ("script with input", "--script: only with --jsbsim"),
        ("evaluations without tune", "--evaluations: only with --tune"),
        ("tune mpc", "--tune tunes the washout only"),
    ],
)
def test_several_flights_fail_before_any_output(tmp_path, capsys, case, named):
    """A bad file or option among several flights: one line naming it, exit 2, no folder, nothing half-written."""
    a = _flight_file(tmp_path / "a.csv")
    (tmp_path / "sub").mkdir()
    others = {
        "missing": [str(tmp_path / "nowhere.csv")],
        "z up": [str(_flight_file(tmp_path / "up.csv", fz=9.81))],
        "same name": [str(_flight_file(tmp_path / "sub" / "a.csv"))],
        "script with input": [str(a), "--script", "scripts/c1723.xml"],
        "evaluations without tune": [str(a), "--evaluations", "3"],
        "tune mpc": [str(a), "--tune", "--cueing", "mpc"],
    }[case]
    out = tmp_path / "out"
    extra = [] if case in ("evaluations without tune", "tune mpc", "script with input") else ["--tune"]
    one_line_error(capsys, ["cue", "--input", str(a), *others, *extra, "--out", str(out)], named)
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_several_flights_without_tune_each_get_a_folder(tmp_path, capsys):
    a, b = _flight_file(tmp_path / "a.csv"), _flight_file(tmp_path / "b.csv", seconds=1.0)
    out = tmp_path / "out"
    assert main(["cue", "--input", str(a), str(b), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tuned"] is False and summary["tuning"] is None and set(summary["flights"]) == {"a", "b"}
    assert mb.Params.from_toml(out / "params.toml") == mb.Params.preset("realistic")
    assert sorted(p.name for p in out.iterdir()) == ["a", "b", "params.toml", "summary.json"]
    assert json.loads((out / "b" / "summary.json").read_text())["duration"] == 1.0


def test_ctrl_c_in_the_second_flight_keeps_the_earlier_folder(tmp_path, monkeypatch, capsys):
    from motionbase.studies import cueing

    a, b = _flight_file(tmp_path / "a.csv"), _flight_file(tmp_path / "b.csv")
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.txt").write_text("kept")
    real, calls = cueing.cue, []

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(cueing, "cue", interrupted)
    assert main(["cue", "--input", str(a), str(b), "--out", str(out)]) == 130
    assert sorted(p.name for p in out.iterdir()) == ["earlier.txt"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
