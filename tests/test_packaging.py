"""What `pip install .` ships: every package of the tree and every data file it needs.

(The tests run on an editable install, which finds every folder by itself; a regular
install, README command 1, ships only what pyproject.toml lists.)
"""

from __future__ import annotations

import fnmatch
import subprocess
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"][
    "setuptools"
]


def _tracked(folder: str) -> list[Path]:
    out = subprocess.run(
        ["git", "ls-files", folder], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return [ROOT / line for line in out.stdout.splitlines()]


def test_every_package_of_the_tree_is_listed():
    found = {
        ".".join(path.relative_to(ROOT).parent.parts)
        for path in _tracked("pd_ilc")
        if path.name == "__init__.py"
    }
    assert found, "no package found (is this a git checkout?)"
    assert found <= set(SETUPTOOLS["packages"]), sorted(found - set(SETUPTOOLS["packages"]))


def test_every_data_file_is_package_data():
    data = SETUPTOOLS["package-data"]
    missing = []
    for path in _tracked("pd_ilc"):
        if path.suffix in (".py", ".cpp", ".hpp"):  # modules, and the kernel source
            continue
        rel = path.relative_to(ROOT)
        package = ".".join(rel.parent.parts)
        # the closest listed package above the file, and the file's path below it
        while package and package not in SETUPTOOLS["packages"]:
            package = package.rpartition(".")[0]
        below = rel.relative_to(Path(*package.split("."))).as_posix()
        if not any(fnmatch.fnmatch(below, pattern) for pattern in data.get(package, [])):
            missing.append(str(rel))
    assert not missing, missing
    urdfs = [p for p in _tracked("urdf") if p.suffix != ".py"]
    assert urdfs and all(
        any(fnmatch.fnmatch(p.name, pat) for pat in data["pd_ilc.urdf"]) for p in urdfs
    )
