"""The README and the documentation pages: their commands, code and words.

- The README's two set-up commands are the documented ones, and ``.ci/run`` runs the test
  command verbatim.
- The README's library example runs verbatim (in a fresh folder, as a new process).
- Every dotted ``pd_ilc.`` name the pages give exists, and the law table of the
  explanation lists every law of ``pd_ilc.LAWS`` with its class.
- The reference of the files' keys renders every key of every table the readers check.
- Every ``pd-ilc`` command line in a bash block of the README or the docs parses with the
  command's own parser, and every TOML block is valid TOML.
- No page cites a tracker item, speaks in the first person, or describes a measurement as
  "this run" or "the session before" (the pages speak to users; history is the
  CHANGELOG's).
"""

from __future__ import annotations

import importlib
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
INSTALL = "python -m pip install . && pd-ilc paper --out results/paper"
TEST = 'python -m pip install -e ".[test]" && python -m pytest'
GENERATED = ("_build", "notebooks", "reference/api")  # written by the docs build


def _pages() -> list[Path]:
    """README.md, CHANGELOG.md excluded, and every Markdown page of docs/ (not generated)."""
    docs = ROOT / "docs"
    pages = [
        p
        for p in sorted(docs.rglob("*.md"))
        if not any(p.relative_to(docs).as_posix().startswith(g) for g in GENERATED)
    ]
    return [README, *pages]


def _blocks(text: str, language: str) -> list[str]:
    """The fenced blocks in ``language`` of a Markdown text (```lang, ```{code-cell} lang)."""
    pattern = rf"^```(?:{{code-cell}}\s*)?{re.escape(language)}\s*\n(.*?)^```\s*$"
    return [m.group(1) for m in re.finditer(pattern, text, flags=re.M | re.S)]


def _prose(text: str) -> str:
    """A Markdown text without its fenced blocks, inline code, front matter and comments."""
    text = re.sub(r"\A---\n.*?\n---\n", "", text, flags=re.S)
    text = re.sub(r"^(```+|:::+).*?^\1\s*$", "", text, flags=re.M | re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    return re.sub(r"<!--.*?-->", "", text, flags=re.S)


def _notebook_prose(path: Path) -> str:
    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    return "\n".join(_prose("".join(c["source"])) for c in cells if c["cell_type"] == "markdown")


def test_the_readme_gives_the_two_set_up_commands_and_ci_runs_the_test_command():
    commands = [
        line.strip()
        for block in _blocks(README.read_text(), "bash")
        for line in block.splitlines()
    ]
    assert INSTALL in commands and TEST in commands
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert TEST in ci, ".ci/run must run the README's test command verbatim"


def test_the_readme_is_a_quickstart():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 150, f"README.md has {len(lines)} lines; the rest belongs in docs/"
    assert "docs/learning_page.png" in README.read_text()


def test_the_readme_library_example_runs_verbatim(tmp_path):
    (example,) = _blocks(README.read_text(encoding="utf-8"), "python")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", example],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    # it prints the (n_trials, nv) metric and saves the history where it says
    rows = re.findall(r"\[[^\[\]]+\]", done.stdout)
    assert len(rows) == 6, done.stdout
    assert (tmp_path / "results" / "switched.npz").is_file()
    assert (tmp_path / "results" / "switched.json").is_file()


def _command_lines() -> list[tuple[str, str]]:
    found = []
    for page in _pages():
        for block in _blocks(page.read_text(encoding="utf-8"), "bash"):
            joined = block.replace("\\\n", " ")
            for line in joined.splitlines():
                words = line.split("#", 1)[0].strip()
                for part in words.split("&&"):
                    part = part.strip()
                    if part.startswith("pd-ilc "):
                        found.append((page.relative_to(ROOT).as_posix(), part))
    return found


COMMANDS = _command_lines()


def test_the_pages_show_commands():
    assert len(COMMANDS) >= 15
    assert {c.split()[1] for _, c in COMMANDS} >= {
        "paper",
        "run",
        "compare",
        "sweep",
        "check",
        "certify",
        "learn",
        "export-html",
        "play",
    }


@pytest.mark.parametrize(("page", "command"), COMMANDS, ids=[c for _, c in COMMANDS])
def test_every_documented_command_parses(page, command, tmp_path, monkeypatch):
    from pd_ilc.cli.main import build_parser

    monkeypatch.chdir(tmp_path)  # output paths are checked against the working folder
    words = shlex.split(command)[1:]
    try:
        args = build_parser().parse_args(words)
    except SystemExit as exc:  # argparse's exit on a bad command line
        pytest.fail(f"{page}: `{command}` does not parse (exit {exc.code})")
    assert args.command == words[0]


def test_every_toml_block_is_valid_toml():
    count = 0
    for page in _pages():
        for block in _blocks(page.read_text(encoding="utf-8"), "toml"):
            tomllib.loads(block)  # raises with the line on a bad block
            count += 1
    assert count >= 4


def _dotted_names() -> list[tuple[str, str]]:
    """Every ``pd_ilc.a.b`` the pages and notebooks write (code, roles, prose)."""
    files = [*_pages(), *sorted((ROOT / "notebooks").glob("*.ipynb"))]
    return sorted(
        {
            (page.relative_to(ROOT).as_posix(), name)
            for page in files
            for name in re.findall(r"(?<![\w/])pd_ilc(?:\.\w+)+", page.read_text())
        }
    )


def _resolve(name: str) -> object:
    """The module, or the module's attribute, a dotted name stands for."""
    parts = name.split(".")
    for split in range(len(parts), 0, -1):
        try:
            found: object = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        for attr in parts[split:]:
            found = getattr(found, attr)
        return found
    raise ImportError(name)


def test_every_dotted_name_the_pages_give_exists():
    names = _dotted_names()
    assert len(names) >= 50
    missing = []
    for page, name in names:
        try:
            _resolve(name)
        except (ImportError, AttributeError) as exc:
            missing.append(f"{page}: {name} ({exc})")
    assert not missing, "names the pages give that the code does not have:\n" + "\n".join(missing)


def test_the_law_table_lists_every_law_with_its_class():
    import pd_ilc

    text = (ROOT / "docs" / "explanation" / "law.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| `([\w-]+)` \| `(\w+)` \|", text, flags=re.M)
    assert rows == [(name, info.law_class.__name__) for name, info in pd_ilc.LAWS.items()]


def _extension(name: str):
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(ROOT / "docs" / "_ext"))


@pytest.mark.parametrize("kind", ["experiment", "sweep"])
def test_the_file_keys_page_renders_every_key_with_its_default(kind):
    file_keys = _extension("file_keys")
    tables = file_keys.tables(kind)
    assert len(tables) >= 8
    for table in tables:
        text = file_keys.render_table(table.keys)
        for name, key in table.keys.items():
            (row,) = [r for r in text.split("   * - ")[1:] if r.startswith(f"``{name}``")]
            assert file_keys.type_text(key.types) in row
            assert file_keys.default_text(key) in row, (table.name, name)
    page = (ROOT / "docs" / "reference" / "file_keys.md").read_text(encoding="utf-8")
    assert f".. pd-ilc-file-keys:: {kind}" in page


def test_the_file_keys_page_writes_types_and_defaults_as_toml():
    file_keys = _extension("file_keys")
    assert file_keys.type_text((int, float, list)) == "number or array"
    assert file_keys.type_text((int,)) == "integer"
    assert [file_keys.toml_text(v) for v in (True, "rk4", (0.0, 1.5), 1e-6, 6)] == [
        "true",
        '"rk4"',
        "[0.0, 1.5]",
        "1e-06",
        "6",
    ]
    with pytest.raises(ValueError, match="takes experiment or sweep, got 'case'"):
        file_keys.tables("case")


# Words a page for users does not use: tracker items, the first person, diaries.
FORBIDDEN = {
    "a tracker item": re.compile(r"\b(issue|item|ticket|PR)\s*#?\d+", re.I),
    "a tracker reference": re.compile(r"(?<![\w&])#\d{1,4}\b"),
    "the first person": re.compile(
        r"\b(I\s+(?:[a-z]+ed|have|had|am|was|think|kept|ran|found|made|did|saw|got|use|will)\b"
        r"|I'(?:ve|m|d|ll)\b|[Mm]y\b|[Ww]e\b|[Oo]ur\b|[Uu]s\b)"
    ),
    "a measurement diary": re.compile(
        r"\b(this run|the run before|this session|the session before|earlier runs?|"
        r"in an earlier run|it was \d)",
        re.I,
    ),
    "a test count": re.compile(r"\b\d+\s+tests\b"),
}


def _texts() -> list[tuple[str, str]]:
    texts = [
        (p.relative_to(ROOT).as_posix(), _prose(p.read_text(encoding="utf-8"))) for p in _pages()
    ]
    texts += [
        (p.relative_to(ROOT).as_posix(), _notebook_prose(p))
        for p in sorted((ROOT / "notebooks").glob("*.ipynb"))
    ]
    return texts


@pytest.mark.parametrize(("name", "pattern"), FORBIDDEN.items(), ids=list(FORBIDDEN))
def test_no_page_uses(name, pattern):
    hits = [
        f"{page}: ...{text[max(m.start() - 30, 0) : m.end() + 30]!r}..."
        for page, text in _texts()
        for m in pattern.finditer(text)
    ]
    assert not hits, f"{name} in the pages:\n" + "\n".join(hits)


@pytest.mark.parametrize(
    "text",
    [
        "as issue 13 says",
        "see #15",
        "I measured 3 s",
        "we found it",
        "in this run it took",
        "the session before, on a machine",
        "all 1028 tests pass",
    ],
)
def test_the_word_rules_catch(text):
    assert any(p.search(_prose(text)) for p in FORBIDDEN.values())


@pytest.mark.parametrize(
    "text",
    ["Kp0 = Kd0 = 210 I, and beta(j) = 2j", "A_j = I - L_j G_j", "trial 3 on", "user"],
)
def test_the_word_rules_let_pass(text):
    assert not any(p.search(_prose(text)) for p in FORBIDDEN.values())
