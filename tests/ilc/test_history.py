"""Saving and loading histories: lossless round trip, clear errors for damaged files."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import HistoryFormatError, MissingDependencyError
from pd_ilc.model.noise import GaussianNoise


@pytest.fixture(scope="module")
def history(paper_robot):
    return pd_ilc.run_ilc(
        paper_robot,
        pd_ilc.paper_trajectory(),
        pd_ilc.SwitchedPDLaw(210.0, 210.0),
        n_trials=2,
        duration=0.5,
        measurement_noise=GaussianNoise(1e-4, 1e-3, seed=5),
    )


def test_round_trip_is_lossless(history, tmp_path):
    npz, js = history.save(tmp_path / "run")
    assert npz.name == "run.npz" and js.name == "run.json"
    back = pd_ilc.History.load(tmp_path / "run")
    assert back.name == history.name
    assert back.joint_names == history.joint_names
    assert back.metadata == json.loads(json.dumps(history.metadata))
    np.testing.assert_array_equal(back.qd, history.qd)
    for a, b in zip(history.trials, back.trials, strict=True):
        assert (a.index, a.beta) == (b.index, b.beta)
        for name in ("kp", "kd", "feedforward"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        for name in ("t", "q", "dq", "e", "de", "torque", "q_noise", "dq_noise"):
            np.testing.assert_array_equal(getattr(a.result, name), getattr(b.result, name))
        assert a.result.n_steps_taken == b.result.n_steps_taken
        assert a.result.max_error_ratio == b.result.max_error_ratio
    assert back.summary() == history.summary()


def test_loading_by_either_file_name(history, tmp_path):
    history.save(tmp_path / "run")
    assert pd_ilc.History.load(tmp_path / "run.npz").n_trials == 2


def test_missing_and_truncated_files(history, tmp_path):
    with pytest.raises(HistoryFormatError, match=r"nothing\.json does not exist"):
        pd_ilc.History.load(tmp_path / "nothing")
    npz, _ = history.save(tmp_path / "run")
    data = npz.read_bytes()
    npz.write_bytes(data[: len(data) // 2])
    with pytest.raises(HistoryFormatError, match=r"run\.npz cannot be read"):
        pd_ilc.History.load(tmp_path / "run")


def test_tampered_metadata(history, tmp_path):
    _, js = history.save(tmp_path / "run")
    meta = json.loads(js.read_text())
    meta["format"] = "something-else"
    js.write_text(json.dumps(meta))
    with pytest.raises(HistoryFormatError, match=r"is not a pd-ilc history"):
        pd_ilc.History.load(tmp_path / "run")
    js.write_text("{ not json")
    with pytest.raises(HistoryFormatError, match=r"is not valid JSON"):
        pd_ilc.History.load(tmp_path / "run")


def test_stored_arrays_are_read_only(history):
    with pytest.raises(ValueError, match="read-only"):
        history.trials[0].result.q[0, 0] = 1.0


# -- results as data ---------------------------------------------------------------------
def test_stacked_arrays_equal_the_per_trial_records(history):
    n, k, nv = history.n_trials, history.t.size, history.nv
    for name in ("q", "dq", "e", "de", "torque", "feedforward"):
        stacked = getattr(history, name)
        assert stacked.shape == (n, k, nv), name
        assert not stacked.flags.writeable, name
        for j, tr in enumerate(history.trials):
            record = tr.feedforward if name == "feedforward" else getattr(tr.result, name)
            np.testing.assert_array_equal(stacked[j], record)
    np.testing.assert_array_equal(history.beta, [tr.beta for tr in history.trials])
    assert history.t.shape == (k,)
    with pytest.raises(ValueError, match="read-only"):
        history.e[0, 0, 0] = 1.0


def test_to_dataframe_is_tidy_and_round_trips(history):
    from pd_ilc.ilc.history import QUANTITIES, arrays_from_dataframe

    frame = history.to_dataframe()
    assert list(frame.columns) == ["trial", "t", "joint", "quantity", "value"]
    n, k, nv = history.n_trials, history.t.size, history.nv
    assert len(frame) == n * k * nv * len(QUANTITIES)
    row = frame[(frame.trial == 1) & (frame.quantity == "e") & (frame.joint == "joint2")]
    np.testing.assert_array_equal(row["t"].to_numpy(), history.t)
    np.testing.assert_array_equal(row["value"].to_numpy(), history.trials[1].result.e[:, 1])
    back = arrays_from_dataframe(frame.sample(frac=1.0, random_state=0))  # any row order
    np.testing.assert_array_equal(back["t"], history.t)
    for name in QUANTITIES:
        np.testing.assert_array_equal(back[name], getattr(history, name))
    only_e = history.to_dataframe(quantities=("e",))
    assert set(only_e["quantity"]) == {"e"}
    with pytest.raises(KeyError, match="unknown quantities \\['x'\\]"):
        history.to_dataframe(quantities=("x",))
    with pytest.raises(ValueError, match="do not cover every trial"):
        arrays_from_dataframe(frame.iloc[1:])


def test_metrics_frame_has_one_row_per_trial_and_joint(history):
    frame = history.metrics_frame()
    assert list(frame.columns) == [
        "trial",
        "beta",
        "joint",
        "max_abs_error",
        "max_abs_velocity_error",
        "rms_error",
    ]
    assert len(frame) == history.n_trials * history.nv
    wide = frame.pivot(index="trial", columns="joint", values="max_abs_error")
    np.testing.assert_array_equal(wide.to_numpy(), history.metric("max_abs_error"))
    np.testing.assert_array_equal(frame.groupby("trial")["beta"].first(), history.beta)


def test_the_frames_without_pandas_name_the_extra(history, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    for method in ("to_dataframe", "metrics_frame"):
        with pytest.raises(
            MissingDependencyError,
            match=rf"'pandas', needed by History\.{method}\(\), is not installed: "
            r'pip install "pd-ilc\[sweep\]"',
        ):
            getattr(history, method)()
