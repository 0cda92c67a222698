"""``motionbase cue``: flights (CSV or JSBSim) through the washout and the closed loop, scored by perception.

Writes into ``--out`` the files of ``outputs.cue_files`` (tables and figures), all or none: for one
flight into ``--out`` itself; for several, one subfolder per flight (named after its file)
beside ``summary.json`` (the flights, the tuning and its default-against-tuned table) and
``params.toml`` (the ``[cueing]`` table used). The tables are written as the cue advances, the
closed loop's arrays streamed through a temporary folder: memory does not grow with a flight's
length.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from motionbase.apps.cli.common import UsageError, params_of, park_verdict, platform_arguments, positive, stop_problem
from motionbase.core import guards
from motionbase.core.params import Params
from motionbase.outputs import cue_files
from motionbase.outputs.staging import staged, write_atomic
from motionbase.studies import cueing, flight
from motionbase.studies.tune import compare, tune
from motionbase.studies.washout import Washout

DEFAULT_SCRIPT = "scripts/c1723.xml"
DEFAULT_EVALUATIONS = 150
DEFAULT_DURATION = 60.0  # s of a JSBSim script flown by default: the c1723 takeoff and the start of the climb


def add_parser(sub: Any) -> None:
    """Register ``motionbase cue`` on the subcommands ``sub``."""
    cue = sub.add_parser(
        "cue", help="motion cueing of a flight (CSV or JSBSim): command, closed loop, perceived error, figures"
    )
    platform_arguments(cue, default="realistic")
    source = cue.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--input",
        type=Path,
        nargs="+",
        metavar="FLIGHT.csv",
        help="flight records t,fx,fy,fz,p,q,r (SI); several: one subfolder of --out each (and --tune over all)",
    )
    source.add_argument("--jsbsim", metavar="AIRCRAFT", help="fly a JSBSim aircraft in process (e.g. c172x)")
    cue.add_argument(
        "--script",
        nargs="+",
        help=f"the JSBSim scripts, with --jsbsim (default {DEFAULT_SCRIPT}, takeoff and climb); several as --input",
    )
    cue.add_argument(
        "--duration",
        type=positive,
        help=f"s of the flight to cue (default: all of a CSV, {DEFAULT_DURATION:g} s of a JSBSim script)",
    )
    cue.add_argument(
        "--cueing",
        choices=cueing.CUEINGS,
        default="washout",
        help="washout (default), mpc (model-predictive, real time) or optimum (one QP over the whole flight: "
        "the floor, offline)",
    )
    cue.add_argument(
        "--preview",
        action="store_true",
        help="--cueing mpc: the vehicle's future over the horizon is known (a recorded flight); "
        "otherwise the last input is held, as live",
    )
    cue.add_argument(
        "--tune",
        action="store_true",
        help="first fit the washout to these flights and platform (kept only if no channel of any flight is worse)",
    )
    cue.add_argument("--evaluations", type=int, help="cost evaluations of --tune (default 150)")
    cue.add_argument(
        "--any-convention",
        action="store_true",
        help="cue a flight whose data look like another convention (z up, g, degrees) anyway",
    )
    cue.add_argument("--out", type=Path, required=True, help="output folder")
    cue.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``motionbase cue``: write the run folders and print the scores; exit 3 as ``simulate``."""
    params = params_of(args)
    if args.evaluations is not None and not args.tune:
        raise UsageError("--evaluations: only with --tune (the tuner's evaluations)")
    if args.script is not None and args.input is not None:
        raise UsageError("--script: only with --jsbsim (a CSV flight has no script)")
    evaluations = DEFAULT_EVALUATIONS if args.evaluations is None else args.evaluations
    if evaluations < 1:
        raise UsageError(f"--evaluations must be >= 1, got {evaluations}")
    if args.tune and args.cueing != "washout":
        raise UsageError("--tune tunes the washout only: drop --tune or use --cueing washout")
    if args.preview and args.cueing != "mpc":
        raise UsageError("--preview is an option of --cueing mpc")
    sources = args.input if args.input is not None else args.script or [DEFAULT_SCRIPT]
    names = [Path(source).stem for source in sources]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        option = "--input" if args.input is not None else "--script"
        raise UsageError(f"{option}: two flights named {twice[0]!r}: each gets the subfolder of its file's name")
    flights = [_flight(args, source, params) for source in sources]  # every file read and checked before any work
    Washout.from_params(params)  # a bad [cueing] table fails before any work
    tuned, tuning = None, None
    if args.tune:
        tuned, tuning = tune(params, flights, evaluations=evaluations, progress=_progress)
        print(file=sys.stderr)
    single = len(flights) == 1
    with staged(args.out) as stage:  # all the outputs, or none: an earlier run's stay whole
        runs = []
        for record, name in zip(flights, names):
            tables = [params] if tuned is None else [params, tuned]
            runs.append([_cue(args, table, record, stage.stage / f".{name}.{k}") for k, table in enumerate(tables)])
        k = 0  # the table used: 0 the default, 1 the tuned one
        if tuning is not None:
            comparison = compare([r[0][0].summary for r in runs], [r[1][0].summary for r in runs])
            tuning["comparison"] = comparison
            k = int(comparison["accepted"])
        used = params if tuned is None or k == 0 else tuned
        written, problems = [], {}
        for name, options in zip(names, runs):
            for j, (_, writer) in enumerate(options):
                if j != k:
                    writer.close()
                    shutil.rmtree(writer.out)
            result, writer = options[k]
            result.summary["tuned"], result.summary["tuning"] = k == 1, tuning
            files = writer.finish(result)
            folder = stage.stage if single else stage.stage / name
            if single:
                for file in files:
                    (writer.out / file).rename(folder / file)
                writer.out.rmdir()
            else:
                writer.out.rename(folder)
            written += [str(args.out / file) if single else str(args.out / name / file) for file in files]
            print(format_scores(result.summary))
            problems[f"cue {name}"] = stop_problem(result.summary)
        if not single:
            summary = {
                "flights": {name: record.name for name, record in zip(names, flights)},
                "tuned": k == 1,
                "tuning": tuning,
                "cueing": dataclasses.asdict(used.cueing),
            }
            write_atomic(stage / "summary.json", lambda p: p.write_text(guards.strict_json(summary)))
            write_atomic(stage / "params.toml", lambda p: p.write_text(used.to_toml()))
            written += [str(args.out / "summary.json"), str(args.out / "params.toml")]
    if tuning is not None:
        print(format_tuning(tuning))
    print(f"wrote {', '.join(written)}")
    return park_verdict(problems)


def _flight(args: argparse.Namespace, source: Path | str, params: Params) -> flight.Flight:
    """One flight of ``--input`` or ``--script``, cut to ``--duration`` and checked for its conventions."""
    if args.input is not None:
        record = flight.read_csv(source)
        if args.duration is not None:
            record = record.until(args.duration)
    else:
        record = flight.from_jsbsim(args.jsbsim, source, args.duration or DEFAULT_DURATION)
    problem = None if args.any_convention else flight.convention_problem(record, params.gravity)
    if problem is not None:
        raise UsageError(f"{source}: {problem} (--any-convention cues it anyway)")
    return record


def _cue(
    args: argparse.Namespace, params: Params, record: flight.Flight, folder: Path
) -> tuple[cueing.CueResult, cue_files.Writer]:
    """Cue ``record`` with ``params``, its tables written into ``folder`` as it advances (finished by the caller).

    The closed loop's arrays are streamed through a temporary folder, removed at the end: the
    result keeps no run (``result`` None), its figures are drawn from its ``series``.
    """
    folder.mkdir()
    writer = cue_files.Writer(folder)
    records = Path(tempfile.mkdtemp(prefix=".records-", dir=folder))
    try:
        result = cueing.cue(
            params, record, cueing=args.cueing, preview=args.preview, record_to=records, on_chunk=writer
        )
    except BaseException:
        writer.close()
        raise
    finally:
        shutil.rmtree(records)
    return dataclasses.replace(result, result=None), writer


def _progress(done: int, total: int, best: float) -> None:
    """The tuner's progress bar on stderr: evaluations done of the most, and the best objective so far."""
    width = 30
    filled = min(width, width * done // total)
    print(
        f"\rtuning [{'#' * filled}{'.' * (width - filled)}] {min(done, total)}/{total} evaluations, "
        f"best objective {best:.4g}",
        end="",
        file=sys.stderr,
        flush=True,
    )


def format_tuning(tuning: dict[str, Any]) -> str:
    """The tuning's table for the terminal: per flight and channel, felt error / fixed base's, default and tuned."""
    comparison = tuning["comparison"]
    width = max(len("flight"), *(len(row["flight"]) for row in comparison["channels"]))
    lines = [
        f"tuning over {len(tuning['flights'])} flight(s): objective {tuning['objective_default']:.4g} -> "
        f"{tuning['objective_tuned']:.4g} in {tuning['evaluations']} evaluations (the command alone)",
        "closed loop, felt error / fixed base's per flight and channel; lower is better; "
        "- where the vehicle feels nothing",
        f"{'flight':<{width}} {'channel':<8} {'default':>8} {'tuned':>8}",
    ]
    for row in comparison["channels"]:
        flag = "  << worse" if f"{row['flight']} {row['channel']}" in comparison["worse"] else ""
        shown = [f"{row[k]:>8.3f}" if row["fixed_base"] > 0 else f"{'-':>8}" for k in ("default", "tuned")]
        lines.append(f"{row['flight']:<{width}} {row['channel']:<8} {shown[0]} {shown[1]}{flag}")
    bounds = tuning["bounds"]
    for name in tuning["on_bound"]:
        value = tuning["values"][name]
        lines.append(
            f"warning: {name} ends on a bound of the search ({value:.4g} in [{bounds[name][0]:.4g}, "
            f"{bounds[name][1]:.4g}]): it would have gone further"
        )
    lines.append("tuned values: " + ", ".join(f"{k} {v:.4g}" for k, v in tuning["values"].items()))
    if comparison["accepted"]:
        lines.append("the tuned table is used: no channel of any flight is worse than with the default")
    else:
        lines.append(
            f"the tuned table is NOT used: worse than the default on {', '.join(comparison['worse'])}; "
            "the default table is kept"
        )
    return "\n".join(lines)


def format_scores(summary: dict[str, Any]) -> str:
    """The scores table for the terminal: felt perceived error per channel, platform against a fixed base.

    Per channel: the RMS of the felt error (the threshold a dead zone on the vehicle's and on the
    platform's perceived signal, then their difference), on the platform and on a fixed base, and
    their ratio; the plain RMS ratio (no threshold); the false cues (felt on the platform while
    nothing is felt in the vehicle, or felt with the wrong sign) as a share of the time; the ratio
    with the lower modern thresholds. Lower is better; a channel whose ratio is above 1 (worse
    than no motion at all) is flagged; "-" where neither the vehicle nor the platform is felt.
    """
    method = summary.get("cueing_method", "washout")
    label = f"washout {'tuned' if summary['tuned'] else 'default'}" if method == "washout" else method
    lines = [
        f"{summary['flight']}, {summary['duration']:.1f} s, {label}",
        "felt perceived error, RMS (threshold as a dead zone on each perceived signal); lower is better, "
        "ratio = platform / fixed base (> 1: worse than no motion)",
        f"{'channel':<8} {'platform':>10} {'fixed base':>11} {'ratio':>7} {'plain':>7} {'false cue':>10} "
        f"{'wrong sign':>11} {'modern':>7} {'unit':>6}",
    ]
    worse = []
    for name, ch in summary["channels"].items():
        scale, unit = (1.0, "m/s²") if name.startswith("f") else (np.degrees(1.0), "deg/s")
        ratio = ch.get("ratio", float("nan"))
        plain = (
            ch["rms_linear_error_platform"] / ch["rms_linear_error_fixed_base"]
            if ch["rms_linear_error_fixed_base"] > 0
            else float("nan")
        )
        modern = ch.get("modern", {}).get("ratio", float("nan"))
        flag = "  << worse than a fixed base" if ratio > 1.0 else ""
        if flag:
            worse.append(name)
        shown = f"{ratio:>7.3f}" if ch["rms_error_fixed_base"] > 0 or ch["rms_error_platform"] > 0 else f"{'-':>7}"
        lines.append(
            f"{name:<8} {scale * ch['rms_error_platform']:>10.4f} {scale * ch['rms_error_fixed_base']:>11.4f} "
            f"{shown} {plain:>7.3f} {100 * ch.get('false_cue_share', 0.0):>9.1f}% "
            f"{100 * ch['wrong_sign_share']:>10.1f}% {modern:>7.3f} {unit:>6}{flag}"
        )
    lines.append(
        "plain: RMS of the perceived difference, no threshold; modern: the ratio with the thresholds of "
        "Benson et al. 1986 and 1989 (0.063, 0.057, 0.154 m/s²; 2.04, 2.07, 1.5 deg/s)"
    )
    if worse:
        lines.append(f"worse than a fixed base: {', '.join(worse)}")
    ws = summary["workspace"]
    lines.append(
        "workspace used: "
        + ", ".join(f"{axis} {100 * ws[axis]['used']:.0f} %" for axis in ws)
        + f"; limiter active {100 * summary['limited_share']:.1f} % of the time"
    )
    if "drives" in summary:
        d = summary["drives"]
        lines.append(
            f"drives: peak {d['peak_voltage']:.0f} V of {d['voltage_limit']:g}, {d['peak_current']:.0f} A of "
            f"{d['current_limit']:g}; limited {d['limited_periods']} periods; legs' stroke used "
            + ", ".join(f"{100 * leg['stroke_used']:.0f} %" for leg in summary["legs"].values())
        )
        lines.append(f"governor (the runtime's backstop) active {100 * summary['governor']['share']:.1f} % of the time")
    tilt = summary["tilt_rotation_above_threshold"]
    lines.append(
        f"tilt: peak rate {np.degrees(max(tilt['peak_tilt_rate_roll'], tilt['peak_tilt_rate_pitch'])):.2f} deg/s "
        f"(bound {np.degrees(summary['tilt_bounds']['rate']):.2f}), felt {100 * max(tilt['roll'], tilt['pitch']):.1f} %"
        " of the time"
    )
    if "command_bounds" in summary:
        b = summary["command_bounds"]
        lines.append(
            "bounds on any flight (z, phi, theta; [safety] holds them): velocity "
            + ", ".join(f"{v:.3g}" for v in b["velocity"])
            + "; acceleration "
            + ", ".join(f"{v:.3g}" for v in b["acceleration"])
            + "; jerk "
            + ", ".join(f"{v:.3g}" for v in b["jerk"])
            + " (m, rad; per s, s², s³)"
        )
    if "mpc" in summary and "solves" in summary["mpc"]:
        m = summary["mpc"]
        step = m["step_seconds"]
        lines.append(
            f"mpc: {m['rate_hz']:g} Hz, horizon {m['horizon_s']:g} s, {'preview' if m['preview'] else 'input held'}; "
            f"{m['solves']} solves: {m['solved']} solved, {m['inaccurate']} inaccurate (used), {m['failed']} failed, "
            f"{m['fallbacks']} fallbacks; a step's solves in C: median {1e6 * step['median']:.0f} us, "
            f"99.9 % {1e6 * step['p999']:.0f} us, worst {1e6 * step['max']:.0f} us (wall; CPU worst "
            f"{1e6 * m['step_cpu_seconds']['max']:.0f} us)"
        )
    if summary["tuning"] and summary["tuned"]:
        tn = summary["tuning"]
        lines.append(
            f"tuning: objective {tn['objective_default']:.4g} -> {tn['objective_tuned']:.4g} in {tn['evaluations']} "
            "evaluations: " + ", ".join(f"{k} {v:.3g}" for k, v in tn["values"].items())
        )
    return "\n".join(lines)
