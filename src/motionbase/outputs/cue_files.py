"""The files of a cued flight (``studies.cueing.CueResult``): tables and figures.

A :class:`Writer` (or :func:`write_outputs`, for a cue kept in memory) writes into a folder:
``commands.csv``, the closed loop's ``timeseries.csv``, ``perception.csv``, ``summary.json``,
``params.toml`` (with the ``[cueing]`` table used), ``flight.csv`` (the input, readable by
``--input``) and the figures ``cue_perception.png``, ``cue_workspace.png``,
``cue_legs.png``. Every file is written to a temporary name in the folder, then renamed; the
tables as the cue advances, so that memory does not grow with the flight's length.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from motionbase.core import guards
from motionbase.core.result import CSV_HEADER
from motionbase.outputs import tables
from motionbase.outputs.staging import write_atomic
from motionbase.studies import flight
from motionbase.studies.cueing import CueChunk, CueResult

COMMANDS_HEADER = "t,z,phi,theta,zd,phid,thetad,zdd,phidd,thetadd"
PERCEPTION_HEADER = ",".join(
    ["t"] + [f"{c}_vehicle" for c in flight.MOTION_CHANNELS] + [f"{c}_platform" for c in flight.MOTION_CHANNELS]
)


class Writer:
    """The run folder of a cue written as the cue advances (``cue(on_chunk=writer)``): memory stays bounded.

    The tables grow chunk by chunk under temporary names (``.NAME.partial``); :meth:`finish`
    renames them and writes the rest; :meth:`close` removes what a failed cue left.
    """

    TABLES = {"commands.csv": COMMANDS_HEADER, "timeseries.csv": CSV_HEADER, "perception.csv": PERCEPTION_HEADER}

    def __init__(self, out: Path):
        self.out = Path(out)
        self.files: dict[str, TextIO] = {}
        for name, header in self.TABLES.items():
            self.files[name] = open(self._partial(name), "w", encoding="ascii")  # closed in finish() or close()
            self.files[name].write(header + "\n")

    def _partial(self, name: str) -> Path:
        return self.out / f".{name}.partial"

    def __call__(self, chunk: CueChunk) -> None:
        """Append a chunk's rows to the tables."""
        if chunk.run is None:
            raise ValueError(
                "write_outputs: the cue was run without the closed loop (closed_loop=False): no run to write"
            )
        table = functools.partial(np.savetxt, delimiter=",", fmt="%.10g")
        table(self.files["commands.csv"], np.column_stack([chunk.t, chunk.command]))
        tables.append_timeseries(chunk.run, self.files["timeseries.csv"])
        table(self.files["perception.csv"], np.column_stack([chunk.t, *chunk.vehicle, *chunk.platform]))

    def finish(self, result: CueResult) -> list[str]:
        """Complete the tables and write the summary, parameters, flight and figures; the names written."""
        for name, file in self.files.items():
            file.close()
            os.replace(self._partial(name), self.out / name)
        self.files = {}
        out = self.out
        write_atomic(out / "summary.json", lambda p: p.write_text(guards.strict_json(result.summary)))
        write_atomic(out / "params.toml", lambda p: p.write_text(result.params.to_toml()))
        write_atomic(out / "flight.csv", lambda p: flight.write_csv(result.flight, p))
        figures = {
            "cue_perception.png": perception_figure,
            "cue_workspace.png": workspace_figure,
            "cue_legs.png": legs_figure,
        }
        for name, draw in figures.items():
            write_atomic(out / name, functools.partial(draw, result))
        return [*self.TABLES, "summary.json", "params.toml", "flight.csv", *figures]

    def close(self) -> None:
        """Remove the tables of a cue that did not finish."""
        for name, file in self.files.items():
            file.close()
            self._partial(name).unlink(missing_ok=True)
        self.files = {}


def write_outputs(result: CueResult, out: Path) -> list[str]:
    """Write the run folder of a closed-loop :class:`motionbase.studies.cueing.CueResult` kept in memory.

    Returns the names written. A cue streamed with ``record_to`` writes its folder through a
    :class:`Writer` as it advances instead.
    """
    if result.result is None:
        raise ValueError("write_outputs: the cue was run without the closed loop (closed_loop=False): no run to write")
    if result.t is None or result.vehicle is None or result.platform is None:
        raise ValueError("write_outputs: the cue was streamed (record_to): its rows went to its on_chunk writer")
    writer = Writer(out)
    try:
        writer(CueChunk(result.t, result.command.command(result.t), result.result, result.vehicle, result.platform))
        return writer.finish(result)
    finally:
        writer.close()


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def perception_figure(result: Any, path: Path) -> None:
    """Per channel: perceived specific force and angular rate, vehicle against platform."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True)
    names = (("fx", "m/s²"), ("fy", "m/s²"), ("fz", "m/s²"), ("p", "deg/s"), ("q", "deg/s"), ("r", "deg/s"))
    t, columns = result.series["perception"]  # vehicle's six, then the platform's (the min/max envelope)
    for k, (name, unit) in enumerate(names):
        ax = axes[k % 3, k // 3]
        scale = 1.0 if unit == "m/s²" else np.degrees(1.0)
        ax.plot(t, scale * columns[:, k], "k", lw=1.0, label="vehicle")
        ax.plot(t, scale * columns[:, 6 + k], lw=1.0, label="platform")
        ax.set_ylabel(f"perceived {name} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right")
    axes[0, 0].set_title("specific force (otoliths)")
    axes[0, 1].set_title("angular rate (semicircular canals)")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{result.flight.name}: what the pilot perceives")
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def workspace_figure(result: Any, path: Path) -> None:
    """The platform's pose (closed loop) and command against the declared workspace and its usable part."""
    plt = _pyplot()
    w = result.params.workspace
    t, pose = result.series["pose"]  # the pose, then the command (the min/max envelope)
    usable = 1.0 - result.params.cueing.margin
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for k, (ax, (label, scale), (low, high)) in enumerate(
        zip(
            axes,
            (("heave z [m]", 1.0), ("roll φ [deg]", np.degrees(1.0)), ("pitch θ [deg]", np.degrees(1.0))),
            (w.heave, w.roll, w.pitch),
        )
    ):
        ax.plot(t, scale * pose[:, k], lw=1.0, label="platform")
        ax.plot(t, scale * pose[:, 3 + k], "k--", lw=0.8, label="command")
        for bound in (low, high):
            ax.axhline(scale * bound, color="r", lw=1.0)
            ax.axhline(scale * usable * bound, color="r", lw=0.8, ls=":")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[0].set_title("pose against the workspace (red) and its usable part (dotted)")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def legs_figure(result: Any, path: Path) -> None:
    """Leg lengths against the strokes, and the drives' voltage and current against their limits."""
    plt = _pyplot()
    p = result.params
    t, legs = result.series["legs"]  # lengths, voltages, currents (the min/max envelope)
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    axes[0].plot(t, legs[:, :3], lw=1.0)
    for bound in (p.geometry.leg_length_min, p.geometry.leg_length_max):
        axes[0].axhline(bound, color="r", lw=1.0)
    axes[0].set_ylabel("leg length [m]")
    axes[1].plot(t, legs[:, 3:6], lw=0.8)
    axes[1].set_ylabel("voltage [V]")
    axes[2].plot(t, legs[:, 6:9], lw=0.8)
    axes[2].set_ylabel("current [A]")
    for ax, limit in ((axes[1], p.limits.voltage), (axes[2], p.limits.current)):
        if np.isfinite(limit):
            for bound in (-limit, limit):
                ax.axhline(bound, color="r", lw=1.0)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title("legs against their strokes; drives against their limits (red)")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
