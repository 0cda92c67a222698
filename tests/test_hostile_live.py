"""Hostile input for ``motionbase live`` (issue 27, kind 4): signals, bad packets, restarted senders, options.

A session in its own process is ended by SIGINT or SIGTERM wherever the signal lands: parked,
its folder whole (``trace.f64`` as long as the rows recorded). No packet ends a session; a
simulator restarted on a new port is the simulator again after the loss; an option the runner
cannot hold is named.
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motionbase import _live
from motionbase.apps import live
from motionbase.apps.cli import main
from motionbase.core.params import Params
from motionbase.studies import mpc
from motionbase.studies.flight import MOTION_CHANNELS

HOSTILE = settings(derandomize=True, deadline=None, database=None, suppress_health_check=list(HealthCheck))
DEEP = b'{"fx":' + b"[" * 2000 + b"]" * 2000 + b"}"
HUGE = ('{"fx":' + "9" * 400 + ',"fy":0,"fz":-9.81,"p":0,"q":0,"r":0}').encode()
BAD_LINES = [DEEP, HUGE, b"9" * 400 + b",0,0,-9.81,0,0,0", b"\xff\xfe\x00", b"[1,2]", b'{"fx":true}', b"{}" * 900]


def good_line(t: float) -> bytes:
    return f"{t},{0.5 * math.sin(2 * t)},0,-9.81,0,{0.02 * math.sin(3 * t)},0".encode()


def extreme_line(t: float) -> bytes:
    """As hard as the judge lets through at 60 Hz: 9 g of surge and sway at 2 Hz, 7 rad/s of roll and pitch at 1 Hz."""
    f = 9.0 * live.G0 * math.sin(4 * math.pi * t)
    w = 7.0 * math.sin(2 * math.pi * t)
    return f"{t},{f},{-0.5 * f},-9.81,{w},{-0.5 * w},0".encode()


# -- packets never end a session -------------------------------------------------------------------


@pytest.mark.parametrize("data", BAD_LINES)
def test_a_bad_line_packet_is_a_verdict(data):
    with pytest.raises(live.Rejected):
        live.parse_line(data)
    judge = live.Judge(live.Settings(protocol="line"))
    verdict, sample = judge.judge(0.0, "127.0.0.1:9", data)
    assert verdict in ("format", "non_finite", "range") and sample is None


@HOSTILE
@given(st.sampled_from(live.PROTOCOLS), st.one_of(st.binary(max_size=600), st.sampled_from(BAD_LINES)))
def test_no_bytes_raise_from_the_judge(protocol, data):
    judge = live.Judge(live.Settings(protocol=protocol))
    verdict, _ = judge.judge(0.0, "127.0.0.1:9", data)
    assert verdict in live.VERDICTS


@HOSTILE
@given(
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
        lambda c: st.lists(c, max_size=4) | st.dictionaries(st.sampled_from(MOTION_CHANNELS), c),
        max_leaves=30,
    )
)
def test_no_json_raises_from_the_line_parser(value):
    data = json.dumps({"fx": value, "fy": 0, "fz": -9.8, "p": 0, "q": 0, "r": 0}).encode()
    try:
        live.parse_line(data)
    except live.Rejected:
        pass


# -- a restarted simulator -------------------------------------------------------------------------


def test_a_restarted_simulator_is_accepted_after_a_loss():
    judge = live.Judge(live.Settings(protocol="line"))
    assert judge.judge(0.0, "10.0.0.5:4000", good_line(0.0))[0] == "ok"
    assert judge.judge(0.1, "10.0.0.5:4001", good_line(0.1))[0] == "foreign"  # while streaming: another program
    assert judge.foreign == {"10.0.0.5:4001": 1}
    judge.reset(lost=True)  # the stream was lost: the simulator's host may come back on a new port
    assert judge.judge(5.0, "10.0.0.6:4001", good_line(0.0))[0] == "foreign"  # not another host
    assert judge.judge(5.1, "10.0.0.5:4001", good_line(0.1))[0] == "ok"
    assert judge.judge(5.2, "10.0.0.5:4000", good_line(0.2))[0] == "foreign"  # the new port is the simulator


def test_allow_with_a_port_is_kept_after_a_loss():
    judge = live.Judge(live.Settings(protocol="line", allow="10.0.0.5:4000"))
    judge.reset(lost=True)
    assert judge.judge(0.0, "10.0.0.5:4001", good_line(0.0))[0] == "foreign"
    assert judge.judge(0.1, "10.0.0.5:4000", good_line(0.1))[0] == "ok"


# -- options the runner cannot hold ----------------------------------------------------------------


@pytest.mark.parametrize(
    "option, value",
    [
        ("--washout-time", "1e300"),
        ("--resume-ramp", "1e300"),
        ("--record-hz", "1e-300"),
        ("--stream-timeout", "1e300"),
        ("--washout-time", "nan"),
        ("--max-jump-g", "1e300"),
        ("--max-packet-rate", "1e300"),
    ],
)
def test_an_option_beyond_the_runner_is_named(tmp_path, capsys, option, value):
    assert main(["live", "--listen", "127.0.0.1:0", "--out", str(tmp_path / "s"), option, value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option in err and "Traceback" not in err, err
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    "kwargs, named",
    [
        ({"protocol": "bogus"}, "--protocol"),
        ({"record_hz": 0.0}, "--record-hz"),
        ({"washout_time": "1"}, "--washout-time"),
        ({"burst": 0}, "burst"),
        ({"xplane_version": 13}, "--xplane-version"),
    ],
)
def test_settings_are_checked_naming_the_option(kwargs, named):
    with pytest.raises(live.LiveError, match=named):
        live.Judge(live.Settings(**kwargs))


@pytest.mark.parametrize("duration", [math.nan, math.inf, 0.0, -1.0, "5"])
def test_a_session_duration_is_checked(tmp_path, duration):
    with pytest.raises(live.LiveError, match="--duration"):
        live.Session(Params.preset("realistic"), live.Settings(), tmp_path / "s", "127.0.0.1:0", duration)
    assert not (tmp_path / "s").exists()


def test_a_runner_without_its_configuration_raises_instead_of_crashing():
    """Runner.__new__ alone has no runner behind it (every method segfaulted); a second __init__ is refused."""
    bare = _live.Runner.__new__(_live.Runner)
    calls = [bare.drain, bare.drain_steps, bare.start, bare.stats, lambda: bare.run_until(1), lambda: bare.period]
    calls += [lambda: bare.push(_live.INPUT, 1, 0, 0.0, 0.0, 0.0, 0.0, 0.0), lambda: bare.push_jerks(0, 0.0, 0.0, 0.0)]
    for call in calls:
        with pytest.raises(RuntimeError, match=r"not initialised: make it with Runner\(config\)"):
            call()
    bare.stop()  # never started: nothing to stop
    realistic = Params.preset("realistic")
    runner = live.make_runner(realistic, live.Settings())
    with pytest.raises(RuntimeError, match="initialised already"):
        runner.__init__(live.runner_config(realistic, live.Settings()))
    assert runner.run_until(10) == 10


# -- signals, in a process of its own ---------------------------------------------------------------


def _start(out: Path, *extra: str) -> tuple[subprocess.Popen, tuple[str, int]]:
    command = [sys.executable, "-m", "motionbase", "live", "--listen", "127.0.0.1:0", "--protocol", "line"]
    process = subprocess.Popen(
        [*command, "--out", str(out), "--quiet", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    line = process.stderr.readline() if process.stderr else ""  # stderr: with the status lines (--quiet: none)
    assert "listening on" in line, line + (process.stderr.read() if process.stderr else "")
    host, port = line.split()[2].rsplit(":", 1)
    return process, (host, int(port))


def _finish(process: subprocess.Popen, timeout: float = 60) -> tuple[int, str, str]:
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    finally:
        process.kill()
    return process.returncode, stdout, stderr


def _check_folder(out: Path) -> dict:
    """The folder is whole: a summary, and ``trace.f64`` holds exactly its rows."""
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "trace.f64").stat().st_size == summary["rows"] * _live.ROW_WIDTH * 8
    csv_rows = sum(1 for _ in open(out / "timeseries.csv")) - 1
    assert csv_rows == summary["rows"]
    return summary


def _stream(
    target: tuple[str, int], seconds: float, bad_every: int = 0, sender: socket.socket | None = None, line=good_line
) -> int:
    own = sender is None
    sock = sender or socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent, start, k = 0, time.monotonic(), 0
    try:
        while time.monotonic() - start < seconds:
            t = time.monotonic() - start
            sock.sendto(line(t), target)
            if bad_every:
                for j in range(bad_every):
                    sock.sendto(BAD_LINES[(k + j) % len(BAD_LINES)], target)
                    sent += 1
            k += 1
            time.sleep(1 / 60)
    finally:
        if own:
            sock.close()
    return sent


def _drive(process: subprocess.Popen, session: Callable[[], Any], number: int = signal.SIGTERM) -> Any:
    """Run ``session()`` against the live process, then end it with the signal (killed if anything fails)."""
    try:
        result = session()
        process.send_signal(number)
    except BaseException:
        process.kill()
        raise
    return result


def _one_signal(out: Path, number: int, delay: float, stream: float = 0.0) -> tuple[int, dict, str]:
    process, target = _start(out)
    _drive(process, lambda: (_stream(target, stream) if stream else None, time.sleep(delay)), number)
    code, _, stderr = _finish(process)
    return code, _check_folder(out), stderr


@pytest.mark.realtime
@pytest.mark.parametrize("number, reason", [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "terminated")])
def test_a_signal_parks_the_session(tmp_path, number, reason):
    code, summary, stderr = _one_signal(tmp_path / "s", number, 0.0, stream=0.8)
    assert code == 0, stderr
    assert summary["parked"] and not summary["stopped_at_once"] and summary["packets"]["applied"] > 20
    latency = summary["latency"]  # packet to applied period: measured, and below the grid step and a bit
    assert 0 <= latency["median"] <= latency["p99"] <= latency["worst"] < 0.5
    ends = [json.loads(x) for x in (tmp_path / "s" / "packets.jsonl").read_text().splitlines() if '"event"' in x]
    assert ends[-1] == {**ends[-1], "event": "end", "reason": reason}


@pytest.mark.realtime
def test_two_ctrl_c_stop_at_once_and_say_what_was_written(tmp_path):
    process, target = _start(tmp_path / "s")
    _stream(target, 0.5)
    process.send_signal(signal.SIGINT)
    process.send_signal(signal.SIGINT)
    code, _, stderr = _finish(process)
    summary = _check_folder(tmp_path / "s")
    assert "no outputs written" not in stderr and "Traceback" not in stderr, stderr
    if summary["stopped_at_once"]:  # the second one landed before the park was verified
        assert code == 3 and "stopped at once" in stderr and not summary["parked"]
    else:
        assert code == 0 and summary["parked"]


@pytest.mark.realtime
def test_a_flood_of_bad_line_packets_never_ends_the_session(tmp_path):
    process, target = _start(tmp_path / "s")
    bad = _drive(process, lambda: _stream(target, 1.5, bad_every=20))
    code, _, stderr = _finish(process)
    assert code == 0, stderr
    summary = _check_folder(tmp_path / "s")
    verdicts = summary["packets"]["by_verdict"]
    assert summary["parked"] and verdicts["ok"] > 30
    assert verdicts["format"] + verdicts["non_finite"] + verdicts["range"] >= 0.9 * bad


@pytest.mark.realtime
def test_hostile_packets_never_make_the_mpc_jerks_non_finite(tmp_path):
    """--cueing mpc: bad lines (NaN, 400 digits, deep JSON) among the hardest accepted ones, then SIGTERM: parked.

    The judge keeps NaN, infinities and huge values from the runner; what it accepts is finite and
    within 10 g and 10 rad/s, so the MPC's jerks stay finite and inside their bounds (the runner
    would reject a non-finite one and brake: tests/test_mb_live.c).
    """
    out = tmp_path / "s"
    process, target = _start(out, "--cueing", "mpc")
    bad = _drive(process, lambda: _stream(target, 2.5, bad_every=3, line=extreme_line))
    code, _, stderr = _finish(process)
    assert code == 0, stderr
    summary = _check_folder(out)
    verdicts = summary["packets"]["by_verdict"]
    assert summary["parked"] and summary["inside_workspace"] and summary["finite"] and verdicts["ok"] > 30, (
        verdicts,
        summary["stream"],
        bad,
    )
    assert verdicts["format"] + verdicts["non_finite"] + verdicts["range"] >= 0.9 * bad
    m = summary["mpc"]
    assert m["error"] is None and m["rejected"] == 0 and m["steps"] >= 40
    steps = live.read_recording(out).steps
    assert np.all(np.isfinite(steps))
    jerk = np.array(mpc.Mpc.from_params(Params.preset("realistic")).limits["jerk"])
    assert np.all(np.abs(steps[:, 2:5]) <= jerk * (1 + 1e-12))  # the jerks applied, within their bounds
    assert np.abs(steps[:, 5:7]).max() > 5 * live.G0  # the inputs were extreme


@pytest.mark.realtime
def test_a_restarted_sender_drives_again_after_the_loss(tmp_path):
    out = tmp_path / "s"
    process, target = _start(out, "--stream-timeout", "0.3", "--washout-time", "0.2", "--resume-ramp", "0.2")

    def simulator_restarted() -> None:
        _stream(target, 0.8)  # the simulator
        time.sleep(2.0)  # lost: washed out and parked
        _stream(target, 1.5)  # restarted: a new socket, a new source port

    _drive(process, simulator_restarted)
    code, _, stderr = _finish(process)
    assert code == 0, stderr
    summary = _check_folder(out)
    assert summary["parked"] and len(summary["stream"]["losses"]) >= 1 and len(summary["stream"]["resumes"]) >= 1
    assert summary["packets"]["by_verdict"]["foreign"] == 0 and summary["packets"]["applied"] > 100


@pytest.mark.heavy
@pytest.mark.slow
def test_signals_park_wherever_they_land(tmp_path):
    """120 sessions, each ended by SIGINT or SIGTERM at a random moment of its first half second."""
    rng = random.Random(27)
    plan = [(k, rng.choice([signal.SIGINT, signal.SIGTERM]), rng.uniform(0.0, 0.5)) for k in range(120)]

    def one(item):
        k, number, delay = item
        return number, *_one_signal(tmp_path / f"s{k}", number, delay)

    workers = max(1, min(3, (os.cpu_count() or 2)))
    with ThreadPoolExecutor(workers) as pool:
        results = list(pool.map(one, plan))
    bad = [
        (number, code, summary["final_mode"], stderr[-200:])
        for number, code, summary, stderr in results
        if code != 0 or not summary["parked"]
    ]
    assert not bad, bad
