"""``motionbase bode``: the closed loop's frequency response (Fig. 5), bode.csv and bode.png."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from motionbase.apps.cli.common import UsageError, params_of, platform_arguments, pose, positive, with_options
from motionbase.core.axes import POSE_NAMES
from motionbase.core.platform import Platform
from motionbase.outputs import plots
from motionbase.outputs.staging import staged
from motionbase.studies import frequency


def add_parser(sub: Any) -> None:
    """Register ``motionbase bode`` on the subcommands ``sub``."""
    bode = sub.add_parser("bode", help="closed-loop frequency response and bandwidth (Fig. 5)")
    platform_arguments(bode)
    bode.add_argument(
        "--filter-hz",
        type=positive,
        nargs="+",
        default=[100.0, 200.0],
        help="derivative-filter break frequencies, Hz (default 100 200)",
    )
    bode.add_argument(
        "--at", type=pose, default=(0.0, 0.0, 0.0), help="operating point z,phi,theta in m, rad, rad (default 0,0,0)"
    )
    bode.add_argument(
        "--workspace", action="store_true", help="also survey the workspace, computed torque vs PD (default off)"
    )
    bode.add_argument(
        "--hz", action="store_true", help="frequencies in Hz in bode.csv, the figure and the table (default rad/s)"
    )
    bode.add_argument("--out", type=Path, required=True, help="output folder, created if missing (required)")
    bode.set_defaults(run=run)


def run(args: argparse.Namespace) -> None:
    """``motionbase bode``: write bode.csv and bode.png, print the bandwidth table."""
    params = params_of(args)
    for f in args.filter_hz:
        with_options(params, {"--filter-hz": f})
    try:
        frequency.check_pose(params, args.at, "--at")  # outside the workspace a bandwidth is not one
    except ValueError as error:
        raise UsageError(str(error)) from None
    Platform(params).forward_kinematics(Platform(params).leg_lengths(np.array(args.at)))  # reachable?
    result = frequency.bode(params, args.filter_hz, at=args.at, progress=True)
    rows, curves = result
    mimo = getattr(result, "mimo", {})  # the 3×3 responses (a bare (rows, curves) pair has none)
    couplings = {  # every gain and phase of the 3×3 responses: the linearization and the measurement
        (f, output, command, source): frequency.entry(system, i, j)
        for (f, source), system in mimo.items()
        if source in ("linear", "simulation")
        for i, output in enumerate(POSE_NAMES)
        for j, command in enumerate(POSE_NAMES)
    }
    survey = []
    if args.workspace:  # at poses inside the file's [workspace]
        survey = frequency.workspace_survey(params.replace(**{"control.filter_hz": args.filter_hz[0]}), progress=True)
    per, unit = (1 / (2 * np.pi), "Hz") if args.hz else (1.0, "r/s")  # --hz: frequencies in Hz

    def bode_csv(path: Path) -> None:
        with open(path, "w") as csv:
            csv.write(f"filter_hz,axis,source,{'frequency_hz' if args.hz else 'omega'},mag_db,phase_deg\n")
            for (f, axis, source), (w, mag, phase) in curves.items():  # every curve of bode.png
                for values in zip(w * per, mag, phase):
                    csv.write(f"{f:g},{axis},{source},{values[0]:.10g},{values[1]:.10g},{values[2]:.10g}\n")

    def coupling_csv(path: Path) -> None:
        with open(path, "w") as csv:
            csv.write(f"filter_hz,output,input,source,{'frequency_hz' if args.hz else 'omega'},mag_db,phase_deg\n")
            for (f, output, command, source), (w, mag, phase) in couplings.items():
                for values in zip(w * per, mag, phase):
                    csv.write(
                        f"{f:g},{output},{command}_cmd,{source},{values[0]:.10g},{values[1]:.10g},{values[2]:.10g}\n"
                    )

    def workspace_csv(path: Path) -> None:
        with open(path, "w") as csv:
            csv.write(
                "controller,point,axis,bandwidth,peak_db,predicted_bandwidth,predicted_at_harmonics,coupling,"
                "coupling_output,coupling_omega,coupling_gain\n"
            )
            for row in survey:
                csv.write(
                    f"{row['controller']},{row['point']},{row['axis']},{row['bandwidth']:.6g},{row['peak_db']:.6g},"
                    f"{row['predicted_bandwidth']:.6g},{row['predicted_at_harmonics']:.6g},{row['coupling']:.6g},"
                    f"{row['coupling_output']},"
                    f"{row['coupling_omega']:.6g},{row['coupling_gain']:.6g}\n"
                )

    lines = [
        f"operating point z, φ, θ = {args.at}",
        f"{'filter':>8} {'axis':>6} {'model BW':>10} {'sampled BW':>11} {'linear BW':>10} {'measured BW':>12}"
        f" {'model peak':>11} {'measured peak':>14}",
    ]
    for r in rows:
        lines.append(
            f"{r.filter_hz:>6g} Hz {r.axis:>6} {r.model_bandwidth * per:>6.0f} {unit} "
            f"{r.sampled_bandwidth * per:>7.0f} {unit} {r.linear_bandwidth * per:>6.0f} {unit} "
            f"{r.measured_bandwidth * per:>8.0f} {unit} {r.model_peak_db:>8.2f} dB {r.measured_peak_db:>11.2f} dB"
        )
    scale = frequency.coupling_scale(params)
    for f in (f for f in args.filter_hz if (f, "simulation") in mimo):
        top = frequency.cross_couplings(mimo[(f, "simulation")], scale)[0]
        lines.append(
            f"{f:>6g} Hz largest cross-coupling (measured): {top['input']}_cmd -> {top['output']}, "
            f"{top['gain']:.3g} at {top['omega'] * per:.0f} {unit} ({100 * top['relative']:.3g} % of range per range)"
        )
    written = ["bode.csv", "coupling.csv", "bode.png"]
    with staged(args.out) as out:
        out.write("bode.csv", bode_csv)
        out.write("coupling.csv", coupling_csv)
        out.write(
            "bode.png",
            lambda path: plots.bode_figure(curves, args.filter_hz, path, hz=args.hz, couplings=couplings or None),
        )
        if args.workspace:
            out.write("workspace.csv", workspace_csv)
            out.write("workspace.png", lambda path: plots.workspace_figure(survey, path))
            points = len({row["point"] for row in survey})
            lines.append(f"across the workspace ({points} points, filter {args.filter_hz[0]:g} Hz):")
            for controller in dict.fromkeys(row["controller"] for row in survey):
                bw = [row["bandwidth"] for row in survey if row["controller"] == controller]
                peak = [row["peak_db"] for row in survey if row["controller"] == controller]
                lines.append(
                    f"  {controller:<16} bandwidth {min(bw):.0f}-{max(bw):.0f} rad/s "
                    f"(spread {100 * (max(bw) / min(bw) - 1):.1f} %), "
                    f"peak gain {min(peak):.2f} to {max(peak):.2f} dB"
                )
            written += ["workspace.csv", "workspace.png"]
    print("\n".join(lines))
    print(f"wrote {', '.join(f'{args.out}/{name}' for name in written)}")
