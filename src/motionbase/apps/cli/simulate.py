"""``motionbase simulate``: the closed loop on a scenario; timeseries.csv, summary.json and the figures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from motionbase.apps.cli.common import (
    MAX_SECONDS,
    UsageError,
    implausible_drives,
    number,
    params_of,
    park_verdict,
    platform_arguments,
    platform_name,
    positive,
    provenance,
    stop_problem,
    with_options,
)
from motionbase.core import guards
from motionbase.core.axes import POSE_NAMES
from motionbase.core.params import Params
from motionbase.core.result import SensorFault
from motionbase.core.simulate import simulate
from motionbase.outputs import plots, tables
from motionbase.outputs.staging import staged


def add_parser(sub: Any) -> None:
    """Register ``motionbase simulate`` on the subcommands ``sub``."""
    sim = sub.add_parser("simulate", help="simulate the closed loop; write time series, summary and figures")
    platform_arguments(sim)
    sim.add_argument(
        "--scenario",
        default="paper",
        choices=["paper", "step", "ramp", "sine"],
        help="the command: the paper's eq. 14, or a step, ramp or sine on --axis (default paper)",
    )
    sim.add_argument("--axis", choices=POSE_NAMES, help="axis of step, ramp, sine (default z)")
    sim.add_argument(
        "--amplitude", type=number, help="m for z, rad for phi, theta (step, ramp, sine; default 0.1 m, 10 deg)"
    )
    sim.add_argument("--frequency", type=positive, help="rad/s (sine; default 1)")
    sim.add_argument(
        "--space",
        choices=["operational", "joint"],
        help="where the loop closes (Fig. 2; default operational, joint for pd)",
    )
    sim.add_argument(
        "--controller",
        default="computed-torque",
        choices=["computed-torque", "pd"],
        help="the model-based law of eq. 9-13, or the linear PD baseline (default computed-torque)",
    )
    sim.add_argument(
        "--filter-hz", type=positive, help="derivative-filter break frequency, Hz (default: the preset's, 100)"
    )
    sim.add_argument(
        "--derivatives",
        default="filter",
        choices=["filter", "exact"],
        help="the command's rates from the derivative filter (the paper), or exact (default filter)",
    )
    sim.add_argument(
        "--start",
        default="neutral",
        choices=["neutral", "on-trajectory"],
        help="at rest in the neutral pose (the paper's Fig. 4), or on the command (default neutral)",
    )
    sim.add_argument("--duration", type=positive, default=10.0, help="s (default 10)")
    sim.add_argument("--rate-hz", type=positive, help="controller rate, Hz (default: the preset's, 10000)")
    sim.add_argument(
        "--park", action="store_true", help="unpark from neutral first and park after (bounded moves; default off)"
    )
    sim.add_argument(
        "--sensor-fault",
        type=_sensor_fault,
        action="append",
        default=[],
        metavar="LEG,START,DURATION[,OFFSET]",
        help="lose leg LEG's reading (or add OFFSET m) from START s for DURATION s; repeatable (default none)",
    )
    sim.add_argument(
        "--no-stop", action="store_true", help="ride through faults instead of a controlled stop (default: stop)"
    )
    sim.add_argument("--out", type=Path, required=True, help="output folder, created if missing (required)")
    sim.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``motionbase simulate``: write timeseries.csv, summary.json and the figures; print the summary."""
    params = with_options(params_of(args), {"--filter-hz": args.filter_hz, "--rate-hz": args.rate_hz})
    options = _scenario_options(args)
    _check_run(args, params)
    try:
        result = simulate(
            params,
            args.scenario,
            space=args.space,
            controller=args.controller,
            derivatives=args.derivatives,
            start=args.start,
            duration=args.duration,
            park=args.park,
            sensor_faults=args.sensor_fault,
            stop_on_fault=not args.no_stop,
            **options,
        )
    except ValueError as error:
        if str(error).startswith("SensorFault"):
            raise UsageError(f"--sensor-fault: {error}") from None
        raise
    if (slip := unit_slip(params, options)) is not None:  # once the run is possible at all
        print(slip, file=sys.stderr)
    summary = result.summary()
    # the rate of timeseries.csv beside it (tables.write_timeseries thins to [simulation] record_hz)
    summary["record_hz"] = result.row_rate / result.stride(result.params.simulation.record_hz)
    summary["provenance"] = provenance(args)
    if (step := tables.step_metrics(result)) is not None:
        summary["step_response"] = step
    with staged(args.out) as out:
        out.write("timeseries.csv", lambda path: tables.write_timeseries(result, path))
        out.write("summary.json", lambda path: path.write_text(guards.strict_json(summary)))
        out.write("params.toml", lambda path: path.write_text(result.params.to_toml()))  # `view` reads it
        out.write("fig3_response.png", lambda path: plots.response_figure(result, path))
        out.write("fig4_error.png", lambda path: plots.error_figure(result, path))
        out.write("actuators.png", lambda path: plots.actuator_figure(result, path))
        table = format_summary(summary)
    print(table)
    if (warning := implausible_drives(summary, result.params)) is not None:
        print(warning, file=sys.stderr)
    print(
        f"wrote {args.out}/timeseries.csv, summary.json, params.toml, fig3_response.png, fig4_error.png, actuators.png"
    )
    return park_verdict({f"simulate {args.scenario}": stop_problem(summary)})


def _scenario_options(args: argparse.Namespace) -> dict[str, Any]:
    """--axis, --amplitude, --frequency for the scenarios that use them; given to one that does not, an error."""
    given = {"--axis": args.axis, "--amplitude": args.amplitude, "--frequency": args.frequency}
    used = {"paper": (), "step": ("--axis", "--amplitude"), "ramp": ("--axis", "--amplitude")}.get(args.scenario)
    unused = [name for name, value in given.items() if value is not None and used is not None and name not in used]
    if unused:
        raise UsageError(
            f"{', '.join(unused)}: not used by --scenario {args.scenario} "
            f"({'its command is [trajectory] of the platform' if args.scenario == 'paper' else 'only sine'})"
        )
    if args.scenario == "paper":
        return {}
    return {
        "axis": args.axis or "z",
        "amplitude": args.amplitude,
        "frequency": 1.0 if args.frequency is None else args.frequency,
    }


UNIT_SLIP = 3.0  # a command this many times the workspace's half-range is a unit typed wrong, not a wish


def unit_slip(params: Params, options: dict[str, Any]) -> str | None:
    """A warning when ``--amplitude`` exceeds the workspace several times over: degrees for radians, mm for m."""
    amplitude = options.get("amplitude")
    if amplitude is None:
        return None
    axis = options.get("axis", "z")
    w = params.workspace
    low, high = {"z": w.heave, "phi": w.roll, "theta": w.pitch}[axis]
    reach = max(abs(low), abs(high))
    if not abs(amplitude) > UNIT_SLIP * reach:
        return None
    unit, guess = ("m", "mm") if axis == "z" else ("rad", "degrees")
    meant = amplitude / 1000.0 if axis == "z" else float(np.radians(amplitude))
    return (
        f"motionbase: warning: --amplitude {amplitude:g} {unit} is {abs(amplitude) / reach:.0f} times the workspace "
        f"on {axis} (±{reach:.3g} {unit}); did you mean {guess} ({amplitude:g} {guess} = {meant:.4g} {unit})? "
        "The command is governed to the workspace's edge"
    )


def _check_run(args: argparse.Namespace, params: Params) -> None:
    """The run's length against the control rate, and the sensor faults against the run: errors name the option."""
    rate = params.control.rate_hz
    periods = args.duration * rate
    if periods < 1:
        raise UsageError(f"--duration {args.duration:g}: shorter than one control period ({1 / rate:g} s)")
    if not periods < guards.MAX_PERIODS:
        raise UsageError(f"--duration {args.duration:g}: {periods:.3g} control periods at {rate:g} Hz is too many")
    for fault in args.sensor_fault:
        if not args.park and fault.start >= args.duration:
            raise UsageError(
                f"--sensor-fault {fault.leg},{fault.start:g},{fault.duration:g}: starts at {fault.start:g} s, "
                f"after the end of the run (--duration {args.duration:g} s)"
            )


def format_summary(summary: dict[str, Any]) -> str:
    """A table of the summary for the terminal."""
    units = {"z": ("mm", 1e3), "phi": ("deg", np.degrees(1.0)), "theta": ("deg", np.degrees(1.0))}
    lines = [
        f"{platform_name(summary)}: {summary['scenario']}, {summary['controller']}, "
        f"derivatives: {summary['derivatives']}, "
        f"filter {summary['filter_hz']:g} Hz, control {summary['rate_hz']:g} Hz, {summary['duration']:g} s",
        f"{'axis':<6} {'e(0)':>10} {'e(0.1 s)/e(0)':>14} {'peak |e| >0.1 s':>16} {'peak |e| >0.3 s':>16}"
        f" {'rms >0.3 s':>12}",
    ]
    for axis, a in summary["axes"].items():
        unit, scale = units[axis]

        def show(value, scale=scale):
            return "-" if value is None else f"{value * scale:.4g}"

        rel = "-" if a["error_at_0.1s_relative"] is None else f"{100 * a['error_at_0.1s_relative']:.2f} %"
        lines.append(
            f"{axis:<6} {show(a['initial_error']):>10} {rel:>14} {show(a['peak_error_after_0.1s']):>16} "
            f"{show(a['peak_error_after_0.3s']):>16} {show(a['rms_error_after_0.3s']):>12}  {unit}"
        )
    lines.append(f"{'leg':<6} {'peak |F| kN':>12} {'peak |i| A':>12} {'peak |v| V':>12} {'stroke used':>12}")
    for leg, d in summary["legs"].items():
        lines.append(
            f"{leg:<6} {d['peak_force'] / 1e3:>12.4g} {d['peak_current']:>12.4g} {d['peak_voltage']:>12.4g} "
            f"{100 * d['stroke_used']:>11.1f}%"
        )
    if step := summary.get("step_response"):  # control.step_info of the response to the governed move
        r = step["response"]
        lines.append(
            f"step {step['axis']} (governed, bounded move): rise {1e3 * r['RiseTime']:.1f} ms, "
            f"settling {1e3 * r['SettlingTime']:.1f} ms (2 %), overshoot {r['Overshoot']:.3g} %"
        )
    for name, event in summary["events"].items():
        if event["periods"]:
            lines.append(f"{name.replace('_', ' ')}: from {event['first']:.4f} s, {event['time']:.4f} s in all")
    if summary["fault"]:
        f = summary["fault"]
        if f["parked"]:
            stop = f"at rest and parked at {f['parked_at']:.4f} s, {f['stop_duration']:.3f} s after it"
        else:
            stop = "UNVERIFIED: not seen at rest on trusted readings by the end of the run"
        trust = "" if f["trusted_throughout"] else " (readings were replaced during the stop)"
        lines.append(f"fault at {f['time']:.4f} s ({', '.join(f['status'])}): controlled stop, {stop}{trust}")
    elif summary.get("park"):
        lines.append("parked at the end" if summary["parked"] else "park UNVERIFIED: not at rest by the end of the run")
    return "\n".join(lines)


def _sensor_fault(text: str):
    parts = text.split(",")
    if len(parts) not in (3, 4):
        raise argparse.ArgumentTypeError(f"expected LEG,START,DURATION[,OFFSET], got {text!r}")
    if parts[0] not in ("1", "2", "3"):
        raise argparse.ArgumentTypeError(f"LEG must be 1, 2 or 3, got {parts[0]!r}")
    start, duration = number(parts[1]), positive(parts[2])
    if not 0 <= start <= MAX_SECONDS or duration > MAX_SECONDS:
        raise argparse.ArgumentTypeError(f"START must be 0 to {MAX_SECONDS:g} s, DURATION at most that, got {text!r}")
    value = number(parts[3]) if len(parts) == 4 else float("nan")
    return SensorFault(leg=int(parts[0]), start=start, duration=duration, value=value)
