"""A session's folder: written while it runs (:class:`Recorder`), read back against its schema (:func:`read_recording`).

Everything the runner is told is recorded with the period at which it applied (``packets.jsonl``),
beside its rows (``trace.f64``, ``timeseries.csv``), the platform, the settings, the summary and,
with the MPC's cueing, its steps (``mpc.f64``): what ``motionbase replay`` needs, bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from motionbase import _kernels, _live
from motionbase.apps.live.judge import MAX_DATAGRAM, VERDICTS
from motionbase.apps.live.runner import MPC_COLUMNS, STEP_SOURCES
from motionbase.apps.live.settings import LiveError, Settings
from motionbase.core import files, guards, records
from motionbase.core.params import ParameterError, Params
from motionbase.outputs.staging import write_atomic

TRACE_COLUMNS = (
    "t,z,phi,theta,z_cmd,phi_cmd,theta_cmd,l1,l2,l3,F1,F2,F3,i1,i2,i3,v1,v2,v3,status,"
    "z_raw,phi_raw,theta_raw,zd_raw,phid_raw,thetad_raw,zdd_raw,phidd_raw,thetadd_raw,ramp,stream_lost"
)
MAX_PACKET_LINE = 2 * (MAX_DATAGRAM + 1) + 512  # characters of one packets.jsonl line at most
EVENTS = ("loss", "end")


class Recorder:
    """Writes a session's folder while it runs, in constant memory.

    ``packets.jsonl``: one line per packet (arrival time s since period 0, sender, verdict, the
    period at which it applied, raw bytes in hex) and per event (loss, end); ``trace.f64``: the
    runner's rows as float64, exact; ``timeseries.csv``: the rows for ``motionbase view``;
    ``params.toml``, ``live.json`` (the settings) at once and ``summary.json`` at the end; with the
    MPC's cueing ``mpc.f64``: a row per MPC step boundary (:data:`MPC_COLUMNS`).
    """

    def __init__(self, out: Path, params: Params, settings: Settings, record_packets: bool = True):
        self.out = out
        out.mkdir(parents=True, exist_ok=True)
        self.rate = params.control.rate_hz
        self.lmin, self.lmax = params.geometry.leg_length_min, params.geometry.leg_length_max
        write_atomic(out / "params.toml", params.to_toml())
        write_atomic(out / "live.json", json.dumps(dataclasses.asdict(settings), indent=2) + "\n")
        self.packets: IO[str] | None = open(out / "packets.jsonl", "w", encoding="utf-8") if record_packets else None
        self.trace = open(out / "trace.f64", "wb")
        self.steps: IO[bytes] | None = open(out / "mpc.f64", "wb") if settings.cueing == "mpc" else None
        self.csv = open(out / "timeseries.csv", "w", encoding="utf-8")
        self.csv.write(TRACE_COLUMNS + "\n")
        self.events = _Events(self.rate)
        self.peak = np.zeros(3)
        self.low = np.full(3, np.inf)
        self.high = np.full(3, -np.inf)
        self.finite = True
        self.last: np.ndarray | None = None
        self.rows = 0

    def write_rows(self, rows: np.ndarray) -> None:
        """Append trace rows."""
        if len(rows) == 0:
            return
        self.trace.write(rows.data)  # the rows as they are, without a copy: C-contiguous float64
        t = rows[:, 0] / self.rate
        state = rows[:, 22:31]
        table = np.column_stack(
            [t, state[:, :3], rows[:, 13:16], rows[:, 34:37], rows[:, 37:40], state[:, 6:9], rows[:, 31:34]]
            + [rows[:, 1], rows[:, 4:13], rows[:, 3], rows[:, 2].astype(np.int64) & 1]
        )
        np.savetxt(self.csv, table, delimiter=",", fmt="%.10g")
        self.finite &= bool(np.all(np.isfinite(rows)))
        self.low = np.minimum(self.low, state[:, :3].min(axis=0))
        self.high = np.maximum(self.high, state[:, :3].max(axis=0))
        self.events.add(rows[:, 0], rows[:, 1].astype(np.int64))
        self.last = rows[-1]
        self.rows += len(rows)

    def write_steps(self, rows: list[np.ndarray]) -> None:
        """Append MPC step rows (:data:`MPC_COLUMNS` each)."""
        if self.steps is not None and rows:
            self.steps.write(np.array(rows, dtype=np.float64).tobytes())

    def write_packet(self, record: dict[str, Any]) -> None:
        """Append one packet's or event's line."""
        if self.packets is not None:
            self.packets.write(json.dumps(record, separators=(",", ":")) + "\n")

    def legs_use(self) -> float:
        """The largest share of a leg's stroke in use at the last row, from its middle (0 to 1)."""
        if self.last is None:
            return 0.0
        middle, half = (self.lmin + self.lmax) / 2, (self.lmax - self.lmin) / 2
        return float(np.max(np.abs(self.last[34:37] - middle)) / half)

    def close(self, summary: dict[str, Any]) -> None:
        """Close the streams and write ``summary.json``."""
        for stream in (self.packets, self.trace, self.steps, self.csv):
            if stream is not None:
                stream.close()
        write_atomic(self.out / "summary.json", json.dumps(summary, indent=2, default=_numpy_to_json) + "\n")


class _Events:
    """Per status bit: the first time it was set, and for how many recorded rows (``summary.json``'s ``events``)."""

    def __init__(self, rate: float):
        self.rate = rate
        self.bits = dict(_kernels.STATUS_BITS)
        self.first: dict[str, float] = {}
        self.count: dict[str, int] = {}
        self.step = 0.0

    def add(self, periods: np.ndarray, status: np.ndarray) -> None:
        if len(periods) > 1:
            self.step = float(periods[1] - periods[0]) / self.rate
        for name, bit in self.bits.items():
            hit = (status & bit) != 0
            if hit.any():
                self.first.setdefault(name, float(periods[np.argmax(hit)] / self.rate))
                self.count[name] = self.count.get(name, 0) + int(hit.sum())

    def summary(self) -> dict[str, dict[str, float]]:
        return {
            name: {"first": self.first[name], "periods": self.count[name], "time": self.count[name] * self.step}
            for name in self.first
        }


def _numpy_to_json(value: Any) -> Any:
    """``json.dumps``' ``default``: a NumPy scalar or array as the Python number or list it holds."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON: {type(value).__name__}")


@dataclass
class Recording:
    """A recorded session's folder, read once against its schema (:func:`read_session`)."""

    folder: Path
    params: Params
    settings: Settings
    summary: dict[str, Any]
    periods: int  # the periods the session ran
    rows: int  # trace rows recorded
    losses: int  # stream losses recorded
    steps: np.ndarray  # mpc.f64's rows (MPC_COLUMNS each; none with the washout)
    late_steps: set[int]  # the MPC step boundaries whose jerks were late in the session


def read_packets(path: Path, recording: Recording | None = None) -> Iterator[dict[str, Any]]:
    """The records of a ``packets.jsonl``, one at a time, each checked against the schema.

    A packet: ``t`` (finite s), ``from`` (str), ``hex`` (the bytes, at most one datagram),
    ``verdict`` (one of :data:`VERDICTS`), ``seq`` and ``period`` optional; an event: ``event``
    (``loss`` or ``end``), ``t``, ``seq`` and ``period``. With ``recording``, the periods lie
    within its periods and never go back, and the losses are no more than it counted.
    Every refusal is a :class:`LiveError` naming the file, the line and the field.
    """
    try:
        handle = files.open_regular(path, "rb")
    except OSError as error:
        raise LiveError(f"{path}: cannot read: {error.strerror}") from None
    periods = recording.periods if recording is not None else guards.MAX_PERIODS
    last_period, losses = 0, 0
    with handle:
        for number, raw in enumerate(iter(lambda: handle.readline(MAX_PACKET_LINE + 1), b""), 1):
            where = f"{path}: line {number}"
            if len(raw) > MAX_PACKET_LINE:
                raise LiveError(f"{where}: longer than {MAX_PACKET_LINE} characters")
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as error:
                raise LiveError(f"{where}: not UTF-8 (byte 0x{raw[error.start]:02x})") from None
            record = records.parse_object(text, where, LiveError)
            records.field(record, "t", "number", where, LiveError)
            records.field(record, "seq", "int", where, LiveError, low=1, high=guards.MAX_PERIODS, optional=True)
            period = records.field(record, "period", "int", where, LiveError, low=0, high=periods, optional=True)
            if period is not None:
                records.field(record, "seq", "int", where, LiveError)  # applied: it had a sequence number
            if "event" in record:
                event = records.field(record, "event", "str", where, LiveError, choices=EVENTS)
                records.field(record, "seq", "int", where, LiveError)
                if event == "loss":
                    losses += 1
                    if recording is not None and losses > recording.losses:
                        raise LiveError(
                            f"{where}: loss event {losses}, but summary.json counts {recording.losses} losses"
                        )
            else:
                records.field(record, "from", "str", where, LiveError, high=300)
                records.field(record, "hex", "str", where, LiveError, high=2 * (MAX_DATAGRAM + 1))
                records.field(record, "verdict", "str", where, LiveError, choices=VERDICTS)
                try:
                    bytes.fromhex(record["hex"])
                except ValueError:
                    raise LiveError(f"{where}: field 'hex': not hexadecimal bytes") from None
            if period is not None:
                if period < last_period:
                    raise LiveError(f"{where}: field 'period': {period} goes back (before {last_period})")
                last_period = period
            yield record


def read_session(folder: Path) -> tuple[Params, Settings, dict[str, Any]]:
    """A recorded session's parameters, settings and summary (:func:`read_recording`)."""
    recording = read_recording(folder)
    return recording.params, recording.settings, recording.summary


def read_recording(folder: Path) -> Recording:
    """The one reader of a recorded session's folder: every file and field checked, sizes against each other.

    ``params.toml`` (a platform), ``live.json`` (the :class:`Settings`, checked as the command
    line's), ``summary.json`` (``periods``, ``rows`` and ``stream.losses`` of the types and sizes
    the recording has), ``trace.f64`` (exactly ``rows`` rows, as many as the periods allow).
    ``packets.jsonl`` is checked line by line as it is read (:func:`read_packets`); with the MPC's
    cueing ``mpc.f64`` (:func:`read_steps`).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise LiveError(f"{folder}: not a live session folder (no such directory)")
    for name in ("params.toml", "live.json", "packets.jsonl", "summary.json", "trace.f64"):
        if not (folder / name).is_file():
            raise LiveError(f"{folder / name}: missing (not a finished live session)")
    try:
        params = Params.from_toml(folder / "params.toml")
    except ParameterError as error:
        raise LiveError(str(error)) from None
    path = folder / "live.json"
    raw = records.read_object(path, LiveError)
    known = {f.name for f in dataclasses.fields(Settings)}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise LiveError(f"{path}: unknown field {unknown[0]!r}")
    try:
        settings = Settings(**raw)
        settings.check()
    except LiveError as error:
        raise LiveError(f"{path}: {error}") from None
    path = folder / "summary.json"
    summary = records.read_object(path, LiveError)
    decimate = max(1, int(round(params.control.rate_hz / settings.record_hz)))
    rows = records.field(summary, "rows", "int", path, LiveError, low=0, high=guards.MAX_PERIODS)
    deadlines = records.field(summary, "deadlines", "dict", path, LiveError, optional=True, default={})
    overflow = records.field(
        deadlines, "overflow_rows", "int", path, LiveError, low=0, optional=True, default=0, prefix="deadlines."
    )
    periods = records.field(summary, "periods", "int", path, LiveError, low=0, high=(rows + overflow + 1) * decimate)
    stream = records.field(summary, "stream", "dict", path, LiveError)
    losses = records.field(stream, "losses", "list", path, LiveError, prefix="stream.", high=periods + 1)
    size = (folder / "trace.f64").stat().st_size
    if size != rows * _live.ROW_WIDTH * 8:
        raise LiveError(
            f"{folder / 'trace.f64'}: {size} bytes, not the {rows} rows of {_live.ROW_WIDTH} float64 of summary.json"
        )
    steps = read_steps(folder / "mpc.f64", periods) if settings.cueing == "mpc" else np.zeros((0, MPC_COLUMNS))
    late = {int(p) for p in steps[steps[:, 1] == _live.STEP_LATE, 0]}
    return Recording(folder, params, settings, summary, periods, rows, len(losses), steps, late)


def read_steps(path: Path, periods: int) -> np.ndarray:
    """A session's ``mpc.f64``: rows of :data:`MPC_COLUMNS` float64, boundaries in order within the periods run."""
    if not path.is_file():
        raise LiveError(f"{path}: missing (an MPC session's steps)")
    size = path.stat().st_size
    if size % (MPC_COLUMNS * 8) != 0 or size > (periods + 1) * MPC_COLUMNS * 8:
        raise LiveError(f"{path}: {size} bytes, not rows of {MPC_COLUMNS} float64 within {periods} periods")
    steps = np.fromfile(path, dtype=np.float64).reshape(-1, MPC_COLUMNS)
    boundary, source = steps[:, 0], steps[:, 1]
    with np.errstate(invalid="ignore"):
        ok = (boundary == np.round(boundary)) & (boundary >= 0) & (boundary <= periods)
        ok &= np.isin(source, list(STEP_SOURCES))
        ok[1:] &= boundary[1:] > boundary[:-1]
    if not ok.all():
        k = int(np.argmin(ok))
        raise LiveError(f"{path}: row {k + 1}: not a step boundary after the last within the session (period, source)")
    return steps
