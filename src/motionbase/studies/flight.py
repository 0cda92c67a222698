"""A vehicle's motion at the pilot's head, the input of motion cueing: from a CSV file or from JSBSim.

A :class:`Flight` holds, at its (possibly irregular) sample times, the specific force
f = a − g in body axes (x forward, y right, z down: a vehicle at rest and level reads
f = (0, 0, −9.81) m/s²) and the body angular rates p, q, r (rad/s).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import xml.etree.ElementTree as ElementTree
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motionbase.core import files

# the motion at the pilot's head, per body axis: the specific force (m/s²) and the rotation rate (rad/s)
MOTION_CHANNELS = ("fx", "fy", "fz", "p", "q", "r")
CSV_COLUMNS = ("t", *MOTION_CHANNELS)
FEET = 0.3048  # m per ft
MIN_RATE_HZ = 20.0  # the slowest sampling a flight record may have (s between samples: 1 / 20)


class FlightError(ValueError):
    """A flight record that cannot be read or used; the message names the file."""


MAX_FORCE = 30.0 * 9.80665  # m/s²: no aircraft's pilot feels more
MAX_RATE = 4.0  # rad/s (229 deg/s): 99 % of a flight's samples below it, for any aircraft but an aerobatic roll
# beyond these no record of a vehicle lies, in any convention (g, degrees, ft/s², z up): a value past them is a
# typo or an attack, refused whatever --any-convention says (1e300 m/s² overflowed the cueing's arithmetic)
PHYSICAL_FORCE = 1e4  # m/s², about 1000 g
PHYSICAL_RATE = 1e3  # rad/s, about 57,000 deg/s
PHYSICAL_TIME = 1e9  # s, 32 years


def convention_problem(record: Flight, gravity: float = 9.80665) -> str | None:
    """What in a flight's data breaks the project's conventions, or None (docs/conventions.md).

    The specific force is in m/s², body axes with z down: about (0, 0, −g) when still, so the
    median of f_z over a flight is near −g (+g: z up; −1: in g); rates are in rad/s, so rates
    beyond any aircraft's look like degrees; values beyond any pilot's are units gone wrong.
    """
    f, omega = np.asarray(record.f), np.asarray(record.omega)
    with np.errstate(over="ignore"):  # 1e300 squared: inf, beyond any pilot's all the same
        peak_f = float(np.max(np.linalg.norm(f, axis=1)))
    if peak_f > MAX_FORCE:
        return f"a specific force of {peak_f:.3g} m/s², beyond any pilot's ({MAX_FORCE:.3g}): not m/s²?"
    fz = float(np.median(f[:, 2]))
    if fz > 0.5 * gravity:
        return (
            f"the specific force's median z is {fz:+.3g} m/s²: z up? The body axes have z down, "
            f"f ≈ (0, 0, -{gravity:.4g}) when still"
        )
    if not 0.3 * gravity < -fz < 3.0 * gravity:
        return f"the specific force's median z is {fz:+.3g} m/s², far from -{gravity:.4g} (1 g when still): in g?"
    rates = float(np.quantile(np.linalg.norm(omega, axis=1), 0.99))
    if rates > MAX_RATE:
        return (
            f"1 % of the rates exceed {rates:.3g} rad/s ({np.degrees(rates):.0f} deg/s), beyond any aircraft's "
            f"({MAX_RATE:g} rad/s): did you mean degrees? Rates are in rad/s"
        )
    return None


@dataclass(frozen=True)
class Flight:
    """Specific force ``f`` (N, 3) and angular rates ``omega`` (N, 3) at the pilot, at times ``t`` (N,)."""

    name: str
    t: np.ndarray
    f: np.ndarray
    omega: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        f = np.asarray(self.f, dtype=np.float64)
        omega = np.asarray(self.omega, dtype=np.float64)
        if t.ndim != 1 or len(t) < 2 or f.shape != (len(t), 3) or omega.shape != (len(t), 3):
            raise FlightError(f"{self.name}: expected times (N,) and (N, 3) forces and rates, N >= 2")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f)) and np.all(np.isfinite(omega))):
            raise FlightError(f"{self.name}: non-finite values")
        for what, values, bound, unit in (
            ("time", t[:, None], PHYSICAL_TIME, "s"),
            ("specific force", f, PHYSICAL_FORCE, "m/s²"),
            ("rate", omega, PHYSICAL_RATE, "rad/s"),
        ):
            peaks = np.max(np.abs(values), axis=1)
            if not np.all(peaks <= bound):
                k = int(np.argmax(peaks))
                raise FlightError(
                    f"{self.name}: row {k + 2}: a {what} of {peaks[k]:.3g} {unit}, beyond any vehicle's record in "
                    f"any convention (at most {bound:g} {unit})"
                )
        gaps = np.diff(t)
        if np.any(gaps <= 0):
            k = int(np.argmax(gaps <= 0))
            raise FlightError(f"{self.name}: times must increase, row {k + 2} has t = {t[k + 1]} after {t[k]}")
        if gaps.max() > 1.0 / MIN_RATE_HZ + 1e-9:
            k = int(np.argmax(gaps))
            raise FlightError(
                f"{self.name}: a gap of {gaps[k]:.4g} s after t = {t[k]:.4g} s; samples must come at "
                f"{MIN_RATE_HZ:g} Hz or faster"
            )
        object.__setattr__(self, "t", t - t[0])
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "omega", omega)

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last."""
        return float(self.t[-1])

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Specific force and rates linearly interpolated at the times ``t`` (held beyond the ends)."""
        t = np.asarray(t, dtype=np.float64)
        f = np.column_stack([np.interp(t, self.t, self.f[:, k]) for k in range(3)])
        omega = np.column_stack([np.interp(t, self.t, self.omega[:, k]) for k in range(3)])
        return f, omega

    def until(self, duration: float) -> Flight:
        """The first ``duration`` seconds."""
        keep = self.t <= duration + 1e-12
        return Flight(self.name, self.t[keep], self.f[keep], self.omega[keep])


def read_csv(path: str | Path) -> Flight:
    """Read a flight record with the header ``t,fx,fy,fz,p,q,r`` (s, m/s², rad/s).

    Raises
    ------
    FlightError
        If the file cannot be read, the header differs, a value is not a number, or the
        times do not increase at 20 Hz or faster.
    """
    path = Path(path)
    try:
        with files.open_regular(path, encoding="utf-8") as handle:  # a FIFO or device is refused
            header = handle.readline().strip()
    except OSError as error:
        raise FlightError(f"{path}: cannot read: {error.strerror}") from None
    except UnicodeDecodeError as error:
        raise FlightError(f"{path}: not UTF-8: byte 0x{error.object[error.start]:02x} in the header") from None
    if tuple(name.strip() for name in header.split(",")) != CSV_COLUMNS:
        raise FlightError(f"{path}: the header must be {','.join(CSV_COLUMNS)}, got {header!r}")
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as error:
        raise FlightError(f"{path}: {error}") from None
    if table.shape[1] != len(CSV_COLUMNS):
        raise FlightError(f"{path}: expected {len(CSV_COLUMNS)} columns, got {table.shape[1]}")
    return Flight(str(path), table[:, 0], table[:, 1:4], table[:, 4:7])


def write_csv(flight: Flight, path: str | Path) -> None:
    """Write a flight record that :func:`read_csv` reads back."""
    table = np.column_stack([flight.t, flight.f, flight.omega])
    np.savetxt(path, table, delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.10g")


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """JSBSim prints its banner and the scripts' notices on the C++ stdout: send them to /dev/null."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


@contextlib.contextmanager
def _inside(folder: str) -> Iterator[None]:
    """Run with ``folder`` as the working directory: scripts may write state files there."""
    before = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(before)


def script_aircraft(script: Path) -> str:
    """The aircraft a JSBSim script flies (its ``<use aircraft=...>``)."""
    try:
        use = ElementTree.parse(script).getroot().find("use")
    except (ElementTree.ParseError, OSError) as error:
        raise FlightError(f"{script}: not a JSBSim script: {error}") from None
    if use is None or "aircraft" not in use.attrib:
        raise FlightError(f"{script}: not a JSBSim script (no <use aircraft=...>)")
    return use.attrib["aircraft"]


def from_jsbsim(aircraft: str, script: str | Path, duration: float = 60.0) -> Flight:
    """Fly a JSBSim script in process and record the motion at the pilot's position.

    Parameters
    ----------
    aircraft : str
        The aircraft the script flies (e.g. ``c172x``); checked against the script.
    script : str or Path
        A script file, or a path relative to the jsbsim package's data (e.g.
        ``scripts/c1723.xml``, a takeoff and climb).
    duration : float
        Seconds to fly at most (the script may end earlier).

    Returns
    -------
    Flight
        ``accelerations/a-pilot-{x,y,z}-ft_sec2`` (the specific force at the pilot, in body
        axes) in m/s² and ``velocities/{p,q,r}-rad_sec``, at the script's time step.
    """
    try:
        import jsbsim
    except ImportError:  # pragma: no cover - a runtime dependency
        raise FlightError("the jsbsim package is not installed (pip install jsbsim)") from None
    if not np.isfinite(duration) or duration <= 0:
        raise FlightError(f"duration must be a positive number of seconds, got {duration}")
    root = Path(jsbsim.get_default_root_dir())
    path = Path(script)
    if not path.is_file():
        path = root / script
    if not path.is_file():
        shipped = sorted(p.name for p in (root / "scripts").glob("*.xml"))
        raise FlightError(
            f"{script}: no such script (the jsbsim package ships scripts/{{{','.join(shipped[:6])},...}})"
        )
    flown = script_aircraft(path)
    if flown != aircraft:
        raise FlightError(f"{script}: the script flies {flown!r}, not {aircraft!r}")
    names = [f"accelerations/a-pilot-{a}-ft_sec2" for a in "xyz"] + [f"velocities/{a}-rad_sec" for a in "pqr"]
    rows = []
    with tempfile.TemporaryDirectory() as folder, _inside(folder), _quiet():
        fdm = jsbsim.FGFDMExec(str(root))
        fdm.set_debug_level(0)
        try:  # a script whose aircraft or initialisation file is missing: JSBSim raises its own kinds
            loaded = fdm.load_script(str(path.resolve()))
            if loaded:
                fdm.run_ic()
        except Exception as error:  # noqa: BLE001 - jsbsim.BaseError, RuntimeError, ...: named, one line
            first = str(error).strip().splitlines()[0][:200] if str(error).strip() else type(error).__name__
            raise FlightError(f"{script}: JSBSim could not load the script: {first}") from None
        if not loaded:
            raise FlightError(f"{script}: JSBSim could not load the script")
        while fdm.get_sim_time() < duration - 1e-9 and fdm.run():
            rows.append([fdm.get_sim_time()] + [fdm[name] for name in names])
    if len(rows) < 2:
        raise FlightError(f"{script}: the script produced no motion")
    table = np.array(rows)
    return Flight(f"{aircraft} {Path(script).name}", table[:, 0], table[:, 1:4] * FEET, table[:, 4:7])
