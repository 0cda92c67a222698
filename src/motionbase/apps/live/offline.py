"""A recorded session offline: re-run in virtual time, bit for bit (:func:`replay`), and cued (:func:`offline_command`).

The packets are judged again and applied at the periods recorded, so the replay's trace equals
the session's; the offline cue runs the same washout (or MPC) as ``motionbase cue`` on the
inputs the runner was given, to compare with the recorded command.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from motionbase import _kernels, _live
from motionbase.apps.live.judge import Judge
from motionbase.apps.live.recording import Recorder, Recording, read_packets, read_recording
from motionbase.apps.live.runner import MpcCue, cue_inputs, make_runner, mpc_grid, runner_config, trace_rows
from motionbase.apps.live.settings import LiveError, Settings
from motionbase.core.params import Params
from motionbase.outputs.staging import staged
from motionbase.studies import mpc
from motionbase.studies.flight import Flight
from motionbase.studies.washout import Washout


def replay(folder: Path, out: Path) -> dict[str, Any]:
    """Re-run a recorded session in virtual time from its packets and their applied periods.

    Every packet is judged again (the verdicts must agree with the recording), accepted ones
    become the same inputs, and the runner applies them, and the loss and end events, at the
    periods recorded. Writes the replay's ``trace.f64``, ``timeseries.csv``, ``summary.json``
    and ``params.toml`` into ``out`` and compares the trace with the session's, bit for bit.
    """
    recording = read_recording(folder)
    _check_replay_out(Path(folder), Path(out))
    with staged(Path(out)) as outputs:  # the replay's folder appears whole, or not at all (Ctrl-C)
        return _replay(recording, outputs.stage, Path(out))


def _check_replay_out(folder: Path, out: Path) -> None:
    """A replay never writes into the recording: ``out`` is not the session's folder nor holds its files."""
    if out.exists() and (out.resolve() == folder.resolve() or _same_file(out, folder)):
        raise LiveError(f"--out {out}: is the recorded session's folder; a replay never writes into the recording")
    for name in ("trace.f64", "timeseries.csv", "summary.json", "params.toml"):
        if (out / name).exists() and _same_file(out / name, folder / name):
            raise LiveError(f"--out {out}: its {name} is the recording's; a replay never writes into the recording")


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.samefile(b)
    except OSError:
        return False


def _replay(recording: Recording, stage: Path, out: Path) -> dict[str, Any]:
    folder, params, settings = recording.folder, recording.params, recording.settings
    inputs = cue_inputs(params, settings)
    cue, late = None, set()
    if settings.cueing == "mpc":  # the MPC's steps between the runner's; the live session's late ones late again
        model = mpc.Mpc.from_params(params)
        cue = MpcCue(model, mpc_grid(params, model)[0])
        late = recording.late_steps
    runner = make_runner(params, settings, model=None if cue is None else cue.mpc)
    judge = Judge(settings)
    recorder = Recorder(stage, params, settings, record_packets=False)
    disagreements = 0
    kinds = {"loss": _live.LOSS, "end": _live.END}
    # at most a step at a time with the MPC: each step's jerks are queued before its boundary
    chunk = (1 << 15) * runner_config(params, settings)["decimate"] if cue is None else cue.step_periods

    def run_to(period: int) -> None:
        while runner.period < period and not runner.done:
            runner.run_until(min(period, runner.period + chunk))
            recorder.write_rows(trace_rows(runner.drain()[0]))
            if cue is not None:
                recorder.write_steps(virtual_steps(runner, cue, late))

    for record in read_packets(folder / "packets.jsonl", recording):
        if "event" in record:
            if record["event"] == "loss":
                judge.reset(lost=True)
            if record["event"] in kinds and "period" in record:
                run_to(int(record["period"]))
                runner.push(kinds[record["event"]], int(record["seq"]), int(record["period"]), *(0.0,) * 5)
            continue
        try:
            data = bytes.fromhex(record["hex"])
            verdict, sample = judge.judge(float(record["t"]), str(record["from"]), data)
        except (KeyError, ValueError, TypeError) as error:
            raise LiveError(f"{folder / 'packets.jsonl'}: a packet record without t, from or hex: {error}") from None
        expected = record.get("verdict")
        if expected == "queue_full" and verdict == "ok":
            continue  # never applied live
        if verdict != expected:
            disagreements += 1
        if verdict == "ok" and sample is not None and "period" in record:
            run_to(int(record["period"]))
            runner.push(_live.INPUT, int(record["seq"]), int(record["period"]), *inputs(sample))
    run_to(recording.periods)
    recorder.write_rows(trace_rows(runner.drain()[0]))
    recorder.trace.flush()
    same = _same_bytes(folder / "trace.f64", stage / "trace.f64")
    summary = {
        "replay_of": str(folder),
        "periods": int(runner.period),
        "rows": recorder.rows,
        "verdict_disagreements": disagreements,
        "bit_identical": same,
        "final_mode": _kernels.MODES[runner.mode],
        "parked": _kernels.MODES[runner.mode] == "parked",
        "events": recorder.events.summary(),
        "finite": recorder.finite,
    }
    recorder.close(summary)
    return summary


def virtual_steps(runner: Any, cue: MpcCue, late: set[int] | frozenset[int] = frozenset()) -> list[np.ndarray]:
    """Virtual time: the MPC's steps of the records the runner published since the last call (``mpc.f64`` rows).

    Each record's next jerks are queued for the runner, but not for the boundaries in ``late``
    (late in the session replayed: the runner brakes there again). Call it at least once a step.
    """
    steps = []
    for row in np.frombuffer(runner.drain_steps(), dtype=np.float64).reshape(-1, _live.STEP_WIDTH):
        boundary, jerks = cue.record(row)
        if boundary not in late:
            runner.push_jerks(boundary, *jerks)
        steps.append(np.concatenate([row, jerks, [cue.seconds[-1], 0.0]]))
    return steps


def _same_bytes(a: Path, b: Path) -> bool:
    if _same_file(a, b):  # a file is always identical to itself: no verdict
        raise LiveError(f"{b}: is {a} itself; a replay compares its own trace with the recording's")
    with open(a, "rb") as left, open(b, "rb") as right:
        while True:
            x, y = left.read(1 << 20), right.read(1 << 20)
            if x != y:
                return False
            if not x:
                return True


def offline_command(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """The cue of a session's packets offline: (periods, command rows (N, 9)) at the recorded rows.

    The washout: the packets' inputs are held on the cueing grid from the grid point after the
    one their applied period reaches (as the runner does), ramped at the start, and filtered by
    :meth:`motionbase.studies.washout.Washout.run_inputs`: the same washout as ``motionbase cue``. The MPC:
    :meth:`Mpc.run` on the same inputs (:func:`offline_mpc`). Covers the rows before the first
    stream loss or the end.
    """
    recording = read_recording(folder)
    params, settings = recording.params, recording.settings
    rate = params.control.rate_hz
    changes, stop = _accepted_inputs(recording)
    rows = np.fromfile(folder / "trace.f64", dtype=np.float64).reshape(-1, _live.ROW_WIDTH)
    periods = rows[:, 0].astype(np.int64)
    periods = periods[periods < stop]
    if settings.cueing == "mpc":
        return periods, offline_mpc(params, settings, changes, stop).command(periods / rate)
    washout = Washout.from_params(params)
    every = int(round(rate / params.cueing.rate_hz))
    grid = np.arange(int(periods[-1] // every) + 2) * every
    # the input of grid point g is taken at the grid point before; grid point 0 is the start, at rest
    u = _ramp(grid, settings.resume_ramp * rate)[:, None] * _held(changes, grid - every)
    u[0] = 0.0
    command = washout.run_inputs(washout.limit_tilt_rate(u), "offline cue")  # as the runner limits the tilts
    return periods, command.command(periods / rate)


def offline_mpc(
    params: Params, settings: Settings, changes: list[tuple[int, tuple[float, ...]]], stop: int
) -> mpc.MpcCommand:
    """:meth:`Mpc.run` (the input held over the horizon) on the inputs the runner sampled, before ``stop``.

    ``changes``: the inputs (:func:`mpc_inputs`) the runner was given, with their periods.
    The runner samples the held input (ramped) every ``sample_every`` periods and gives the MPC
    of step k + 1 the mean over step k, up to its boundary; ``Mpc.vehicle_inputs`` closes the
    mean of row k + 1 one sample after grid point k, so the flight here is the runner's samples
    one sample later, from a first sample at rest (the runner's start).
    """
    model = mpc.Mpc.from_params(params)
    rate = params.control.rate_hz
    _, sample_every = mpc_grid(params, model)
    samples = np.arange(0, stop, sample_every)
    v = _ramp(samples, settings.resume_ramp * rate)[:, None] * _held(changes, samples)
    v = np.vstack([np.zeros(5), v])  # the rest before the start: the sample one earlier
    t = np.arange(len(v)) / (model.settings.rate_hz * mpc.SAMPLES)
    f = np.column_stack([v[:, 0], v[:, 1], v[:, 2] - params.gravity])
    omega = np.column_stack([v[:, 3], v[:, 4], np.zeros(len(v))])
    return model.run(Flight("live", t, f, omega))


def _accepted_inputs(recording: Recording) -> tuple[list[tuple[int, tuple[float, ...]]], int]:
    """The accepted packets' inputs with their applied periods, before the first loss or end (its period)."""
    judge = Judge(recording.settings)
    inputs = cue_inputs(recording.params, recording.settings)
    changes: list[tuple[int, tuple[float, ...]]] = []
    for record in read_packets(recording.folder / "packets.jsonl", recording):
        if "event" in record:
            return changes, int(record.get("period", recording.periods))
        verdict, sample = judge.judge(float(record["t"]), str(record["from"]), bytes.fromhex(record["hex"]))
        if verdict == "ok" and sample is not None and "period" in record:
            changes.append((int(record["period"]), inputs(sample)))
    return changes, recording.periods


def _held(changes: list[tuple[int, tuple[float, ...]]], periods: np.ndarray) -> np.ndarray:
    """(len(periods), 5): the latest input applied at or before each period (0 before the first): the runner's hold."""
    values = np.vstack([np.zeros(5)] + [np.array(u) for _, u in changes])
    at = np.array([p for p, _ in changes], dtype=np.int64)
    return values[np.searchsorted(at, periods, side="right")]


def _ramp(periods: np.ndarray, ramp_periods: float) -> np.ndarray:
    """The runner's ramp 3 s² − 2 s³ of the input from the start (s = period / ramp periods)."""
    n = int(round(ramp_periods))
    if n <= 0:
        return np.ones(len(periods))
    return _kernels.ramp(periods / n)  # mb_ramp, the runner's own
