"""Recording a run: in memory chunk by chunk, at a chosen rate, or streamed to .npy files (issue 14)."""

import mmap
from pathlib import Path

import numpy as np
import pytest

import motionbase as mb
from motionbase.core.result import SensorFault
from motionbase.core.simulate import release_pages, simulate

FIELDS = ("t", "x", "xd", "x_cmd", "l", "ld", "F_a", "i", "v", "x_hat", "fk_residual", "status", "command", "x_raw")


def _resident_kb(path):
    """kB of the process's memory in its map of ``path`` (Linux's /proc/self/smaps)."""
    resident, inside = 0, False
    for line in Path("/proc/self/smaps").read_text().splitlines():
        fields = line.split()
        if "-" in fields[0]:  # a mapping's first line: addresses, permissions, offset, device, inode, path
            inside = fields[-1] == str(path)
        elif inside and fields[0] == "Rss:":
            resident += int(fields[1])
    return resident


def _same(a, b):
    for name in FIELDS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.parametrize("record_hz", [None, 300.0])
def test_streamed_run_equals_the_run_in_memory(params, tmp_path, record_hz):
    """Over several chunks into C (1,024 periods, then 2,048, 4,096, ...), at every period and at a
    rate that does not divide them: the in-memory run's rows are faulted in ahead of the loop."""
    duration = 2.0 * (1 << 14) / params.control.rate_hz + 0.05
    in_memory = simulate(params, "paper", duration=duration, record_hz=record_hz)
    streamed = simulate(params, "paper", duration=duration, record_hz=record_hz, record_to=tmp_path)
    _same(in_memory, streamed)
    assert not streamed.x.flags.writeable and isinstance(streamed.x.base.base, mmap.mmap)  # a view of state.npy's map
    assert _resident_kb(tmp_path / "state.npy") > 0  # read by _same
    release_pages(streamed)
    assert _resident_kb(tmp_path / "state.npy") == 0
    assert np.array_equal(streamed.x, in_memory.x)  # mapped again from the file
    state = np.load(tmp_path / "state.npy")  # plain .npy files, readable without motionbase
    assert np.array_equal(state, np.column_stack([in_memory.x, in_memory.xd, in_memory.i]))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{name}.npy" for name in mb._kernels.RECORD_WIDTHS)


def test_streamed_stop_and_park(params, tmp_path):
    """A fault's stop runs past the scenario's end: its rows are streamed too."""
    fault = [SensorFault(leg=2, start=0.2, duration=0.1)]
    in_memory = simulate(params, "paper", duration=0.5, sensor_faults=fault)
    streamed = simulate(params, "paper", duration=0.5, sensor_faults=fault, record_to=tmp_path)
    assert in_memory.fault is not None and len(in_memory.t) > 5000  # ran past the end
    _same(in_memory, streamed)
    assert streamed.fault == in_memory.fault


@pytest.mark.parametrize("options", [{"park": True}, {"sensor_faults": [SensorFault(leg=1, start=3.2, duration=0.1)]}])
def test_a_run_without_look_ahead_equals_the_run_with_it(params, options):
    """Chunks of 16,384 periods evaluated in the loop's own thread (as a sweep runs them), against
    1,024, 2,048, ... evaluated ahead: the same rows, a stop or park past the end grown into."""
    duration = 2.0 * (1 << 14) / params.control.rate_hz + 0.05
    ahead = simulate(params, "paper", duration=duration, **options)
    inline = simulate(params, "paper", duration=duration, look_ahead=False, **options)
    assert len(ahead.t) > duration * params.control.rate_hz  # ran past the end
    _same(ahead, inline)
    assert inline.fault == ahead.fault


def test_the_fault_record_does_not_depend_on_the_recorded_rate():
    """When the stop ended parked comes from the loop, not from the first recorded row that says so."""
    realistic = mb.Params.preset("realistic")
    fault = [SensorFault(leg=2, start=0.2, duration=0.1)]
    every_period = simulate(realistic, "paper", duration=0.5, sensor_faults=fault)
    assert every_period.fault["parked_at"] is not None
    for record_hz in (1000.0, 300.0):
        thinned = simulate(realistic, "paper", duration=0.5, sensor_faults=fault, record_hz=record_hz)
        assert thinned.fault == every_period.fault


def test_a_failed_run_leaves_the_earlier_files(params, tmp_path):
    simulate(params, "paper", duration=0.1, record_to=tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    class Broken:
        name = "broken"

        def command(self, t):
            if t[0] > 0:
                raise RuntimeError("the command source failed")
            return np.zeros((len(t), 9))

    with pytest.raises(RuntimeError, match="command source failed"):
        simulate(params, Broken(), duration=4.0, record_to=tmp_path)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # no partial folder either


def test_a_run_that_fails_while_its_files_move_in_leaves_the_earlier_ones(params, tmp_path, monkeypatch):
    """A failure (here the fifth rename) as the files move into place: the earlier run's files come back."""
    import os

    simulate(params, "paper", duration=0.1, record_to=tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    replace, calls = os.replace, []

    def failing(source, target):
        calls.append(source)
        if len(calls) == 5 + len(before):  # all set aside, four moved in
            raise OSError("disk gone")
        replace(source, target)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(OSError, match="disk gone"):
        simulate(params, "paper", duration=0.2, record_to=tmp_path)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_record_to_must_be_a_folder(params, tmp_path):
    with pytest.raises(ValueError, match="record_to: .* is not a folder"):
        simulate(params, "paper", duration=0.1, record_to=tmp_path / "missing")
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="is not a folder"):
        simulate(params, "paper", duration=0.1, record_to=tmp_path / "file")


def test_advance_into_checks_the_arrays(params):
    """The binding writes into the caller's arrays only when they fit."""
    platform, plant = mb.Platform(params), mb.Plant(params)
    state = plant.equilibrium(np.zeros(3))
    run = mb._kernels.Run(platform._model, "operational", state, np.zeros(9), True, 1, plant=plant._model)
    commands = np.zeros((10, 9))
    into = {name: np.empty((11, width)) for name, width in mb._kernels.RECORD_WIDTHS.items()}
    assert run.advance(commands, into=into, row=0) == {"recorded": 10, "periods": 10}
    with pytest.raises(ValueError, match="no room for 11 rows from row 1"):
        run.advance(commands, into=into, row=1)
    with pytest.raises(ValueError, match=r"into\['info'\] must be"):
        run.advance(commands, into={**into, "info": np.empty((11, 3))})
    with pytest.raises(ValueError, match=r"into\['state'\] must be"):
        run.advance(commands, into={**into, "state": np.empty((11, 9), dtype=">f8")})
    with pytest.raises(TypeError, match="into must be a dict"):
        run.advance(commands, into=[])
    with pytest.raises(ValueError, match=r"into\['force'\] shares memory with another array"):
        run.advance(commands, into={**into, "voltage": into["force"]})
    with pytest.raises(ValueError, match=r"into\['command'\] shares memory"):
        run.advance(into["command"][:10], into=into)  # the commands would be overwritten as they are read
