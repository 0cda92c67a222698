"""Hostile input for what motionbase reads back (issue 27, kinds 1-3): recordings, results folders, sweeps.

A recorded session or a results folder is read by one reader with a schema (``core.records``):
each edit a user could make is refused in one line naming the file and the field; a replay
never writes into the recording nor compares a file with itself; ``view`` refuses NaN and reads
long runs decimated. A sweep is bounded before anything is built, and a failing one leaves the
folder as it was.
"""

from __future__ import annotations

import json
import math
import shutil
import socket
import sys
import threading
import time
import types
from pathlib import Path

import numpy as np
import pytest

from motionbase.apps import live
from motionbase.apps.cli import main
from motionbase.apps.live import offline
from motionbase.core import records
from motionbase.core.params import Params
from motionbase.outputs import sweep_files, view
from motionbase.outputs.view import reader
from motionbase.studies import sweep as sw
from tests.conftest import one_line_error

# -- the schema ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value, kind, message",
    [
        (True, "int", "expected int"),
        (1.5, "int", "expected int"),
        (math.nan, "number", "finite"),
        ("1", "number", "expected number"),
        (-1, "int", "outside"),
    ],
)
def test_a_field_is_checked_naming_file_and_field(value, kind, message):
    with pytest.raises(records.RecordError, match=rf"f\.json: field 'x'.*{message}"):
        records.field({"x": value}, "x", kind, "f.json", low=0)


@pytest.mark.parametrize("text", ["[1]", "{", "NaN", '{"a": NaN}', "[" * 5000, "1" * 5000])
def test_json_that_is_not_an_object_is_named(text):
    with pytest.raises(records.RecordError, match="f.json"):
        records.parse_object(text, "f.json")


# -- 1. a recorded session ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    """A short live session of the line protocol, with a loss and a resume."""
    out = tmp_path_factory.mktemp("live") / "session"
    settings = live.Settings(protocol="line", stream_timeout=0.2, washout_time=0.1, resume_ramp=0.1)
    s = live.Session(Params.preset("realistic"), settings, out, "127.0.0.1:0", duration=1.6)

    def send() -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for phase in (0.4, 0.5):
            start = time.monotonic()
            while time.monotonic() - start < phase:
                t = time.monotonic() - start
                sock.sendto(f"{t},{0.3 * math.sin(3 * t)},0,-9.81,0,0,0".encode(), s.address)
                time.sleep(1 / 60)
            time.sleep(0.4)
        sock.close()

    sender = threading.Thread(target=send)
    sender.start()
    summary = s.run()
    sender.join()
    assert len(summary["stream"]["losses"]) >= 1
    return out


@pytest.fixture
def copy(session, tmp_path) -> Path:
    target = tmp_path / "copy"
    shutil.copytree(session, target)
    return target


def _edit_json(path: Path, change) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def _lines(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines()]


def _write_lines(path: Path, lines: list[dict]) -> None:
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))


def test_an_untouched_recording_replays_bit_identical(session, tmp_path, capsys):
    assert main(["replay", str(session), "--out", str(tmp_path / "r")]) == 0
    assert "bit-identical" in capsys.readouterr().out


EDITS = {
    "summary without periods": ("summary.json", lambda d: d.pop("periods"), "'periods'"),
    "summary periods a string": ("summary.json", lambda d: d.update(periods="12"), "'periods'"),
    "summary periods huge": ("summary.json", lambda d: d.update(periods=10**15), "'periods'"),
    "summary rows off": ("summary.json", lambda d: d.update(rows=d["rows"] + 1), "trace.f64"),
    "summary losses not a list": ("summary.json", lambda d: d["stream"].update(losses=3), "stream.losses"),
    "record_hz 0": ("live.json", lambda d: d.update(record_hz=0), "--record-hz"),
    "protocol bogus": ("live.json", lambda d: d.update(protocol="bogus"), "--protocol"),
    "unknown setting": ("live.json", lambda d: d.update(colour="red"), "colour"),
    "washout a string": ("live.json", lambda d: d.update(washout_time="1"), "--washout-time"),
}


@pytest.mark.parametrize("edit", list(EDITS))
def test_an_edited_recording_is_refused_naming_file_and_field(copy, tmp_path, capsys, edit):
    name, change, field = EDITS[edit]
    _edit_json(copy / name, change)
    one_line_error(capsys, ["replay", str(copy), "--out", str(tmp_path / "r")], name, field)
    assert not (tmp_path / "r").exists()


def _edit_packets(copy: Path, change) -> None:
    lines = _lines(copy / "packets.jsonl")
    _write_lines(copy / "packets.jsonl", change(lines))


def _applied(lines: list[dict]) -> dict:
    return next(x for x in lines if "period" in x and "event" not in x)


PACKET_EDITS = {
    "period 10**15": (lambda ls: [_applied(ls).update(period=10**15), ls][1], "'period'"),
    "period goes back": (lambda ls: ls + [{**_applied(ls), "period": 0, "seq": 10**6}], "goes back"),
    "100,000 extra losses": (
        lambda ls: ls + [{"event": "loss", "t": 9.0, "seq": 10**6 + k} for k in range(100_000)],
        "losses",
    ),
    "verdict bogus": (lambda ls: [_applied(ls).update(verdict="bogus"), ls][1], "'verdict'"),
    "hex not hex": (lambda ls: [_applied(ls).update(hex="zz"), ls][1], "'hex'"),
    "t a string": (lambda ls: [_applied(ls).update(t="0"), ls][1], "'t'"),
    "event unknown": (lambda ls: ls + [{"event": "boom", "t": 1.0, "seq": 1}], "'event'"),
}


@pytest.mark.parametrize("edit", list(PACKET_EDITS))
def test_an_edited_packet_log_is_refused_naming_the_line(copy, tmp_path, capsys, edit):
    change, field = PACKET_EDITS[edit]
    _edit_packets(copy, change)
    start = time.monotonic()
    one_line_error(capsys, ["replay", str(copy), "--out", str(tmp_path / "r")], "packets.jsonl", "line", field)
    assert time.monotonic() - start < 30  # no hang on a huge period
    assert not (tmp_path / "r").exists()


def test_a_binary_packet_log_is_named(copy, tmp_path, capsys):
    (copy / "packets.jsonl").write_bytes(b"\xff\xfe\x00garbage\n")
    one_line_error(capsys, ["replay", str(copy), "--out", str(tmp_path / "r")], "packets.jsonl", "line 1", "UTF-8")


def test_a_replay_never_writes_into_the_recording(copy, capsys):
    before = {p.name: p.read_bytes() for p in copy.iterdir() if p.is_file()}
    one_line_error(capsys, ["replay", str(copy), "--out", str(copy)], "--out", "recording")
    one_line_error(capsys, ["replay", str(copy), "--out", str(copy / "." / "")], "--out")
    assert {p.name: p.read_bytes() for p in copy.iterdir() if p.is_file()} == before


def test_a_replay_never_compares_a_file_with_itself(copy, tmp_path):
    with pytest.raises(live.LiveError, match="itself"):
        offline._same_bytes(copy / "trace.f64", copy / "trace.f64")


def test_an_interrupted_replay_leaves_no_folder(copy, tmp_path, monkeypatch):
    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(offline, "_same_bytes", interrupt)
    with pytest.raises(KeyboardInterrupt):
        live.replay(copy, tmp_path / "r")
    assert not (tmp_path / "r").exists() and not list(tmp_path.glob(".r.*"))


# -- 2. a results folder -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "run"
    assert main(["simulate", "--duration", "0.5", "--out", str(out)]) in (0, None)
    return out


@pytest.fixture
def results(run_folder, tmp_path) -> Path:
    target = tmp_path / "results"
    shutil.copytree(run_folder, target)
    return target


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_view_refuses_non_finite_values_naming_the_column(results, capsys, bad):
    path = results / "timeseries.csv"
    lines = path.read_text().splitlines()
    fields = lines[5].split(",")
    fields[1] = bad
    lines[5] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    one_line_error(capsys, ["view", str(results)], "timeseries.csv", "row 5")
    assert not (results / "view.html").exists()


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda d: d.update(fault="boom"), "'fault'"),
        (lambda d: d.update(events={"parked": {"first": "soon"}}), "events.parked.first"),
        (lambda d: d.update(scenario=5), "'scenario'"),
    ],
)
def test_view_refuses_an_edited_summary_naming_the_field(results, capsys, change, field):
    _edit_json(results / "summary.json", change)
    one_line_error(capsys, ["view", str(results)], "summary.json", field)


def test_view_reads_a_long_run_decimated(tmp_path):
    n = 400_000
    t = np.arange(n) / 100.0
    status = np.zeros(n)
    status[123_457] = 1  # one row of a status bit: kept
    table = np.column_stack([t, np.zeros((n, 3)), np.full((n, 3), 1.2), status])
    path = tmp_path / "timeseries.csv"
    np.savetxt(path, table, delimiter=",", header="t,z,phi,theta,l1,l2,l3,status", comments="", fmt="%.6g")
    start = time.monotonic()
    columns = reader._read_timeseries(path)
    assert time.monotonic() - start < 60
    assert len(columns["t"]) <= view.MAX_ROWS + 10
    assert columns["t"][-1] == t[-1] and columns["status"].max() == 1
    assert len(view.frame_indices(columns["t"], view.MAX_FRAMES / t[-1])) <= view.MAX_FRAMES + 2


# -- 3. sweeps -------------------------------------------------------------------------------------


SHORT = {"scenario": {"name": "paper", "duration": 0.05}}


@pytest.mark.parametrize(
    "grid, message",
    [
        ({"control.filter_hz": {"start": 50, "stop": 400, "num": 10**7}}, "num"),
        ({"control.filter_hz": {"start": 50, "stop": 400, "num": 10**10}}, "num"),
        (
            {
                "control.filter_hz": {"start": 50, "stop": 400, "num": 10**4},
                "payload.mass": {"start": 1, "stop": 2, "num": 10**4},
            },
            "10000 x 10000",
        ),
    ],
)
def test_a_sweep_too_large_is_refused_up_front(grid, message):
    start = time.monotonic()
    with pytest.raises(sw.SweepError, match=message):
        sw.from_dict({**SHORT, "grid": grid})
    assert time.monotonic() - start < 5


def test_an_amplitude_of_the_paper_scenario_is_refused():
    with pytest.raises(sw.SweepError, match="scenario.amplitude"):
        sw.from_dict({"scenario": {"name": "paper", "duration": 0.05, "amplitude": 0.1}})


def _sweep_file(tmp_path: Path, grid: str = "'control.filter_hz' = [100, 200]") -> Path:
    path = tmp_path / "s.toml"
    path.write_text(f"[scenario]\nname = 'paper'\nduration = 0.05\n[grid]\n{grid}\n")
    return path


def test_a_run_failing_its_memory_check_is_an_error_row(tmp_path):
    sweep = sw.load(_sweep_file(tmp_path, "'control.rate_hz' = [1000, 1e9]"))
    frame, _, _ = sweep_files.run_into(sweep, tmp_path / "out", progress=False, figures=False)
    errors = list(frame["error"])
    assert errors[0] == "" and errors[1] != ""


def test_a_sweep_failing_before_any_run_leaves_nothing(tmp_path, monkeypatch):
    sweep = sw.load(_sweep_file(tmp_path))

    def fail(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(sw, "run_chunk", fail)
    with pytest.raises(RuntimeError):
        sweep_files.run_into(sweep, tmp_path / "new", progress=False, figures=False)
    assert not (tmp_path / "new").exists()


def test_a_finished_folder_is_unchanged_by_a_failing_sweep_or_a_refused_resume(tmp_path, monkeypatch, capsys):
    path = _sweep_file(tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--no-progress", "--workers", "1"]) in (0, None)
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    (tmp_path / "o").mkdir()
    other = _sweep_file(tmp_path / "o", "'control.filter_hz' = [300]")
    one_line_error(capsys, ["sweep", str(other), "--out", str(out), "--resume", "--no-progress"], "another sweep")
    monkeypatch.setattr(sw, "run_chunk", lambda *a: (_ for _ in ()).throw(OSError(28, "No space left")))
    assert main(["sweep", str(other), "--out", str(out), "--no-progress", "--workers", "1"]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_corrupted_partial_log_is_named(tmp_path):
    sweep = sw.load(_sweep_file(tmp_path))
    out = tmp_path / "out"
    out.mkdir()
    (out / sweep_files.PARTIAL).write_text(json.dumps({"fingerprint": sweep.fingerprint()}) + "\n{oops\n{}\n")
    with pytest.raises(sw.SweepError, match=r"runs\.partial\.jsonl: line 2"):
        sweep_files.run_into(sweep, out, resume=True, progress=False, figures=False)


@pytest.mark.parametrize(
    "kwargs, named", [({"workers": 0}, "workers"), ({"chunk": -1}, "chunk"), ({"runs": [99]}, "runs")]
)
def test_execute_checks_its_arguments(tmp_path, kwargs, named):
    sweep = sw.load(_sweep_file(tmp_path))
    with pytest.raises(ValueError, match=named):
        sw.execute(sweep, progress=False, **kwargs)


def test_a_silent_scheduler_is_given_up_after_the_timeout(monkeypatch):
    class Client:
        def __init__(self, address, timeout):
            time.sleep(60)  # accepts and says nothing

    monkeypatch.setitem(sys.modules, "distributed", types.SimpleNamespace(Client=Client))
    monkeypatch.setattr(sw, "CONNECT_TIMEOUT", 0.5)
    start = time.monotonic()
    with pytest.raises(sw.SweepError, match="within 0.5 s"):
        sw.connect("tcp://127.0.0.1:1")
    assert time.monotonic() - start < 3
