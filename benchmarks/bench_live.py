"""Deadline statistics of ``motionbase live`` at 10 kHz, and the loop's headroom.

Runs of the realistic platform (control at 10 kHz, the washout's grid at 1 kHz):

- real time, a FlightGear FDM stream at 60 Hz over loopback (what a simulator sends), cued by the
  washout, then the same session cued by the MPC (``--cueing mpc``: its thread one step ahead of
  the runner), back to back in one process;
- real time, the washout's stream with a flood of 5,000 packets/s of distinct plausible samples
  from the simulator's address on top (thinned by the session's rate limit; the loop must not
  starve; ``--no-flood`` leaves it out);
- virtual time (no sleeping): the compute time per period of the same runner, the headroom
  against the 100 us period;
- a session's drain pass (runner to recorder, virtual time): the bytes it allocates (tracemalloc's
  peak) with no row ready, one, and 300, and its time with none or one (the session's pace: a
  pass every 5 ms, a row every 10 ms at the default 100 Hz).

For the MPC also its steps: late (the runner braked), the step's wall time in the MPC's thread
(median, 99.9 %, worst), when after the boundary the next step's jerks were queued, and the
solver's failed solves and fallbacks. ``--seconds 600``: the 10-minute sessions of docs/live.md.

Prints the figures and merges them into results.json (section ``live``). Not a test.
"""

from __future__ import annotations

import argparse
import math
import socket
import struct
import tempfile
import threading
import time
import tracemalloc
from pathlib import Path

from common import machine, save

from motionbase import _live
from motionbase.apps import live
from motionbase.core.params import Params
from motionbase.studies.washout import Washout


def fdm_packet(t: float, k: int) -> bytes:
    """A FlightGear v24 packet of a gentle manoeuvre at time t (net_fdm.hxx layout, big-endian)."""
    data = bytearray(408)
    struct.pack_into(">II", data, 0, 24, 0)
    struct.pack_into(">2f", data, 36, 0.1 * math.sin(0.5 * t), 0.05)
    struct.pack_into(">3f", data, 56, 0.05 * math.cos(0.5 * t), 0.02 * math.sin(t), 0.0)
    struct.pack_into(">3f", data, 100, 3.0 * math.sin(0.7 * t), 1.5 * math.sin(0.4 * t), -32.17 + 2.0 * math.sin(2 * t))
    struct.pack_into(">I", data, 304 + 52, k)
    return bytes(data)


def stream(target: tuple[str, int], seconds: float, flood: float) -> None:
    """60 Hz packets for ``seconds``; with ``flood`` > 0, that many packets/s more of the same."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start, k = time.monotonic(), 0
    while (now := time.monotonic() - start) < seconds:
        packet = fdm_packet(now, k)
        sock.sendto(packet, target)
        for j in range(int(flood / 60)):  # distinct plausible samples: the rate limit thins them
            sock.sendto(fdm_packet(now + 1e-4 * (j + 1), k), target)
        k += 1
        time.sleep(max(0.0, k / 60 - (time.monotonic() - start)))
    sock.close()


def real_time(params: Params, seconds: float, flood: float, cueing: str = "washout") -> dict:
    """A live session for ``seconds`` (+ 1.5 s: the loss, washout and park) fed by :func:`stream`."""
    with tempfile.TemporaryDirectory() as folder:
        settings = live.Settings(cueing=cueing)
        session = live.Session(params, settings, Path(folder) / "run", "127.0.0.1:0", duration=seconds + 1.5)
        sender = threading.Thread(target=stream, args=(session.address, seconds, flood))
        sender.start()
        summary = session.run()
        sender.join()
    return {
        "deadlines": summary["deadlines"],
        "packets": summary["packets"],
        "parked": summary["parked"],
        **({"mpc": summary["mpc"]} if "mpc" in summary else {}),
    }


def virtual_time(params: Params, seconds: float) -> dict:
    """The runner without sleeping: seconds of compute per period."""

    runner = live.make_runner(params, live.Settings())
    washout = Washout.from_params(params)
    rate = params.control.rate_hz
    every = int(rate / 60)
    periods = int(seconds * rate)
    start = time.perf_counter()
    for k in range(periods // every):
        sample = live.parse_flightgear(fdm_packet(k / 60, k))
        runner.push(_live.INPUT, k + 1, k * every, *live.washout_inputs(washout, sample))
        runner.run_until((k + 1) * every)
        runner.drain()
    elapsed = time.perf_counter() - start
    return {"periods": int(runner.period), "seconds_per_period": elapsed / runner.period, "period": 1 / rate}


def drain_passes(params: Params, passes: int = 2000) -> dict:
    """A session's drain pass in virtual time: bytes allocated (peak) by rows drained, and its time."""
    every = int(params.control.rate_hz / 1000.0)  # a row each `every` periods at record_hz 1000
    with tempfile.TemporaryDirectory() as folder:
        session = live.Session(params, live.Settings(record_hz=1000.0), Path(folder) / "run", "127.0.0.1:0")
        session.socket.close()  # no packets: the runner is driven in virtual time

        def allocated(rows: int) -> int:
            session.runner.run_until(session.runner.period + rows * every)
            tracemalloc.start()
            session.drain()
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            return peak

        allocated(10)  # first calls' caches (savetxt's, numpy's) out of the figures
        by_rows = {str(rows): allocated(rows) for rows in (0, 1, 300)}
        seconds = 0.0
        for k in range(passes):  # none ready and one ready, in turn
            session.runner.run_until(session.runner.period + every * (k % 2))
            start = time.perf_counter()
            session.drain()
            seconds += time.perf_counter() - start
    return {"bytes_allocated_by_rows": by_rows, "seconds_per_pass": seconds / passes, "row_bytes": 8 * _live.ROW_WIDTH}


def show(name: str, result: dict) -> None:
    d, p = result["deadlines"], result["packets"]
    print(
        f"{name:<34} {d['periods']:>8} {d['late_periods']:>6} {1e6 * d['median_lateness']:>8.0f} "
        f"{1e6 * d['p999_lateness']:>8.0f} {1e6 * d['worst_lateness']:>8.0f} {1e6 * d['mean_compute']:>8.1f} "
        f"{1e6 * d['p999_compute']:>8.0f} {1e6 * d['worst_compute']:>8.0f} {100 * d['headroom']:>7.1f}% "
        f"{p['received']:>7} {p['applied']:>6}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="s of each real-time run (20)")
    parser.add_argument("--no-flood", action="store_true", help="leave the flooded run out")
    args = parser.parse_args()
    params = Params.preset("realistic")
    steady = real_time(params, args.seconds, 0.0)
    with_mpc = real_time(params, args.seconds, 0.0, "mpc")
    flooded = None if args.no_flood else real_time(params, args.seconds, 5000.0)
    virtual = virtual_time(params, min(args.seconds, 20.0))
    drain = drain_passes(params)
    print(f"\nmotionbase live at {params.control.rate_hz:g} Hz  ({machine()})")
    print(
        f"{'run':<34} {'periods':>8} {'late':>6} {'p50 us':>8} {'p99.9 us':>8} {'worst us':>8} "
        f"{'cpu us':>8} {'p99.9':>8} {'worst':>8} {'headroom':>8} {'packets':>7} {'applied':>6}"
    )
    show("FlightGear 60 Hz, washout", steady)
    show("FlightGear 60 Hz, MPC", with_mpc)
    if flooded is not None:
        show("FlightGear 60 Hz + 5,000 packets/s", flooded)
    share = virtual["seconds_per_period"] / virtual["period"]
    print(
        f"virtual time: {1e6 * virtual['seconds_per_period']:.2f} us per period of {1e6 * virtual['period']:.0f} us "
        f"({100 * share:.1f} % of the period; headroom {100 * (1 - share):.1f} %)"
    )
    print("lateness: wake-up after the absolute deadline; late: a period that ended after the next deadline")
    allocated = drain["bytes_allocated_by_rows"]
    print(
        f"drain pass: {1e6 * drain['seconds_per_pass']:.0f} us with 0 or 1 row; allocates "
        + ", ".join(f"{allocated[rows] / 1e3:.1f} kB for {rows} rows" for rows in allocated)
        + f" ({drain['row_bytes']} B a row)"
    )
    m = with_mpc["mpc"]
    t, ready = m["step_seconds"], m["ready_after_boundary"]
    print(
        f"MPC {m['rate_hz']:g} Hz, horizon {m['horizon_s']:g} s: {m['steps']} steps, {m['late']} late, "
        f"{m['rejected']} rejected; step in the thread {1e3 * t['median']:.2f} ms median, "
        f"{1e3 * t['p999']:.2f} ms 99.9 %, {1e3 * t['worst']:.2f} ms worst; jerks queued after the boundary "
        f"{1e3 * ready['median']:.2f} ms median, {1e3 * ready['p99']:.2f} ms 99 %, {1e3 * ready['worst']:.1f} ms worst "
        f"(of {1e3 / m['rate_hz']:.0f}); solves {m['solves']}, failed {m['failed']}, fallbacks {m['fallbacks']}; "
        f"real-time policy {m['realtime_policy']}"
    )
    save(
        "live",
        {
            "steady": steady,
            "mpc": with_mpc,
            "virtual": virtual,
            "drain": drain,
            **({"flooded": flooded} if flooded else {}),
        },
    )


if __name__ == "__main__":
    main()
