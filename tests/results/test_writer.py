"""The one result-folder writer: manifest checksums, atomic files, no half file after a kill."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from pd_ilc._files import sha256_file
from pd_ilc.errors import ConfigError, HistoryFormatError
from pd_ilc.results import MANIFEST, ResultFolder, ResultWriter, add_files, write_file

ROOT = Path(__file__).resolve().parents[2]


def assert_manifest_verifies(out: Path) -> dict:
    """Every listed file exists with its recorded size and SHA-256; return the manifest."""
    ResultFolder.open(out)  # raises on any mismatch
    manifest = json.loads((out / MANIFEST).read_text())
    for rel, entry in manifest["files"].items():
        path = out / rel
        assert path.stat().st_size == entry["bytes"], rel
        assert sha256_file(path) == entry["sha256"], rel
    return manifest


def visible_files(out: Path) -> set[str]:
    """Every file a user sees (no hidden temporaries)."""
    return {
        p.relative_to(out).as_posix()
        for p in out.rglob("*")
        if p.is_file() and not any(part.startswith(".") for part in p.relative_to(out).parts)
    }


def test_every_write_is_listed_with_its_checksum(tmp_path):
    out = tmp_path / "f"
    writer = ResultWriter.create(out, kind="compare", fingerprint={"x": 1})
    writer.write_text("a.csv", "a,b\n1,2\n")
    writer.write_bytes("b.bin", b"\x00\x01")
    made = writer.write_files(
        lambda d: [_touch(d / "fig.png", b"png"), _touch(d / "s/x.txt", b"x")]
    )
    assert made == [out / "fig.png", out / "s" / "x.txt"]
    writer.finish({"ok": True}, name="comparison.json")
    manifest = assert_manifest_verifies(out)
    assert manifest["kind"] == "compare" and manifest["complete"] is True
    assert set(manifest["files"]) == {"a.csv", "b.bin", "fig.png", "s/x.txt", "comparison.json"}
    assert visible_files(out) == {*manifest["files"], MANIFEST}
    assert ResultFolder.open(out).kind == "compare"


def test_a_replaced_file_is_unlisted_before_it_is_rewritten(tmp_path, monkeypatch):
    out = tmp_path / "f"
    writer = ResultWriter.create(out, kind="compare", fingerprint={})
    writer.write_text("t.csv", "old\n")
    writer.finish(None)

    import pd_ilc.results.writer as w

    seen = []
    real = w.atomic_write

    def spy(path, write, **options):
        if path.name == "t.csv":
            seen.append(json.loads((out / MANIFEST).read_text()))
        real(path, write, **options)

    monkeypatch.setattr(w, "atomic_write", spy)
    writer.write_text("t.csv", "new\n")
    # while t.csv was being replaced the manifest listed it no more, and was not complete
    assert "t.csv" not in seen[0]["files"] and seen[0]["complete"] is False
    assert assert_manifest_verifies(out)["files"]["t.csv"]["bytes"] == 4


def test_failing_figures_leave_nothing_in_sight(tmp_path):
    out = tmp_path / "f"
    writer = ResultWriter.create(out, kind="paper", fingerprint={})

    def half(folder: Path) -> list[Path]:
        _touch(folder / "fig2.png", b"half a png")
        raise RuntimeError("plotting failed")

    with pytest.raises(RuntimeError, match="plotting failed"):
        writer.write_files(half)
    assert [p.name for p in out.iterdir()] == [MANIFEST]  # the staging folder is gone too
    assert_manifest_verifies(out)


def test_producer_paths_outside_its_folder_are_refused(tmp_path):
    writer = ResultWriter.create(tmp_path / "f", kind="paper", fingerprint={})
    outside = _touch(tmp_path / "elsewhere.png", b"x")
    with pytest.raises(ConfigError, match=r"elsewhere.png is outside the folder"):
        writer.write_files(lambda d: [outside])


def test_kinds_are_kept_apart(tmp_path):
    out = tmp_path / "f"
    ResultWriter.create(out, kind="paper", fingerprint={}).finish(None)
    again = ResultWriter.create(out, kind="paper", fingerprint={"n": 2}, replace=True)
    assert again.fingerprint == {"n": 2}
    with pytest.raises(ConfigError, match=r"holds a pd-ilc paper result, and a compare replaces"):
        ResultWriter.create(out, kind="compare", fingerprint={}, replace=True)
    with pytest.raises(ConfigError, match=r"already holds a paper .* --resume"):
        ResultWriter.create(out, kind="paper", fingerprint={})
    with pytest.raises(ConfigError, match=r"holds a pd-ilc paper result, not a run"):
        ResultWriter.open(out).check_kind("run")
    with pytest.raises(ConfigError, match=r"kind must be one of"):
        ResultWriter.create(tmp_path / "g", kind="report", fingerprint={})


def test_add_files_needs_a_result_folder(tmp_path):
    with pytest.raises(HistoryFormatError, match=r"manifest.json does not exist"):
        add_files(tmp_path, lambda d: [])


def test_write_file_is_atomic_for_path_writers(tmp_path):
    target = tmp_path / "sub" / "plot.png"
    assert write_file(target, lambda p: p.write_bytes(b"png")) == target
    assert target.read_bytes() == b"png" and sorted(target.parent.iterdir()) == [target]
    with pytest.raises(RuntimeError, match="boom"):
        write_file(target, lambda p: (p.write_bytes(b"ha"), _raise()))
    assert target.read_bytes() == b"png" and sorted(target.parent.iterdir()) == [target]


# -- real kills -------------------------------------------------------------------------------
KILL_WHILE_REPLACING = """\
import os, signal
import pd_ilc.results.writer as w
from pd_ilc.results import ResultWriter

writer = ResultWriter.open({out!r})
real = w.atomic_write

def killed(path, write, **options):
    if path.name != "summary.json":
        return real(path, write, **options)
    def half(f):
        f.write("{{\\"half\\": ")
        f.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    real(path, half, binary=False)

w.atomic_write = killed
writer.finish({{"new": True}})
"""

KILL_WHILE_PLOTTING = """\
import os, signal
from pd_ilc.results import ResultWriter

writer = ResultWriter.open({out!r})

def figures(folder):
    with open(folder / "fig.png", "wb") as f:
        f.write(b"\\x89PNG half")
        f.flush()
        os.kill(os.getpid(), signal.SIGKILL)

writer.write_files(figures)
"""


@pytest.mark.parametrize("script", [KILL_WHILE_REPLACING, KILL_WHILE_PLOTTING])
def test_sigkill_mid_write_leaves_no_half_file(tmp_path, script):
    out = tmp_path / "f"
    writer = ResultWriter.create(out, kind="paper", fingerprint={})
    writer.write_text("table.md", "| a |\n")
    writer.finish({"old": True})
    code = textwrap.dedent(script.format(out=str(out)))
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == -9, proc.stderr
    manifest = assert_manifest_verifies(out)
    # the old summary is whole (the rename never happened); whatever the manifest lists is whole
    assert json.loads((out / "summary.json").read_text()) == {"old": True}
    assert not (out / "fig.png").exists()
    assert "table.md" in manifest["files"]
    leftovers = [p for p in out.rglob(".*") if p.name.endswith(".tmp")]
    assert leftovers  # the half file is a hidden temporary, never under its own name
    assert ResultWriter.open(out).remove_temporaries()
    assert not [p for p in out.rglob(".*") if p.name.endswith(".tmp")]
    assert visible_files(out) == {"table.md", "summary.json", MANIFEST}


def _touch(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def _raise() -> None:
    raise RuntimeError("boom")
