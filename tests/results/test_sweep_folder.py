"""A sweep's folder through the one writer: manifest, resume of a pd-ilc 0.1 folder, kinds."""

from __future__ import annotations

import json
import textwrap

import pytest

from pd_ilc.config.sweep import load_sweep
from pd_ilc.errors import ConfigError
from pd_ilc.results import MANIFEST, ResultFolder, ResultWriter, read_table, run_sweep

SWEEP = """\
name = "two"
base = "paper"
[run]
trials = 2
duration = 0.2
[parameters]
gain_scale = [1.0, 2.0]
"""


@pytest.fixture
def sweep(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(textwrap.dedent(SWEEP), encoding="utf-8")
    return load_sweep(path)


def test_manifest_lists_the_head_and_tables_not_each_point(sweep, tmp_path):
    out = tmp_path / "out"
    table = run_sweep(sweep, out)
    folder = ResultFolder.open(out)
    assert folder.kind == "sweep" and folder.complete
    assert folder.fingerprint["sweep"] == sweep.fingerprint()
    assert set(folder.files) == {"sweep.json", "results.parquet", "results.csv"}
    assert sorted(p.name for p in (out / "points").iterdir()) == ["000000.json", "000001.json"]
    assert len(read_table(out)) == len(table) == 4


def test_a_folder_without_manifest_resumes_and_gets_one(sweep, tmp_path):
    out = tmp_path / "out"
    first = run_sweep(sweep, out)
    (out / MANIFEST).unlink()  # what pd-ilc 0.1 wrote: sweep.json and the points
    (out / "results.parquet").unlink()
    seen = []
    again = run_sweep(sweep, out, resume=True, progress=seen.append)
    assert seen == []  # every point came from disk
    assert again.drop(columns=["wall_time", "host"]).equals(
        first.drop(columns=["wall_time", "host"])
    )
    assert ResultFolder.open(out).complete


def test_a_sweep_does_not_write_into_another_kind_of_folder(sweep, tmp_path):
    out = tmp_path / "out"
    ResultWriter.create(out, kind="compare", fingerprint={}).finish(None)
    for resume in (False, True):
        with pytest.raises(ConfigError, match=r"holds a pd-ilc compare result, not a sweep"):
            run_sweep(sweep, out, resume=resume)
    assert json.loads((out / MANIFEST).read_text())["kind"] == "compare"
