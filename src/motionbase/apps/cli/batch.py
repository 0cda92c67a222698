"""``motionbase batch``: the controller on many perturbed payloads, a case of ``motionbase sweep``."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from motionbase.apps.cli.common import (
    UsageError,
    params_of,
    park_verdict,
    platform_arguments,
    positive,
    row_stop_problem,
)
from motionbase.core import guards
from motionbase.outputs import sweep_files
from motionbase.outputs.staging import staged
from motionbase.studies import sweep


def add_parser(sub: Any) -> None:
    """Register ``motionbase batch`` on the subcommands ``sub``."""
    batch = sub.add_parser("batch", help="the controller on many perturbed payloads: a case of sweep")
    platform_arguments(batch)
    batch.add_argument("--runs", type=int, default=100, help="number of runs (default 100)")
    batch.add_argument("--duration", type=positive, default=1.0, help="seconds per run (default 1)")
    batch.add_argument("--mass-spread", type=float, default=0.05, help="relative std of the payload mass (0.05)")
    batch.add_argument("--com-spread", type=float, default=0.02, help="std of the CoM position, m (0.02)")
    batch.add_argument("--start", default="on-trajectory", choices=["neutral", "on-trajectory"])
    batch.add_argument("--workers", type=int, help="threads (default: all cores)")
    batch.add_argument("--seed", type=int, default=0)
    batch.add_argument("--out", type=Path, required=True, help="output folder")
    batch.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``motionbase batch``: the sweep ``sweep.payload_batch``; runs.parquet, runs.csv, sweep.png in --out.

    Exit 3 as ``simulate``'s when a run's stop or park was not verified.
    """
    params = params_of(args)
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if not 1 <= args.runs <= sweep.MAX_RUNS:  # more is a sweep on a cluster (motionbase sweep --scheduler)
        raise UsageError(f"--runs must be 1 to {sweep.MAX_RUNS:,}, got {args.runs}")
    for option, spread, most in (("--mass-spread", args.mass_spread, 10.0), ("--com-spread", args.com_spread, 1.0)):
        if not (math.isfinite(spread) and 0 <= spread <= most):
            raise UsageError(f"{option} must be 0 to {most:g}, got {spread:g}")
    if not 0 <= args.seed < 2**63:
        raise UsageError(f"--seed must be 0 to 2^63 - 1, got {args.seed}")
    periods = args.duration * params.control.rate_hz
    if not 1 <= periods < guards.MAX_PERIODS:
        raise UsageError(f"--duration {args.duration:g}: {periods:.3g} control periods per run (1 to 2^53)")
    clipped = math.erfc(0.5 / (args.mass_spread * math.sqrt(2))) if args.mass_spread > 0 else 0.0
    if clipped > 0.01:  # the mass factor N(1, spread) is clipped to 0.5-1.5 (sweep.payload_batch)
        print(
            f"motionbase: warning: --mass-spread {args.mass_spread:g}: the mass factor is clipped to 0.5-1.5, "
            f"about {100 * clipped:.0f} % of the runs get 0.5 or 1.5 times the mass",
            file=sys.stderr,
        )
    batch = sweep.payload_batch(
        params,
        args.runs,
        mass_spread=args.mass_spread,
        com_spread=args.com_spread,
        duration=args.duration,
        start=args.start,
        seed=args.seed,
    )
    with staged(args.out) as out:
        frame, outcome, written = sweep_files.run_into(batch, out.stage, workers=args.workers)
        lines = [
            f"{len(frame)} runs of {args.duration:g} s, payload mass ±{100 * args.mass_spread:g} %, "
            f"CoM ±{args.com_spread:g} m:"
        ]
        for axis, unit, scale in (("z", "mm", 1e3), ("phi", "deg", np.degrees(1.0)), ("theta", "deg", np.degrees(1.0))):
            peaks = scale * frame[f"{axis}.peak_error_after_0.1s"].to_numpy(dtype=float, na_value=np.nan)
            if np.isfinite(peaks).any():
                lines.append(
                    f"  peak |e| after 0.1 s, {axis:<5}: median {np.nanmedian(peaks):.4g}, "
                    f"max {np.nanmax(peaks):.4g} {unit}"
                )
            else:
                lines.append(f"  peak |e| after 0.1 s, {axis:<5}: - (no run reached 0.1 s, or every run failed)")
    print("\n".join(lines))
    print(f"wrote {', '.join(str(args.out / p.name) for p in written)}")
    return park_verdict({f"batch run {row['run']}": row_stop_problem(row) for row in frame.to_dict("records")})
