"""The closed loop: the model-based controller (Fig. 2) on the complete plant (section 4).

The loop is libmb's (``src/libmb/``, the same C code a real-time target runs), called through
``_kernels.Run``: per control period the sensors read the leg lengths and rates, the
supervisor checks them, the governor bounds the command, the controller step turns them into
three voltages, held over the period (zero-order hold) while the plant advances by ``substeps``
steps of Runge–Kutta–Nyström 4 (docs/performance.md). After a fault (or at the end of a parked
run) the loop brakes to rest and parks.
"""

from __future__ import annotations

import dataclasses
import mmap
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from motionbase import _kernels
from motionbase.core import motion
from motionbase.core.axes import POSE_NAMES
from motionbase.core.controller import DERIVATIVES, choose, kernel_name
from motionbase.core.guards import check_simulate_arguments
from motionbase.core.params import Params
from motionbase.core.platform import Plant, Platform
from motionbase.core.result import Result, SensorFault, decode
from motionbase.core.scenarios import Command, make

STARTS = ("neutral", "on-trajectory")


FAULTS = _kernels.STATUS_FAULTS  # the statuses that start a controlled stop (codegen/contract.py)
MAX_STOP_TIME = 10.0  # s the loop may run past a run's end to finish a stop and park
RUNNING, PARKED = _kernels.MODES.index("run"), _kernels.MODES.index("parked")


def simulate(
    params: Params,
    scenario: str | Command = "paper",
    *,
    space: str | None = None,
    controller: str = "computed-torque",
    filter_hz: float | None = None,
    derivatives: str = "filter",
    start: str = "neutral",
    duration: float = 10.0,
    rate_hz: float | None = None,
    substeps: int | None = None,
    plant_params: Params | None = None,
    park: bool = False,
    sensor_faults: list[SensorFault] | None = None,
    stop_on_fault: bool = True,
    governed: bool = True,
    record_hz: float | None = None,
    record_to: str | os.PathLike[str] | None = None,
    look_ahead: bool = True,
    **scenario_options: Any,
) -> Result:
    """Simulate the closed loop and return its arrays.

    Parameters
    ----------
    params : Params
        The platform; ``filter_hz``, ``rate_hz`` and ``substeps`` override its values.
    scenario : str or Command
        ``"paper"`` (eq. 14), ``"step"``, ``"ramp"``, ``"sine"`` (with ``axis=``,
        ``amplitude=``, ``frequency=``), or any command (``scenarios.Command``).
    space : {"operational", "joint"}, optional
        Where the computed-torque controller closes the loop (Fig. 2a or 2b); default
        operational. The PD baseline works in joint space.
    controller : {"computed-torque", "pd"}
        The model-based controller of the paper, or a linear PD designed at neutral.
    derivatives : {"filter", "exact"}
        Command derivatives from the derivative filter H(s) = ω_f s/(s + ω_f), or exact.
    start : {"neutral", "on-trajectory"}
        At rest in the neutral pose holding itself (the paper), or on the command.
    duration : float
        Seconds of the scenario.
    plant_params : Params, optional
        A plant that differs from the controller's model (e.g. another payload); default
        ``params``. The control settings (rate, filter) are always ``params``'.
    park : bool
        Start at rest in the neutral pose, unpark to the scenario's first state, run it, and
        park back at neutral, with the moves bounded by ``params.safety``.
    sensor_faults : list of SensorFault, optional
        Faults injected into the leg sensors.
    stop_on_fault : bool
        On a fault (a lost sensor, forward kinematics that fails, the drives saturated for
        longer than ``safety.saturation_time``) switch the command to a controlled stop.
    governed : bool
        The command through libmb's governor (inside the workspace and ``[safety]``), as on the
        platform. ``False`` hands it to the controller as it is, for identifying the closed loop
        alone (``frequency.measure``): a simulation-only experiment, never a ride.
    record_hz : float, optional
        Rate of the returned arrays: every control period for runs up to a minute (default),
        ``params.simulation.record_hz`` beyond. Memory grows with the recorded rows only: the
        commands are evaluated chunk by chunk as the loop advances.
    record_to : str or path, optional
        An existing folder: the recorded arrays are streamed there as ``.npy`` files while the
        run advances (``t``, ``state``, ``voltage``, ``force``, ``lengths``, ``rates``, ``info``,
        ``command``, ``raw``), and the result's arrays are read-only memory maps of them, so
        memory no longer grows with the run's length (:func:`release_pages` lets the kernel drop
        the pages read so far). Earlier files of those names are replaced when the run ends, not
        before.
    look_ahead : bool
        Evaluate the next chunk's commands, and write its rows' pages, on a second thread while
        the loop runs the current chunk in C. That overlaps them with the loop when a core is
        free; a batch that keeps every core busy with runs turns it off (``motionbase.studies.sweep``):
        the threads would only take turns at the GIL.
    """
    check_simulate_arguments(
        params,
        scenario,
        duration=duration,
        rate_hz=rate_hz,
        filter_hz=filter_hz,
        substeps=substeps,
        record_hz=record_hz,
        sensor_faults=sensor_faults,
        park=park,
        plant_params=plant_params,
    )
    kind = kernel_name(controller, space)
    choose("derivatives", derivatives, DERIVATIVES)
    choose("start", start, STARTS)
    space = "joint" if kind == "pd" else kind
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    changes = {"control.filter_hz": filter_hz, "control.rate_hz": rate_hz, "simulation.substeps": substeps}
    changes = {k: v for k, v in changes.items() if v is not None}
    if changes:
        params = params.replace(**changes)
    command = make(scenario, params, **scenario_options) if isinstance(scenario, str) else scenario
    rate = params.control.rate_hz
    if park:
        command, park_time = _unparked(command, params)
        duration += park_time
        start = "neutral"

    n = int(round(duration * rate))
    if n < 1:
        raise ValueError(f"duration: {duration} s is shorter than one control period ({1 / rate:g} s)")
    every = _record_every(params, duration, record_hz)
    platform, plant = Platform(params), Plant(params if plant_params is None else plant_params)
    first = command.command(np.zeros(1))[0]
    before = command.command(np.array([-1 / rate]))[0]  # the governed command starts one period before t = 0
    if start == "neutral":
        state = plant.equilibrium(np.zeros(3))
    else:
        _check_inside(first[:3], params)
        state = plant.state_for(first[:3], first[3:6], first[6:9])
    faults = _fault_rows(sensor_faults, n, rate)
    run = _kernels.Run(
        platform._model,
        kind,
        state,
        None if park else before,
        derivatives == "filter",
        params.simulation.substeps,
        plant=plant._model,
        stop_mask=FAULTS if stop_on_fault else 0,
        on_trajectory=start == "on-trajectory",
        hold_after_stop=params.safety.after_stop == "hold",
        ungoverned=not governed,
    )
    extra = int(round(MAX_STOP_TIME * rate)) if stop_on_fault or park else 0
    # rows are the periods at multiples of every, ceil((n + extra) / every) at most; a call into C
    # asks for room for its own share plus one: a few rows to spare. In memory, the rows of the
    # n periods are allocated first, and those of a stop or park only once one runs past the end.
    rows = (n + extra) // every + 4
    first = n // every + 4  # the rows of the n periods
    if record_to is None:
        _rows_that_fit(rows + (first if rows > first else 0))  # growing for a stop holds both blocks a moment
        capacity = first
    else:
        capacity = CHUNK + 1  # a call: <= CHUNK + 1 rows
    stream = None if record_to is None else _Stream(record_to, rows, ROW_BYTES)
    try:
        recorder = _Recorder(run, capacity, stream)
        arrays, raw = _advance(run, recorder, command, n, rate, every, faults, extra, park, look_ahead, rows)
    except BaseException:
        if stream:
            stream.discard()
        raise
    t = arrays.pop("t")
    fault_record = _stop_record(run, rate) if run.fault_period >= 0 and run.fault else None
    s, info = arrays["state"], arrays["info"]
    return Result(
        t=t,
        x=s[:, :3],
        xd=s[:, 3:6],
        x_cmd=arrays["command"][:, :3],
        l=arrays["lengths"],
        ld=arrays["rates"],
        F_a=arrays["force"],
        i=s[:, 6:9],
        v=arrays["voltage"],
        x_hat=info[:, :3],
        fk_residual=info[:, 9],
        status=info[:, 10],
        params=params,
        scenario=command,
        command=arrays["command"],
        x_raw=raw,
        controller=f"{controller} ({space} space)" if controller == "computed-torque" else "pd (joint space)",
        settings={
            "derivatives": derivatives,
            "start": start,
            "park": park,
            "filter_hz": params.control.filter_hz,
            "rate_hz": rate,
            "record_hz": rate / every,
            "substeps": params.simulation.substeps,
            "parked": run.mode == PARKED,
        },
        fault=fault_record,
    )


CHUNK = 1 << 14  # control periods per call into C: about 20 ms, so Ctrl-C is honoured at once
FIRST_CHUNK = 1 << 10  # the first call's periods: the loop starts after a sixteenth of a chunk's commands


def _chunks(n: int, first: int = FIRST_CHUNK) -> list[tuple[int, int]]:
    """The first and end period of each call into C: ``first``, then twice the last, up to CHUNK.

    Looking ahead, the loop waits only for the first chunk's commands; each later chunk's are
    evaluated (and its rows faulted in) while the loop runs the one before. That must take longer: the paper's sines
    take about 0.2 µs a period and the rows' first writes 0.04 µs, the loop about 1 µs, so a chunk
    may be at most about three times the last; twice leaves room for a busy core.
    """
    bounds, k0, size = [], 0, FIRST_CHUNK
    while k0 < n:
        bounds.append((k0, min(n, k0 + size)))
        k0, size = k0 + size, min(CHUNK, 2 * size)
    return bounds


def _command_chunks(
    command: Command, n: int, rate: float, prepare: Callable[[int, int], None] | None = None, look_ahead: bool = True
) -> Iterator[tuple[int, np.ndarray]]:
    """The first period and the command rows of each chunk of the ``n`` periods.

    ``look_ahead``: the chunks start at FIRST_CHUNK periods (``_chunks``), and with more than
    one, a thread evaluates the next chunk's commands while the loop runs the current one in C,
    without the GIL (the paper scenario's sines took a tenth of the run); ``prepare(first, end)``,
    if given, runs first on that thread (``_Recorder.prefault``). Otherwise each chunk is CHUNK
    periods, evaluated in this thread before the loop runs it.
    """
    chunks = _chunks(n, FIRST_CHUNK if look_ahead else CHUNK)

    def rows(chunk: tuple[int, int]) -> np.ndarray:
        return command.command(np.arange(*chunk) / rate)

    def rows_ahead(chunk: tuple[int, int]) -> np.ndarray:
        if prepare is not None:
            prepare(*chunk)
        return rows(chunk)

    if len(chunks) == 1 or not look_ahead:
        for chunk in chunks:
            yield chunk[0], rows(chunk)
        return
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="motionbase-commands") as pool:
        ahead = pool.submit(rows_ahead, chunks[0])
        for j, chunk in enumerate(chunks):
            current = ahead.result()
            if j + 1 < len(chunks):
                ahead = pool.submit(rows_ahead, chunks[j + 1])
            yield chunk[0], current


def _advance(
    run: Any,
    recorder: _Recorder,
    command: Command,
    n: int,
    rate: float,
    every: int,
    faults: np.ndarray | None,
    extra: int,
    park: bool,
    look_ahead: bool,
    rows_at_most: int,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Run the ``n`` periods chunk by chunk, then any stop or park under way; the recorded arrays.

    ``rows_at_most``: the rows the run may record, a stop or park to its end included.
    """

    def prefault(first: int, end: int) -> None:  # on the look-ahead thread: the loop's first writes are cheap
        recorder.prefault(first, end, every)

    for k0, commands in _command_chunks(command, n, rate, prefault, look_ahead):
        rows = None if faults is None else faults[k0 : k0 + len(commands)]
        recorder.advance(commands, sensor_faults=rows, every=every)
    last = command.command(np.array([(n - 1) / rate]))
    park_now = park  # the park at the end of a parked run
    while extra > 0 and (park_now or run.mode not in (RUNNING, PARKED)):  # a stop or park under way
        recorder.make_room(rows_at_most)
        periods = min(CHUNK, extra)
        park_at = 0 if park_now else -1
        ran = recorder.advance(last, periods=periods, park_at=park_at, every=every, until_settled=True)
        extra -= ran
        park_now = False
        if ran == 0:
            break
    return recorder.arrays()


ROW_BYTES = 8 * sum(_kernels.RECORD_WIDTHS.values())  # a recorded row, its raw pose and t included


def _rows_that_fit(rows: int) -> int:
    """``rows``, or a ValueError naming the size when they would not fit in this machine's memory."""
    needed = rows * ROW_BYTES
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if needed > memory / 2:
        raise ValueError(
            f"duration: the run would record {rows:,} rows ({needed / 1e9:.3g} GB), more than half of this "
            f"machine's memory ({memory / 1e9:.3g} GB); record fewer with record_hz"
        )
    return rows


class _Recorder:
    """The recorded rows of a run, which the C loop writes chunk by chunk.

    In memory: arrays for the run's periods, moved into larger ones if a stop or park runs
    past the end (``make_room``). Streamed (``stream``): one chunk's rows, appended to a
    ``.npy`` file per array after each chunk, so that memory does not grow with the run's
    length; ``arrays()`` then maps the files.
    """

    def __init__(self, run: Any, capacity: int, stream: _Stream | None = None):
        self.run, self.rows, self.capacity, self.stream = run, 0, capacity, stream
        # every array in one block: one allocation, large enough for transparent huge pages, takes
        # 1,300 page faults for the paper's 10 s where nine took 3,400 (about 3 ms of 130); the C
        # loop writes every one of them, the raw command's pose and the time included
        self.store = self._allocate(capacity)

    @staticmethod
    def _allocate(capacity: int) -> dict[str, np.ndarray]:
        block = np.empty(capacity * sum(_kernels.RECORD_WIDTHS.values()))
        store: dict[str, np.ndarray] = {}
        for name, width in _kernels.RECORD_WIDTHS.items():
            store[name], block = block[: capacity * width].reshape(capacity, width), block[capacity * width :]
        return store

    def make_room(self, capacity: int) -> None:
        """In memory: room for ``capacity`` rows, the rows so far moved into a larger block if needed."""
        if self.stream is None and capacity > self.capacity:
            store = self._allocate(capacity)
            for name, rows in self.store.items():
                store[name][: self.rows] = rows[: self.rows]
            self.store, self.capacity = store, capacity

    def prefault(self, first: int, end: int, every: int) -> None:
        """Write zeros into the rows that periods [first, end) will record (in memory: ``every``-th periods).

        The first write to a page makes the kernel map and clear it. Done here, on the commands'
        thread ahead of the loop, that is not the loop's time: 5 to 8 ms of the paper's 10 s.
        """
        if self.stream is None:
            begin, stop = -(-first // every), min(self.capacity, -(-end // every))
            for rows in self.store.values():
                rows[begin:stop] = 0.0

    def advance(self, commands: np.ndarray, **options: Any) -> int:
        """``Run.advance`` into the arrays. Returns the periods run."""
        row = 0 if self.stream else self.rows
        count = (chunk := self.run.advance(commands, into=self.store, row=row, **options))["recorded"]
        if self.stream:
            self.stream.append({name: _shown(name, rows[:count]) for name, rows in self.store.items()})
        self.rows += count
        return int(chunk["periods"])

    def arrays(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        if self.stream:
            arrays = self.stream.close(self.rows)
        else:
            arrays = {name: _shown(name, rows[: self.rows]) for name, rows in self.store.items()}
        return arrays, arrays.pop("raw")


def _shown(name: str, rows: np.ndarray) -> np.ndarray:
    """A recorded array as the result holds it: the time as a vector, the others row by row."""
    return rows[:, 0] if name == "t" else rows


NPY_HEADER = 128  # bytes: a .npy (format 1.0) header with room for any row count, completed on close


class _Stream:
    """The recorded arrays appended as ``NAME.npy`` files in ``folder`` as a run advances.

    The files are written in a hidden folder next to the final ones and moved into place
    when the run ends, so that ``folder`` never holds a half-written array; a run that fails
    leaves nothing behind.
    """

    def __init__(self, folder: str | os.PathLike[str], rows: int, row_bytes: int):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise ValueError(f"record_to: {self.folder} is not a folder")
        free = shutil.disk_usage(self.folder).free
        if rows * row_bytes > free:
            raise ValueError(
                f"record_to: the run would write {rows * row_bytes / 1e9:.3g} GB into {self.folder}, which has "
                f"{free / 1e9:.3g} GB free; record fewer rows with record_hz"
            )
        self.partial = Path(tempfile.mkdtemp(prefix=".record-", dir=self.folder))
        self.files: dict[str, Any] = {}
        self.row_shapes: dict[str, tuple[int, ...]] = {}

    def append(self, chunk: dict[str, np.ndarray]) -> None:
        for name, rows in chunk.items():
            if name not in self.files:
                self.files[name] = open(self.partial / f"{name}.npy", "wb")  # closed in close() or discard()
                self.files[name].write(b"\0" * NPY_HEADER)
                self.row_shapes[name] = rows.shape[1:]
            self.files[name].write(np.ascontiguousarray(rows, dtype=np.float64).tobytes())

    def close(self, rows: int) -> dict[str, np.ndarray]:
        """Complete the headers (``rows`` rows), move the files into ``folder``; the arrays as memory maps.

        Older files of the same names are first moved aside into the hidden folder, and put back
        if any move fails (a Ctrl-C included), so that ``folder`` holds one run's files or the
        other's, never a mix.
        """
        for name, file in self.files.items():
            file.seek(0)
            file.write(_npy_header((rows, *self.row_shapes[name])))
            file.close()
        targets = {name: self.folder / f"{name}.npy" for name in self.files}
        older = {name: self.partial / f"{name}.older" for name in self.files}
        try:
            for name, target in targets.items():
                if target.exists():
                    os.replace(target, older[name])
            for name, target in targets.items():
                os.replace(self.partial / f"{name}.npy", target)
        except BaseException:
            for name, target in targets.items():
                if older[name].exists():
                    os.replace(older[name], target)
                elif target.exists() and not (self.partial / f"{name}.npy").exists():
                    target.unlink()  # moved in already, with nothing of the earlier run to restore
            raise
        for path in older.values():
            path.unlink(missing_ok=True)
        self.partial.rmdir()
        return {name: _mapped(target, (rows, *self.row_shapes[name])) for name, target in targets.items()}

    def discard(self) -> None:
        """Remove what a failed run wrote."""
        for file in self.files.values():
            file.close()
        shutil.rmtree(self.partial, ignore_errors=True)


def _mapped(path: Path, shape: tuple[int, ...]) -> np.ndarray:
    """The rows of a .npy file written by :class:`_Stream`, read-only, their pages mapped from the file.

    The array's ``base`` is the ``mmap.mmap`` itself (``numpy.memmap`` keeps its map in a private
    attribute), so :func:`release_pages` reaches it through the views a :class:`Result` holds.
    """
    with open(path, "rb") as file:  # a mapping outlives its file's descriptor
        pages = mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)
    return np.ndarray(shape, dtype=np.float64, buffer=pages, offset=NPY_HEADER)


def release_pages(result: Result) -> None:
    """Let the kernel drop the pages read so far of a streamed run's memory maps (``record_to``).

    A memory map's pages count in the process's memory once read; ``MADV_DONTNEED`` unmaps
    them (they stay on disk and in the page cache), and a later read maps them again from the
    file, so a reader going through a long run chunk by chunk stays in constant memory. The arrays
    of a run in memory have no map, and are left alone.
    """
    for item in dataclasses.fields(result):
        base = getattr(result, item.name)
        while isinstance(base, np.ndarray):  # a view's base is the array it views, down to the map
            base = base.base
        if isinstance(base, mmap.mmap):
            base.madvise(mmap.MADV_DONTNEED)


def _npy_header(shape: tuple[int, ...]) -> bytes:
    """The NPY_HEADER bytes of a C-ordered float64 .npy file (numpy.lib.format, version 1.0)."""
    text = f"{{'descr': '{np.dtype(np.float64).str}', 'fortran_order': False, 'shape': {shape}, }}"
    text = text.ljust(NPY_HEADER - 10 - 1) + "\n"  # magic (6), version (2), length (2); ends in a newline
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text.encode("latin1")


LONG_RUN = 60.0  # s: longer runs are recorded at params.simulation.record_hz by default


def _record_every(params: Params, duration: float, record_hz: float | None) -> int:
    """Periods per recorded row."""
    rate = params.control.rate_hz
    if record_hz is None:
        record_hz = rate if duration <= LONG_RUN else params.simulation.record_hz
    if not (np.isfinite(record_hz) and 0 < record_hz):
        raise ValueError(f"record_hz must be a positive number of Hz, got {record_hz}")
    return max(1, int(round(rate / min(record_hz, rate))))


def _fault_rows(sensor_faults: list[SensorFault] | None, n: int, rate: float) -> np.ndarray | None:
    """The (n, 6) sensor offsets of the faults, or None."""
    if not sensor_faults:
        return None
    faults = np.zeros((n, 6))
    for fault in sensor_faults:
        fault.add_to(faults, rate)
    return faults


def _check_inside(x: np.ndarray, params: Params) -> None:
    """A start on the command needs the command inside the declared workspace."""
    w = params.workspace
    for axis, value, (low, high) in zip(POSE_NAMES, x, (w.heave, w.roll, w.pitch)):
        if not low <= value <= high:
            raise ValueError(
                f"start='on-trajectory': the command starts at {axis} = {value:.6g}, outside the workspace "
                f"[{low:g}, {high:g}]; start at neutral, or park=True"
            )


def _stop_record(run: Any, rate: float) -> dict[str, Any]:
    """What the controlled stop after a fault did: when, why, and whether it is verified parked."""
    k = run.fault_period
    parked_at = run.parked_period / rate if run.parked_period >= 0 else None  # exact, whatever was recorded
    return {
        "time": float(k / rate),
        "status": decode(int(run.fault)),
        "parked": bool(run.mode == PARKED),
        "parked_at": parked_at,
        "stop_duration": parked_at - k / rate if parked_at is not None else None,
        "trusted_throughout": bool(run.stop_trusted),
    }


def _unparked(command: Command, params: Params) -> tuple[Command, float]:
    """Unpark from rest at neutral to the command's first state (within the workspace and [safety]).

    The park at the end is the loop's own (``mb_loop_park``): it brakes the governed command to
    rest and returns to ``safety.park_pose``.
    """
    w, limits = params.workspace, motion.limits_of(params)
    low, high = (np.array([r[i] for r in (w.heave, w.roll, w.pitch)]) for i in (0, 1))
    first = command.command(np.zeros(1))[0].reshape(3, 3)
    target = np.array([np.clip(first[0], low, high), np.clip(first[1], -limits[0], limits[0]), first[2]])
    target[2] = np.clip(target[2], -limits[1], limits[1])
    target[1:, first[0] != target[0]] = 0.0  # an axis clipped to the workspace starts at rest
    name = f"{command.name} (parked)"
    try:
        unpark = motion.plan(motion.at_rest(np.zeros(3)), target, params, name="unpark")
    except ValueError:  # no quintic reaches that state within [safety]: the governor takes it from rest
        return motion.Sequence((command,), (0.0,), name), 0.0
    return motion.Sequence((unpark, command), (0.0, unpark.duration), name), unpark.duration
