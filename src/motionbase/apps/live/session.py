"""One live session in real time: the socket, the judge, the runner and the recorder (:class:`Session`).

The stream's loss washes out to neutral and parks; its return resumes with a ramp. SIGINT and
SIGTERM are flags the session's loop polls (:class:`Signals`), so a signal parks wherever it
lands; with the MPC's cueing a thread runs :class:`MpcCue` one step ahead of the runner.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import os
import signal
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from motionbase import _kernels, _live
from motionbase.apps.live.judge import MAX_DATAGRAM, VERDICTS, Judge
from motionbase.apps.live.recording import Recorder
from motionbase.apps.live.runner import MpcCue, cue_inputs, make_runner, mpc_grid, trace_rows
from motionbase.apps.live.settings import LiveError, Settings
from motionbase.core.params import Params
from motionbase.core.result import decode
from motionbase.studies import mpc


def host_port(host: str, port: int) -> str:
    """A sender or socket address as ``HOST:PORT``, as the judge and the summary name it."""
    return f"{host}:{port}"


def deadline_summary(stats: dict[str, Any]) -> dict[str, Any]:
    """The deadline statistics of a real-time run (s), without the histograms."""
    period = stats["period_s"]
    return {
        "periods": stats["periods"],
        "late_periods": stats["late"],
        "period": period,
        "worst_lateness": stats["worst_lateness"],
        "p999_lateness": stats["p999_lateness"],
        "median_lateness": stats["p50_lateness"],
        "mean_compute": stats["mean_compute"],
        "p999_compute": stats["p999_compute"],
        "worst_compute": stats["worst_compute"],
        "headroom": 1.0 - stats["mean_compute"] / period if period > 0 else 0.0,
        "realtime_policy": bool(stats["realtime_policy"]),
        "overflow_rows": stats["overflow_rows"],
        "drive_datagrams": stats["drive_sent"],
        "drive_errors": stats["drive_errors"],
    }


@dataclass
class Counters:
    """Packets by verdict, and the stream's events."""

    verdicts: dict[str, int] = dataclasses.field(default_factory=lambda: dict.fromkeys(VERDICTS, 0))
    losses: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    resumes: list[dict[str, Any]] = dataclasses.field(default_factory=list)

    @property
    def received(self) -> int:
        """Packets received."""
        return sum(self.verdicts.values())

    @property
    def dropped(self) -> int:
        """Packets received and not applied."""
        return self.received - self.verdicts["ok"]


def _parse_address(text: str, option: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    try:
        number = int(port)
    except ValueError:
        raise LiveError(f"{option}: expected HOST:PORT, got {text!r}") from None
    if not host or not 0 <= number < 65536:
        raise LiveError(f"{option}: expected HOST:PORT, got {text!r}")
    return host, number


class Session:
    """One live session: the socket, the judge, the runner, the recorder (``run`` drives it).

    Parameters
    ----------
    params : Params
        The platform, with its ``[cueing]`` table.
    settings : Settings
        Protocol and stream handling.
    out : Path
        The session's folder.
    listen : str
        ``HOST:PORT`` to bind (``127.0.0.1:5500`` by default; port 0 picks a free one).
    duration : float, optional
        Seconds of the session before it parks and ends (default: until Ctrl-C).
    status : file, optional
        Where the status line goes once a second (default: none).
    drive : str, optional
        ``HOST:PORT`` to send the drive datagram to every control period (docs/live.md).
    """

    def __init__(
        self,
        params: Params,
        settings: Settings,
        out: Path,
        listen: str = "127.0.0.1:5500",
        duration: float | None = None,
        status: IO[str] | None = None,
        drive: str | None = None,
    ):
        if not isinstance(settings, Settings):
            raise TypeError(f"settings: expected a live.Settings, got {type(settings).__name__}")
        settings.check()
        if duration is not None and (
            isinstance(duration, bool)
            or not isinstance(duration, (int, float))
            or not (math.isfinite(duration) and 0 < duration <= 1e9)
        ):
            raise LiveError(f"--duration: must be a number > 0 and <= 1e9 s, got {duration!r}")
        self.drive: socket.socket | None = None
        if drive is not None:
            self.drive = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                self.drive.connect(_parse_address(drive, "--drive"))
            except OSError as error:
                self.drive.close()
                raise LiveError(f"--drive {drive}: {error.strerror}") from None
        self.params, self.settings, self.duration, self.status = params, settings, duration, status
        host, port = _parse_address(listen, "--listen")
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.socket.bind((host, port))
        except OSError as error:
            self.socket.close()
            raise LiveError(f"--listen {listen}: cannot bind: {error.strerror}") from None
        self.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.address = self.socket.getsockname()
        self.judge = Judge(settings)
        self.counters = Counters()
        self.inputs = cue_inputs(params, settings)
        self.cue: MpcCue | None = None
        if settings.cueing == "mpc":
            planner = mpc.Mpc.from_params(params)
            self.cue = MpcCue(planner, mpc_grid(params, planner)[0])
        fd = -1 if self.drive is None else self.drive.fileno()
        self.runner = make_runner(params, settings, fd, None if self.cue is None else self.cue.mpc)
        self.recorder = Recorder(out, params, settings)
        self.steps: deque[np.ndarray] = deque()  # mpc.f64 rows from the MPC's thread, for the recorder
        self.ready: list[float] = []  # s from each MPC step boundary to the next step's jerks queued (capped)
        self.mpc_error: str | None = None
        self.mpc_realtime = False  # the MPC's thread was granted SCHED_FIFO
        self._mpc_stop = threading.Event()
        self.pending: deque[dict[str, Any]] = deque()  # records waiting for their applied period
        self.waiting: dict[int, dict[str, Any]] = {}
        self.seq = 0
        self.streaming = False  # an accepted packet within stream_timeout
        self.lost = False
        self.last_alive = 0.0
        self.ended = False
        self.stopped_at_once = False
        self.latencies: list[float] = []  # s from a packet's arrival to the period it applied at (capped)
        self.recent: deque[float] = deque(maxlen=1000)  # the last ones, for the status line
        self.t0 = 0.0
        self._received_now = 0

    def now(self) -> float:
        """Seconds since period 0's deadline (CLOCK_MONOTONIC, as the runner's)."""
        return time.monotonic() - self.t0

    def _push(self, kind: int, u: tuple[float, ...], record: dict[str, Any]) -> bool:
        self.seq += 1
        record["seq"] = self.seq
        if not self.runner.push(kind, self.seq, -1, *u):
            del record["seq"]
            return False
        self.waiting[self.seq] = record
        self.pending.append(record)
        return True

    def receive(self, data: bytes, sender: tuple[str, int], arrival: float) -> str:
        """Judge one packet and hand an accepted one to the runner; returns the verdict."""
        verdict, sample = self.judge.judge(arrival, host_port(*sender), data)
        record: dict[str, Any] = {"t": arrival, "from": host_port(*sender), "verdict": verdict, "hex": data.hex()}
        if verdict in ("ok", "duplicate"):
            self.last_alive = arrival
        if verdict == "ok" and sample is not None:
            u = self.inputs(sample)
            if self._push(_live.INPUT, u, record):
                if self.lost:
                    self.counters.resumes.append({"t": arrival, "seq": self.seq})
                self.lost = False
                self.streaming = True
            else:
                verdict = record["verdict"] = "queue_full"
                self.pending.append(record)
        else:
            self.pending.append(record)
        self.counters.verdicts[verdict] += 1
        return verdict

    def check_stream(self, now: float) -> None:
        """Declare the stream lost after ``stream_timeout`` without an accepted packet."""
        if self.streaming and not self.lost and now - self.last_alive > self.settings.stream_timeout:
            self.lost = True
            self.judge.reset(lost=True)
            record = {"event": "loss", "t": now}
            self._push(_live.LOSS, (0.0,) * 5, record)
            self.counters.losses.append({"t": now, "seq": self.seq})

    def end(self, reason: str) -> None:
        """Park and end the session."""
        if not self.ended:
            self.ended = True
            self._push(_live.END, (0.0,) * 5, {"event": "end", "t": self.now(), "reason": reason})

    def drain(self) -> None:
        """Move the runner's rows to disk, and packet records whose period is known."""
        rows, applied = self.runner.drain()
        self.recorder.write_rows(trace_rows(rows))
        for seq, period in np.frombuffer(applied, dtype=np.int64).reshape(-1, 2):
            record = self.waiting.pop(int(seq), None)
            if record is not None:
                record["period"] = int(period)
                if "hex" in record:  # a packet: its latency, arrival to the period that applied it
                    latency = period / self.params.control.rate_hz - record["t"]
                    if len(self.latencies) < MAX_LATENCIES:
                        self.latencies.append(latency)
                    self.recent.append(latency)
        while self.pending and ("seq" not in self.pending[0] or "period" in self.pending[0]):
            self.recorder.write_packet(self.pending.popleft())
        steps = []
        while self.steps:
            steps.append(self.steps.popleft())
        self.recorder.write_steps(steps)

    def _run_mpc(self) -> None:
        """The MPC's thread: each step record of the runner in, the next step's jerks out (:class:`MpcCue`).

        It sleeps until the next boundary is near, then polls; an error ends the session (parked).
        """
        assert self.cue is not None
        rate, every = self.params.control.rate_hz, self.cue.step_periods
        expected = 0  # the next boundary
        self.mpc_realtime = _realtime(MPC_PRIORITY) is not None
        try:
            while not self._mpc_stop.is_set():
                rows = np.frombuffer(self.runner.drain_steps(), dtype=np.float64).reshape(-1, _live.STEP_WIDTH)
                for row in rows:
                    period, jerks = self.cue.record(row)
                    self.runner.push_jerks(period, *jerks)  # a full queue: none at the boundary, late
                    ready = (self.runner.period - row[0]) / rate
                    if len(self.ready) < MAX_LATENCIES:
                        self.ready.append(ready)
                    self.steps.append(np.concatenate([row, jerks, [self.cue.seconds[-1], ready]]))
                    expected = period
                behind = self.runner.period - expected  # > a step: no MPC now (the stream lost, the end)
                time.sleep(MPC_IDLE if behind > every else max(MPC_POLL, -behind / rate - MPC_POLL))
        except Exception as error:  # noqa: BLE001 - the session ends parked and says why
            self.mpc_error = f"{type(error).__name__}: {error}"

    def status_line(self, now: float, packets: int) -> str:
        """Packet rate, late periods, status bits, legs' use."""
        stats = self.runner.stats()
        last = self.recorder.last
        status = int(last[1]) if last is not None else 0
        state = "lost" if self.lost else ("streaming" if self.streaming else "waiting")
        foreign = self.counters.verdicts["foreign"]
        others = f"  foreign {foreign} from {', '.join(list(self.judge.foreign)[:3])}" if foreign else ""
        if self.recent:
            others = f"  latency {1e3 * float(np.median(self.recent)):.2f} ms" + others
        if last is not None:
            z, phi, theta = last[22:25]
            others = f"  pose {1e3 * z:+6.1f} mm {math.degrees(phi):+5.2f} {math.degrees(theta):+5.2f} deg" + others
        if self.cue is not None:
            others = f"  mpc late {stats['steps_late']}/{stats['steps']}" + others
        return (
            f"t {now:7.1f} s  {packets:4d} pkt/s  {state:9s}  late {stats['late']}/{stats['periods']}  "
            f"legs {100 * self.recorder.legs_use():3.0f} %  [{' '.join(decode(status)) or 'ok'}]{others}"
        )

    def run(self, stop: Callable[[], bool] | None = None, signals: Signals | None = None) -> dict[str, Any]:
        """Run until ``duration``, a signal or ``stop()``; park; write the summary and return it.

        ``signals``: the :class:`Signals` that caught SIGINT and SIGTERM (the command line's); the
        loop polls them, so a signal parks wherever it lands. Without it, a ``KeyboardInterrupt``
        inside the loop parks too (the API's caller owns its signals).
        """
        mpc_thread, policy = None, None
        if self.cue is not None:  # before the runner: the first step's jerks are due 1 / rate_hz after its start
            # this thread real-time too, below the MPC's: the GIL the MPC's thread needs is held by a thread the
            # machine's load cannot preempt for long (a priority inversion through the GIL otherwise)
            policy = _realtime(RECEIVE_PRIORITY)
            gc.freeze()  # the objects of the set-up out of the collector's reach: no long collection in a step
            mpc_thread = threading.Thread(target=self._run_mpc, name="motionbase-mpc", daemon=True)
            mpc_thread.start()
        self.runner.start()
        while self.runner.start_ns == 0:
            time.sleep(0.0005)
        self.t0 = self.runner.start_ns * 1e-9
        self.socket.settimeout(0.005)
        next_status, packets_this_second, interrupted = 1.0, 0, False
        try:
            while True:
                try:  # the loop's test too: a Ctrl-C between two passes must park, not escape
                    if self.runner.done:
                        break
                    if signals is not None and signals.caught:
                        if signals.at_once:  # a second Ctrl-C: stop at once, not parked (docs/live.md)
                            self.stopped_at_once = True
                            break
                        self.end(signals.reason)  # park first
                    self._receive_some()
                    now = self.now()
                    packets_this_second += self._received_now
                    self.check_stream(now)
                    if self.mpc_error is not None:
                        self.end("mpc")  # the MPC's thread failed: its jerks would be late from here
                    if not self.ended and (
                        (self.duration is not None and now >= self.duration) or (stop is not None and stop())
                    ):
                        self.end("duration" if self.duration is not None and now >= self.duration else "stopped")
                    self.drain()
                    if now >= next_status:
                        if self.status is not None:
                            print(self.status_line(now, packets_this_second), file=self.status, flush=True)
                        next_status += 1.0
                        packets_this_second = 0
                except KeyboardInterrupt:
                    if interrupted:
                        raise
                    interrupted = True
                    self.end("interrupted")  # park first; a second Ctrl-C stops at once
        finally:
            self.runner.stop()
            if mpc_thread is not None:
                self._mpc_stop.set()
                mpc_thread.join()
            if mpc_thread is not None:
                gc.unfreeze()
            if policy is not None:  # the caller's thread as it was
                os.sched_setscheduler(0, *policy)
            self.socket.close()
            if self.drive is not None:
                self.drive.close()
            self.drain()
            while self.pending:  # records whose event the runner never reached
                self.recorder.write_packet(self.pending.popleft())
            summary = self.summary()
            self.recorder.close(summary)
        return summary

    def _receive_some(self) -> None:
        """Read what the socket holds (at most a few hundred datagrams per call)."""
        self._received_now = 0
        for _ in range(512):
            try:
                data, sender = self.socket.recvfrom(MAX_DATAGRAM + 1)
            except TimeoutError:
                return
            except BlockingIOError:
                return
            self.receive(data, sender[:2], self.now())
            self._received_now += 1
            self.socket.settimeout(0.0)
        self.socket.settimeout(0.005)

    def summary(self) -> dict[str, Any]:
        """The session's summary (``summary.json``)."""
        stats = self.runner.stats()
        rec = self.recorder
        w = self.params.workspace
        inside = bool(
            rec.low[0] >= w.heave[0]
            and rec.high[0] <= w.heave[1]
            and rec.low[1] >= w.roll[0]
            and rec.high[1] <= w.roll[1]
            and rec.low[2] >= w.pitch[0]
            and rec.high[2] <= w.pitch[1]
        )

        c = self.counters
        return {
            "scenario": f"live {self.settings.protocol}",
            "controller": "computed-torque (operational space)",
            "listen": host_port(*self.address[:2]),
            "periods": int(self.runner.period),
            "duration": self.runner.period / self.params.control.rate_hz,
            "deadlines": deadline_summary(stats),
            "packets": {
                "received": c.received,
                "applied": c.verdicts["ok"],
                "dropped": c.dropped,
                "out_of_order": c.verdicts["out_of_order"],
                "duplicated": c.verdicts["duplicate"],
                "by_verdict": c.verdicts,
            },
            "stream": {"losses": c.losses, "resumes": c.resumes},
            "final_mode": _kernels.MODES[self.runner.mode],
            "parked": _kernels.MODES[self.runner.mode] == "parked",
            "failed": bool(self.runner.failed),
            "finite": rec.finite,
            "inside_workspace": inside,
            "pose_range": {"low": rec.low.tolist(), "high": rec.high.tolist()},
            "events": rec.events.summary(),
            "rows": rec.rows,
            "foreign_senders": dict(self.judge.foreign),
            "latency": _latency_summary(self.latencies),
            "stopped_at_once": self.stopped_at_once,
            "cueing": self.settings.cueing,
            **({} if self.cue is None else {"mpc": self.mpc_summary(stats)}),
        }

    def mpc_summary(self, stats: dict[str, Any]) -> dict[str, Any]:
        """The MPC's steps: by what the runner applied, the thread's times, the solver's counts."""
        assert self.cue is not None
        ready = _latency_summary(self.ready)
        return {
            "steps": stats["steps"],
            "late": stats["steps_late"],
            "rejected": stats["steps_rejected"],
            "braked": stats["steps_braked"],
            "stale_jerks": stats["jerks_stale"],
            "overflow_steps": stats["overflow_steps"],
            "ready_after_boundary": {k: ready[k] for k in ("median", "p99", "worst")},
            "error": self.mpc_error,
            "realtime_policy": self.mpc_realtime,
            **self.cue.summary(),
        }


MAX_LATENCIES = 1_000_000  # packets whose latency the summary keeps (and MPC steps their readiness)
MPC_POLL = 0.0005  # s: the MPC's thread polls the runner's step records this often near a boundary
MPC_IDLE = 0.005  # s: and this often while there is no MPC (a start's jerks are due a step after it)
MPC_PRIORITY = 5  # the MPC's thread's SCHED_FIFO priority above the minimum; the runner's is 10 (mb_live.c)
RECEIVE_PRIORITY = 1  # the receiving thread's, with the MPC


def _realtime(priority: int) -> tuple[int, os.sched_param] | None:
    """The calling thread to SCHED_FIFO at ``priority`` above the minimum; its policy before, or None if not granted.

    Granted to root or with CAP_SYS_NICE (as the runner's, docs/live.md); Linux applies it to the thread.
    """
    try:
        before = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(os.sched_get_priority_min(os.SCHED_FIFO) + priority))
    except (OSError, AttributeError):
        return None
    return before


def _latency_summary(latencies: list[float]) -> dict[str, float | None]:
    """Packet to applied period, s: the first packet's, the median, the 99th percentile and the worst."""
    if not latencies:
        return {"first": None, "median": None, "p99": None, "worst": None}
    values = np.array(latencies)
    return {
        "first": float(values[0]),
        "median": float(np.median(values)),
        "p99": float(np.quantile(values, 0.99)),
        "worst": float(values.max()),
    }


class Signals:
    """SIGINT and SIGTERM caught as flags the session's loop polls: no race with the loop's code.

    A handler that raises (``KeyboardInterrupt``) can land anywhere, between the loop's ``try``
    and its test, in the recorder's writes or the summary's; this one only counts, and the loop
    parks at its next pass (every 5 ms). The first SIGINT or any SIGTERM parks; a second SIGINT
    stops at once (``at_once``). A context manager: the previous handlers come back on exit.
    Signals are only caught in the main thread (elsewhere this does nothing).
    """

    def __init__(self) -> None:
        self.interrupts = 0
        self.terminated = False
        self._previous: dict[int, Any] = {}

    def _handle(self, number: int, frame: Any) -> None:
        if number == signal.SIGTERM:
            self.terminated = True
        else:
            self.interrupts += 1

    @property
    def caught(self) -> bool:
        """A signal asked the session to end."""
        return self.terminated or self.interrupts > 0

    @property
    def at_once(self) -> bool:
        """Two Ctrl-Cs: the user asked to stop at once."""
        return self.interrupts >= 2

    @property
    def reason(self) -> str:
        """The end event's reason: ``interrupted`` (SIGINT) or ``terminated`` (SIGTERM)."""
        return "interrupted" if self.interrupts > 0 else "terminated"

    def __enter__(self) -> Signals:
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for number, previous in self._previous.items():
            signal.signal(number, previous)
