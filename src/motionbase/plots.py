"""Figures: the response over the command (Fig. 3) and the errors on a log scale (Fig. 4)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from motionbase.simulate import Result  # noqa: E402

LABELS = (
    ("z", "heave z [mm]", 1e3),
    ("phi", "roll φ [deg]", np.degrees(1.0)),
    ("theta", "pitch θ [deg]", np.degrees(1.0)),
)


def response_figure(result: Result, path: Path) -> None:
    """Each axis: the command (dashed) and the platform's response, as the paper's Fig. 3."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for k, (ax, (_, label, scale)) in enumerate(zip(axes, LABELS)):
        ax.plot(result.t, scale * result.x_cmd[:, k], "k--", lw=1.2, label="command")
        ax.plot(result.t, scale * result.x[:, k], lw=1.0, label="response")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[0].set_title(f"{result.scenario.name}: {result.controller}")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def error_figure(result: Result, path: Path) -> None:
    """|e| per axis on a log scale, with the paper's 0.1 s settling time, as Fig. 4."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    e = np.abs(result.error)
    for k, (ax, (_, label, scale)) in enumerate(zip(axes, LABELS)):
        ax.semilogy(result.t, np.maximum(scale * e[:, k], 1e-12), lw=1.0)
        ax.axvline(0.1, color="gray", ls=":", lw=1)
        ax.set_ylabel(f"|e| {label.split(' ', 1)[1]}")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_title(f"tracking error, {result.controller}; dotted: 0.1 s settling time")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def bode_figure(curves: dict, filters: list[float], path: Path) -> None:
    """Gain and phase per axis: model as lines, the nonlinear plant as markers, a colour per filter."""
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for col, axis in enumerate(("z", "phi", "theta")):
        for f, colour in zip(filters, colours):
            w, mag, phase = curves[(f, axis, "model")]
            axes[0, col].semilogx(w, mag, color=colour, lw=1.2, label=f"model T(s), {f:g} Hz")
            axes[1, col].semilogx(w, phase, color=colour, lw=1.2)
            w, mag, phase = curves[(f, axis, "sampled")]
            axes[0, col].semilogx(w, mag, color=colour, lw=0.8, ls="--", label=f"sampled model, {f:g} Hz")
            axes[1, col].semilogx(w, phase, color=colour, lw=0.8, ls="--")
            w, mag, phase = curves[(f, axis, "simulation")]
            axes[0, col].semilogx(w, mag, "o", color=colour, ms=4, mfc="none", label=f"nonlinear plant, {f:g} Hz")
            axes[1, col].semilogx(w, phase, "o", color=colour, ms=4, mfc="none")
        axes[0, col].axhline(-3, color="gray", ls=":", lw=1)
        axes[0, col].set_title({"z": "z / z_c", "phi": "φ / φ_c", "theta": "θ / θ_c"}[axis])
        axes[1, col].set_xlabel("ω [rad/s]")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel("gain [dB]")
    axes[1, 0].set_ylabel("phase [deg]")
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle("closed-loop frequency response, computed-torque controller (dotted: −3 dB)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def workspace_figure(survey: list[dict], path: Path) -> None:
    """Measured bandwidth and peak gain at each operating point, per controller and axis."""
    points = list(dict.fromkeys(row["point"] for row in survey))
    controllers = list(dict.fromkeys(row["controller"] for row in survey))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    markers = {"z": "o", "phi": "s", "theta": "^"}
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for c, colour in zip(controllers, colours):
        for axis, marker in markers.items():
            rows = [r for r in survey if r["controller"] == c and r["axis"] == axis]
            xs = [points.index(r["point"]) for r in rows]
            top.plot(xs, [r["bandwidth"] for r in rows], marker, color=colour, label=f"{c}, {axis}")
            bottom.plot(xs, [r["peak_db"] for r in rows], marker, color=colour)
    top.set_ylabel("−3 dB bandwidth [rad/s]")
    bottom.set_ylabel("peak gain [dB]")
    bottom.set_xticks(range(len(points)), points, rotation=20)
    top.legend(fontsize=7, ncol=2)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    top.set_title("measured bandwidth and peak gain across the workspace")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
