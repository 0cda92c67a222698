"""The packets a flight simulator sends, parsed into samples of the motion at the pilot (docs/live.md).

FlightGear's native FDM (versions 24 and 25), X-Plane's UDP ``DATA`` (X-Plane 11 and 12) and a
JSON or CSV line protocol, each turned into a :class:`Sample`: the specific force and the body
rates at the pilot. A packet that is not a sample raises :class:`Rejected`, naming its verdict.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from motionbase.studies.flight import FEET, MOTION_CHANNELS

G0 = 9.80665  # m/s² per g: X-Plane's g-loads
PROTOCOLS = ("flightgear", "xplane", "line")
FG_SIZES = {408: 24, 552: 25}  # net_fdm.hxx: FGNetFDM1 (304 B) + FGNetFDM2 (144 B, v25 only) + FGNetFDM3 (104 B)
FG_CUR_TIME = {24: 304 + 52, 25: 448 + 52}  # FGNetFDM3.cur_time (uint32) and warp (int32) follow
XPLANE_RECORD = 36  # int32 group index + 8 float32
XPLANE_GROUPS = {"g_load": 4, "angular_velocities": 16, "attitude": 17}  # X-Plane 11/12 Data Output rows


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
            values = [_number(record[name]) for name in MOTION_CHANNELS]
            order = _number(record["t"]) if "t" in record else None
        except (KeyError, TypeError, ValueError, OverflowError, RecursionError) as error:
            # a 400-digit integer (OverflowError, or ValueError past Python's digit limit), JSON
            # nested 2,000 deep (RecursionError): a packet in a bad format, never an error
            raise Rejected("format", f"JSON: {type(error).__name__}") from None
    else:
        parts = text.split(",")
        if len(parts) != 1 + len(MOTION_CHANNELS):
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
