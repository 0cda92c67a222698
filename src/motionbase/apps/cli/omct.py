"""``motionbase omct``: the objective motion cueing test of the whole chain, omct.csv, omct.png and summary.json."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from motionbase.apps.cli.common import params_of, park_verdict, platform_arguments, provenance, stop_problem
from motionbase.outputs import omct_files
from motionbase.outputs.staging import staged
from motionbase.studies import omct
from motionbase.studies.cueing import REALTIME_CUEINGS
from motionbase.studies.washout import Washout


def add_parser(sub: Any) -> None:
    """Register ``motionbase omct`` on the subcommands ``sub``."""
    parser = sub.add_parser(
        "omct",
        help="objective motion cueing test (ICAO 9625): gain and phase of cueing, governor, controller and plant",
    )
    platform_arguments(parser, default="realistic")
    parser.add_argument(
        "--cueing",
        choices=REALTIME_CUEINGS,
        default="washout",
        help="the cueing algorithm: washout (default) or mpc (model-predictive, the vehicle's future held, as live)",
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder, created if missing (required)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``motionbase omct``: run the tests, write the folder, print the table at 1 rad/s; exit 3 as ``simulate``."""
    params = params_of(args)
    Washout.from_params(params)  # a bad [cueing] table fails before any work
    result = omct.omct(params, cueing=args.cueing, progress=True)
    with staged(args.out) as stage:  # all the outputs, or none
        written = omct_files.write_outputs(result, stage.stage, provenance(args))
    print(omct_files.format_table(result))
    print(f"wrote {', '.join(f'{args.out}/{name}' for name in written)}")
    return park_verdict(
        {f"omct {r.input} at {r.omega:.4g} rad/s": stop_problem({"fault": r.fault}) for r in result.runs.values()}
    )
