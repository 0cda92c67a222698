"""``motionbase live`` and ``motionbase replay``: a flight simulator drives the platform (``apps.live``)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from motionbase.apps import live
from motionbase.apps.cli.common import number, params_of, park_verdict, platform_arguments, positive, stop_problem
from motionbase.studies.cueing import REALTIME_CUEINGS


def add_parser(sub: Any) -> None:
    """Register ``motionbase live`` and ``motionbase replay`` on the subcommands ``sub``."""
    d = live.Settings()
    command = sub.add_parser("live", help="drive the platform in real time from a flight simulator's UDP stream")
    platform_arguments(command, default="realistic")
    command.add_argument("--listen", default="127.0.0.1:5500", metavar="HOST:PORT", help="UDP address to bind")
    command.add_argument(
        "--protocol", default=d.protocol, choices=live.PROTOCOLS, help="packet format (default flightgear)"
    )
    command.add_argument(
        "--cueing", default=d.cueing, choices=REALTIME_CUEINGS, help="washout (default) or mpc (docs/live.md)"
    )
    command.add_argument("--out", type=Path, required=True, help="output folder")
    command.add_argument("--duration", type=positive, help="s before the session parks and ends (default: Ctrl-C)")
    command.add_argument("--xplane-version", type=int, default=11, choices=[11, 12], help="X-Plane's version (11)")
    command.add_argument("--allow", metavar="HOST[:PORT]", help="the only sender accepted (default: the first heard)")
    command.add_argument(
        "--stream-timeout", type=positive, default=d.stream_timeout, help="s without packets: lost (1)"
    )
    command.add_argument("--washout-time", type=number, default=d.washout_time, help="s washing out before parking (1)")
    command.add_argument("--resume-ramp", type=number, default=d.resume_ramp, help="s of the ramp on (re)start (2)")
    command.add_argument(
        "--max-jump-g", type=positive, default=d.max_jump_force / live.G0, help="largest specific-force change, g (3)"
    )
    command.add_argument(
        "--max-angular-acceleration",
        type=positive,
        default=math.degrees(d.max_angular_acceleration),
        help="largest angular acceleration between packets, deg/s² (4000)",
    )
    command.add_argument(
        "--max-packet-rate", type=positive, default=d.max_packet_rate, help="packets/s accepted at most (250)"
    )
    command.add_argument("--record-hz", type=positive, default=d.record_hz, help="rows/s of the time series (100)")
    command.add_argument("--drive", metavar="HOST:PORT", help="send each period's drive datagram there (docs/live.md)")
    command.add_argument("--quiet", action="store_true", help="no status line")
    command.set_defaults(run=run_live)
    rep = sub.add_parser("replay", help="re-run a recorded live session offline, bit for bit")
    rep.add_argument("folder", type=Path, metavar="DIR", help="the live session's folder")
    rep.add_argument("--out", type=Path, help="output folder (default DIR/replay)")
    rep.set_defaults(run=run_replay)


def run_live(args: argparse.Namespace) -> int:
    """``motionbase live``: run a session, print its summary."""
    params = params_of(args)
    settings = live.Settings(
        protocol=args.protocol,
        cueing=args.cueing,
        stream_timeout=args.stream_timeout,
        washout_time=args.washout_time,
        resume_ramp=args.resume_ramp,
        max_jump_force=args.max_jump_g * live.G0,
        max_angular_acceleration=math.radians(args.max_angular_acceleration),
        max_packet_rate=args.max_packet_rate,
        allow=args.allow,
        xplane_version=args.xplane_version,
        record_hz=args.record_hz,
    )
    status = None if args.quiet else sys.stderr
    with live.Signals() as signals:  # flags the loop polls, from before the session exists: no race
        session = live.Session(params, settings, args.out, args.listen, args.duration, status, args.drive)
        print(  # on stderr with the status lines: stdout is the summary's
            f"listening on {live.host_port(*session.address[:2])} ({settings.protocol}, {settings.cueing}); "
            "Ctrl-C parks and ends",
            file=sys.stderr,
            flush=True,
        )
        summary = session.run(signals=signals)
        print(format_summary(summary))  # still under the flags: a late Ctrl-C cannot cut the summary
        if summary["stopped_at_once"]:
            print(f"motionbase: stopped at once (a second Ctrl-C), not parked; wrote {args.out}", file=sys.stderr)
    return park_verdict({"live session": stop_problem({**summary, "park": True})})  # a session ends parked


def run_replay(args: argparse.Namespace) -> int:
    """``motionbase replay``: re-run a session, report whether it is bit-identical."""
    out = args.out if args.out is not None else args.folder / "replay"
    summary = live.replay(args.folder, out)
    print(
        f"replayed {summary['periods']} periods, {summary['rows']} rows: "
        f"{'bit-identical' if summary['bit_identical'] else 'DIFFERENT'} to {args.folder / 'trace.f64'}; "
        f"verdicts that differ: {summary['verdict_disagreements']}; wrote {out}"
    )
    verdict = park_verdict({f"replay of {args.folder}": stop_problem({**summary, "park": True})})
    return verdict if summary["bit_identical"] and summary["verdict_disagreements"] == 0 else 1


def format_summary(summary: dict[str, Any]) -> str:
    """A few lines of a session's summary."""
    d, p = summary["deadlines"], summary["packets"]
    return "\n".join(
        [
            f"{d['periods']} periods of {1e6 * d['period']:.0f} us: {d['late_periods']} late, lateness worst "
            f"{1e6 * d['worst_lateness']:.0f} us, 99.9 % {1e6 * d['p999_lateness']:.0f} us; compute mean "
            f"{1e6 * d['mean_compute']:.1f} us (headroom {100 * d['headroom']:.0f} %)",
            f"packets: {p['received']} received, {p['applied']} applied, {p['dropped']} dropped "
            f"({p['out_of_order']} out of order, {p['duplicated']} duplicated)",
            f"stream losses {len(summary['stream']['losses'])}, resumes {len(summary['stream']['resumes'])}; "
            f"ended {summary['final_mode']}, inside the workspace: {summary['inside_workspace']}",
        ]
        + (
            [
                f"latency, packet to applied: median {1e3 * lat['median']:.2f} ms, 99 % {1e3 * lat['p99']:.2f} ms, "
                f"first packet {1e3 * lat['first']:.2f} ms"
            ]
            if (lat := summary.get("latency") or {}).get("median") is not None
            else []
        )
        + (
            [f"foreign senders ignored: {', '.join(f'{k} ({v})' for k, v in summary['foreign_senders'].items())}"]
            if summary.get("foreign_senders")
            else []
        )
        + ([format_mpc(summary["mpc"])] if "mpc" in summary else [])
    )


def format_mpc(m: dict[str, Any]) -> str:
    """The MPC's steps in one line: late, rejected, the thread's step time, the solver's failures."""
    times = m["step_seconds"]
    took = (
        f"; step {1e3 * times['median']:.2f} ms median, {1e3 * times['p999']:.2f} ms 99.9 %, "
        f"{1e3 * times['worst']:.2f} ms worst"
        if times["median"] is not None
        else ""
    )
    error = f"; failed: {m['error']}" if m["error"] else ""
    return (
        f"mpc: {m['steps']} steps, {m['late']} late, {m['rejected']} rejected (braked){took}; "
        f"solves {m['solves']}, failed {m['failed']}, fallbacks {m['fallbacks']}{error}"
    )
