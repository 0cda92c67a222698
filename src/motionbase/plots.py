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
