"""Live: a flight simulator's motion over UDP, cued, drives the platform in real time (docs/live.md).

``motionbase live`` receives packets (FlightGear's native FDM, X-Plane's ``DATA``, or a JSON/CSV
line protocol: :mod:`~motionbase.apps.live.protocols`), checks them (sender, rate, size, version,
finite values, plausible jumps: :mod:`~motionbase.apps.live.judge`), turns each accepted one into
the cueing's inputs and pushes it to the C runner (``motionbase._live``, ``src/libmb/mb_live.c``:
:mod:`~motionbase.apps.live.runner`), which runs the washout, or integrates the MPC's jerks, the
supervised loop and the simulated plant every control period on absolute deadlines. No Python
runs per control period. With ``cueing="mpc"`` a thread (:class:`MpcCue`) computes the MPC's
jerks one step ahead of the runner from the step records it publishes. The stream's loss washes
out to neutral and parks; its return resumes with a ramp (:mod:`~motionbase.apps.live.session`).
Everything the runner is told is recorded with the period at which it applied
(:mod:`~motionbase.apps.live.recording`), so ``motionbase replay DIR`` re-runs the session in
virtual time, bit for bit (:mod:`~motionbase.apps.live.offline`).

The names below are the package's face; each module holds one job.
"""

from motionbase.apps.live.judge import MAX_DATAGRAM, VERDICTS, Judge
from motionbase.apps.live.offline import offline_command, offline_mpc, replay, virtual_steps
from motionbase.apps.live.protocols import (
    G0,
    PARSERS,
    PROTOCOLS,
    Rejected,
    Sample,
    body_rates,
    parse_flightgear,
    parse_line,
    parse_xplane,
)
from motionbase.apps.live.recording import (
    MPC_COLUMNS,
    Recorder,
    Recording,
    read_packets,
    read_recording,
    read_session,
    read_steps,
)
from motionbase.apps.live.runner import (
    MpcCue,
    axis_inputs,
    cue_inputs,
    make_runner,
    mpc_grid,
    mpc_inputs,
    runner_config,
    trace_rows,
    washout_inputs,
)
from motionbase.apps.live.session import Counters, Session, Signals, deadline_summary, host_port
from motionbase.apps.live.settings import SETTING_BOUNDS, LiveError, Settings

__all__ = [
    "G0",
    "MAX_DATAGRAM",
    "MPC_COLUMNS",
    "PARSERS",
    "PROTOCOLS",
    "SETTING_BOUNDS",
    "VERDICTS",
    "Counters",
    "Judge",
    "LiveError",
    "MpcCue",
    "Recorder",
    "Recording",
    "Rejected",
    "Sample",
    "Session",
    "Settings",
    "Signals",
    "axis_inputs",
    "body_rates",
    "cue_inputs",
    "deadline_summary",
    "host_port",
    "make_runner",
    "mpc_grid",
    "mpc_inputs",
    "offline_command",
    "offline_mpc",
    "parse_flightgear",
    "parse_line",
    "parse_xplane",
    "read_packets",
    "read_recording",
    "read_session",
    "read_steps",
    "replay",
    "runner_config",
    "trace_rows",
    "virtual_steps",
    "washout_inputs",
]
