"""An interactive 3D view of a run: the platform moving, beside its pose and leg plots.

``motionbase view DIR`` reads a run folder (``timeseries.csv``, ``params.toml``, and
``summary.json`` when there is one: :mod:`~motionbase.outputs.view.reader`) and writes one
self-contained HTML file (:mod:`~motionbase.outputs.view.page`): plotly with its JavaScript
embedded, so it opens without a network. ``figure(result)`` returns the same figure for a
notebook (:mod:`~motionbase.outputs.view.scene`); headless Chromium takes screenshots of the
page (:mod:`~motionbase.outputs.view.browser`). See ``docs/view.md``.
"""

from motionbase.outputs.view.browser import ChromiumUnavailable, find_chromium, page_errors, screenshot, screenshots
from motionbase.outputs.view.page import write_html
from motionbase.outputs.view.reader import MAX_ROWS, Run, ViewError, from_result, load_run
from motionbase.outputs.view.scene import (
    FPS,
    HEAD,
    MAX_FRAMES,
    SLOW,
    Mark,
    deck_points,
    drawn,
    figure,
    frame_indices,
    marks,
    rotation,
    stroke_margin,
)

__all__ = [
    "FPS",
    "HEAD",
    "MAX_FRAMES",
    "MAX_ROWS",
    "SLOW",
    "ChromiumUnavailable",
    "Mark",
    "Run",
    "ViewError",
    "deck_points",
    "drawn",
    "figure",
    "find_chromium",
    "frame_indices",
    "from_result",
    "load_run",
    "marks",
    "page_errors",
    "rotation",
    "screenshot",
    "screenshots",
    "stroke_margin",
    "write_html",
]
