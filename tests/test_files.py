"""pd_ilc._files: atomic writes under write faults (StorageError), and format stamps."""

from __future__ import annotations

import ast
import errno
import os
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from pd_ilc._files import (
    STORAGE_FAULTS,
    atomic_write,
    atomic_write_text,
    check_format,
    make_folder,
    storage_faults,
    way_on,
)
from pd_ilc.errors import HistoryFormatError, PdIlcError, StorageError
from tests._faults import fill_disk_after


def test_a_full_disk_is_a_storage_error_naming_the_file_and_its_size(tmp_path, monkeypatch):
    path = tmp_path / "a.npz"
    path.write_bytes(b"old")
    arrays = {"q": np.zeros((1000, 6)), "t": np.arange(1000.0)}
    fill_disk_after(monkeypatch, budget=1000)
    with pytest.raises(StorageError) as info:
        atomic_write(path, lambda f: np.savez(f, allow_pickle=False, **arrays), binary=True)
    error = info.value
    assert isinstance(error, PdIlcError) and isinstance(error, OSError)
    assert error.errno == errno.ENOSPC and error.path == str(path)
    # The size is measured by writing the content again to a sink that keeps nothing.
    monkeypatch.undo()
    atomic_write(path, lambda f: np.savez(f, allow_pickle=False, **arrays), binary=True)
    assert error.needed == path.stat().st_size
    assert re.fullmatch(
        rf"cannot write {re.escape(str(path))} \(No space left on device\): the disk is full; "
        rf"it needs 56\.\d kB \({error.needed} bytes\), .* free there; free space there, then "
        r"write it again",
        str(error),
    ), str(error)
    assert isinstance(error.__cause__, OSError) and error.__cause__.errno == errno.ENOSPC


def test_the_old_file_stays_and_no_temporary_is_left(tmp_path, monkeypatch):
    path = tmp_path / "a.json"
    path.write_text("old")
    fill_disk_after(monkeypatch, budget=2)
    with pytest.raises(StorageError, match=r"it needs 15 bytes, .* free there; free space there"):
        atomic_write_text(path, '{"new": "abc"}\n')
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_the_way_on_comes_from_the_block(tmp_path, monkeypatch):
    fill_disk_after(monkeypatch)
    with way_on("continue with --resume"), pytest.raises(StorageError) as info:
        atomic_write_text(tmp_path / "x.txt", "text")
    assert str(info.value).endswith("; free space there, then continue with --resume")
    assert info.value.way_on == "continue with --resume"


@pytest.mark.parametrize(
    ("code", "what"),
    [
        (errno.EFBIG, r"the file would exceed this process's file-size limit"),
        (errno.EROFS, r"its file system is read-only; remount it read-write"),
        (errno.EACCES, r"this user may not write there; give this user write permission"),
        (errno.EDQUOT, r"the disk quota is used up"),
    ],
)
def test_each_fault_says_what_happened_and_what_to_do(tmp_path, code, what):
    with pytest.raises(StorageError, match=what) as info, storage_faults(tmp_path / "f"):
        raise OSError(code, os.strerror(code))
    assert info.value.errno == code
    assert f"({os.strerror(code)})" in str(info.value)


def test_other_os_errors_pass_unchanged(tmp_path):
    assert errno.ENOENT not in STORAGE_FAULTS
    with pytest.raises(FileNotFoundError), storage_faults(tmp_path):
        raise FileNotFoundError(errno.ENOENT, "gone")


def test_a_folder_that_cannot_be_made_is_a_storage_error(tmp_path, monkeypatch):
    def refuse(self, *args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)
    with pytest.raises(StorageError, match=r"cannot write .*/new \(Read-only file system\)"):
        make_folder(tmp_path / "new")


def test_storage_errors_survive_pickling(tmp_path):
    """A sweep's worker processes send their errors back pickled."""
    with pytest.raises(StorageError) as info, storage_faults(tmp_path / "f", needed=12):
        raise OSError(errno.ENOSPC, "No space left on device")
    back = pickle.loads(pickle.dumps(info.value))
    assert (str(back), back.errno, back.path, back.needed, back.way_on) == (
        str(info.value),
        errno.ENOSPC,
        str(tmp_path / "f"),
        12,
        "write it again",
    )


# -- every write goes through pd_ilc._files -----------------------------------------------
ROOT = Path(__file__).resolve().parents[1]
#: Calls that write to the file system by themselves.
_RAW_WRITES = {"savefig", "write_xml_file", "mkdir", "mkstemp", "mkdtemp", "fdopen", "savez"}
#: Calls that write through pd_ilc._files (the result writer's methods, the atomic writes).
_ROUTES = {"atomic_write", "_write", "write_file", "write_files", "add_files"}
_WRITERS = {"self", "self._store", "self.writer", "writer", "store"}  # ResultWriter objects


def _raw_writes(tree: ast.AST) -> list[tuple[int, str]]:
    """The writes of ``tree`` outside ``with storage_faults(...)`` and the routes above."""
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}

    def name(func: ast.expr) -> str:
        return func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")

    def guarded(node: ast.AST) -> bool:
        while node in parents:
            node = parents[node]
            if isinstance(node, ast.With) and any(
                isinstance(item.context_expr, ast.Call)
                and name(item.context_expr.func) == "storage_faults"
                for item in node.items
            ):
                return True
            if isinstance(node, ast.Call) and name(node.func) in _ROUTES:
                return True
        return False

    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        call, func = name(node.func), node.func
        receiver = ast.unparse(func.value) if isinstance(func, ast.Attribute) else ""
        raw = call in _RAW_WRITES
        on_paths = call in ("write_text", "write_bytes", "unlink", "rmdir")
        raw |= on_paths and receiver not in _WRITERS
        raw |= call == "replace" and receiver == "os"
        if call == "open" and len(node.args) > 1 and isinstance(node.args[1], ast.Constant):
            raw |= any(c in str(node.args[1].value) for c in "wax+")
        if call == "savez" and node.args and ast.unparse(node.args[0]) == "buffer":
            raw = False  # into memory (io.BytesIO), written by the result writer
        if raw and not guarded(node):
            found.append((node.lineno, ast.unparse(node)[:80]))
    return found


def test_every_write_of_the_package_goes_through_storage_faults():
    """A full disk, a size limit or a read-only folder is a StorageError wherever it strikes."""
    # Clean-ups that give way silently (a failed removal leaves a harmless empty file).
    allowed = {("results/run_folder.py", "unlink"), ("results/run_folder.py", "rmdir")}
    found = []
    for path in sorted((ROOT / "pd_ilc").rglob("*.py")):
        rel = path.relative_to(ROOT / "pd_ilc").as_posix()
        if rel == "_files.py":
            continue
        for line, call in _raw_writes(ast.parse(path.read_text(encoding="utf-8"))):
            if not any(rel == a and f".{c}(" in call for a, c in allowed):
                found.append(f"pd_ilc/{rel}:{line}: {call}")
    assert found == [], "writes outside pd_ilc._files.storage_faults:\n" + "\n".join(found)


def test_the_scan_sees_a_raw_write():
    source = (
        "def f(path, fig, store):\n"
        "    path.write_text('x')\n"
        "    fig.savefig(path)\n"
        "    open(path, 'wb')\n"
        "    store.write_text('a.csv', 'x')\n"
        "    with storage_faults(path):\n"
        "        fig.savefig(path)\n"
    )
    assert [line for line, _ in _raw_writes(ast.parse(source))] == [2, 3, 4]


_STAMP = {"format": "pd-ilc-history", "format_version": 1}


def test_check_format_accepts_its_stamp():
    check_format(dict(_STAMP), Path("run.json"), "history", "pd-ilc-history", 1)


@pytest.mark.parametrize("document", [[], None, {"format": "pd-ilc-results"}, {}])
def test_check_format_names_the_file_and_the_format(document):
    with pytest.raises(
        HistoryFormatError,
        match=r"^run\.json is not a pd-ilc history \(no format 'pd-ilc-history'\)$",
    ):
        check_format(document, Path("run.json"), "history", "pd-ilc-history", 1)


def test_check_format_names_the_version_it_reads():
    document = {**_STAMP, "format_version": 2}
    with pytest.raises(
        HistoryFormatError,
        match=r"^manifest\.json has format version 2; this pd-ilc reads version 1$",
    ):
        check_format(document, Path("manifest.json"), "result manifest", "pd-ilc-history", 1)
