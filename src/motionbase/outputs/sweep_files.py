"""A sweep's folder: the table (``runs.parquet``, ``runs.csv``), the figure, ``sweep.json``, the log for ``--resume``.

:func:`run_into` runs a sweep (:mod:`motionbase.studies.sweep`) into a folder: the rows of
finished chunks are appended to ``runs.partial.jsonl`` as they arrive, so an interrupted sweep
loses at most the chunks in flight, and the table, the figure and ``sweep.json`` are each
written whole or not at all (:func:`~motionbase.outputs.staging.write_atomic`). :func:`read_table`
reads either table back to the same bits (docs/sweeps.md).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from motionbase.core import files
from motionbase.outputs.staging import write_atomic
from motionbase.studies.sweep import UNITLESS, Outcome, Sweep, SweepError, column_unit, execute, table

TABLE = "runs"  # runs.parquet, runs.csv
PARTIAL = "runs.partial.jsonl"  # rows of finished chunks, for --resume


def _jsonable(value: Any) -> Any:
    """A row's numpy scalar (a resumed table's) as JSON."""
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def write_table(frame, out: Path) -> list[Path]:
    """``runs.parquet`` and ``runs.csv`` in ``out``, each written atomically.

    The CSV's header names each column's SI unit as ``timeseries.csv`` does (``payload.mass [kg]``,
    ``-`` for a pure number; ``run``, ``seed`` and ``error`` without); the parquet's columns are
    the plain names, their units in the frame's ``attrs["units"]``. :func:`read_table` reads
    either to the plain names and the same bits.
    """
    units = {column: column_unit(column) for column in frame.columns if column not in UNITLESS}
    frame = frame.copy()
    frame.attrs["units"] = units
    labelled = frame.rename(columns={column: f"{column} [{unit}]" for column, unit in units.items()})
    written = [out / f"{TABLE}.parquet", out / f"{TABLE}.csv"]
    write_atomic(written[0], lambda path: frame.to_parquet(path, index=False))
    # shortest round-trip reprs: the CSV reads back to the same bits
    write_atomic(written[1], lambda path: labelled.to_csv(path, index=False, float_format=None, na_rep="nan"))
    return written


def read_table(path: str | Path):
    """A sweep's table (``runs.parquet`` or ``runs.csv``, or the folder holding them) as a DataFrame.

    The columns are the plain names, their SI units in ``attrs["units"]`` (a CSV's header without
    units, from before they were written, reads too).
    """
    import pandas as pd

    path = Path(path)
    if path.is_dir():
        path = path / f"{TABLE}.parquet"
    if path.suffix != ".csv":
        frame = pd.read_parquet(path)
        frame.attrs["units"] = {c: column_unit(c) for c in frame.columns if c not in UNITLESS}
        return frame
    frame = pd.read_csv(path, dtype={"error": "string"}, keep_default_na=False)
    names, units = [], {}
    for label in frame.columns:
        match = re.fullmatch(r"(.+?) \[([^\[\]]*)\]", str(label))
        name = match.group(1) if match else str(label)
        names.append(name)
        if name not in UNITLESS:
            units[name] = match.group(2) if match else column_unit(name)
    frame.columns = pd.Index(names)
    for column in frame.columns:
        if column not in UNITLESS:
            frame[column] = frame[column].astype(np.float64)
    frame["error"] = frame["error"].fillna("").astype("string")
    frame.attrs["units"] = units
    return frame


# -- a sweep into a folder, with resume --------------------------------------------------------


def run_into(
    sweep: Sweep,
    out: str | Path,
    *,
    resume: bool = False,
    scheduler: Any = None,
    workers: int | None = None,
    chunk: int | None = None,
    progress: bool = True,
    figures: bool = True,
) -> tuple[Any, Outcome, list[Path]]:
    """Run a sweep into ``out``: the table, the figures and ``sweep.json``; resume a partial one.

    Finished chunks are appended to ``runs.partial.jsonl`` as they arrive, so an interrupted
    sweep loses at most the chunks in flight; ``resume=True`` keeps the rows found there (the
    sweep must be the same: its fingerprint is checked) and runs only the others.

    Returns
    -------
    frame : pandas.DataFrame
        The table.
    outcome : Outcome
        How the runs of this call went (the resumed rows are not in it).
    written : list of Path
        The files written.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError(f"{out}: exists and is not a folder")
    partial, tag = out / PARTIAL, sweep.fingerprint()
    done: dict[int, dict[str, Any]] = {}
    if resume:  # read (and refuse) before anything in the folder changes
        done = _read_partial(partial, tag, sweep)
        if not done and (out / f"{TABLE}.parquet").exists():
            done = _rows_of_table(out / f"{TABLE}.parquet", out / "sweep.json", tag, sweep)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SweepError(f"cannot create {out}: {error.strerror}") from None
    # the log of finished runs is opened when the first chunk finishes: a sweep that fails before
    # leaves the folder as it was (a finished one unchanged, a new one not there)
    log: Any = None
    had_log = partial.exists()

    def save(rows: list[dict[str, Any]]) -> None:
        nonlocal log
        if log is None:
            append = bool(done) and partial.exists()
            log = open(partial, "a" if append else "w", encoding="utf-8")
            if not append:
                log.write(json.dumps({"fingerprint": tag}) + "\n")
                log.writelines(json.dumps(row, default=_jsonable) + "\n" for row in done.values())
        log.write("".join(json.dumps(row, default=_jsonable) + "\n" for row in rows))
        log.flush()

    todo = [k for k in range(sweep.runs) if k not in done]
    try:
        outcome = execute(
            sweep,
            todo,
            scheduler=scheduler,
            workers=workers,
            chunk=chunk,
            progress=progress,
            on_chunk=save,
            resumed=len(done),
        )
    except BaseException:
        if log is None and not had_log and created:
            shutil.rmtree(out, ignore_errors=True)  # nothing ran: no folder
        raise
    finally:
        if log is not None:
            log.close()
    frame = table(sweep, {**done, **outcome.rows})
    written = write_table(frame, out)
    if figures:
        written.append(figure(frame, sweep, out / "sweep.png"))
    info = {
        "source": sweep.source,
        "fingerprint": tag,
        "runs": sweep.runs,
        "resumed": len(done),
        "failed": int((frame["error"] != "").sum()),
        "engine": outcome.engine,
        "slots": outcome.slots,
        "tasks": outcome.tasks,
        "chunk": outcome.chunk,
        "wall_s": outcome.wall,
        "overhead": outcome.overhead,
        "scenario": sweep.scenario,
        "grid": [dataclasses.asdict(a) for a in sweep.grid],
        "random": [dataclasses.asdict(a) for a in sweep.random],
        "seed": sweep.seed,
        "samples": sweep.samples,
        "metrics": list(sweep.metric_names),
        "base": sweep.base.to_toml(),
    }
    write_atomic(out / "sweep.json", json.dumps(info, indent=2, default=str) + "\n")
    written.append(out / "sweep.json")
    partial.unlink(missing_ok=True)
    return frame, outcome, written


def _read_partial(partial: Path, tag: str, sweep: Sweep) -> dict[int, dict[str, Any]]:
    if not partial.exists():
        return {}
    try:
        lines = files.read_text(partial, 1 << 30).splitlines()
    except OSError as error:
        raise SweepError(f"{partial}: cannot read: {error.strerror or error}") from None
    try:
        head = json.loads(lines[0]) if lines else {}
    except (ValueError, RecursionError):
        head = {}
    if not isinstance(head, dict) or head.get("fingerprint") != tag:
        raise SweepError(f"{partial}: the partial results are of another sweep; run without --resume to start over")
    rows: dict[int, dict[str, Any]] = {}
    wanted = {"run", "error", *sweep.columns, *sweep.metric_names}
    for number, line in enumerate(lines[1:], 2):
        try:
            row = json.loads(line)
        except (ValueError, RecursionError):
            if number == len(lines):  # the line being written when the sweep stopped
                continue
            raise SweepError(f"{partial}: line {number}: not a JSON row; run without --resume to start over") from None
        run = row.get("run") if isinstance(row, dict) else None
        if (
            not isinstance(row, dict)
            or isinstance(run, bool)
            or not isinstance(run, int)
            or not 0 <= run < sweep.runs
            or not wanted <= set(row)
        ):
            raise SweepError(
                f"{partial}: line {number}: not a row of this sweep (run, its columns, error); "
                "run without --resume to start over"
            )
        rows[run] = row
    return rows


def _rows_of_table(path: Path, info: Path, tag: str, sweep: Sweep) -> dict[int, dict[str, Any]]:
    """A finished sweep's rows, if the folder holds this sweep (resume of a finished sweep: nothing to do)."""
    try:
        same = json.loads(info.read_text())["fingerprint"] == tag
    except (OSError, KeyError, json.JSONDecodeError):
        same = False
    if not same:
        raise SweepError(f"{path}: the table is of another sweep; run without --resume to start over")
    frame = read_table(path)
    return {int(row["run"]): row for row in frame.to_dict("records")}


# -- figures ----------------------------------------------------------------------------------


def unit(name: str) -> tuple[str, float]:
    """The unit a figure of merit or a parameter is shown in, and the factor from SI."""
    if name.startswith(("z.", "max_fk")) and "relative" not in name:
        return "mm", 1e3
    if name.startswith(("phi.", "theta.")) and "relative" not in name:
        return "deg", float(np.degrees(1.0))
    ends = {"peak_force": ("kN", 1e-3), "peak_current": ("A", 1.0), "peak_voltage": ("V", 1.0)}
    for end, shown in ends.items():
        if name.endswith(end):
            return shown
    if name.endswith(("stroke_used",)):
        return "%", 100.0
    if name.endswith(("margin_to_stroke_ends", "length_min", "length_max", "com_offset[0]", "com_offset[1]")):
        return "m", 1.0
    if name.endswith("com_offset[2]") or name.endswith(".time") or name.endswith(".first"):
        return ("m", 1.0) if "com_offset" in name else ("s", 1.0)
    if name.endswith("filter_hz"):
        return "Hz", 1.0
    if name.endswith("mass"):
        return "kg", 1.0
    return "", 1.0


def _label(name: str) -> str:
    shown, _ = unit(name)
    return f"{name} [{shown}]" if shown else name


def figure(frame: Any, sweep: Sweep, path: Path) -> Path:
    """Figures of merit against the varied keys: lines for a 1-D grid, heat maps for 2-D, scatter for draws."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, MaxNLocator, NullFormatter

    ok = frame[frame["error"] == ""]
    metrics = (list(sweep.plot) or list(sweep.metric_names[:4])) if len(ok) else []
    grid = [a.column for a in sweep.grid]
    draws = [a.column for a in sweep.random][:4] if len(grid) == 0 else []
    rows, cols = max(1, len(metrics)), max(1, len(draws))
    if grid:
        rows, cols = max(1, math.ceil(len(metrics) / 2)), max(1, min(2, len(metrics)))
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.6 * rows), squeeze=False)
    flat = list(axes.flat)
    for ax in flat[len(metrics) * max(1, len(draws)) :]:
        ax.set_visible(False)
    for m, metric in enumerate(metrics):
        _, scale = unit(metric)
        if len(grid) == 1:
            ax = flat[m]
            x = grid[0]
            _, xscale = unit(x)
            groups = ok.groupby(x)[metric]
            values = np.array(sorted(groups.groups))
            if sweep.samples > 1:
                ax.scatter(xscale * ok[x], scale * ok[metric], s=6, alpha=0.3, color="C0", label="runs")
                ax.fill_between(
                    xscale * values, scale * groups.min().to_numpy(), scale * groups.max().to_numpy(), alpha=0.2
                )
            ax.plot(xscale * values, scale * groups.median().to_numpy(), "o-", color="C0", ms=3)
            if (
                len(values) > 2
                and np.all(values > 0)
                and np.allclose(np.diff(np.log(values)), np.log(values[1] / values[0]))
            ):
                ax.set_xscale("log")  # a log grid
                ax.set_xticks(xscale * values[:: max(1, len(values) // 6)], minor=False)
                ax.xaxis.set_major_formatter(FormatStrFormatter("%.3g"))
                ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel(_label(x))
            ax.set_ylabel(_label(metric))
            ax.grid(alpha=0.3)
        elif len(grid) >= 2:
            ax = flat[m]
            y, x = grid[0], grid[1]
            mean = ok.groupby([y, x])[metric].mean().unstack(x)
            _, xscale = unit(x)
            _, yscale = unit(y)
            image = ax.imshow(scale * mean.to_numpy(), origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(mean.columns)), [f"{xscale * v:.3g}" for v in mean.columns], rotation=45)
            ax.set_yticks(range(len(mean.index)), [f"{yscale * v:.3g}" for v in mean.index])
            ax.set_xlabel(_label(x))
            ax.set_ylabel(_label(y))
            averaged = "mean over runs" if sweep.samples > 1 or len(grid) > 2 else ""
            ax.set_title(f"{_label(metric)}" + (f"\n{averaged}" if averaged else ""), fontsize=9)
            fig.colorbar(image, ax=ax)
        else:
            for d, x in enumerate(draws):
                ax = flat[m * cols + d]
                _, xscale = unit(x)
                ax.scatter(xscale * ok[x], scale * ok[metric], s=4, alpha=0.4)
                ax.xaxis.set_major_locator(MaxNLocator(5))
                ax.set_xlabel(_label(x))
                ax.set_ylabel(_label(metric))
                ax.grid(alpha=0.3)
    failed = int((frame["error"] != "").sum())
    fig.suptitle(f"{Path(sweep.source).name}: {sweep.runs} runs" + (f", {failed} failed" if failed else ""))
    fig.tight_layout()
    try:
        write_atomic(path, lambda partial: fig.savefig(partial, format="png", dpi=110))
    finally:
        plt.close(fig)
    return path
