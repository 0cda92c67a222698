"""A live session's settings (``live.json``) and its error: one table bounds every number, named by its option."""

from __future__ import annotations

import math
from dataclasses import dataclass

from motionbase.apps.live.protocols import G0, PROTOCOLS
from motionbase.core.records import RecordError
from motionbase.studies.cueing import REALTIME_CUEINGS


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
        if not isinstance(self.cueing, str) or self.cueing not in REALTIME_CUEINGS:
            raise LiveError(f"--cueing: expected one of {', '.join(REALTIME_CUEINGS)}, got {self.cueing!r}")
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
