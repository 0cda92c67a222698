"""motionbase live and replay: packets, the stream's checks, JSBSim over loopback, stream faults, fuzz."""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import socket
import struct
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from motionbase import _live
from motionbase.apps import cli, live
from motionbase.apps.live.offline import _accepted_inputs
from motionbase.core.params import Params
from motionbase.core.result import STATUS_BITS
from motionbase.studies import flight as flights
from motionbase.studies import mpc
from motionbase.studies.washout import Washout
from tests.conftest import c_program, write_live_config

SEED = 20261214
FT = flights.FEET


@pytest.fixture(scope="module")
def realistic() -> Params:
    return Params.preset("realistic")


def fg_packet(
    version: int = 24,
    accel: tuple[float, float, float] = (0.0, 0.0, -32.174),
    euler: tuple[float, float] = (0.0, 0.0),
    euler_rates: tuple[float, float, float] = (0.0, 0.0, 0.0),
    cur_time: int = 0,
) -> bytes:
    """A FlightGear native FDM packet laid out as net_fdm.hxx (FGNetFDM1, [FGNetFDM2], FGNetFDM3), big-endian."""
    size = {24: 408, 25: 552}[version]
    data = bytearray(size)
    struct.pack_into(">II", data, 0, version, 0)
    struct.pack_into(">2f", data, 36, *euler)  # phi, theta after agl (32)
    struct.pack_into(">3f", data, 56, *euler_rates)  # phidot, thetadot, psidot
    struct.pack_into(">3f", data, 100, *accel)  # A_X/Y/Z_pilot
    struct.pack_into(">I", data, (304 if version == 24 else 448) + 52, cur_time)  # FGNetFDM3.cur_time
    return bytes(data)


def xplane_packet(g_normal: float, g_axial: float, g_side: float, q: float, p: float, r: float) -> bytes:
    rows = [(4, [0.2, 0, 500, 0, g_normal, g_axial, g_side, 0]), (16, [q, p, r, 0, 0, 0, 0, 0])]
    rows.append((17, [1.0, 2.0, 90.0, 91.0, 0, 0, 0, 0]))
    return b"DATA*" + b"".join(struct.pack("<i8f", index, *values) for index, values in rows)


# -- packets -------------------------------------------------------------------------------------


@pytest.mark.parametrize("version", [24, 25])
def test_flightgear_packet_fields(version):
    data = fg_packet(version, accel=(3.0, -2.0, -30.0), euler=(0.1, 0.2), euler_rates=(0.3, -0.1, 0.05), cur_time=7)
    sample = live.parse_flightgear(data)
    assert sample.f == pytest.approx((3.0 * FT, -2.0 * FT, -30.0 * FT), rel=1e-6)
    phi, theta, (phid, thetad, psid) = 0.1, 0.2, (0.3, -0.1, 0.05)
    p = phid - psid * math.sin(theta)
    q = thetad * math.cos(phi) + psid * math.sin(phi) * math.cos(theta)
    r = -thetad * math.sin(phi) + psid * math.cos(phi) * math.cos(theta)
    assert sample.omega == pytest.approx((p, q, r), rel=1e-6)
    assert sample.order == 7


def test_flightgear_rejects_size_version_and_nan():
    good = fg_packet(24)
    with pytest.raises(live.Rejected) as size:
        live.parse_flightgear(good[:-1])
    assert size.value.verdict == "size"
    with pytest.raises(live.Rejected) as version:
        live.parse_flightgear(fg_packet(25)[:408])  # 408 bytes claiming v25
    assert version.value.verdict == "version"
    bad = bytearray(good)
    struct.pack_into(">f", bad, 104, float("nan"))
    with pytest.raises(live.Rejected) as nan:
        live.parse_flightgear(bytes(bad))
    assert nan.value.verdict == "non_finite"


def test_xplane_and_line_protocols():
    sample = live.parse_xplane(xplane_packet(1.2, 0.1, -0.05, 0.02, 0.03, 0.04))
    assert sample.f == pytest.approx((0.1 * live.G0, -0.05 * live.G0, -1.2 * live.G0), rel=1e-6)
    assert sample.omega == pytest.approx((0.03, 0.02, 0.04), rel=1e-6)
    x12 = live.parse_xplane(xplane_packet(1.2, 0.1, -0.05, 3.0, 2.0, 1.0), version=12)  # P, Q, R in deg/s
    assert x12.omega == pytest.approx(tuple(math.radians(v) for v in (3.0, 2.0, 1.0)), rel=1e-6)
    with pytest.raises(live.Rejected):
        live.parse_xplane(xplane_packet(1, 0, 0, 0, 0, 0)[:-3])
    as_json = live.parse_line(b'{"t": 1.5, "fx": 1, "fy": 2, "fz": -9.8, "p": 0.1, "q": 0.2, "r": 0.3}')
    as_csv = live.parse_line(b"1.5,1,2,-9.8,0.1,0.2,0.3\n")
    assert as_json == as_csv == live.Sample((1.0, 2.0, -9.8), (0.1, 0.2, 0.3), 1.5)
    for junk in (b"1,2,3", b'{"fx": 1}', b"\xff\xfe", b"1,2,3,4,5,6,nan"):
        with pytest.raises(live.Rejected):
            live.parse_line(junk)


def test_judge_jumps_order_duplicates_senders_and_flood():
    judge = live.Judge(live.Settings(protocol="line", max_packet_rate=100.0, burst=5))
    sim, other = "127.0.0.1:5000", "127.0.0.1:5001"

    def line(t, fz=-9.81, p=0.0):
        return f"{t},0,0,{fz},{p},0,0".encode()

    assert judge.judge(0.00, sim, line(0.00))[0] == "ok"
    assert judge.judge(0.01, other, line(0.01))[0] == "foreign"
    assert judge.judge(0.02, sim, line(0.02))[0] == "ok"
    assert judge.judge(0.03, sim, line(0.02))[0] == "duplicate"
    assert judge.judge(0.04, sim, line(0.01))[0] == "out_of_order"
    assert judge.judge(0.05, sim, line(0.05, fz=-9.81 - 3.5 * live.G0))[0] == "jump"  # 3.5 g in one packet
    assert judge.judge(0.06, sim, line(0.06, p=3.0))[0] == "jump"  # 3 rad/s in 40 ms: 4300 deg/s²
    assert judge.judge(0.07, sim, line(0.07, p=0.05))[0] == "ok"  # 0.05 rad/s in 50 ms: 57 deg/s²
    assert judge.judge(0.08, sim, line(0.08, fz=-200.0))[0] == "range"
    assert judge.judge(0.09, sim, b" " * 4090 + line(0.09))[0] == "size"  # parses, but longer than any packet
    verdicts = [judge.judge(0.1 + 1e-5 * k, sim, line(0.1 + 1e-5 * k))[0] for k in range(50)]  # a flood
    assert verdicts.count("rate_limited") >= 44 and verdicts.count("ok") <= 6


# -- live sessions -------------------------------------------------------------------------------


def fly_jsbsim(port: int, seconds: float, version: int = 24) -> None:
    """JSBSim flies its c1723 script in real time and sends FlightGear FDM packets at 60 Hz to ``port``."""
    import jsbsim

    from motionbase.studies.flight import _inside, _quiet

    root = jsbsim.get_default_root_dir()
    with tempfile.TemporaryDirectory() as folder, _inside(folder), _quiet():
        directive = Path(folder) / "flightgear.xml"
        directive.write_text(
            f'<?xml version="1.0"?>\n<output name="127.0.0.1" type="FLIGHTGEAR" port="{port}" protocol="UDP" '
            f'rate="60" version="{version}"><time type="simulation" resolution="0.001"/></output>\n'
        )
        fdm = jsbsim.FGFDMExec(root)
        fdm.set_debug_level(0)
        fdm.load_script(os.path.join(root, "scripts/c1723.xml"))
        assert fdm.set_output_directive(str(directive))
        fdm.run_ic()
        start = time.monotonic()
        while fdm.get_sim_time() < seconds:
            fdm.run()
            ahead = fdm.get_sim_time() - (time.monotonic() - start)
            if ahead > 0:
                time.sleep(ahead)


@pytest.mark.realtime
def test_jsbsim_flies_the_platform_over_loopback(realistic, tmp_path):
    """JSBSim -> FlightGear FDM over UDP -> live: real time, the offline cue exactly, parked; replay bit for bit."""
    out = tmp_path / "session"
    session = live.Session(realistic, live.Settings(), out, "127.0.0.1:0", duration=5.6)
    sender = threading.Thread(target=fly_jsbsim, args=(session.address[1], 3.0, 25))
    sender.start()
    started = time.monotonic()
    summary = session.run()
    wall = time.monotonic() - started
    sender.join()
    rate = realistic.control.rate_hz

    d = summary["deadlines"]  # real time: a period every 100 us, on absolute deadlines
    assert summary["periods"] == d["periods"]
    assert abs(d["periods"] / rate - wall) < 0.1  # it kept up with the wall clock throughout
    # how many single periods woke late depends on what else this shared 2-core machine runs (the
    # sender, the suite): a figure for benchmarks/bench_live.py, not an assertion of a test
    print(f"late periods: {d['late_periods']} of {d['periods']}")
    assert d["mean_compute"] < 0.5 * d["period"]
    p = summary["packets"]  # 60 Hz for 3 s, all applied
    assert 170 <= p["received"] <= 185 and p["applied"] == p["received"]
    assert len(summary["stream"]["losses"]) == 1  # the stream ended: washed out and parked
    assert summary["parked"] and summary["final_mode"] == "parked"
    assert summary["inside_workspace"] and summary["finite"]
    loss = summary["stream"]["losses"][0]["t"]
    assert summary["events"]["stopping"]["first"] == pytest.approx(loss + 1.0, abs=0.02)  # after washout_time

    # the commands the runner cued equal an offline cue of the same packets (Washout.run_inputs)
    periods, offline = live.offline_command(out)
    rows = np.fromfile(out / "trace.f64").reshape(-1, _live.ROW_WIDTH)
    assert len(periods) > 300  # the rows before the loss, at 100 Hz
    recorded = rows[: len(periods), 4:13]
    assert np.all(np.abs(offline[:, :3]).max(axis=0) > [1e-4, 1e-4, 1e-4])  # it moved on every axis
    np.testing.assert_allclose(recorded, offline, rtol=0, atol=1e-12 * np.abs(offline).max())

    replayed = live.replay(out, tmp_path / "replay")
    assert replayed["bit_identical"] and replayed["verdict_disagreements"] == 0
    assert (tmp_path / "replay" / "trace.f64").read_bytes() == (out / "trace.f64").read_bytes()
    assert json.loads((out / "summary.json").read_text())["packets"]["applied"] == p["applied"]
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "z", "phi", "theta"] and (out / "params.toml").is_file()


@pytest.mark.realtime
def test_jsbsim_flies_the_platform_with_the_mpc_in_real_time(realistic, tmp_path):
    """--cueing mpc: the MPC's thread one step ahead of the runner; Mpc.run's jerks offline; a late step; replay.

    JSBSim's take-off over loopback for 3 s. One step's computation is held up by 80 ms (the
    thread's `record` wrapped), so its jerks come after their boundary: the runner brakes there,
    counts it late and discards them when they come; the replay applies the braking law at the
    same step again, bit for bit.
    """
    out = tmp_path / "session"
    session = live.Session(realistic, live.Settings(cueing="mpc"), out, "127.0.0.1:0", duration=5.6)
    assert session.cue is not None
    every = session.cue.step_periods
    held_up = 70 * every  # 3.5 s: the jerks of the step at 3.55 s come late
    record = session.cue.record

    def slow(row):
        if int(row[0]) == held_up:
            time.sleep(0.08)
        return record(row)

    session.cue.record = slow
    # JSBSim in a process of its own, as a simulator is: in this one its thread would hold the GIL the MPC's needs
    sender = multiprocessing.get_context("fork").Process(target=fly_jsbsim, args=(session.address[1], 3.0, 25))
    sender.start()
    summary = session.run()
    sender.join()

    assert summary["cueing"] == "mpc" and summary["parked"] and summary["inside_workspace"] and summary["finite"]
    assert summary["packets"]["applied"] >= 170 and len(summary["stream"]["losses"]) == 1
    m = summary["mpc"]
    assert m["error"] is None and m["rejected"] == 0 and m["overflow_steps"] == 0
    assert m["steps"] >= 80 and m["computed"] == m["steps"] and m["solves"] == 3 * (m["steps"] + 1)  # + the start
    print(f"mpc: {m['late']} late of {m['steps']}, step {m['step_seconds']}, ready {m['ready_after_boundary']}")
    recording = live.read_recording(out)
    steps = recording.steps
    late = steps[steps[:, 1] == _live.STEP_LATE, 0].astype(int)
    # the held-up step late, and any the machine's load made late (single ones: the MPC goes on from the brake)
    assert held_up + every in late and m["late"] == len(late) and m["corrected"] >= 1
    assert m["stale_jerks"] >= 1  # the held-up jerks, when they came

    # until the first late step, the runner's jerks are Mpc.run's on the same input samples and its command
    # the exact cubic of MpcCommand.command (test_the_mpc_in_virtual_time_is_mpc_run: over a whole flight)
    changes, stop = _accepted_inputs(recording)
    offline = live.offline_mpc(realistic, recording.settings, changes, stop)
    first_late = int(late.min()) // every
    np.testing.assert_array_equal(steps[:first_late, 0], np.arange(first_late) * every)
    applied = steps[:first_late, 2:5]
    np.testing.assert_allclose(applied, offline.jerks[:first_late], rtol=0, atol=1e-10 * np.abs(offline.jerks).max())
    periods, command = live.offline_command(out)
    rows = np.fromfile(out / "trace.f64").reshape(-1, _live.ROW_WIDTH)
    before = periods < first_late * every
    recorded = rows[: len(periods), 4:13][before]
    np.testing.assert_allclose(recorded, command[before], rtol=0, atol=1e-10 * np.abs(command).max())
    status = rows[:, 1].astype(np.int64)
    assert not np.any(status[rows[:, 0] < stop] & STATUS_BITS["command_governed"])  # the governor never acted
    braking = (rows[:, 2].astype(np.int64) & 8) != 0  # the trace's flag: a step on the braking law
    assert np.any(braking[(rows[:, 0] >= held_up + every) & (rows[:, 0] < held_up + 2 * every)])

    replayed = live.replay(out, tmp_path / "replay")
    assert replayed["bit_identical"] and replayed["verdict_disagreements"] == 0
    again = live.read_steps(tmp_path / "replay" / "mpc.f64", recording.periods)
    np.testing.assert_array_equal(again[:, :10], steps[:, :10])  # the runner's records, the late ones too


def test_the_mpc_in_virtual_time_is_mpc_run(realistic):
    """The runner and its MPC (the session's MpcCue) in virtual time on JSBSim's take-off at 60 Hz: Mpc.run's jerks.

    Packets at their periods, the MPC's steps between the runner's (as the replay runs them), no
    step late; against :meth:`Mpc.run` on the input samples the runner took (``live.offline_mpc``).
    """
    record = flights.from_jsbsim("c172x", "scripts/c1723.xml", 8.0)
    settings = live.Settings(cueing="mpc")
    model = mpc.Mpc.from_params(realistic)
    every = live.mpc_grid(realistic, model)[0]
    runner = live.make_runner(realistic, settings, model=model)
    cue = live.MpcCue(model, every)
    inputs = live.cue_inputs(realistic, settings)
    rate = realistic.control.rate_hz
    changes, steps, chunks = [], [], []

    def run_to(period: int) -> None:
        while runner.period < period:
            runner.run_until(min(period, runner.period + every))
            steps.extend(live.virtual_steps(runner, cue))
            chunks.append(live.trace_rows(runner.drain()[0]))

    for k in range(int(7.5 * 60)):  # 60 Hz, off the steps' grid
        period = 37 + int(round(k * rate / 60))
        f, omega = record.at(np.array([k / 60]))
        u = inputs(live.Sample(tuple(f[0]), tuple(omega[0])))
        run_to(period)
        assert runner.push(_live.INPUT, k + 1, period, *u)
        changes.append((period, u))
    end = int(8.0 * rate)
    run_to(end)
    steps, rows = np.array(steps), np.concatenate(chunks)
    assert np.all(steps[1:, 1] == _live.STEP_MPC) and steps[0, 1] == _live.STEP_START  # none late in virtual time
    offline = live.offline_mpc(realistic, settings, changes, end)
    K = len(steps)
    assert K == 160 and len(offline.jerks) >= K
    applied = steps[:, 2:5]
    assert np.all(np.abs(applied).max(axis=0) > 1e-3 * np.array(model.limits["jerk"]))  # every axis moved
    np.testing.assert_allclose(applied, offline.jerks[:K], rtol=0, atol=1e-10 * np.abs(offline.jerks[:K]).max())
    command = offline.command(rows[:, 0] / rate)
    np.testing.assert_allclose(rows[:, 4:13], command, rtol=0, atol=1e-10 * np.abs(command).max())
    assert not np.any(rows[:, 1].astype(np.int64) & STATUS_BITS["command_governed"])  # within [safety]


def _virtual_session(params: Params, settings: live.Settings, events: list[tuple[int, int, tuple]], end: int):
    runner = live.make_runner(params, settings)
    chunks = []
    for seq, (period, kind, u) in enumerate(events, 1):
        runner.run_until(period)
        chunks.append(live.trace_rows(runner.drain()[0]))
        assert runner.push(kind, seq, period, *u)
    runner.run_until(end)
    chunks.append(live.trace_rows(runner.drain()[0]))
    return runner, np.concatenate(chunks)


def test_a_drain_allocates_for_the_rows_it_drains(realistic, tmp_path):
    """A session's drain pass (runner to recorder, virtual time) allocates for its rows, not for the ring.

    A drained row is ROW_WIDTH float64 (320 B); the pass holds it as the runner's bytes, the CSV's
    table of 31 of its columns and savetxt's lines of them at once: under three rows' bytes per row.
    The runner's ring (MB_LIVE_RING rows, 21 MB) was allocated whole by every pass.
    """
    import tracemalloc

    session = live.Session(realistic, live.Settings(record_hz=1000.0), tmp_path / "run", "127.0.0.1:0")
    every = int(realistic.control.rate_hz / 1000.0)
    row_bytes = _live.ROW_WIDTH * 8

    def peak(rows: int) -> int:
        session.runner.run_until(session.runner.period + rows * every)
        tracemalloc.start()
        try:
            session.drain()
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    try:
        peak(10)  # savetxt's and numpy's first-call caches out of the figures
        idle, busy = peak(0), peak(300)
    finally:
        session.socket.close()
    assert idle < 1024, idle  # nothing ready: a few small objects (the arrays' headers), no buffer
    assert busy < 3 * 300 * row_bytes, busy
    assert session.recorder.rows == 310


def test_stream_loss_washes_out_parks_and_resumes_with_a_ramp(realistic):
    """Virtual time: 60 Hz inputs, a loss (the session's LOSS event), the stream back, the end."""
    settings = live.Settings(record_hz=1000.0)
    rate = realistic.control.rate_hz

    washout = Washout.from_params(realistic)

    def inputs(t):  # a braking and a turn: sustained fx, a pitch and roll rate
        f = (2.0 * math.sin(0.8 * t), 1.0 * math.sin(0.5 * t), -9.81 + 1.5 * math.sin(2.0 * t))
        omega = (0.2 * math.sin(1.3 * t), 0.15 * math.cos(0.9 * t), 0.0)
        return live.washout_inputs(washout, live.Sample(f, omega))

    every = int(rate / 60)
    events = [(k * every, _live.INPUT, inputs(k / 60)) for k in range(int(3 * 60))]  # 0..3 s
    events.append((int(4.0 * rate), _live.LOSS, (0.0,) * 5))  # declared lost at 4 s
    events += [(int(7.0 * rate) + k * every, _live.INPUT, inputs(7 + k / 60)) for k in range(int(3 * 60))]  # 7..10 s
    events.append((int(10.0 * rate), _live.END, (0.0,) * 5))
    runner, rows = _virtual_session(realistic, settings, events, int(20 * rate))
    t = rows[:, 0] / rate
    status = rows[:, 1].astype(np.int64)
    governed = rows[:, 13:22]
    assert np.all(np.isfinite(rows))

    stopping = status & STATUS_BITS["stopping"] != 0
    parked = status & STATUS_BITS["parked"] != 0
    assert t[np.argmax(stopping)] == pytest.approx(5.0, abs=2e-3)  # the park starts after washout_time
    first_parked = t[np.argmax(parked)]
    assert first_parked < 7.0  # parked before the stream returns
    back = (t >= 7.0) & (t < 10.0)
    assert not np.any(parked[back & (t > 7.01)])  # resumed at once from parked
    ramp = rows[:, 3]
    assert ramp[np.argmax(t >= 7.0)] < 1e-5 and ramp[np.argmax(t >= 9.5)] > 0.99  # a 2 s ramp
    # never a jump: the governed command's acceleration changes within [safety] jerk
    jerk = np.abs(np.diff(governed[:, 6:9], axis=0)) / np.diff(t)[:, None]
    assert np.all(jerk <= np.array(realistic.safety.jerk) * 1.001)
    # gentle: the resumed acceleration's first half second stays below that of the streamed flight
    resuming = np.abs(governed[(t >= 7.0) & (t < 7.5), 6:9]).max(axis=0)
    assert np.all(resuming <= np.abs(governed[t < 3.0, 6:9]).max(axis=0))
    rate_after = np.abs(governed[back, 3:6]).max(axis=0)
    assert np.all(rate_after > 1e-4)  # it moves again
    assert runner.done and runner.mode == 3  # parked at the end (MODES: run, stopping, parking, parked)


@pytest.mark.realtime
def test_fuzz_stream(realistic, tmp_path):
    """>= 10,000 malformed, truncated, oversized, reordered, duplicated, foreign and flooded packets."""
    rng = np.random.default_rng(SEED)
    settings = live.Settings()
    out = tmp_path / "fuzz"
    session = live.Session(realistic, settings, out, "127.0.0.1:0", duration=4.0)
    target = session.address
    sent = {"count": 0}

    def send() -> None:
        sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        foreign = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        last, k, start = b"", 0, time.monotonic()
        while k < 150:  # 2.5 s at 60 Hz, ~16,000 packets
            now = time.monotonic() - start
            a = (4.0 * math.sin(3 * now), 2.0 * math.cos(2 * now), -32.2 + 3.0 * math.sin(5 * now))
            good = fg_packet(24, a, (0.1 * math.sin(now), 0.05), (0.2 * math.sin(2 * now), 0.1, 0.0), 1000 + k)
            sim.sendto(good, target)
            batch = []
            for kind in rng.integers(0, 10, size=70):
                if kind == 0:  # random bytes, any length
                    batch.append(rng.bytes(int(rng.integers(0, 1500))))
                elif kind == 1:  # truncated
                    batch.append(good[: int(rng.integers(0, len(good)))])
                elif kind == 2:  # oversized: a tail, or beyond what is read
                    batch.append(good + rng.bytes(int(rng.choice([1, 144, 5000]))))
                elif kind == 3:  # wrong version
                    batch.append(struct.pack(">I", int(rng.integers(0, 100))) + good[4:])
                elif kind == 4:  # a field NaN, inf or huge
                    bad = bytearray(good)
                    struct.pack_into(
                        ">f", bad, int(rng.choice([36, 56, 60, 100, 104, 108])), rng.choice([np.nan, np.inf, 1e30])
                    )
                    batch.append(bytes(bad))
                elif kind == 5:  # an implausible jump: 4 g more
                    batch.append(fg_packet(24, (a[0], a[1], a[2] - 4 * 32.2), cur_time=1000 + k))
                elif kind == 6:  # reordered: an older packet
                    batch.append(fg_packet(24, a, cur_time=1000 + k - int(rng.integers(1, 50))))
                elif kind == 7:  # duplicated
                    batch.append(good)
                elif kind == 8:  # random bytes the size of a packet, its version in front
                    batch.append(struct.pack(">II", 24, 0) + rng.bytes(400))
                else:
                    batch.append(b"")
            for data in batch:
                sim.sendto(data, target)
                sent["count"] += 1
            if 20 <= k < 25:  # a flood of plausible samples: thousands at once from the simulator's address
                for j in range(800):
                    sim.sendto(fg_packet(24, (a[0], a[1], a[2] + 1e-4 * j), cur_time=1000 + k), target)
                    sent["count"] += 1
            for _ in range(5):
                foreign.sendto(good, target)
                sent["count"] += 1
            last = good
            k += 1
            time.sleep(max(0.0, k / 60 - (time.monotonic() - start)))
        del last
        sim.close()
        foreign.close()

    sender = threading.Thread(target=send)
    sender.start()
    started = time.monotonic()
    summary = session.run()
    wall = time.monotonic() - started
    sender.join()
    v = summary["packets"]["by_verdict"]
    assert sent["count"] >= 10000 and summary["packets"]["received"] >= 10000
    for verdict in ("ok", "size", "version", "non_finite", "jump", "out_of_order", "duplicate", "foreign"):
        assert v[verdict] > 0, verdict
    assert v["rate_limited"] > 0  # the flood
    assert summary["finite"] and not summary["failed"]
    assert summary["inside_workspace"] and summary["parked"]
    d = summary["deadlines"]  # the flood never starved the loop: it kept up with the wall clock
    assert abs(d["periods"] / realistic.control.rate_hz - wall) < 0.25
    # single late wake-ups depend on what else the 2-core machine runs (here the flood's own sender
    # and receiver in this process): a figure for benchmarks/bench_live.py, printed
    print(f"late periods under the flood: {d['late_periods']} of {d['periods']}")
    rows = np.fromfile(out / "trace.f64").reshape(-1, _live.ROW_WIDTH)
    assert np.all(np.isfinite(rows))
    w = realistic.workspace
    x = rows[:, 22:25]
    assert np.all((x >= [w.heave[0], w.roll[0], w.pitch[0]]) & (x <= [w.heave[1], w.roll[1], w.pitch[1]]))
    replayed = live.replay(out, tmp_path / "replay")
    assert replayed["bit_identical"] and replayed["verdict_disagreements"] == 0


# -- the command line ----------------------------------------------------------------------------


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert cli.main(["live", "--listen", "nowhere", "--out", str(tmp_path / "a"), "--duration", "1"]) == 2
    assert cli.main(["replay", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("motionbase: error: ") for line in err)
    assert "--listen" in err[0] and "missing" in err[1]


@pytest.mark.realtime
def test_drive_datagrams_reach_the_c_receiver(libmb, realistic, tmp_path):
    """--drive: the C receiver of docs/live.md, compiled from the page, reads the period's setpoints.

    It needs nothing of libmb (the datagram is its whole interface): compiled with libmb's compiler
    and flags, strictly; the archive it is linked with contributes nothing.
    """
    import re
    import subprocess

    page = (Path(__file__).resolve().parents[1] / "docs" / "live.md").read_text(encoding="utf-8")
    source = re.search(r"```c\n(/\* drive_receiver\.c.*?)```", page, re.S)
    assert source is not None
    (tmp_path / "drive_receiver.c").write_text(source.group(1))
    exe = c_program(libmb, [tmp_path / "drive_receiver.c"], tmp_path / "drive_receiver")
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    printed = tmp_path / "received.txt"
    with open(printed, "w") as stdout:  # a file, not a pipe: a full pipe would stall the receiver
        receiver = subprocess.Popen([str(exe), str(port), "3000"], stdout=stdout)
        try:
            time.sleep(0.2)
            drive = f"127.0.0.1:{port}"
            session = live.Session(realistic, live.Settings(), tmp_path / "s", "127.0.0.1:0", 1.0, drive=drive)
            summary = session.run()
            receiver.wait(timeout=5)
        finally:
            receiver.kill()
    lines = printed.read_text().splitlines()
    d = summary["deadlines"]  # one datagram a period (refused once the receiver has its 3000 and exits)
    assert d["drive_datagrams"] + d["drive_errors"] == d["periods"] and d["drive_datagrams"] >= 3000
    assert len(lines) == 3000
    fields = [line.split() for line in lines]
    periods = np.array([int(f[0]) for f in fields])
    assert np.all(np.diff(periods) > 0)  # in order, from one period each
    lengths = np.array([[float(v) for v in f[3:6]] for f in fields])
    g = realistic.geometry
    assert np.all((lengths > g.leg_length_min) & (lengths < g.leg_length_max))
    volts = np.array([[float(v) for v in f[11:14]] for f in fields])
    assert np.all(np.isfinite(volts)) and np.any(volts != 0)
    assert float(fields[0][1]) == pytest.approx(periods[0] / realistic.control.rate_hz)


@pytest.mark.realtime
@pytest.mark.parametrize("cueing", ["washout", "mpc"])
def test_cli_session_of_the_line_protocol_parks_on_ctrl_c(tmp_path, cueing):
    """`motionbase live --protocol line` in its own process: CSV lines in, SIGINT, parked, exit 0."""
    import signal
    import subprocess
    import sys

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    out = tmp_path / "cli"
    command = [sys.executable, "-m", "motionbase", "live", "--listen", f"127.0.0.1:{port}", "--protocol", "line"]
    command += ["--cueing", cueing]
    process = subprocess.Popen(command + ["--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "listening on" in (process.stderr.readline() if process.stderr else "")  # stderr, as the status
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for k in range(90):  # 1.5 s at 60 Hz: a gentle surge
            t = k / 60
            sender.sendto(
                f"{t},{1.5 * math.sin(2 * t)},0,-9.81,0,{0.05 * math.sin(3 * t)},0".encode(), ("127.0.0.1", port)
            )
            time.sleep(1 / 60)
        sender.close()
        process.send_signal(signal.SIGINT)  # Ctrl-C: park first, then end
        stdout, stderr = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 0, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parked"] and summary["packets"]["applied"] >= 85
    ends = [json.loads(line) for line in (out / "packets.jsonl").read_text().splitlines() if '"event"' in line]
    assert ends[-1]["event"] == "end" and ends[-1]["reason"] == "interrupted"
    assert "packets/s" not in stdout and "pkt/s" in stderr  # the status line, once a second, on stderr
    assert "ended parked" in stdout and "listening" not in stdout  # stdout: the summary only
    assert summary["cueing"] == cueing and ("mpc: " in stdout) == (cueing == "mpc")
    if cueing == "mpc":
        assert summary["mpc"]["steps"] >= 25 and summary["mpc"]["error"] is None


@pytest.mark.slow
def test_runner_in_c(libmb, realistic, tmp_path):
    """tests/test_mb_live.c: the runner's events, park, resume and a real-time run, without Python.

    Linked with libmb's archive, strictly (under ASan and UBSan with ``make sanitize``'s archive).
    """
    import subprocess

    root = Path(__file__).resolve().parents[1]
    config = write_live_config(realistic, tmp_path / "config.txt")
    exe = c_program(libmb, [root / "tests/test_mb_live.c"], tmp_path / "test_mb_live")
    run = subprocess.run([str(exe), str(config)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip().splitlines()[-1].endswith(" 0 failed")
