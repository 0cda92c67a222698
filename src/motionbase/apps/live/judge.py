"""The stream's checks, packet by packet: sender, size, format, range, order, rate, plausible jumps.

``motionbase live`` and ``motionbase replay`` judge every packet with the same :class:`Judge`,
a pure function of the arrival time, the sender, the bytes and its past, so a replay reaches
the recorded verdicts (docs/live.md).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

from motionbase.apps.live.protocols import PARSERS, Rejected, Sample, parse_xplane
from motionbase.apps.live.settings import Settings

MAX_FOREIGN = 16  # foreign senders named in the status line and the summary
REORDER_PATIENCE = 30  # out-of-order packets in a row after which the sender's order is taken afresh
MAX_DATAGRAM = 4096  # bytes read per datagram: anything longer is "size"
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
