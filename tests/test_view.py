"""The 3D view: run folders, geometry in the drawing, decimation, events, the page in headless Chromium."""

from __future__ import annotations

import re

import numpy as np
import pytest

import motionbase as mb
from motionbase.apps.cli import main
from motionbase.outputs import view

plotly = pytest.importorskip("plotly")


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """A 10 s paper run folder written by ``motionbase simulate``."""
    out = tmp_path_factory.mktemp("view") / "paper"
    assert main(["simulate", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def paper_page(paper_run):
    """The run's figure and page, written by ``motionbase view``."""
    assert main(["view", str(paper_run)]) == 0
    return view.load_run(paper_run), paper_run / "view.html"


def test_run_folder_holds_the_parameters(paper_run, params):
    written = mb.Params.from_toml(paper_run / "params.toml")
    assert written.to_dict() == params.to_dict()
    run = view.load_run(paper_run)
    assert run.x.shape == run.l.shape == (len(run.t), 3) and run.x_cmd is not None
    assert run.t[-1] == pytest.approx(10.0, abs=0.01)


def test_drawn_legs_are_the_recorded_legs(paper_run, params):
    """The deck joints the view draws, from the recorded pose, are the recorded leg lengths away from the base."""
    run = view.load_run(paper_run)
    joints = view.deck_points(params, run.x)["joints"]
    lengths = np.linalg.norm(joints - np.array(params.geometry.base_joints)[None], axis=2)
    assert np.max(np.abs(lengths - run.l)) < 1e-8  # the CSV's 10 significant digits


def test_drawing_frame_is_z_up_and_not_mirrored(params):
    flip = view.drawn(np.eye(3))
    assert np.linalg.det(flip) == pytest.approx(1.0)  # a rotation: handedness kept
    raised = view.deck_points(params, np.array([[-0.2, 0.0, 0.0]]))  # z down: p 0.2 m up
    assert view.drawn(raised["pivot"])[0] == pytest.approx([0.0, 0.0, 0.2])
    rolled = view.deck_points(params, np.array([[0.0, 0.2, 0.0]]))["joints"][0]
    # positive roll about x forward lowers the right side (y > 0, z down): leg 2's joint goes down
    assert view.drawn(rolled)[1, 2] < view.drawn(view.deck_points(params, np.zeros((1, 3)))["joints"][0])[1, 2]


def test_frames_every_thirtieth_and_at_events():
    t = np.arange(20000) / 1000.0  # 20 s at 1 kHz
    events = [3.0007, 12.3456]
    index = view.frame_indices(t, 30.0, events)
    assert 20 * 30 <= len(index) <= 20 * 30 + 1 + len(events)
    assert np.max(np.diff(t[index])) <= 1 / 30 + 1e-3
    assert index[0] == 0 and index[-1] == len(t) - 1
    for e in events:
        assert np.min(np.abs(t[index] - e)) < 1e-3  # the event's own sample has a frame


def test_figure_animates_the_deck_and_the_cursor(paper_page):
    run, _ = paper_page
    fig = view.figure(run)
    times = np.array(fig.layout.meta["frame_times"])
    assert len(fig.frames) == len(times) and 295 <= len(times) <= 305
    low, high = int(np.argmax(run.x[:, 0])), int(np.argmin(run.x[:, 0]))
    frame_of = [int(np.argmin(np.abs(times - run.t[k]))) for k in (low, high)]
    decks = []
    for k in frame_of:
        frame = fig.frames[k]
        mesh = next(d for d in frame.data if d.type == "mesh3d")
        decks.append(np.mean(mesh.z))
        cursors = [d for d in frame.data if d.type == "scatter"]
        assert len(cursors) == 3 and all(c.x[0] == pytest.approx(times[k], abs=1e-6) for c in cursors)
    # z down in the run, up in the drawing: the lowest p draws the deck 0.4 m below the highest
    assert decks[1] - decks[0] == pytest.approx(run.x[low, 0] - run.x[high, 0], abs=0.02)
    colours = np.concatenate([np.asarray(f.data[0].line.color, float) for f in fig.frames])
    assert 0.0 <= colours.min() < colours.max() <= 1.0


def test_page_is_self_contained(paper_page):
    _, page = paper_page
    html = page.read_text(encoding="utf-8")
    # nothing loaded from elsewhere: no script, style sheet, image or frame with an address
    assert not re.findall(r"<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)=", html)
    assert "Plotly.newPlot" in html and len(html) > 3_000_000  # plotly.js itself is inside


def test_events_from_the_summary_and_from_a_status_column(paper_run, params):
    run = view.load_run(paper_run)
    run.events = {"voltage_limited": {"first": 2.5, "periods": 10, "time": 0.001}}
    run.fault = {"time": 6.0, "status": ["sensor_fault"], "stop_duration": 1.25}
    found = view.marks(run)
    assert [(m.name, m.start, m.end, m.kind) for m in found] == [
        ("voltage_limited", 2.5, None, "limit"),
        ("fault", 6.0, 7.25, "fault"),
    ]
    fig = view.figure(run)
    assert min(abs(t - 2.5) for t in fig.layout.meta["frame_times"]) < 1e-3
    assert any(s.type == "rect" and s.x0 == 6.0 and s.x1 == 7.25 for s in fig.layout.shapes)
    # a status column: exact intervals, chattering closer than a frame merged
    from motionbase.core.result import STATUS_BITS

    status = np.zeros(len(run.t), dtype=np.int64)
    status[(run.t >= 1.0) & (run.t < 1.5)] |= STATUS_BITS["current_limited"]
    status[(run.t >= 1.51) & (run.t < 1.6)] |= STATUS_BITS["current_limited"]
    status[run.t >= 8.0] |= STATUS_BITS["stopping"]
    run.status = status
    run.fault = None
    run.events = {"sensor_fault": {"first": 4.0004, "periods": 3, "time": 0.0003}}  # between two samples
    found = view.marks(run, min_gap=1 / 30)
    assert [(m.name, round(m.start, 4), m.end and round(m.end, 3)) for m in found] == [
        ("current_limited", 1.0, 1.599),
        ("stopping", 8.0, round(run.t[-1], 3)),
        ("sensor_fault", 4.0004, None),
    ]


def test_the_view_of_a_result_is_a_figure(params):
    result = mb.simulate(params, "paper", duration=0.5)
    fig = view.figure(result, fps=20)
    assert isinstance(fig, plotly.graph_objects.Figure) and 10 <= len(fig.frames) <= 12


def test_view_errors_are_one_line(tmp_path, paper_run, capsys):
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "timeseries.csv").write_text((paper_run / "timeseries.csv").read_text())
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "params.toml").write_text((paper_run / "params.toml").read_text())
    (broken / "timeseries.csv").write_text("t,z,phi,theta,l1,l3\n0,0,0,0,2.2,2.2\n")
    for argv, message in [
        (["view", str(tmp_path / "nowhere")], "nowhere: not a run folder"),
        (["view", str(bare)], "params.toml: missing"),
        (["view", str(broken)], "timeseries.csv: missing column 'l2'"),
        (["view", str(paper_run), "--fps", "0"], "must be a positive number"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    # an old folder without params.toml: the platform given instead
    assert main(["view", str(bare), "--params", str(paper_run / "params.toml")]) == 0


def _image(path):
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(np.int64)


def _deck_rows(image, left):
    """Rows of the deck's outline colour (#1f3b73) in the 3D half of the page."""
    scene = image[:, :left]
    near = np.abs(scene - np.array([0x1F, 0x3B, 0x73])).sum(axis=2) < 40
    return np.flatnonzero(near.any(axis=1)), int(near.sum())


@pytest.mark.heavy
@pytest.mark.slow
def test_page_renders_in_headless_chromium(paper_page, tmp_path):
    if view.find_chromium() is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    run, page = paper_page
    times = view.figure(run).layout.meta["frame_times"]
    low, high = int(np.argmax(run.x[:, 0])), int(np.argmin(run.x[:, 0]))  # z down: p lowest, highest
    frames = [int(np.argmin(np.abs(np.array(times) - run.t[k]))) for k in (low, high)]
    pngs = [tmp_path / "low.png", tmp_path / "high.png"]
    try:
        messages = view.screenshots(page, [(float(run.t[low]), pngs[0]), (float(run.t[high]), pngs[1])])
    except view.ChromiumUnavailable as error:
        pytest.skip(f"chromium cannot run here: {error}")
    assert not view.page_errors(messages), messages
    ready = [m for m in messages if "MBVIEW-READY" in m]
    assert [int(m.split()[3]) for m in ready] == frames, messages  # each shot shows its own frame
    shots = [_image(png) for png in pngs]
    width = shots[0].shape[1]
    for image in shots:
        assert image.shape[:2] == (1000, 1600)
        not_white = (image < 245).any(axis=2).mean()
        assert not_white > 0.05 and len(np.unique(image.reshape(-1, 3), axis=0)) > 500  # not blank
    moved = np.abs(shots[0] - shots[1]).sum(axis=2) > 30
    scene, plots = moved[:, : int(0.5 * width)], moved[:, int(0.58 * width) :]
    assert scene.sum() > 2000 and scene.sum() > 3 * plots.sum()  # the platform moved, the plots only by the cursor
    (low_rows, low_n), (high_rows, high_n) = (_deck_rows(image, int(0.5 * width)) for image in shots)
    assert low_n > 200 and high_n > 200
    assert np.median(high_rows) < np.median(low_rows) - 20  # the raised deck is higher on the screen
