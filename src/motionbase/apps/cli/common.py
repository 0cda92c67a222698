"""What the subcommands share: usage errors, the parameter options, numbers and poses, exit statuses."""

from __future__ import annotations

import argparse
import hashlib
import shlex
import sys
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from motionbase import __version__, _kernels
from motionbase.core import guards
from motionbase.core.files import open_regular
from motionbase.core.params import ParameterError, Params, preset_names
from motionbase.core.result import decode

EXIT_UNVERIFIED = 3  # a stop or park the loop could not verify
EXIT_INTERRUPTED = 130  # Ctrl-C: 128 + SIGINT, as a shell reports it


class UsageError(Exception):
    """Bad input at the command line: reported in one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """argparse with the errors of motionbase: one line (``UsageError``), and negative numbers as values."""

    def error(self, message: str) -> NoReturn:
        """Argparse's own errors: one line, exit 2."""
        raise UsageError(message)

    def _parse_optional(self, arg_string: str) -> Any:
        # "-0.01", "-1e-3", "-0.1,0,0" are values, not options: no option of motionbase starts with a digit
        if guards.NEGATIVE_NUMBER.match(arg_string):
            return None
        return super()._parse_optional(arg_string)  # type: ignore[misc]


def folder(text: str) -> Path:
    """An output folder: a name, not the empty string (``Path("")`` would be the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder or file, got ''")
    return Path(text)


def params_of(args: argparse.Namespace) -> Params:
    """The platform of ``--params FILE`` or ``--preset NAME``."""
    if args.params is not None:
        return Params.from_toml(args.params)
    return Params.preset(args.preset)


def provenance(args: argparse.Namespace) -> dict[str, Any]:
    """What made an output folder: the version, the command line and the platform.

    The platform is the preset's name, or the file with its SHA-256, so that an edited file shows.
    """
    if getattr(args, "params", None) is None:
        platform: dict[str, Any] = {"preset": getattr(args, "preset", None)}
    else:
        with open_regular(args.params, "rb") as file:
            platform = {"file": str(args.params), "sha256": hashlib.sha256(file.read()).hexdigest()}
    return {"motionbase": __version__, "command": shlex.join(["motionbase", *args.argv]), "platform": platform}


def platform_name(summary: dict[str, Any]) -> str:
    """The platform of a run, as the terminal shows it."""
    platform = summary.get("provenance", {}).get("platform", {})
    if "file" in platform:
        return f"{platform['file']} (sha256 {platform['sha256'][:12]})"
    return f"preset {platform.get('preset')}"


# what no drive of this class delivers: beyond these the run is a property of the equations, not a motion
PLAUSIBLE_DRIVE = {"peak_voltage": (1000.0, "V"), "peak_current": (500.0, "A"), "peak_force": (200e3, "N")}


def implausible_drives(summary: dict[str, Any], params: Params) -> str | None:
    """A one-line warning when a leg's peaks are beyond any real drive (None when they are not)."""
    worst = []
    for key, (limit, unit) in PLAUSIBLE_DRIVE.items():
        peak = max(leg[key] for leg in summary["legs"].values())
        if peak > limit:
            worst.append(f"{peak:.3g} {unit}")
    if not worst:
        return None
    unlimited = " (the platform's drives have no limits)" if np.isinf(params.limits.voltage) else ""
    return (
        f"motionbase: warning: peaks of {', '.join(worst)} per leg are beyond any real drive{unlimited}; "
        "--park and --preset realistic show what real drives do"
    )


def positive(text: str) -> float:
    """An option's value: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def number(text: str) -> float:
    """An option's value: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def platform_arguments(parser: argparse.ArgumentParser, default: str = "paper") -> None:
    """``--preset NAME`` (default ``default``) or ``--params FILE``, one of them."""
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--preset", default=default, help=f"a shipped platform: {', '.join(preset_names())} (default {default})"
    )
    source.add_argument(
        "--params", type=Path, help="a platform TOML file; it may extend a preset (default: the --preset's)"
    )


MAX_SECONDS = 1e9  # s: no run is longer (and 1e308 s overflows the period count)


def pose(text: str) -> tuple[float, float, float]:
    """An option's value: z,phi,theta in m, rad, rad."""
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected z,phi,theta (three numbers), got {text!r}")
    return tuple(number(part) for part in parts)  # type: ignore[return-value]


OPTION_KEYS = {"--filter-hz": "control.filter_hz", "--rate-hz": "control.rate_hz"}


def with_options(params: Params, options: dict[str, float | None]) -> Params:
    """``params`` with the options that override a key; an error names the option."""
    for option, value in options.items():
        if value is not None:
            try:
                params = params.replace(**{OPTION_KEYS[option]: value})
            except ParameterError as error:
                raise UsageError(f"{option} {value:g}: {error}") from None
    return params


# -- the end of a command that ran the loop -------------------------------------------------------


def stop_problem(summary: dict[str, Any]) -> str | None:
    """What made a run that was not seen parked have to end parked; None when it was seen parked, or had not to.

    ``summary`` is a run's (``Result.summary()``, ``cue``'s, a live session's): ``fault`` the record of
    the fault that started a controlled stop (``Result.fault``: its time, status and whether it parked)
    or None, ``park`` whether the run was asked to park at its end, ``parked`` whether it was seen
    parked at the end (the fault's record says so where that is missing), ``events`` the status bits
    seen, whose faults are named when no fault's record is.
    """
    fault = summary.get("fault")
    parked = summary["parked"] if "parked" in summary else bool(fault and fault["parked"])
    if parked or not (fault or summary.get("park")):
        return None
    if fault:
        return f"a fault ({', '.join(fault['status'])}) at {fault['time']:.4g} s started a controlled stop"
    seen = summary.get("events") or {}
    faults = [f"{name} from {seen[name]['first']:.4g} s" for name in decode(_kernels.STATUS_FAULTS) if name in seen]
    return "asked to park at the end" + (f" (faults seen: {', '.join(faults)})" if faults else "")


def row_stop_problem(row: dict[str, Any]) -> str | None:
    """:func:`stop_problem` of a sweep's row (its ``stop.verified``, ``fault.status`` and ``fault.time``)."""
    if row["stop.verified"] != 0:  # 1 verified, NaN none needed (or the run failed: its error says why)
        return None
    status = row["fault.status"]
    fault = None if np.isnan(status) else {"time": row["fault.time"], "status": decode(int(status)), "parked": False}
    return stop_problem({"fault": fault, "park": fault is None, "parked": False})


def park_verdict(problems: dict[str, str | None]) -> int:
    """The exit status of a command that ran the loop, as ``simulate``'s: 0, or ``EXIT_UNVERIFIED`` (3).

    ``problems`` holds :func:`stop_problem` per run, by name (a flight, a run of a sweep); each run
    whose stop or park was not verified gets a line on stderr, naming it and the fault (the first
    ``MAX_UNVERIFIED_LINES``, then their count).
    """
    unverified = [(name, problem) for name, problem in problems.items() if problem is not None]
    for name, problem in unverified[:MAX_UNVERIFIED_LINES]:
        print(
            f"motionbase: {name}: {problem}: the platform was not verified parked (exit 3; docs/safety.md)",
            file=sys.stderr,
        )
    if len(unverified) > MAX_UNVERIFIED_LINES:
        print(
            f"motionbase: and {len(unverified) - MAX_UNVERIFIED_LINES} more runs not verified parked", file=sys.stderr
        )
    return EXIT_UNVERIFIED if unverified else 0


MAX_UNVERIFIED_LINES = 10  # runs named one by one on stderr; a sweep's table has them all (stop.verified = 0)
