"""Sweeps: the sweep file, runs reproducible alone, threads and a Dask cluster giving the same bits,
a worker lost mid-sweep, an interrupted sweep resumed."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import motionbase as mb
from motionbase.apps.cli import main
from motionbase.outputs import sweep_files
from motionbase.studies import sweep as sw

SHORT = 0.2  # s per run: the tests check bookkeeping, not physics

MONTE_CARLO = {
    "sweep": {"seed": 7, "samples": 6, "metrics": ["*.peak_error_after_0.1s", "legs.peak_voltage"]},
    "scenario": {"name": "paper", "duration": SHORT, "start": "on-trajectory"},
    "grid": {"control.filter_hz": [100, 200]},
    "plant": {
        "random": {
            "payload.mass": {"uniform": [0.8, 1.2], "mode": "relative"},
            "payload.com_offset[0]": {"normal": [0.0, 0.05], "mode": "offset"},
        }
    },
}


@pytest.fixture(scope="module")
def monte_carlo():
    return sw.from_dict(MONTE_CARLO, source="monte_carlo")


@pytest.fixture(scope="module")
def reference(monte_carlo):
    """The sweep on one local thread: the table every other engine must reproduce."""
    return sw.table(monte_carlo, sw.execute(monte_carlo, workers=1, progress=False).rows)


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# -- the sweep file -----------------------------------------------------------------------------


def test_runs_are_the_grid_times_the_samples_last_key_fastest():
    sweep = sw.from_dict(
        {
            "scenario": {"duration": SHORT},
            "grid": {
                "control.filter_hz": {"start": 50, "stop": 400, "num": 4, "spacing": "log"},
                "payload.mass": {"start": 0.9, "stop": 1.1, "num": 3, "mode": "relative"},
            },
            "plant": {"grid": {"payload.com_offset[2]": {"values": [-0.1, 0.1], "mode": "offset"}}},
        }
    )
    assert sweep.runs == 4 * 3 * 2
    assert sweep.columns == ("control.filter_hz", "payload.mass", "plant.payload.com_offset[2]")
    filters = [sweep.values(k)["control.filter_hz"] for k in range(0, sweep.runs, 6)]
    np.testing.assert_allclose(filters, [50, 100, 200, 400], rtol=1e-12)
    assert sweep.values(1) == {"control.filter_hz": 50.0, "payload.mass": 3600.0, "plant.payload.com_offset[2]": -0.51}
    assert sweep.values(2)["payload.mass"] == pytest.approx(4000.0)
    with pytest.raises(IndexError):
        sweep.values(sweep.runs)


def test_one_element_of_a_matrix_can_vary():
    sweep = sw.from_dict(
        {
            "scenario": {"duration": SHORT},
            "grid": {"geometry.platform_joints[1][0]": {"values": [-0.01, 0.01], "mode": "offset"}},
        }
    )
    base = np.array(sweep.base.geometry.platform_joints)
    params, plant = sweep.platforms(sweep.values(1))
    changed = np.array(params.geometry.platform_joints)
    assert plant is None and changed[1, 0] == base[1, 0] + 0.01
    changed[1, 0] = base[1, 0]
    assert np.array_equal(changed, base)
    with pytest.raises(
        sw.SweepError, match=r"payload\.inertia is a matrix: vary one element, e\.g\. 'payload\.inertia\[0\]\[0\]'"
    ):
        sw.from_dict({"grid": {"payload.inertia[0]": [1.0]}})


def test_plant_only_changes_leave_the_controller_its_model(monte_carlo):
    values = monte_carlo.values(3)
    params, plant = monte_carlo.platforms(values)
    assert params.payload == monte_carlo.base.payload  # the controller's model
    assert params.control.filter_hz == values["control.filter_hz"]  # a change of both
    assert plant is not None and plant.payload.mass == values["plant.payload.mass"]
    assert plant.payload.com_offset[0] == values["plant.payload.com_offset[0]"]
    assert plant.payload.com_offset[1:] == monte_carlo.base.payload.com_offset[1:]
    direct = mb.simulate(params, "paper", duration=SHORT, start="on-trajectory", plant_params=plant)
    assert np.array_equal(monte_carlo.simulate(values).x, direct.x)
    # the same mass change for both: the controller knows it, and the run differs
    both = sw.from_dict({**MONTE_CARLO, "random": MONTE_CARLO["plant"]["random"], "plant": {}})
    knows = both.simulate({k.removeprefix("plant."): v for k, v in values.items()})
    assert knows.params.payload.mass == values["plant.payload.mass"]
    assert not np.array_equal(knows.x, direct.x)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[grid]\n"payload.mas" = [1, 2]\n', r"grid\.'payload\.mas': unknown parameter key .*'payload\.mass'"),
        ('[grid]\n"payload.com_offset" = [1, 2]\n', r"is a vector: vary one element"),
        ('[grid]\n"payload.com_offset[3]" = [1, 2]\n', r"has 3 components, no \[3\]"),
        ('[grid]\n"payload.mass" = []\n', r"non-empty list"),
        ('[grid]\n"payload.mass" = {start = 1, stop = 2}\n', r"\.num: missing"),
        ('[random]\n"payload.mass" = {uniform = [2, 1]}\n', r"uniform: must be \[low, high\]"),
        ('[random]\n"payload.mass" = {gamma = [2, 1]}\n', r"gamma: unknown key"),
        ("[sweep]\nsamples = 3\n", r"without \[random\] draws"),
        ("[sweep]\nbase = 'nowhere.toml'\n", r"nowhere\.toml: cannot read"),
        ("[sweep]\nmetrics = ['z.peak']\n", r"sweep\.metrics: 'z\.peak' matches no figure of merit"),
        ("[sweep]\nsed = 1\n", r"sweep\.sed: unknown key \(did you mean 'seed'\?\)"),
        ("[scenario]\nname = 'circle'\n", r"scenario: (simulate: )?unknown scenario 'circle'"),
        ("[scenario]\nduration = 'long'\n", r"scenario\.duration: must be float"),
        ("[scenario]\nstart = 'upside-down'\n", r"scenario: start"),
        ("grid = 3\n", r"grid: must be a table"),
        ("[sweep\n", r"not valid TOML"),
    ],
)
def test_bad_sweep_files_are_rejected_naming_the_file_and_key(tmp_path, text, message):
    path = write(tmp_path / "bad.toml", text)
    with pytest.raises(sw.SweepError, match=message) as error:
        sw.load(path)
    assert str(error.value).startswith(str(path))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2


def test_the_base_may_be_a_file_relative_to_the_sweep_file(tmp_path):
    params = mb.Params.preset("paper").replace(**{"payload.mass": 3000.0})
    write(tmp_path / "light.toml", 'extends = "paper"\n[payload]\nmass = 3000.0\n')
    sweep = sw.load(write(tmp_path / "s.toml", "[sweep]\nbase = 'light.toml'\n[scenario]\nduration = 0.1\n"))
    assert sweep.base == params


# -- runs --------------------------------------------------------------------------------------


def test_every_row_reruns_alone(monte_carlo, reference):
    for k in (0, 5, 11):
        row = reference.iloc[k].to_dict()
        values = {c: row[c] for c in monte_carlo.columns}
        assert values == monte_carlo.values(k)  # the draws of run k depend on (seed, k) only
        again = monte_carlo.measure(values)
        for name in monte_carlo.metric_names:  # the same bits: NaN where there was no fault
            assert np.array_equal(again[name], row[name], equal_nan=True), name


def test_threads_give_the_same_bits_in_any_order(monte_carlo, reference):
    order = np.random.default_rng(1).permutation(monte_carlo.runs).tolist()
    two = sw.execute(monte_carlo, order, workers=2, chunk=1, progress=False)
    assert sw.table(monte_carlo, two.rows).equals(reference)


def test_an_impossible_run_is_a_row_with_its_error(tmp_path):
    sweep = sw.from_dict(
        {
            "sweep": {"samples": 12, "seed": 3},
            "scenario": {"duration": SHORT},
            "plant": {"random": {"payload.mass": {"normal": [1.0, 1.0], "mode": "relative"}}},
        }
    )
    frame = sw.table(sweep, sw.execute(sweep, progress=False).rows)
    negative = frame["plant.payload.mass"] <= 0
    assert negative.any() and (~negative).any()
    assert (frame.loc[negative, "error"].str.contains("payload.mass: must be > 0")).all()
    assert frame.loc[negative, list(sweep.metric_names)].isna().all().all()
    assert (frame.loc[~negative, "error"] == "").all()
    assert np.isfinite(frame.loc[~negative, "z.peak_error_after_0.1s"]).all()


# -- Dask ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as local,
        distributed.Client(local) as client,
    ):
        yield client


@pytest.mark.slow  # starts a LocalCluster
def test_a_dask_cluster_gives_the_same_tables_bit_for_bit(monte_carlo, reference, cluster, tmp_path):
    order = np.random.default_rng(2).permutation(monte_carlo.runs).tolist()
    outcome = sw.execute(monte_carlo, order, scheduler=cluster, chunk=2, progress=False)
    assert outcome.engine == "dask" and outcome.tasks == monte_carlo.runs // 2
    (tmp_path / "local").mkdir()
    (tmp_path / "dask").mkdir()
    sweep_files.write_table(reference, tmp_path / "local")
    sweep_files.write_table(sw.table(monte_carlo, outcome.rows), tmp_path / "dask")
    for name in ("runs.parquet", "runs.csv"):
        assert (tmp_path / "local" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes(), name
    assert sweep_files.read_table(tmp_path / "dask" / "runs.csv").equals(reference)  # the CSV keeps the bits


def test_the_command_on_a_scheduler_writes_the_same_table(cluster, tmp_path):
    path = sweep_file(tmp_path, 4)
    assert main(["sweep", str(path), "--out", str(tmp_path / "local"), "--no-progress"]) == 0
    address = cluster.scheduler.address
    assert main(["sweep", str(path), "--out", str(tmp_path / "dask"), "--scheduler", address, "--no-progress"]) == 0
    for name in ("runs.parquet", "runs.csv"):
        assert (tmp_path / "local" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes(), name
    assert '"engine": "dask"' in (tmp_path / "dask" / "sweep.json").read_text()


@pytest.mark.slow  # starts a LocalCluster and kills a worker
def test_a_worker_killed_mid_sweep_loses_and_duplicates_no_run(cluster):
    sweep = sw.from_dict({**MONTE_CARLO, "sweep": {**MONTE_CARLO["sweep"], "samples": 30}}, source="kill")
    expected = sw.table(sweep, sw.execute(sweep, progress=False).rows)
    killed: list[int] = []
    seen: list[int] = []

    def kill_once(rows):
        seen.extend(row["run"] for row in rows)
        if killed:
            return
        processing = cluster.processing()
        pids = cluster.run(os.getpid)
        busy = [address for address, keys in processing.items() if keys]
        assert busy, "no worker had work when the first chunk finished"
        os.kill(pids[busy[0]], signal.SIGKILL)
        killed.append(pids[busy[0]])

    outcome = sw.execute(sweep, scheduler=cluster, chunk=2, progress=False, on_chunk=kill_once)
    assert killed and killed[0] not in cluster.run(os.getpid).values()
    assert sorted(seen) == list(range(sweep.runs))  # every run once: the killed worker's chunks were rerun
    assert sw.table(sweep, outcome.rows).equals(expected)


# -- the command line and resume ------------------------------------------------------------------


def sweep_file(folder: Path, samples: int, duration: float = SHORT) -> Path:
    return write(
        folder / "mc.toml",
        f"""
[sweep]
seed = 11
samples = {samples}
metrics = ["z.*", "phi.peak_error_after_0.1s", "legs.peak_current"]
[scenario]
name = "paper"
duration = {duration}
start = "on-trajectory"
[grid]
"control.filter_hz" = [100, 300]
[plant.random]
"payload.mass" = {{ uniform = [0.8, 1.2], mode = "relative" }}
""",
    )


def test_the_command_writes_the_table_figure_and_provenance(tmp_path, capsys):
    path = sweep_file(tmp_path, 3)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "6 runs (6 now, 0 resumed), 0 failed" in printed
    for name in ("runs.parquet", "runs.csv", "sweep.png", "sweep.json"):
        assert (tmp_path / "out" / name).stat().st_size > 0, name
    assert not (tmp_path / "out" / sweep_files.PARTIAL).exists()
    frame = sweep_files.read_table(tmp_path / "out")
    assert list(frame["run"]) == list(range(6))
    assert sweep_files.read_table(tmp_path / "out" / "runs.csv").equals(frame)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "0"]) == 2


def test_runs_csv_names_each_columns_unit_and_reads_back_exact(tmp_path):
    """runs.csv's header gives SI units as timeseries.csv does; read_table strips them into attrs, same bits."""
    import pandas as pd

    text = sweep_file(tmp_path, 2).read_text()
    path = write(tmp_path / "all.toml", "\n".join(line for line in text.splitlines() if "metrics" not in line))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    raw = pd.read_csv(tmp_path / "out" / "runs.csv")
    header = list(raw.columns)
    assert header[:2] == ["run", "seed"] and header[-1] == "error"
    assert "control.filter_hz [Hz]" in header and "plant.payload.mass [kg]" in header
    for label in ("legs.peak_current [A]", "legs.peak_voltage [V]", "legs.peak_force [N]", "legs.stroke_used [-]"):
        assert label in header, header
    assert any(label.startswith("z.") and label.endswith(" [m]") for label in header)
    assert any(label.startswith("phi.") and label.endswith(" [rad]") for label in header)
    assert any(label.startswith("events.") and label.endswith(".time [s]") for label in header)
    frame = sweep_files.read_table(tmp_path / "out" / "runs.csv")
    parquet = sweep_files.read_table(tmp_path / "out")
    assert frame.equals(parquet) and "[" not in "".join(frame.columns)
    assert frame.attrs["units"] == parquet.attrs["units"]
    assert frame.attrs["units"]["plant.payload.mass"] == "kg" and "run" not in frame.attrs["units"]
    old = tmp_path / "old.csv"  # a table written before the units: its plain names read too
    raw.rename(columns=dict(zip(header, frame.columns))).to_csv(old, index=False, na_rep="nan")
    assert sweep_files.read_table(old).attrs["units"] == frame.attrs["units"]


# the command line in a process that kills itself (SIGKILL, nothing flushed or cleaned up) as its
# 13th chunk of runs starts: an interruption at a known point, whatever the machine's speed
KILLED_AT_CHUNK_13 = """
import os, signal, sys
from motionbase.apps import cli
from motionbase.studies import sweep
chunks, original = [], sweep.run_chunk
def run_chunk(s, runs):
    chunks.append(runs)
    if len(chunks) == 13:
        os.kill(os.getpid(), signal.SIGKILL)
    return original(s, runs)
sweep.run_chunk = run_chunk
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.mark.slow  # runs a sweep twice
def test_an_interrupted_sweep_resumes_from_its_partial_table(tmp_path):
    path = sweep_file(tmp_path, 20)
    out = tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--workers", "1", "--chunk", "1", "--no-progress"]
    killed = subprocess.run(
        [sys.executable, "-c", KILLED_AT_CHUNK_13, *argv], capture_output=True, text=True, timeout=120
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert not (out / "runs.parquet").exists()
    done = len((out / sweep_files.PARTIAL).read_text().splitlines()) - 1
    assert 1 <= done <= 12  # the rows of the chunks finished before the kill, not more
    sweep = sw.load(path)
    frame, outcome, _ = sweep_files.run_into(sweep, out, resume=True, progress=False, figures=False)
    assert len(outcome.rows) == sweep.runs - done  # only the missing runs ran
    fresh, _, _ = sweep_files.run_into(sweep, tmp_path / "fresh", progress=False, figures=False)
    assert frame.equals(fresh)
    # a partial table of another sweep is not mixed in
    other = dataclasses.replace(sweep, seed=12)
    write(out / sweep_files.PARTIAL, '{"fingerprint": "0000"}\n')
    with pytest.raises(sw.SweepError, match="of another sweep"):
        sweep_files.run_into(other, out, resume=True, progress=False, figures=False)


def test_batch_is_a_case_of_sweep(tmp_path, capsys):
    argv = ["batch", "--runs", "4", "--duration", str(SHORT), "--seed", "5", "--out", str(tmp_path)]
    assert main(argv) == 0
    assert "4 runs of 0.2 s" in capsys.readouterr().out
    frame = sweep_files.read_table(tmp_path)
    batch = sw.payload_batch(mb.Params.preset("paper"), 4, mass_spread=0.05, com_spread=0.02, duration=SHORT, seed=5)
    assert frame.equals(sw.table(batch, {k: batch.run(k) for k in range(4)}))
    assert frame["plant.payload.mass"].nunique() == 4


def test_a_cued_flight_is_a_scenario(tmp_path):
    t = np.arange(0.0, 1.0, 0.01)
    rows = np.column_stack([t, np.sin(2 * t), 0 * t, -9.81 + 0.5 * np.sin(3 * t), 0.05 * np.sin(t), 0 * t, 0 * t])
    write(
        tmp_path / "flight.csv",
        "t,fx,fy,fz,p,q,r\n" + "\n".join(",".join(f"{v!r}" for v in r.tolist()) for r in rows) + "\n",
    )
    text = (
        '[sweep]\nmetrics = ["z.*"]\n[scenario]\nflight = "flight.csv"\n[plant.grid]\n"payload.mass" = [3800, 4200]\n'
    )
    sweep = sw.load(write(tmp_path / "cue.toml", text))
    assert sweep.scenario["name"] == "cued"
    result = sweep.simulate(sweep.values(1))
    assert result.scenario.name.startswith("cued") and result.settings["derivatives"] == "exact"
    assert result.settings["start"] == "on-trajectory"  # on the washout's steady start, as motionbase cue
    frame = sw.table(sweep, sw.execute(sweep, progress=False).rows)
    assert (frame["error"] == "").all() and frame["z.peak_error_after_0.3s"].nunique() == 2
    bad = write(tmp_path / "bad.toml", '[scenario]\nflight = "nowhere.csv"\n')
    with pytest.raises(sw.SweepError, match=r"scenario\.flight: .*nowhere\.csv"):
        sw.load(bad)


def test_a_two_dimensional_grid_is_drawn_as_heat_maps(tmp_path):
    sweep = sw.from_dict(
        {
            "sweep": {"metrics": ["z.peak_error_after_0.1s"]},
            "scenario": {"duration": SHORT, "start": "on-trajectory"},
            "grid": {"control.filter_hz": {"start": 50, "stop": 400, "num": 3, "spacing": "log"}},
            "plant": {"grid": {"payload.mass": {"values": [0.9, 1.1], "mode": "relative"}}},
        }
    )
    frame, _, written = sweep_files.run_into(sweep, tmp_path, progress=False)
    assert tmp_path / "sweep.png" in written and (tmp_path / "sweep.png").stat().st_size > 0
    # the heat map's cells are the runs: filter down the rows, mass across
    cells = frame.pivot(index="control.filter_hz", columns="plant.payload.mass", values="z.peak_error_after_0.1s")
    assert cells.shape == (3, 2) and np.isfinite(cells.to_numpy()).all()
