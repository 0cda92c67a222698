"""``motionbase sweep``: design sweeps and Monte Carlo from a sweep file, on threads or on Dask."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from motionbase.apps.cli.common import park_verdict, row_stop_problem
from motionbase.outputs import sweep_files
from motionbase.studies import sweep


def add_parser(sub: Any) -> None:
    """Register ``motionbase sweep`` on the subcommands ``sub``."""
    command = sub.add_parser("sweep", help="design sweeps and Monte Carlo from a sweep file, on all cores or on Dask")
    command.add_argument("file", type=Path, metavar="SWEEP.toml", help="the sweep file (docs/sweeps.md)")
    command.add_argument("--out", type=Path, required=True, help="output folder")
    command.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a Dask scheduler (default: local threads)")
    command.add_argument("--workers", type=int, help="local threads (default: all cores)")
    command.add_argument("--chunk", type=int, help="runs per task (default: about 0.5 s of work per task)")
    command.add_argument(
        "--resume", action="store_true", help="keep the finished runs of an interrupted sweep in --out"
    )
    command.add_argument("--no-progress", action="store_true", help="no progress bar")
    command.set_defaults(run=run)


def run(args: Any) -> int:
    """``motionbase sweep FILE --out DIR``: run, write the table and the figures, print the spread.

    Exit 3 as ``simulate``'s when a run's stop or park was not verified. Not staged
    (``outputs.staging.staged``): the log of finished runs must be in --out as they finish, for
    ``--resume`` after a kill; each output replaces its predecessor atomically.
    """
    for name in ("workers", "chunk"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise sweep.SweepError(f"--{name} must be >= 1, got {value}")
    study = sweep.load(args.file)
    scheduler = None
    if args.scheduler is not None:
        scheduler = sweep.connect(args.scheduler)
    try:
        frame, outcome, written = sweep_files.run_into(
            study,
            args.out,
            resume=args.resume,
            scheduler=scheduler,
            workers=args.workers,
            chunk=args.chunk,
            progress=not args.no_progress,
        )
    finally:
        if scheduler is not None:
            scheduler.close()
    print(report(frame, study, outcome))
    print(f"wrote {', '.join(str(p) for p in written)}")
    return park_verdict({f"sweep run {row['run']}": row_stop_problem(row) for row in frame.to_dict("records")})


def report(frame: Any, study: sweep.Sweep, outcome: sweep.Outcome) -> str:
    """A few lines for the terminal: how the sweep ran, and the spread of the plotted figures of merit."""
    failed = int((frame["error"] != "").sum())
    lines = [
        f"{study.runs} runs ({len(outcome.rows)} now, {study.runs - len(outcome.rows)} resumed), {failed} failed; "
        f"{outcome.engine} on {outcome.slots} slot(s), {outcome.tasks} tasks of {outcome.chunk} run(s), "
        f"{outcome.wall:.2f} s wall, overhead {100 * outcome.overhead:.1f} %"
    ]
    ok = frame[frame["error"] == ""]
    for metric in study.plot or study.metric_names[:4]:
        shown, scale = sweep_files.unit(metric)
        values = scale * ok[metric].to_numpy()
        values = values[np.isfinite(values)]
        if values.size:
            lines.append(
                f"  {metric:<32} min {values.min():.4g}  median {np.median(values):.4g}  max {values.max():.4g} {shown}"
            )
    if failed:
        first = frame[frame["error"] != ""].iloc[0]
        lines.append(f"  run {int(first['run'])} failed: {first['error']}")
    return "\n".join(lines)
