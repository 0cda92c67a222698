"""The ``motionbase`` command line (SPEC §7).

Exit 0 on success; exit 2 with one line on stderr, and no traceback, on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from motionbase.params import ParameterError, Params, preset_names
from motionbase.platform import WorkspaceError

CSV_HEADER = "t,z,phi,theta,z_cmd,phi_cmd,theta_cmd,l1,l2,l3,F1,F2,F3,i1,i2,i3,v1,v2,v3"


class UsageError(Exception):
    """Bad input at the command line: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own errors: one line, exit 2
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
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="simulate the closed loop; write time series, summary and figures")
    source = sim.add_mutually_exclusive_group()
    source.add_argument("--preset", default="paper", help=f"a shipped platform ({', '.join(preset_names())})")
    source.add_argument("--params", type=Path, help="a platform TOML file")
    sim.add_argument("--scenario", default="paper", choices=["paper", "step", "ramp", "sine"])
    sim.add_argument("--axis", default="z", choices=["z", "phi", "theta"], help="axis of step, ramp, sine")
    sim.add_argument("--amplitude", type=_number, help="m or rad (step, ramp, sine)")
    sim.add_argument("--frequency", type=_positive, default=1.0, help="rad/s (sine)")
    sim.add_argument("--space", choices=["operational", "joint"], help="where the loop closes (Fig. 2)")
    sim.add_argument("--controller", default="computed-torque", choices=["computed-torque", "pd"])
    sim.add_argument("--filter-hz", type=_positive, help="derivative-filter break frequency (default: the preset's)")
    sim.add_argument("--derivatives", default="filter", choices=["filter", "exact"])
    sim.add_argument("--start", default="neutral", choices=["neutral", "on-trajectory"])
    sim.add_argument("--duration", type=_positive, default=10.0, help="seconds (default 10)")
    sim.add_argument("--rate-hz", type=_positive, help="controller rate (default: the preset's)")
    sim.add_argument("--out", type=Path, required=True, help="output folder")
    sim.set_defaults(run=run_simulate)
    return parser


def run_simulate(args: argparse.Namespace) -> None:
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
        **options,
    )
    out: Path = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"cannot create {out}: {error.strerror}") from None
    every = max(1, int(round(result.params.control.rate_hz / result.params.simulation.record_hz)))
    table = np.column_stack([result.t, result.x, result.x_cmd, result.l, result.F_a, result.i, result.v])[::every]
    np.savetxt(out / "timeseries.csv", table, delimiter=",", header=CSV_HEADER, comments="", fmt="%.10g")
    summary = result.summary()
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    plots.response_figure(result, out / "fig3_response.png")
    plots.error_figure(result, out / "fig4_error.png")
    print(format_summary(summary))
    print(f"wrote {out}/timeseries.csv, summary.json, fig3_response.png, fig4_error.png")


def format_summary(summary: dict[str, Any]) -> str:
    """A table of the summary for the terminal."""
    units = {"z": ("mm", 1e3), "phi": ("deg", np.degrees(1.0)), "theta": ("deg", np.degrees(1.0))}
    lines = [
        f"{summary['scenario']}, {summary['controller']}, derivatives: {summary['derivatives']}, "
        f"filter {summary['filter_hz']:g} Hz, control {summary['rate_hz']:g} Hz, {summary['duration']:g} s",
        f"{'axis':<6} {'e(0)':>10} {'e(0.1 s)/e(0)':>14} {'peak |e| >0.1 s':>16} {'peak |e| >0.3 s':>16} {'rms >0.3 s':>12}",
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
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        args.run(args)
    except (UsageError, ParameterError, WorkspaceError, ValueError, TypeError, OSError) as error:
        print(f"motionbase: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
