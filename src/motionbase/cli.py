"""The ``motionbase`` command line (docs/conventions.md §7).

Exit 0 on success; exit 2 with one line on stderr, and no traceback, on bad input; exit 3 when
a run that had to end parked (after a fault, or with ``--park``) was not seen parked: the stop
is unverified (docs/safety.md).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from motionbase import __version__
from motionbase.params import ParameterError, Params, preset_names
from motionbase.platform import WorkspaceError

CSV_HEADER = "t,z,phi,theta,z_cmd,phi_cmd,theta_cmd,l1,l2,l3,F1,F2,F3,i1,i2,i3,v1,v2,v3"


EXIT_UNVERIFIED = 3  # a stop or park the loop could not verify


class UsageError(Exception):
    """Bad input at the command line: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # argparse's own errors: one line, exit 2
        raise UsageError(message)


def _params(args: argparse.Namespace) -> Params:
    if args.params is not None:
        return Params.from_toml(args.params)
    return Params.preset(args.preset)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``motionbase``: one subcommand per task."""
    parser = _Parser(prog="motionbase", description="Model-based control of a 3-DoF motion platform.")
    parser.add_argument("--version", action="version", version=f"motionbase {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="simulate the closed loop; write time series, summary and figures")
    _platform_arguments(sim)
    sim.add_argument(
        "--scenario",
        default="paper",
        choices=["paper", "step", "ramp", "sine"],
        help="the command: the paper's eq. 14, or a step, ramp or sine on --axis (default paper)",
    )
    sim.add_argument("--axis", default="z", choices=["z", "phi", "theta"], help="axis of step, ramp, sine (default z)")
    sim.add_argument(
        "--amplitude", type=_number, help="m for z, rad for phi, theta (step, ramp, sine; default 0.1 m, 10 deg)"
    )
    sim.add_argument("--frequency", type=_positive, default=1.0, help="rad/s (sine; default 1)")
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
        "--filter-hz", type=_positive, help="derivative-filter break frequency, Hz (default: the preset's, 100)"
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
    sim.add_argument("--duration", type=_positive, default=10.0, help="s (default 10)")
    sim.add_argument("--rate-hz", type=_positive, help="controller rate, Hz (default: the preset's, 10000)")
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
    sim.set_defaults(run=run_simulate)

    bode = sub.add_parser("bode", help="closed-loop frequency response and bandwidth (Fig. 5)")
    _platform_arguments(bode)
    bode.add_argument(
        "--filter-hz",
        type=_positive,
        nargs="+",
        default=[100.0, 200.0],
        help="derivative-filter break frequencies, Hz (default 100 200)",
    )
    bode.add_argument(
        "--at", type=_pose, default=(0.0, 0.0, 0.0), help="operating point z,phi,theta in m, rad, rad (default 0,0,0)"
    )
    bode.add_argument(
        "--workspace", action="store_true", help="also survey the workspace, computed torque vs PD (default off)"
    )
    bode.add_argument("--out", type=Path, required=True, help="output folder, created if missing (required)")
    bode.set_defaults(run=run_bode)

    batch = sub.add_parser("batch", help="the controller on many perturbed payloads: a case of sweep")
    _platform_arguments(batch)
    batch.add_argument("--runs", type=int, default=100, help="number of runs (default 100)")
    batch.add_argument("--duration", type=_positive, default=1.0, help="seconds per run (default 1)")
    batch.add_argument("--mass-spread", type=float, default=0.05, help="relative std of the payload mass (0.05)")
    batch.add_argument("--com-spread", type=float, default=0.02, help="std of the CoM position, m (0.02)")
    batch.add_argument("--start", default="on-trajectory", choices=["neutral", "on-trajectory"])
    batch.add_argument("--workers", type=int, help="threads (default: all cores)")
    batch.add_argument("--seed", type=int, default=0)
    batch.add_argument("--out", type=Path, required=True, help="output folder")
    batch.set_defaults(run=run_batch)
    _add_sweep_parser(sub)
    _add_view_parser(sub)
    _add_cue_parser(sub)
    return parser


def _add_sweep_parser(sub: Any) -> None:
    sweep = sub.add_parser("sweep", help="design sweeps and Monte Carlo from a sweep file, on all cores or on Dask")
    sweep.add_argument("file", type=Path, metavar="SWEEP.toml", help="the sweep file (docs/sweeps.md)")
    sweep.add_argument("--out", type=Path, required=True, help="output folder")
    sweep.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a Dask scheduler (default: local threads)")
    sweep.add_argument("--workers", type=int, help="local threads (default: all cores)")
    sweep.add_argument("--chunk", type=int, help="runs per task (default: about 0.5 s of work per task)")
    sweep.add_argument("--resume", action="store_true", help="keep the finished runs of an interrupted sweep in --out")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.set_defaults(run=run_sweep)


def run_sweep(args: argparse.Namespace) -> None:
    """``motionbase sweep``: runs.parquet, runs.csv, sweep.png and sweep.json in --out."""
    from motionbase import sweep

    sweep.command(args)


def _add_cue_parser(sub: Any) -> None:
    from motionbase import cue_cli

    cue_cli.add_parser(sub, _platform_arguments, _positive)


def _add_view_parser(sub: Any) -> None:
    from motionbase import view

    view.add_parser(sub, _positive)


def _platform_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--preset", default="paper", help=f"a shipped platform: {', '.join(preset_names())} (default paper)"
    )
    source.add_argument(
        "--params", type=Path, help="a platform TOML file; it may extend a preset (default: the --preset's)"
    )


def _sensor_fault(text: str):
    from motionbase.simulate import SensorFault

    parts = text.split(",")
    if len(parts) not in (3, 4):
        raise argparse.ArgumentTypeError(f"expected LEG,START,DURATION[,OFFSET], got {text!r}")
    if parts[0] not in ("1", "2", "3"):
        raise argparse.ArgumentTypeError(f"LEG must be 1, 2 or 3, got {parts[0]!r}")
    start, duration = _number(parts[1]), _positive(parts[2])
    value = _number(parts[3]) if len(parts) == 4 else float("nan")
    return SensorFault(leg=int(parts[0]), start=start, duration=duration, value=value)


def _pose(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected z,phi,theta (three numbers), got {text!r}")
    return tuple(_number(part) for part in parts)  # type: ignore[return-value]


def _output_folder(out: Path) -> Path:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"cannot create {out}: {error.strerror}") from None
    return out


def _write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder."""
    import os

    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(text, encoding="utf-8")
    os.replace(partial, path)


def write_timeseries(result: Any, path: Path) -> None:
    """The closed-loop run's ``timeseries.csv`` (``CSV_HEADER``), at ``[simulation] record_hz``."""
    every = max(1, int(round(result.params.control.rate_hz / result.params.simulation.record_hz)))
    table = np.column_stack([result.t, result.x, result.x_cmd, result.l, result.F_a, result.i, result.v])[::every]
    np.savetxt(path, table, delimiter=",", header=CSV_HEADER, comments="", fmt="%.10g")


def run_simulate(args: argparse.Namespace) -> int:
    """``motionbase simulate``: write timeseries.csv, summary.json and the figures; print the summary."""
    from motionbase import plots
    from motionbase.simulate import simulate

    params = _params(args)
    options: dict[str, Any] = {}
    if args.scenario != "paper":
        options = {"axis": args.axis, "amplitude": args.amplitude, "frequency": args.frequency}
    result = simulate(
        params,
        args.scenario,
        space=args.space,
        controller=args.controller,
        filter_hz=args.filter_hz,
        derivatives=args.derivatives,
        start=args.start,
        duration=args.duration,
        rate_hz=args.rate_hz,
        park=args.park,
        sensor_faults=args.sensor_fault,
        stop_on_fault=not args.no_stop,
        **options,
    )
    out = _output_folder(args.out)
    write_timeseries(result, out / "timeseries.csv")
    summary = result.summary()
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    _write_atomic(out / "params.toml", result.params.to_toml())  # the run's platform: `view` reads it
    plots.response_figure(result, out / "fig3_response.png")
    plots.error_figure(result, out / "fig4_error.png")
    print(format_summary(summary))
    print(f"wrote {out}/timeseries.csv, summary.json, params.toml, fig3_response.png, fig4_error.png")
    if stop_unverified(summary):
        print("motionbase: the platform was not verified parked (exit 3; docs/safety.md)", file=sys.stderr)
        return EXIT_UNVERIFIED
    return 0


def format_summary(summary: dict[str, Any]) -> str:
    """A table of the summary for the terminal."""
    units = {"z": ("mm", 1e3), "phi": ("deg", np.degrees(1.0)), "theta": ("deg", np.degrees(1.0))}
    lines = [
        f"{summary['scenario']}, {summary['controller']}, derivatives: {summary['derivatives']}, "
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


def stop_unverified(summary: dict[str, Any]) -> bool:
    """A run that had to end parked (after a fault, or asked to) and was not seen parked."""
    return bool((summary["fault"] or summary.get("park")) and not summary["parked"])


def run_bode(args: argparse.Namespace) -> None:
    """``motionbase bode``: write bode.csv and bode.png, print the bandwidth table."""
    from motionbase import frequency, plots
    from motionbase.platform import Platform

    params = _params(args)
    Platform(params).forward_kinematics(Platform(params).leg_lengths(np.array(args.at)))  # reachable?
    out = _output_folder(args.out)
    rows, curves = frequency.bode(params, args.filter_hz, at=args.at)
    with open(out / "bode.csv", "w") as csv:
        csv.write("filter_hz,axis,source,omega,mag_db,phase_deg\n")
        for (f, axis, source), (w, mag, phase) in curves.items():
            if source == "sampled":
                continue  # bode.csv holds the closed form and the measurement (docs/conventions.md §7)
            for values in zip(w, mag, phase):
                csv.write(f"{f:g},{axis},{source},{values[0]:.10g},{values[1]:.10g},{values[2]:.10g}\n")
    plots.bode_figure(curves, args.filter_hz, out / "bode.png")
    print(f"operating point z, φ, θ = {args.at}")
    print(
        f"{'filter':>8} {'axis':>6} {'model BW':>10} {'sampled BW':>11} {'measured BW':>12} {'model peak':>11}"
        f" {'measured peak':>14}"
    )
    for r in rows:
        print(
            f"{r.filter_hz:>6g} Hz {r.axis:>6} {r.model_bandwidth:>6.0f} r/s {r.sampled_bandwidth:>7.0f} r/s "
            f"{r.measured_bandwidth:>8.0f} r/s {r.model_peak_db:>8.2f} dB {r.measured_peak_db:>11.2f} dB"
        )
    written = ["bode.csv", "bode.png"]
    if args.workspace:
        survey = frequency.workspace_survey(params.replace(**{"control.filter_hz": args.filter_hz[0]}))
        with open(out / "workspace.csv", "w") as csv:
            csv.write("controller,point,axis,bandwidth,peak_db\n")
            for row in survey:
                csv.write(
                    f"{row['controller']},{row['point']},{row['axis']},{row['bandwidth']:.6g},{row['peak_db']:.6g}\n"
                )
        plots.workspace_figure(survey, out / "workspace.png")
        print(f"across the workspace ({len(frequency.WORKSPACE_POINTS)} points, filter {args.filter_hz[0]:g} Hz):")
        for controller in dict.fromkeys(row["controller"] for row in survey):
            bw = [row["bandwidth"] for row in survey if row["controller"] == controller]
            peak = [row["peak_db"] for row in survey if row["controller"] == controller]
            print(
                f"  {controller:<16} bandwidth {min(bw):.0f}-{max(bw):.0f} rad/s "
                f"(spread {100 * (max(bw) / min(bw) - 1):.1f} %), "
                f"peak gain {min(peak):.2f} to {max(peak):.2f} dB"
            )
        written += ["workspace.csv", "workspace.png"]
    print(f"wrote {', '.join(f'{out}/{name}' for name in written)}")


def run_batch(args: argparse.Namespace) -> None:
    """``motionbase batch``: the sweep ``sweep.payload_batch``; runs.parquet, runs.csv, sweep.png in --out."""
    from motionbase import sweep

    params = _params(args)
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    batch = sweep.payload_batch(
        params,
        args.runs,
        mass_spread=args.mass_spread,
        com_spread=args.com_spread,
        duration=args.duration,
        start=args.start,
        seed=args.seed,
    )
    frame, outcome, written = sweep.run_into(batch, _output_folder(args.out), workers=args.workers)
    print(
        f"{len(frame)} runs of {args.duration:g} s, payload mass ±{100 * args.mass_spread:g} %, "
        f"CoM ±{args.com_spread:g} m:"
    )
    for axis, unit, scale in (("z", "mm", 1e3), ("phi", "deg", np.degrees(1.0)), ("theta", "deg", np.degrees(1.0))):
        peaks = scale * frame[f"{axis}.peak_error_after_0.1s"].to_numpy()
        print(f"  peak |e| after 0.1 s, {axis:<5}: median {np.nanmedian(peaks):.4g}, max {np.nanmax(peaks):.4g} {unit}")
    print(f"wrote {', '.join(str(p) for p in written)}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        status = args.run(args)
    except (UsageError, ParameterError, WorkspaceError, ValueError, TypeError, OSError) as error:
        print(f"motionbase: error: {error}", file=sys.stderr)
        return 2
    return status or 0


if __name__ == "__main__":
    sys.exit(main())
