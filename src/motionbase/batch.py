"""Many closed-loop runs on both cores: e.g. the controller against perturbed payloads.

The closed loop runs in C without the GIL, so threads share the cores; only each run's
set-up and summary take the GIL.
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from motionbase.params import Params
from motionbase.simulate import simulate


def perturbed_payloads(
    params: Params, runs: int, *, mass_spread: float, com_spread: float, seed: int = 0
) -> list[Params]:
    """Plants whose payload mass is scaled by N(1, mass_spread) and whose CoM moves by N(0, com_spread) m."""
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if not (np.isfinite(mass_spread) and np.isfinite(com_spread)) or mass_spread < 0 or com_spread < 0:
        raise ValueError(f"spreads must be finite and >= 0, got {mass_spread}, {com_spread}")
    rng = np.random.default_rng(seed)
    scale = np.clip(rng.normal(1.0, mass_spread, runs), 0.5, 1.5)
    shift = rng.normal(0.0, com_spread, (runs, 3))
    mass, com = params.payload.mass, np.array(params.payload.com_offset)
    return [
        params.replace(**{"payload.mass": float(mass * s), "payload.com_offset": (com + d).tolist()})
        for s, d in zip(scale, shift)
    ]


def run_batch(
    params: Params,
    plants: list[Params],
    scenario: str = "paper",
    *,
    workers: int | None = None,
    progress: bool = True,
    **options: Any,
) -> list[dict[str, Any]]:
    """Simulate the controller of ``params`` on each plant; one row of figures per run."""
    workers = workers or os.cpu_count() or 1

    def one(plant: Params) -> dict[str, Any]:
        summary = simulate(params, scenario, plant_params=plant, **options).summary()
        row: dict[str, Any] = {"mass": plant.payload.mass, "com": list(plant.payload.com_offset)}
        for axis, a in summary["axes"].items():
            row[f"peak_error_{axis}"] = a["peak_error_after_0.3s"]
        row["peak_current"] = max(leg["peak_current"] for leg in summary["legs"].values())
        row["peak_voltage"] = max(leg["peak_voltage"] for leg in summary["legs"].values())
        return row

    rows: list[dict[str, Any]] = []
    with ThreadPoolExecutor(max_workers=workers) as pool:
        bar = _progress(len(plants), progress)
        for row in pool.map(one, plants):
            rows.append(row)
            bar.update(1)
        bar.close()
    return rows


def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, file=sys.stderr, unit="run", desc="batch")
