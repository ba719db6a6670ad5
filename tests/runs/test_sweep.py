"""Sweeps run: points equal direct runs, the three backends (identical tables), faults, resume."""

from __future__ import annotations

import json
import os
import re
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

import pd_ilc
from pd_ilc import results as rs
from pd_ilc.cli.main import main
from pd_ilc.config.sweep import Sweep, load_sweep, loaded_experiments
from pd_ilc.errors import ConfigError, HistoryFormatError
from pd_ilc.model.plant_changes import PayloadSchedule
from pd_ilc.runs import sweep as sw

# 2 x 2 x 2 = 8 points, 3 trials of 0.5 s: a payload from trial 1 (runs alone), a
# disturbance so large that the integrator gives up (a failing point), fixed vs switched.
TINY = """\
name = "tiny"
base = "paper"
tolerance = 0.02

[run]
trials = 3
duration = 0.5

[payload]
frame = "tool"
from_trial = 1

[parameters]
payload_mass = [0.0, 2.0]
disturbance_amplitude = [1.0, 1e12]
schedule = ["fixed", "paper"]
"""


def _write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def _metrics(table: pd.DataFrame) -> pd.DataFrame:
    return table.drop(columns=list(rs.RUN_COLUMNS))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Sweep:
    return load_sweep(_write(tmp_path_factory.mktemp("tiny"), TINY))


@pytest.fixture(scope="module")
def batched(tiny) -> pd.DataFrame:
    return rs.run_sweep(tiny, backend="batched")


# -- what a point computes --------------------------------------------------------------------
def test_points_equal_direct_runs(batched, paper_robot):
    """A sweep row is run_ilc's metric for the experiment the parameters describe."""
    traj = pd_ilc.paper_trajectory()
    # a point runs with the experiment's integrator (the C++ kernel by default), as
    # `pd-ilc run` of it does: the same bits batched or alone
    kw = {"n_trials": 3, "duration": 0.5}
    plant = PayloadSchedule(paper_robot, "tool", {1: 2.0})
    cases = {
        (0.0, "paper"): pd_ilc.run_ilc(
            paper_robot,
            traj,
            pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0),
            disturbance=pd_ilc.PaperDisturbance(1.0),
            **kw,
        ),
        (2.0, "fixed"): pd_ilc.run_ilc(
            paper_robot,
            traj,
            pd_ilc.FixedPDLaw(kp=210.0, kd=210.0),
            disturbance=pd_ilc.PaperDisturbance(1.0),
            plant=plant,
            **kw,
        ),
    }
    for (mass, schedule), history in cases.items():
        rows = batched[
            (batched.payload_mass == mass)
            & (batched.schedule == schedule)
            & (batched.disturbance_amplitude == 1.0)
        ].sort_values("trial")
        assert list(rows.trial) == [0, 1, 2]
        for k in range(2):
            np.testing.assert_array_equal(
                rows[f"max_abs_error_{k}"], history.metric("max_abs_error")[:, k]
            )
            np.testing.assert_array_equal(
                rows[f"rms_error_{k}"], history.metric("rms_error")[:, k]
            )
        np.testing.assert_array_equal(
            rows.max_abs_velocity_error, history.metric("max_abs_velocity_error").max(axis=1)
        )
        assert list(rows.beta) == [tr.beta for tr in history.trials]
        per_trial = history.metric("max_abs_error").max(axis=1)
        reached = next(j + 1 for j, e in enumerate(per_trial) if e <= 0.02)
        assert set(rows.trials_to_tolerance) == {reached}


def test_payload_and_switching_act_as_the_paper_says(batched):
    final = rs.final_rows(batched)
    ok = final[final.status == "ok"].set_index(["payload_mass", "schedule"])
    # the unknown payload from trial 1 on raises the final error; switching lowers it
    for schedule in ("fixed", "paper"):
        assert ok.loc[(2.0, schedule), "max_abs_error"] > ok.loc[(0.0, schedule), "max_abs_error"]
    for mass in (0.0, 2.0):
        assert ok.loc[(mass, "paper"), "max_abs_error"] < ok.loc[(mass, "fixed"), "max_abs_error"]


def test_failing_point_is_a_row_with_status_and_message(batched, tmp_path):
    failed = batched[batched.status == "failed"]
    assert set(failed.point) == {p for p in range(8) if p % 4 in (2, 3)}  # the 1e12 points
    assert (failed.disturbance_amplitude == 1e12).all()
    assert failed.error.str.match(  # an absurd disturbance: the input, not the integrator
        r"DivergenceError: trial 0 \(beta = 1\): the disturbance reaches \|Ta\| = .* N m on "
        r"joint 'joint1' .* the input is to blame, not the integrator or the control"
    ).all()
    assert failed.trial.tolist() == [0] * 4 and failed.max_abs_error.isna().all()
    ok = batched[batched.status == "ok"]
    assert len(ok) == 4 * 3 and (ok.error == "").all() and ok.max_abs_error.notna().all()

    bad = _write(
        tmp_path,
        'base = "paper"\n[run]\ntrials = 2\nduration = 0.2\n'
        "[parameters]\ngain_scale = [1.0, -2.0]\n",
    )
    table = rs.run_sweep(bad)
    row = table[table.point == 1]
    assert len(row) == 1 and row.status.iloc[0] == "failed" and pd.isna(row.trial.iloc[0])
    assert row.error.iloc[0].startswith("ConfigError: parameter gain_scale = -2.0 must be finite")
    assert (table[table.point == 0].status == "ok").all()


# -- backends -------------------------------------------------------------------------------
def test_process_backend_gives_the_same_table(tiny, batched):
    table = rs.run_sweep(tiny, backend="processes", workers=2, chunk_size=3)
    pd.testing.assert_frame_equal(_metrics(table), _metrics(batched), check_exact=True)
    assert table.host.nunique() >= 1


def test_dask_backend_gives_the_same_table_on_loopback(tiny, batched):
    from distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",  # a free port, loopback only
    )
    client = Client(cluster)
    try:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        workers = client.scheduler_info()["workers"]
        assert len(workers) == 2
        assert all(address.startswith("tcp://127.0.0.1:") for address in workers)
        worker_pids = list(client.run(os.getpid).values())
        processes = [psutil.Process(), *(psutil.Process(pid) for pid in worker_pids)]
        processes += [proc.parent() for proc in processes[1:]]  # the nannies
        listening = {
            (proc.pid, conn.laddr.ip)
            for proc in processes
            for conn in proc.net_connections(kind="inet")
            if conn.status == psutil.CONN_LISTEN
        }
        assert listening and {ip for _, ip in listening} <= {"127.0.0.1", "::1"}, listening
        table = rs.run_sweep(tiny, backend="dask", client=client, chunk_size=2)
        # each worker built the paper experiment once, not once per point
        assert set(client.run(loaded_experiments).values()) <= {0, 1}
    finally:
        client.close()
        cluster.close()
    assert client.status == "closed"
    assert cluster.status.name == "closed"
    pd.testing.assert_frame_equal(_metrics(table), _metrics(batched), check_exact=True)
    hosts = set(table.host)
    assert 1 <= len(hosts) <= 2


def test_dask_backend_without_a_scheduler_starts_a_local_loopback_cluster(tiny, batched):
    """No scheduler: a local cluster of two worker processes, the same table, and nothing of
    it left running (no worker process survives the sweep)."""
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    table = rs.run_sweep(tiny, backend="dask", workers=2, chunk_size=2)
    pd.testing.assert_frame_equal(_metrics(table), _metrics(batched), check_exact=True)
    assert 1 <= len(set(table.host)) <= 2
    left = {p.pid for p in psutil.Process().children(recursive=True)} - before
    alive = [p for p in map(psutil.Process, left) if p.is_running() and p.status() != "zombie"]
    assert not alive, alive


def test_bad_backend_settings_name_the_value(tiny):
    with pytest.raises(ConfigError, match=r"backend must be one of"):
        rs.run_sweep(tiny, backend="threads")
    with pytest.raises(ConfigError, match=r"workers must be a positive integer, got 0"):
        rs.run_sweep(tiny, backend="dask", workers=0)


# -- result folders and resume ---------------------------------------------------------------
class _StopError(Exception):
    """Stands for an interruption (Ctrl-C, a killed job) after some points."""


def test_resume_runs_only_the_missing_points(tiny, batched, tmp_path):
    out = tmp_path / "run"
    seen: list[sw.SweepProgress] = []

    def stop_after_three(state: sw.SweepProgress) -> None:
        seen.append(state)
        if state.done == 3:
            raise _StopError

    with pytest.raises(_StopError):
        rs.run_sweep(tiny, out, chunk_size=1, progress=stop_after_three)
    assert [s.done for s in seen] == [1, 2, 3] and seen[0].total == 8
    assert sorted(p.name for p in (out / "points").iterdir()) == [
        f"{i:06d}.json" for i in range(3)
    ]
    assert not (out / "results.parquet").exists()
    with pytest.raises(ConfigError, match=r"already holds a sweep .* --resume"):
        rs.run_sweep(tiny, out)

    resumed: list[sw.SweepProgress] = []
    table = rs.run_sweep(tiny, out, resume=True, chunk_size=1, progress=resumed.append)
    assert [s.done for s in resumed] == [1, 2, 3, 4, 5] and resumed[-1].total == 5
    assert resumed[-1].reused == 3 and resumed[-1].eta == 0.0
    pd.testing.assert_frame_equal(_metrics(table), _metrics(batched), check_exact=True)
    pd.testing.assert_frame_equal(rs.read_table(out), table, check_exact=True)
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == list(table.columns) and len(csv) == len(table)

    # points lost afterwards (deleted files) are the only ones run again
    for index in (1, 6):
        (out / "points" / f"{index:06d}.json").unlink()
    again: list[sw.SweepProgress] = []
    table2 = rs.run_sweep(tiny, out, resume=True, progress=again.append)
    assert again[-1].total == 2 and again[-1].reused == 6
    pd.testing.assert_frame_equal(_metrics(table2), _metrics(batched), check_exact=True)


def test_resume_refuses_another_sweep_and_altered_points(tiny, tmp_path):
    small = load_sweep(
        _write(tmp_path, TINY.replace("[0.0, 2.0]", "[0.0]").replace(", 1e12", ""), "small.toml")
    )
    out = tmp_path / "run"
    rs.run_sweep(small, out)
    with pytest.raises(ConfigError, match=r"holds another sweep"):
        rs.run_sweep(tiny, out, resume=True)
    point = out / "points" / "000000.json"
    data = json.loads(point.read_text())
    data["params"]["schedule"] = "doubling"
    point.write_text(json.dumps(data))
    with pytest.raises(HistoryFormatError, match=r"000000.json does not belong to this sweep"):
        rs.run_sweep(small, out, resume=True)
    point.write_text("{ truncated")
    with pytest.raises(HistoryFormatError, match=r"000000.json is not readable JSON"):
        rs.run_sweep(small, out, resume=True)
    with pytest.raises(ConfigError, match=r"resume needs the result folder"):
        rs.run_sweep(small, resume=True)


# -- figures and the CLI ------------------------------------------------------------------------
def test_heatmap_cells_are_the_final_errors(batched):
    from pd_ilc.plots import plot_sweep_heatmap, plot_sweep_side_by_side

    ax, image = plot_sweep_heatmap(
        batched, "payload_mass", "disturbance_amplitude", where={"schedule": "paper"}
    )
    cells = np.ma.getdata(image.get_array())
    mask = np.ma.getmaskarray(image.get_array())
    final = rs.final_rows(batched)
    for i, amplitude in enumerate((1.0, 1e12)):
        for k, mass in enumerate((0.0, 2.0)):
            row = final[
                (final.payload_mass == mass)
                & (final.disturbance_amplitude == amplitude)
                & (final.schedule == "paper")
            ]
            if amplitude == 1e12:
                assert mask[i, k]  # failed: grey, marked
            else:
                assert cells[i, k] == row.max_abs_error.iloc[0]
    assert "failed" in [t.get_text() for t in ax.texts]
    _, axes, images = plot_sweep_side_by_side(
        batched, "payload_mass", "disturbance_amplitude", by="schedule"
    )
    assert [a.get_title() for a in axes] == ["schedule = fixed", "schedule = paper"]
    assert images[0].norm is images[1].norm  # one colour scale for both panels


def test_cli_sweep(tmp_path, capsys):
    path = _write(
        tmp_path,
        'base = "paper"\n[run]\ntrials = 2\nduration = 0.3\n'
        '[parameters]\ngain_scale = [1.0, 2.0]\nschedule = ["fixed", "paper"]\n',
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "[sweep] 4/4 points (0 failed)" in captured.err and "left" in captured.err
    assert "4 points, 0 failed" in captured.out
    for name in ("results.parquet", "results.csv", "sweep_final_error.png", "sweep.json"):
        assert (out / name).is_file(), name
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    assert "already holds a sweep" in capsys.readouterr().err
    assert main(["sweep", str(path), "--out", str(out), "--resume"]) == 0
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "--scheduler needs --backend dask" in capsys.readouterr().err


def test_cli_sweep_whose_points_all_fail_exits_non_zero(tmp_path, capsys):
    """A sweep with no result is a failed command; one with some results is not."""
    all_bad = _write(
        tmp_path,
        'base = "paper"\n[run]\ntrials = 2\nduration = 0.2\n'
        "[parameters]\ngain_scale = [-1.0, -2.0]\n",
        "all_bad.toml",
    )
    assert main(["sweep", str(all_bad), "--out", str(tmp_path / "a"), "--no-figures"]) == 1
    captured = capsys.readouterr()
    assert "2 points, 2 failed; no point completed" in captured.out
    assert re.search(
        r"pd-ilc sweep: error: all 2 points failed \(the first: ConfigError: parameter "
        r"gain_scale = -1\.0 must be finite.*\); see .*results\.csv\n$",
        captured.err,
    ), captured.err
    assert (tmp_path / "a" / "results.csv").is_file()  # the failures are still a table

    some_bad = _write(
        tmp_path,
        'base = "paper"\n[run]\ntrials = 2\nduration = 0.2\n'
        "[parameters]\ngain_scale = [1.0, -2.0]\n",
        "some_bad.toml",
    )
    assert main(["sweep", str(some_bad), "--out", str(tmp_path / "b"), "--no-figures"]) == 0
    assert "2 points, 1 failed; final max |e| from" in capsys.readouterr().out
