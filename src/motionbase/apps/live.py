"""Live: a flight simulator's motion over UDP, cued, drives the platform in real time (docs/live.md).

``motionbase live`` receives packets (FlightGear's native FDM, X-Plane's ``DATA``, or a JSON/CSV
line protocol), checks them (sender, rate, size, version, finite values, plausible jumps),
turns each accepted one into the cueing's inputs (the washout's, :meth:`motionbase.cueing.Washout.inputs`,
or the MPC's: the specific force's deviation from rest and the rates) and pushes it to the C runner
(``motionbase._live``, ``src/libmb/mb_live.c``), which runs the washout, or integrates the MPC's
jerks, the supervised loop and the simulated plant every control period on absolute deadlines.
No Python runs per control period. With ``cueing="mpc"`` a thread (:class:`MpcCue`) computes the
MPC's jerks one step ahead of the runner from the step records it publishes. The stream's loss
washes out to neutral and parks; its return resumes with a ramp. Everything the runner is told
is recorded with the period at which it applied, so ``motionbase replay DIR`` re-runs the
session in virtual time, bit for bit.
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import json
import math
import os
import signal
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from motionbase import _kernels, _live
from motionbase.core import files, guards, records
from motionbase.core.params import ParameterError, Params
from motionbase.core.platform import Plant
from motionbase.core.records import RecordError
from motionbase.core.result import decode
from motionbase.core.simulate import FAULTS
from motionbase.outputs.staging import staged, write_atomic
from motionbase.studies import cueing, mpc
from motionbase.studies.flight import Flight

FEET = 0.3048  # m per ft
G0 = 9.80665  # m/s² per g: X-Plane's g-loads
PROTOCOLS = ("flightgear", "xplane", "line")
CUEINGS = ("washout", "mpc")
FG_SIZES = {408: 24, 552: 25}  # net_fdm.hxx: FGNetFDM1 (304 B) + FGNetFDM2 (144 B, v25 only) + FGNetFDM3 (104 B)
FG_CUR_TIME = {24: 304 + 52, 25: 448 + 52}  # FGNetFDM3.cur_time (uint32) and warp (int32) follow
XPLANE_RECORD = 36  # int32 group index + 8 float32
XPLANE_GROUPS = {"g_load": 4, "angular_velocities": 16, "attitude": 17}  # X-Plane 11/12 Data Output rows
LINE_FIELDS = ("fx", "fy", "fz", "p", "q", "r")  # motionbase cue's input, t optional
MAX_FOREIGN = 16  # foreign senders named in the status line and the summary
REORDER_PATIENCE = 30  # out-of-order packets in a row after which the sender's order is taken afresh
MAX_DATAGRAM = 4096  # bytes read per datagram: anything longer is "size"
TRACE_COLUMNS = (
    "t,z,phi,theta,z_cmd,phi_cmd,theta_cmd,l1,l2,l3,F1,F2,F3,i1,i2,i3,v1,v2,v3,status,"
    "z_raw,phi_raw,theta_raw,zd_raw,phid_raw,thetad_raw,zdd_raw,phidd_raw,thetadd_raw,ramp,stream_lost"
)
VERDICTS = (
    "ok",
    "duplicate",
    "out_of_order",
    "size",
    "version",
    "format",
    "non_finite",
    "range",
    "jump",
    "foreign",
    "rate_limited",
    "queue_full",
)


class LiveError(RecordError):
    """A live session or recording that cannot be set up or read; the message names the option or file."""


@dataclass(frozen=True)
class Settings:
    """How a session judges the stream and reacts to its faults (recorded in ``live.json``)."""

    protocol: str = "flightgear"
    cueing: str = "washout"  # or "mpc": model-predictive cueing, the vehicle's input held over the horizon
    stream_timeout: float = 1.0  # s without an accepted packet: the stream is lost
    washout_time: float = 1.0  # s of washout to neutral after a loss, before the park
    resume_ramp: float = 2.0  # s of the input's ramp from neutral at the start and on resume
    max_jump_force: float = 3.0 * G0  # m/s²: a larger change of specific force between packets is implausible
    max_angular_acceleration: float = math.radians(4000.0)  # rad/s²: likewise for the rates
    max_force: float = 10.0 * G0  # m/s²: no simulator's pilot feels more (|f| beyond is "range")
    max_rate: float = 10.0  # rad/s: likewise |ω|
    max_packet_rate: float = 250.0  # packets/s sustained from the sender (a token bucket); beyond: rate_limited
    burst: int = 25  # packets the bucket holds
    xplane_version: int = 11  # X-Plane 11 or 12: the units and order of its angular velocities
    allow: str | None = None  # the only sender accepted ("HOST" or "HOST:PORT"); default the first one heard
    record_hz: float = 100.0  # rows per second of the recorded time series
    end_time: float = 30.0  # s after the end at most, waiting for a verified park

    def check(self) -> None:
        """Raise :class:`LiveError` naming the first bad setting (its command-line option, in its units).

        One table, :data:`SETTING_BOUNDS`, bounds every number: a value the runner's period counts
        cannot hold (``--washout-time 1e300``, ``--record-hz 1e-300``) is refused here, by name.
        """
        if not isinstance(self.protocol, str) or self.protocol not in PROTOCOLS:
            raise LiveError(f"--protocol: expected one of {', '.join(PROTOCOLS)}, got {self.protocol!r}")
        if not isinstance(self.cueing, str) or self.cueing not in CUEINGS:
            raise LiveError(f"--cueing: expected one of {', '.join(CUEINGS)}, got {self.cueing!r}")
        for name, (option, scale, low, high, open_low) in SETTING_BOUNDS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise LiveError(f"{option}: expected a number, got {value!r}")
            shown = value / scale
            if not (math.isfinite(value) and (value > low if open_low else value >= low) and value <= high):
                bound = f"> {low / scale:g}" if open_low else f">= {low / scale:g}"
                raise LiveError(f"{option}: must be a number {bound} and <= {high / scale:g}, got {shown:.6g}")
        if isinstance(self.burst, bool) or not isinstance(self.burst, int) or not 1 <= self.burst <= 100_000:
            raise LiveError(f"burst: must be an integer from 1 to 100000, got {self.burst!r}")
        if self.xplane_version not in (11, 12):
            raise LiveError(f"--xplane-version: expected 11 or 12, got {self.xplane_version!r}")
        if self.allow is not None and (not isinstance(self.allow, str) or not self.allow.strip()):
            raise LiveError(f"--allow: expected HOST or HOST:PORT, got {self.allow!r}")
        if self.cueing == "mpc" and not self.resume_ramp > 0:
            # the MPC starts at rest with the vehicle's input at rest: the ramp's value at its start (docs/live.md)
            raise LiveError(f"--resume-ramp: must be > 0 with --cueing mpc, got {self.resume_ramp:g}")


MAX_SETTING_SECONDS = 1e6  # s: no wait, washout or ramp of a session is longer (11 days)
# setting: (option, scale of the option's unit, low, high, low excluded); the bounds in SI units
SETTING_BOUNDS: dict[str, tuple[str, float, float, float, bool]] = {
    "stream_timeout": ("--stream-timeout", 1.0, 0.0, MAX_SETTING_SECONDS, True),
    "washout_time": ("--washout-time", 1.0, 0.0, MAX_SETTING_SECONDS, False),
    "resume_ramp": ("--resume-ramp", 1.0, 0.0, MAX_SETTING_SECONDS, False),
    "end_time": ("end_time", 1.0, 0.0, MAX_SETTING_SECONDS, False),
    "max_jump_force": ("--max-jump-g", G0, 0.0, 1e6 * G0, True),
    "max_angular_acceleration": ("--max-angular-acceleration", math.pi / 180.0, 0.0, 1e9, True),
    "max_force": ("max_force", 1.0, 0.0, 1e9, True),
    "max_rate": ("max_rate", 1.0, 0.0, 1e9, True),
    "max_packet_rate": ("--max-packet-rate", 1.0, 0.0, 1e6, True),
    "record_hz": ("--record-hz", 1.0, 1e-3, 1e7, False),
}


# -- packets -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Sample:
    """One packet's motion at the pilot: specific force (m/s², body axes, z down) and body rates (rad/s)."""

    f: tuple[float, float, float]
    omega: tuple[float, float, float]
    order: float | None = None  # the sender's own time or counter, when the protocol has one


class Rejected(Exception):
    """A packet that is not a sample: ``verdict`` names why (one of ``VERDICTS``)."""

    def __init__(self, verdict: str, detail: str = ""):
        super().__init__(detail or verdict)
        self.verdict = verdict


def body_rates(phi: float, theta: float, phidot: float, thetadot: float, psidot: float) -> tuple[float, float, float]:
    """Body rates p, q, r from the Euler angles' rates (FlightGear sends φ̇, θ̇, ψ̇)."""
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return (phidot - psidot * st, thetadot * cp + psidot * sp * ct, -thetadot * sp + psidot * cp * ct)


def parse_flightgear(data: bytes) -> Sample:
    """FlightGear's native FDM packet, versions 24 (408 bytes) and 25 (552 bytes), big-endian.

    ``A_{X,Y,Z}_pilot`` (ft/s², body axes: the specific force at the pilot) and the Euler
    rates, turned into body rates with the packet's roll and pitch; ``cur_time`` orders packets.
    """
    version = FG_SIZES.get(len(data))
    if version is None:
        raise Rejected("size", f"{len(data)} bytes, not 408 (v24) or 552 (v25)")
    (sent,) = struct.unpack_from(">I", data, 0)
    if sent != version:
        raise Rejected("version", f"version {sent} in a packet of {len(data)} bytes")
    phi, theta = struct.unpack_from(">2f", data, 36)
    phidot, thetadot, psidot = struct.unpack_from(">3f", data, 56)
    ax, ay, az = struct.unpack_from(">3f", data, 100)
    cur_time, warp = struct.unpack_from(">Ii", data, FG_CUR_TIME[version])
    values = (phi, theta, phidot, thetadot, psidot, ax, ay, az)
    if not all(math.isfinite(v) for v in values):
        raise Rejected("non_finite")
    return Sample((ax * FEET, ay * FEET, az * FEET), body_rates(phi, theta, phidot, thetadot, psidot), cur_time + warp)


def parse_xplane(data: bytes, version: int = 11) -> Sample:
    """X-Plane's UDP ``DATA`` packet: ``DATA`` + 1 byte, then 36-byte records, little-endian.

    Rows 4 (Mach, VVI, g-loads: normal, axial, side at items 4-6) and 16 (angular velocities:
    X-Plane 11 sends Q, P, R in rad/s, X-Plane 12 P, Q, R in deg/s) must be there; other rows
    are ignored. The specific force is f = g₀ (axial, side, −normal).
    """
    if len(data) < 5 + XPLANE_RECORD or (len(data) - 5) % XPLANE_RECORD != 0:
        raise Rejected("size", f"{len(data)} bytes: not 5 + 36 n")
    if data[:4] != b"DATA":
        raise Rejected("format", "no DATA header")
    rows = {}
    for offset in range(5, len(data), XPLANE_RECORD):
        index, *values = struct.unpack_from("<i8f", data, offset)
        rows[index] = values
    g_load, rates = rows.get(XPLANE_GROUPS["g_load"]), rows.get(XPLANE_GROUPS["angular_velocities"])
    if g_load is None or rates is None:
        raise Rejected("format", "rows 4 (g-load) and 16 (angular velocities) are needed")
    values = [g_load[4], g_load[5], g_load[6], rates[0], rates[1], rates[2]]
    if not all(math.isfinite(v) for v in values):
        raise Rejected("non_finite")
    normal, axial, side, first, second, r = values
    if version >= 12:
        p, q, r = math.radians(first), math.radians(second), math.radians(r)
    else:
        q, p = first, second
    return Sample((G0 * axial, G0 * side, -G0 * normal), (p, q, r))


def parse_line(data: bytes) -> Sample:
    """One JSON object ``{"t":..,"fx":..,...,"r":..}`` or CSV line ``t,fx,fy,fz,p,q,r`` (SI units)."""
    try:
        text = data.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise Rejected("format", "not UTF-8") from None
    if text.startswith("{"):
        try:
            record = json.loads(text)
            if not isinstance(record, dict):
                raise TypeError("not an object")
            values = [_number(record[name]) for name in LINE_FIELDS]
            order = _number(record["t"]) if "t" in record else None
        except (KeyError, TypeError, ValueError, OverflowError, RecursionError) as error:
            # a 400-digit integer (OverflowError, or ValueError past Python's digit limit), JSON
            # nested 2,000 deep (RecursionError): a packet in a bad format, never an error
            raise Rejected("format", f"JSON: {type(error).__name__}") from None
    else:
        parts = text.split(",")
        if len(parts) != 1 + len(LINE_FIELDS):
            raise Rejected("format", f"{len(parts)} CSV fields, expected t,fx,fy,fz,p,q,r")
        try:
            numbers = [_number(part) for part in parts]
        except (ValueError, OverflowError):
            raise Rejected("format", "a CSV field is not a number") from None
        order, values = numbers[0], numbers[1:]
    if not all(math.isfinite(v) for v in values) or (order is not None and not math.isfinite(order)):
        raise Rejected("non_finite")
    return Sample((values[0], values[1], values[2]), (values[3], values[4], values[5]), order)


def _number(value: Any) -> float:
    """A packet's field as a float: a JSON number or a numeral; a huge integer is out of range (inf)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise TypeError("not a number")
    if isinstance(value, int):
        return float(value) if abs(value) < 1 << 1023 else math.inf
    return float(value)


PARSERS: dict[str, Callable[[bytes], Sample]] = {
    "flightgear": parse_flightgear,
    "xplane": parse_xplane,
    "line": parse_line,
}


def _address(host: str, port: int) -> str:
    return f"{host}:{port}"


class Judge:
    """The stream's checks, in arrival order: a pure function of (arrival time, sender, bytes) and its past.

    ``motionbase live`` and ``motionbase replay`` both judge every packet with it, so a replay
    reaches the same verdicts from the recording.
    """

    def __init__(self, settings: Settings):
        if not isinstance(settings, Settings):
            raise TypeError(f"settings: expected a live.Settings, got {type(settings).__name__}")
        settings.check()
        self.settings = settings
        parse = PARSERS[settings.protocol]
        self.parse: Callable[[bytes], Sample] = (
            functools.partial(parse_xplane, version=settings.xplane_version) if parse is parse_xplane else parse
        )
        self.sender: str | None = settings.allow
        self.rebind: str | None = None  # after a loss: the host whose new port is the simulator again
        self.foreign: dict[str, int] = {}  # packets per foreign sender (the first MAX_FOREIGN of them)
        self.tokens = float(settings.burst)
        self.last_arrival: float | None = None
        self.reset()

    def reset(self, lost: bool = False) -> None:
        """Forget the last accepted sample (after a stream loss the next one is judged afresh).

        ``lost``: after a stream loss the simulator's host is accepted again from any port (a
        restarted simulator binds a new one), unless ``--allow`` named a port.
        """
        if lost and self.sender is not None and ":" in self.sender and self.settings.allow is None:
            self.rebind = self.sender.rsplit(":", 1)[0]
        self.last: Sample | None = None
        self.last_time = 0.0
        self.last_bytes = b""
        self.behind = 0  # out-of-order packets in a row

    def _from_sender(self, sender: str) -> bool:
        if self.sender is None:
            self.sender = sender  # the first sender heard is the simulator
        if sender == self.sender:
            return True
        host = sender.rsplit(":", 1)[0]
        if self.rebind is not None and host == self.rebind:  # the simulator restarted on a new port
            self.sender, self.rebind = sender, None
            return True
        if ":" in self.sender:
            return False
        return host == self.sender

    def _foreign(self, sender: str) -> None:
        if sender in self.foreign or len(self.foreign) < MAX_FOREIGN:
            self.foreign[sender] = self.foreign.get(sender, 0) + 1

    def judge(self, arrival: float, sender: str, data: bytes) -> tuple[str, Sample | None]:
        """The verdict on one packet, and its sample when the verdict is ``ok`` (or ``duplicate``)."""
        s = self.settings
        if not self._from_sender(sender):
            self._foreign(sender)
            return "foreign", None
        if len(data) > MAX_DATAGRAM:  # read as MAX_DATAGRAM + 1 bytes: longer than any packet
            return "size", None
        try:
            sample = self.parse(data)
        except Rejected as rejected:
            return rejected.verdict, None
        except Exception:  # noqa: BLE001 - whatever a packet does to a parser, it is a packet in a bad format
            return "format", None
        if math.hypot(*sample.f) > s.max_force or math.hypot(*sample.omega) > s.max_rate:
            return "range", None
        last = self.last
        if last is not None:
            if data == self.last_bytes:
                return "duplicate", sample
            if sample.order is not None and last.order is not None and sample.order < last.order:
                self.behind += 1
                if self.behind <= REORDER_PATIENCE:
                    return "out_of_order", None
                last = None  # the sender's clock went back for good (a restart): its order from here
        self.behind = 0
        # the token bucket, for packets that would be applied: junk costs no tokens, so a flood of
        # junk cannot crowd out the simulator's packets, and a flood of samples is thinned
        if self.last_arrival is not None:
            self.tokens = min(float(s.burst), self.tokens + (arrival - self.last_arrival) * s.max_packet_rate)
        self.last_arrival = arrival
        if self.tokens < 1.0:
            return "rate_limited", None
        self.tokens -= 1.0
        if last is not None:  # plausible after the last accepted sample
            dt = max(arrival - self.last_time, 1.0 / s.max_packet_rate)
            jump = math.dist(sample.f, last.f)
            spin = math.dist(sample.omega, last.omega) / dt
            if jump > s.max_jump_force or spin > s.max_angular_acceleration:
                return "jump", None
        self.last, self.last_time, self.last_bytes = sample, arrival, data
        return "ok", sample


# -- the runner ----------------------------------------------------------------------------------


def mpc_grid(params: Params, model: mpc.Mpc) -> tuple[int, int]:
    """Control periods per MPC step, and between the input's samples (``Mpc.vehicle_inputs``' grid)."""
    rate = params.control.rate_hz
    step = rate / model.settings.rate_hz
    sample = step / mpc.SAMPLES
    if abs(sample - round(sample)) > 1e-9 or round(sample) < 1:
        raise LiveError(
            f"--cueing mpc: the control rate {rate:g} Hz is not a multiple of the MPC's input samples "
            f"({model.settings.rate_hz:g} Hz x {mpc.SAMPLES})"
        )
    return int(round(step)), int(round(sample))


def runner_config(
    params: Params, settings: Settings, drive_fd: int = -1, model: mpc.Mpc | None = None
) -> dict[str, Any]:
    """The C runner's configuration: the loop, the plant at rest at neutral, the washout's propagators.

    ``drive_fd``: a connected UDP socket the runner sends the drive datagram to every period
    (docs/live.md), or -1. With ``settings.cueing == "mpc"``: the MPC's step and sampling grid and
    its braking law's bounds, from ``model`` (built from ``params`` when None).
    """
    washout = cueing.Washout.from_params(params)
    rate, grid = params.control.rate_hz, params.cueing.rate_hz
    every = int(round(rate / grid))
    h = 1.0 / grid
    phi, f1, f2 = cueing._hold_propagators(washout.A, washout.B, h)
    blocks = [cueing._hold_propagators(washout.A, washout.B, j / rate) for j in range(every)]
    w = params.workspace
    usable = 1.0 - params.cueing.margin
    p = params.vector(_kernels.PARAM_LAYOUT)
    decimate = max(1, int(round(rate / settings.record_hz)))

    def flat(a: Any) -> bytes:
        return np.ascontiguousarray(a, dtype=np.float64).tobytes()

    cueing_config: dict[str, Any] = {
        "cueing": _live.WASHOUT,
        "step_periods": 0,
        "sample_every": 0,
        "brake_rate": flat([0.0]),
        "jerk_bound": flat(np.zeros(3)),
        "acceleration_bound": flat(np.zeros(3)),
    }
    if settings.cueing == "mpc":
        model = mpc.Mpc.from_params(params) if model is None else model
        step_periods, sample_every = mpc_grid(params, model)
        cueing_config = {
            "cueing": _live.MPC,
            "step_periods": step_periods,
            "sample_every": sample_every,
            "brake_rate": flat([mpc.BRAKE_RATE]),
            # the true bounds, as the safety filter's (mb_mpc.c's safe_jerk): the back-off is the QP's room
            "jerk_bound": flat(model.limits["jerk"]),
            "acceleration_bound": flat(model.limits["acceleration"]),
        }

    return {
        "p": flat(p),
        "plant_p": flat(p),
        "plant_state": flat(Plant(params).equilibrium(np.zeros(3))),
        "substeps": int(params.simulation.substeps),
        "controller": 0,  # computed torque in operational space (the paper's)
        "use_filter": 1,
        "stop_mask": int(FAULTS),
        "hold_after_stop": int(params.safety.after_stop == "hold"),
        "n": int(washout.A.shape[0]),
        "every": every,
        "phi": flat(phi),
        "f1": flat(f1),
        "f2": flat(f2),
        "phi_j": flat(np.stack([b[0] for b in blocks])),
        "f1_j": flat(np.stack([b[1] for b in blocks])),
        "f2_j": flat(np.stack([b[2] for b in blocks])),
        "outputs": flat(np.vstack([washout.C, washout.C @ washout.A, washout.C @ washout.A @ washout.A])),
        "low": flat(usable * np.array([w.heave[0], w.roll[0], w.pitch[0]])),
        "high": flat(usable * np.array([w.heave[1], w.roll[1], w.pitch[1]])),
        "scalars": flat([h, params.cueing.soft_knee, params.cueing.tilt_rate_threshold / params.cueing.rate_hz]),
        "washout_periods": int(round(settings.washout_time * rate)),
        "ramp_periods": int(round(settings.resume_ramp * rate)),
        "end_periods": int(round(settings.end_time * rate)),
        "decimate": decimate,
        "drive_fd": int(drive_fd),
        **cueing_config,
    }


def make_runner(params: Params, settings: Settings, drive_fd: int = -1, model: mpc.Mpc | None = None) -> Any:
    """A ``motionbase._live.Runner`` for this platform and these settings (``model``: the MPC's, with its cueing)."""
    return _live.Runner(runner_config(params, settings, drive_fd, model))


def _rows(data: bytes) -> np.ndarray:
    return np.frombuffer(data, dtype=np.float64).reshape(-1, _live.ROW_WIDTH)


# -- the MPC, one step ahead of the runner ---------------------------------------------------------

# mpc.f64: a row per MPC step boundary: the runner's step record (period, source, jerks applied,
# inputs of the step just ended), the jerks computed from it for the next step, the step's wall time
# in the MPC's thread and how long after the boundary they were queued (s; 0 in virtual time)
MPC_COLUMNS = _live.STEP_WIDTH + 3 + 2
SOURCES = {
    _live.STEP_MPC: "mpc",
    _live.STEP_LATE: "late",
    _live.STEP_REJECTED: "rejected",
    _live.STEP_BRAKE: "brake",
    _live.STEP_START: "start",
}


def mpc_inputs(sample: Sample, gravity: float) -> tuple[float, ...]:
    """The MPC's five inputs for one sample: f_x, f_y, f_z + g, p, q (as :meth:`Mpc.vehicle_inputs` takes them)."""
    f, omega = sample.f, sample.omega
    return (float(f[0]), float(f[1]), float(f[2]) + gravity, float(omega[0]), float(omega[1]))


# the MPC's inputs (3, 2) per axis [force deviation, rate] from the five: heave f_z + g; roll f_y, p; pitch f_x, q
_FORCE_INPUT = np.array(mpc.FORCE_AXIS)
_RATE_INPUT = [None if axis is None else 3 + axis for axis in mpc.RATE_AXIS]


def axis_inputs(inputs: np.ndarray) -> np.ndarray:
    """The five inputs (f_x, f_y, f_z + g, p, q) as the stepper's (3, 2) per axis [force deviation, rate]."""
    out = np.zeros((3, 2))
    out[:, 0] = inputs[_FORCE_INPUT]
    for axis, k in enumerate(_RATE_INPUT):
        if k is not None:
            out[axis, 1] = inputs[k]
    return out


class MpcCue:
    """The MPC one step ahead of the C runner: its step records in, the next step's jerks out (docs/live.md).

    At each MPC step boundary the runner publishes a record: the jerks it applies from there
    (the MPC's, or its braking law's when they were late or not finite) and the mean of the
    vehicle's input over the step just ended. The jerks are applied exactly, so the state at the
    next boundary is known now: :meth:`record` advances the stepper (:meth:`Mpc.stepper`) by the
    step's inputs and returns the jerks of the next step, for the runner to find there. A
    ``start`` record (the session's start, a resume) starts a stepper at rest at neutral, where
    the runner starts, whose first jerk is the runner's 0.
    """

    def __init__(self, model: mpc.Mpc, step_periods: int):
        self.mpc = model
        self.step_periods = step_periods
        self.stepper: mpc.MpcStepper | None = None
        self.returned: dict[int, np.ndarray] = {}  # boundary period -> the jerks the stepper returned for it
        self.seconds: list[float] = []  # per step: the stepper's wall time
        self.corrected = 0  # boundaries where the runner applied other jerks than the stepper's
        self.solver: dict[str, int] = {}  # the solver's counts summed over the steppers (one per start)

    def record(self, row: np.ndarray) -> tuple[int, np.ndarray]:
        """One step record (``_live.STEP_WIDTH``): the boundary period and the jerks (3,) of the next step."""
        period, source = int(row[0]), int(row[1])
        applied, inputs = row[2:5], row[5 : 5 + 5]
        if source == _live.STEP_START:
            self._count()
            rest = np.zeros((3, 2))  # the vehicle's input at the start: the ramp's 0
            self.stepper = self.mpc.stepper(rest)
            self.returned = {period: self.stepper.step(rest)}
        returned = self.returned.pop(period, None)
        if self.stepper is None or returned is None:
            raise LiveError(f"MPC: no step record before period {period} (the runner's ring overflowed)")
        if not np.array_equal(returned, applied):  # the runner braked: the axes advanced by what it applied
            self.corrected += 1
            self.stepper.applied(applied)
        start = time.perf_counter()
        jerks = self.stepper.step(axis_inputs(inputs))
        self.seconds.append(time.perf_counter() - start)
        self.returned[period + self.step_periods] = jerks
        return period + self.step_periods, jerks

    def _count(self) -> None:
        if self.stepper is not None:
            stats = self.stepper.stats()
            for key in ("solves", "solved", "inaccurate", "failed", "fallbacks"):
                self.solver[key] = self.solver.get(key, 0) + int(stats[key])
            self.stepper = None

    def summary(self) -> dict[str, Any]:
        """The solver's counts over the session and the steps' wall times in the MPC's thread (s)."""
        self._count()
        seconds = np.array(self.seconds)
        times: dict[str, float | None] = {"median": None, "p999": None, "worst": None}
        if len(seconds):
            times = {
                "median": float(np.median(seconds)),
                "p999": float(np.quantile(seconds, 0.999)),
                "worst": float(seconds.max()),
            }
        return {
            "rate_hz": self.mpc.settings.rate_hz,
            "horizon_s": self.mpc.settings.horizon / self.mpc.settings.rate_hz,
            "computed": len(seconds),
            "corrected": self.corrected,
            "step_seconds": times,
            **{key: self.solver.get(key, 0) for key in ("solves", "solved", "inaccurate", "failed", "fallbacks")},
        }


# -- the recording -------------------------------------------------------------------------------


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
        write_atomic(self.out / "summary.json", json.dumps(summary, indent=2, default=_plain) + "\n")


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


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON: {type(value).__name__}")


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


# -- a live session ------------------------------------------------------------------------------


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
        verdict, sample = self.judge.judge(arrival, _address(*sender), data)
        record: dict[str, Any] = {"t": arrival, "from": _address(*sender), "verdict": verdict, "hex": data.hex()}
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
        self.recorder.write_rows(_rows(rows))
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
            "listen": _address(*self.address[:2]),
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


def washout_inputs(washout: Any, sample: Sample) -> tuple[float, ...]:
    """The washout's five channel inputs for one sample (:meth:`motionbase.cueing.Washout.inputs`)."""
    u = washout.inputs(np.array([sample.f]), np.array([sample.omega]))[0]
    return tuple(float(v) for v in u)


def cue_inputs(params: Params, settings: Settings) -> Callable[[Sample], tuple[float, ...]]:
    """The runner's five inputs of a sample for the session's cueing (:func:`washout_inputs`, :func:`mpc_inputs`)."""
    if settings.cueing == "mpc":
        return functools.partial(mpc_inputs, gravity=params.gravity)
    return functools.partial(washout_inputs, cueing.Washout.from_params(params))


# -- replay --------------------------------------------------------------------------------------


MAX_PACKET_LINE = 2 * (MAX_DATAGRAM + 1) + 512  # characters of one packets.jsonl line at most
EVENTS = ("loss", "end")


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
        ok = (boundary == np.round(boundary)) & (boundary >= 0) & (boundary <= periods) & np.isin(source, list(SOURCES))
        ok[1:] &= boundary[1:] > boundary[:-1]
    if not ok.all():
        k = int(np.argmin(ok))
        raise LiveError(f"{path}: row {k + 1}: not a step boundary after the last within the session (period, source)")
    return steps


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
            recorder.write_rows(_rows(runner.drain()[0]))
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
    recorder.write_rows(_rows(runner.drain()[0]))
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
    :meth:`motionbase.cueing.Washout.run_inputs`: the same washout as ``motionbase cue``. The MPC:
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
    washout = cueing.Washout.from_params(params)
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
    s = np.clip(periods / n, 0.0, 1.0)
    return s * s * (3 - 2 * s)
