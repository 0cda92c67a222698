"""The files of an objective motion cueing test (``studies.omct.OMCT``): ``omct.csv``, ``summary.json``, ``omct.png``.

:func:`write_outputs` writes them into a folder (the command stages the folder, so they appear
together or not at all); :func:`format_table` is the terminal's table.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from motionbase.core import guards
from motionbase.outputs.staging import write_atomic
from motionbase.studies.omct import OMCT, REFERENCE_OMEGA, TARGETS, by_name

CSV_HEADER = "test,input,output,omega_rad_s,gain,phase_deg"
UNITS = {"fx": "m/s²", "fy": "m/s²", "fz": "m/s²", "p": "rad/s", "q": "rad/s", "r": "rad/s"}
# the figure's panels: a title and the tests drawn in it
PANELS = (
    ("rotational", ("pitch", "roll")),
    ("specific force", ("surge", "sway", "heave")),
    ("rotation → specific force", ("pitch to surge", "roll to sway")),
    ("specific force → rotation", ("surge to pitch", "sway to roll")),
)


def write_csv(result: OMCT, path: Path) -> None:
    """``omct.csv``: one row per applicable test and frequency, phase in degrees in (−180, 180]."""
    lines = [CSV_HEADER]
    for row in result.rows():
        lines.append(
            f"{row['test']},{row['input']},{row['output']},{row['omega_rad_s']:.6g},{row['gain']:.6g},"
            f"{row['phase_deg']:.6g}"
        )
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_outputs(result: OMCT, out: Path, provenance: dict[str, Any] | None = None) -> list[str]:
    """Write ``omct.csv``, ``summary.json`` and ``omct.png`` into ``out``; return the names written."""
    summary = result.summary()
    if provenance is not None:
        summary["provenance"] = provenance
    write_atomic(out / "omct.csv", lambda p: write_csv(result, p))
    write_atomic(out / "summary.json", lambda p: p.write_text(guards.strict_json(summary)))
    write_atomic(out / "omct.png", lambda p: figure(result, p))
    return ["omct.csv", "summary.json", "omct.png"]


def _unwrapped(h: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Phase in degrees, unwrapped along frequency, shifted by whole turns to its wrapped value at 1 rad/s.

    So the figure reads at 1 rad/s what ``omct.csv`` and the table say there, (−180°, 180°].
    """
    phase = np.degrees(np.unwrap(np.angle(h)))
    k = int(np.argmin(np.abs(np.log(omega / REFERENCE_OMEGA))))
    return phase - 360.0 * np.round((phase[k] - np.degrees(np.angle(h[k]))) / 360.0)


def figure(result: OMCT, path: Path) -> None:
    """Gain and phase per test: the whole chain measured (markers) and, for the washout, its transfer function (lines).

    The issue's targets at 1 rad/s are marked where they apply; the standard's own reference
    boundaries were not at hand, and the figure says so rather than draw any.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(PANELS), figsize=(17, 7.5), sharex=True)
    w = result.omega
    for col, (title, names) in enumerate(PANELS):
        gain_ax, phase_ax = axes[0, col], axes[1, col]
        for k, name in enumerate(names):
            t = by_name(name)
            color, marker = f"C{k}", "oxs"[k]  # pitch and roll (surge and sway) coincide: the marker tells them apart
            h = result.response(name)
            label = f"{t.number} {name} ({t.input}→{t.output})"
            style = {"color": color, "marker": marker, "ms": 7 - 2 * k, "lw": 1.2, "ls": "-:"[k % 2]}
            gain_ax.loglog(w, np.abs(h), label=label, **style)
            phase_ax.semilogx(w, _unwrapped(h, w), **style)
            if name in result.model:
                m = result.model[name]
                gain_ax.loglog(w, np.abs(m), "--", color=color, lw=0.9, alpha=0.7)
                phase_ax.semilogx(w, _unwrapped(m, w), "--", color=color, lw=0.9, alpha=0.7)
            if name in TARGETS:
                target = TARGETS[name]
                if "gain_min" in target:
                    gain_ax.plot([REFERENCE_OMEGA], [target["gain_min"]], "^", color=color, ms=8, mfc="none")
                bound = target["phase_abs_max"]
                phase_ax.errorbar(
                    [REFERENCE_OMEGA * (1.0 + 0.04 * k)], [0.0], yerr=[[bound], [bound]], color=color, capsize=4, lw=1.5
                )
        unit_in, unit_out = UNITS[by_name(names[0]).input], UNITS[by_name(names[0]).output]
        gain_ax.set_title(title)
        gain_ax.set_ylabel(f"gain [{unit_out} per {unit_in}]" if unit_in != unit_out else "gain [-]")
        phase_ax.set_ylabel("phase [deg]")
        phase_ax.set_xlabel("ω [rad/s]")
        gain_ax.legend(loc="lower center", fontsize=8)
        for ax in (gain_ax, phase_ax):
            ax.grid(True, which="both", alpha=0.3)
    chain = f"whole chain ({result.cueing}, governor, controller, plant)" if result.closed_loop else "cueing alone"
    model = "; dashed the washout's own transfer function (linear)" if result.model else ""
    fig.suptitle(
        f"Objective motion cueing test, {result.cueing}: markers the {chain}{model}\n△ and bars: issue 24's targets "
        "at 1 rad/s (gain ≥ 0.5, |phase| ≤ 40°; heave |phase| ≤ 90°), not the standard's; the standard's reference "
        "boundaries were not at hand and are not drawn",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def format_table(result: OMCT) -> str:
    """The terminal's table: per test the gain and phase at 1 rad/s, the notes, and the targets."""
    chain = (
        f"the whole chain ({result.cueing}, governor, controller, complete plant)"
        if result.closed_loop
        else f"the {result.cueing}'s command alone"
    )
    lines = [
        f"objective motion cueing test, cueing {result.cueing}, {chain}; at {REFERENCE_OMEGA:g} rad/s "
        f"({len(result.omega)} frequencies {result.omega[0]:.3g}-{result.omega[-1]:.4g} rad/s in omct.csv)",
        f"{'test':<20} {'in':>3} {'out':>4} {'gain':>9} {'phase':>8} {'washout TF':>18}  note",
    ]
    k = int(np.argmin(np.abs(np.log(result.omega / REFERENCE_OMEGA))))
    for t in result.tests:
        if not t.applies:
            lines.append(f"{t.number:>2} {t.name:<17} {t.input:>3} {t.output:>4} {'-':>9} {'-':>8} {'-':>18}  {t.note}")
            continue
        gain, phase = result.at(t.name)
        model = ""
        if t.name in result.model:
            m = result.model[t.name][k]
            model = f"{abs(m):.3g} ∠ {np.degrees(np.angle(m)):+.0f}°"
        lines.append(
            f"{t.number:>2} {t.name:<17} {t.input:>3} {t.output:>4} {gain:>9.3g} {phase:>+7.1f}° {model:>18}  {t.note}"
        )
    lines.append("gain in output per input unit (m/s², rad/s); phase of the head's motion against the vehicle's")
    for name, target in result.targets().items():
        wanted = []
        if "gain_min" in target:
            wanted.append(f"gain >= {target['gain_min']:g}")
        wanted.append(f"|phase| <= {target['phase_abs_max']:g}°")
        verdict = "met" if target["met"] else "NOT met"
        lines.append(
            f"target {name} at 1 rad/s ({', '.join(wanted)}): {target['gain']:.3g} ∠ {target['phase_deg']:+.0f}°, "
            f"{verdict}"
        )
    summary = result.summary()
    lines.append(
        f"governor active at most {100 * summary['governor_share_max']:.2f} % of a run; workspace limiter "
        f"{100 * summary['limiter_share_max']:.2f} %; the tilt's rate limit acted in "
        f"{len(summary['tilt_rate_limited'])} runs (a describing function there)"
    )
    return "\n".join(lines)
