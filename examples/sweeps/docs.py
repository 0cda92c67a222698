"""Run the sweeps of docs/sweeps.md and write their figures and numbers into the docs.

    .venv/bin/python examples/sweeps/docs.py            # about 4 minutes on 2 cores

Each sweep goes to ``results/sweeps/NAME`` (a finished one is reused: ``resume``), its
figure to ``docs/figures/sweep_NAME.png``, and the tables between the ``results`` markers
of ``docs/sweeps.md`` are rewritten from the sweeps' tables, never typed by hand.
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

import numpy as np

from motionbase.apps.cli.sweep import report
from motionbase.outputs import sweep_files
from motionbase.studies import sweep as sw

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DOC = ROOT / "docs" / "sweeps.md"
NAMES = ("filter", "filter_step", "payload", "payload_montecarlo")
MM, DEG = 1e3, float(np.degrees(1.0))


def run(name: str, out: Path):
    """Run one sweep of the docs (reusing a finished one) and copy its figure."""
    sweep = sw.load(HERE / f"{name}.toml")
    try:
        frame, outcome, _ = sweep_files.run_into(sweep, out / name, resume=True)
    except sw.SweepError:  # the folder holds an older sweep (another base or file): start over
        frame, outcome, _ = sweep_files.run_into(sweep, out / name)
    shutil.copyfile(out / name / "sweep.png", ROOT / "docs" / "figures" / f"sweep_{name}.png")
    print(f"{name}: {report(frame, sweep, outcome)}", file=sys.stderr)
    return frame


def filter_table(frame, step) -> str:
    """The filter sweeps as a Markdown table, one row per frequency."""
    lines = [
        "| filter | heave rms error | roll rms error | pitch rms error | peak voltage | peak current "
        "| step: error at 0.1 s | step: peak voltage | step: peak current |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for (_, r), (_, s) in zip(frame.iterrows(), step.iterrows()):
        lines.append(
            f"| {r['control.filter_hz']:.0f} Hz | {MM * r['z.rms_error_after_0.3s']:.4f} mm "
            f"| {DEG * r['phi.rms_error_after_0.3s']:.5f}° | {DEG * r['theta.rms_error_after_0.3s']:.5f}° "
            f"| {r['legs.peak_voltage']:.1f} V | {r['legs.peak_current']:.2f} A "
            f"| {MM * s['z.error_at_0.1s']:.4f} mm | {s['legs.peak_voltage']:.1f} V | {s['legs.peak_current']:.1f} A |"
        )
    return "\n".join(lines)


def payload_table(grid, monte_carlo) -> str:
    """The payload sweeps against the nominal payload, as a Markdown table."""
    nominal = grid[(grid["plant.payload.mass"] == 4000.0) & (grid["plant.payload.com_offset[0]"] == 0.0)].iloc[0]
    keys = [
        ("z.peak_error_after_0.3s", "heave peak error", MM, "mm", ".4f"),
        ("z.rms_error_after_0.3s", "heave rms error", MM, "mm", ".4f"),
        ("phi.peak_error_after_0.3s", "roll peak error", DEG, "°", ".5f"),
        ("phi.rms_error_after_0.3s", "roll rms error", DEG, "°", ".5f"),
        ("theta.peak_error_after_0.3s", "pitch peak error", DEG, "°", ".5f"),
    ]
    lines = [
        "| figure of merit | nominal payload | grid: worst (mass, CoM x) | Monte Carlo: median | 95 % | worst "
        "| worst / nominal |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for key, label, scale, unit, fmt in keys:
        worst = grid.loc[grid[key].idxmax()]
        values = monte_carlo[key].to_numpy()
        lines.append(
            f"| {label} | {scale * nominal[key]:{fmt}} {unit} "
            f"| {scale * worst[key]:{fmt}} {unit} ({worst['plant.payload.mass']:.0f} kg, "
            f"{worst['plant.payload.com_offset[0]']:+.3f} m) "
            f"| {scale * np.median(values):{fmt}} {unit} | {scale * np.quantile(values, 0.95):{fmt}} {unit} "
            f"| {scale * values.max():{fmt}} {unit} | {max(values.max(), worst[key]) / nominal[key]:.1f}× |"
        )
    best = grid.loc[grid["z.rms_error_after_0.3s"].idxmin()]
    lines += [
        "",
        f"The heave error is smallest not at the nominal payload but at {best['plant.payload.mass']:.0f} kg "
        f"(CoM x {best['plant.payload.com_offset[0]']:+.3f} m): {MM * best['z.rms_error_after_0.3s']:.4f} mm rms, "
        f"against {MM * nominal['z.rms_error_after_0.3s']:.4f} mm at 4000 kg.",
    ]
    return "\n".join(lines)


def correlation_table(monte_carlo) -> str:
    """Correlations of the Monte Carlo errors with each drawn parameter."""
    drawn = [c for c in monte_carlo.columns if c.startswith("plant.")]
    lines = [
        "| correlation with | " + " | ".join(f"`{c.removeprefix('plant.payload.')}`" for c in drawn) + " |",
        "|---|" + "---:|" * len(drawn),
    ]
    for key, label in (("z.rms_error_after_0.3s", "heave rms error"), ("phi.rms_error_after_0.3s", "roll rms error")):
        r = [np.corrcoef(monte_carlo[c], monte_carlo[key])[0, 1] for c in drawn]
        lines.append(f"| {label} | " + " | ".join(f"{v:+.2f}" for v in r) + " |")
    return "\n".join(lines)


def replace(text: str, name: str, block: str) -> str:
    """Replace the text between the ``results:NAME`` markers."""
    pattern = re.compile(rf"(<!-- results:{name} -->\n).*?(<!-- /results:{name} -->)", re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no results:{name} markers")
    return pattern.sub(lambda m: m.group(1) + block + "\n" + m.group(2), text)


def main() -> None:
    """Run the sweeps, write the figures and the tables."""
    out = ROOT / "results" / "sweeps"
    frames = {name: run(name, out) for name in NAMES}
    text = DOC.read_text()
    text = replace(text, "filter", filter_table(frames["filter"], frames["filter_step"]))
    text = replace(text, "payload", payload_table(frames["payload"], frames["payload_montecarlo"]))
    text = replace(text, "correlation", correlation_table(frames["payload_montecarlo"]))
    DOC.write_text(text)
    print(f"wrote {DOC} and docs/figures/sweep_*.png", file=sys.stderr)


if __name__ == "__main__":
    main()
