"""The examples in the documentation run and print what they say."""

from __future__ import annotations

import doctest
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
WITH_EXAMPLES = [p for p in DOCS if ">>> " in p.read_text(encoding="utf-8")]


@pytest.mark.parametrize("page", WITH_EXAMPLES, ids=[str(p.relative_to(ROOT)) for p in
                                                      WITH_EXAMPLES])
def test_examples(page: Path) -> None:
    cwd = os.getcwd()
    os.chdir(ROOT)  # examples use paths relative to the repository
    try:
        result = doctest.testfile(str(page), module_relative=False,
                                  optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    finally:
        os.chdir(cwd)
    assert result.failed == 0


def test_relative_links_resolve() -> None:
    broken = []
    for page in DOCS:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text("utf-8")):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)} -> {target}")
    assert not broken


#: Folders of the repository a path in the docs may start with.
_TOP = sorted(p.name for p in ROOT.iterdir()
              if p.is_dir() and not p.name.startswith(".") and "." not in p.name
              and p.name not in {"build", "dist"})
_FOLDERS = "|".join(map(re.escape, _TOP))
_PATH = re.compile(rf"(?<![\w./<-])((?:{_FOLDERS})/[\w./*<>-]*[\w*/>])")
#: Names a doc uses for a file the reader chooses (`specs/NAME.hgd`), not for one of ours.
_PLACEHOLDER = re.compile(r"\b(?:NAME|FILE|OUT|PATH|DIR)\b|<[^>]*>|\*")
#: Where scripts write their results (not in the repository: generated).
_GENERATED = ("benchmarks/results/",)


def named_files(text: str) -> set[str]:
    """Paths of the repository a page names: in backticks, links or code blocks, starting
    with one of its folders (`specs/grab_strut.hgd`, `tests/grammarc/golden/x.hgd:5:10:`),
    and every `*.md` in backticks."""
    found = {m.group(1) for m in _PATH.finditer(text)}
    found |= set(re.findall(r"`([\w./-]+\.md)`", text))
    return {f for f in found if not _PLACEHOLDER.search(f)
            and not f.startswith(_GENERATED)}


def test_every_file_a_page_names_exists() -> None:
    """The docs are self-contained: no page defers to a file that is not in the repository."""
    missing = []
    for page in DOCS:
        for name in sorted(named_files(page.read_text("utf-8"))):
            candidates = [ROOT / name, page.parent / name, ROOT / "docs" / name]
            if not any(c.exists() for c in candidates):
                missing.append(f"{page.relative_to(ROOT)} names {name}")
    assert not missing


def test_named_files_finds_what_it_should() -> None:
    text = ("see `SEMANTICS.md` and [x](y.md); run `grammarc check specs/bad.hgd`\n"
            "```text\ntests/grammarc/golden/e102.hgd:5:10: error\n```\n"
            "`specs/NAME.hgd`, `benchmarks/results/x.json`, `my_package/env.py`")
    assert named_files(text) == {"SEMANTICS.md", "specs/bad.hgd",
                                 "tests/grammarc/golden/e102.hgd"}


#: A word of a command that stands for something the reader chooses.
_PLACEHOLDER_WORD = re.compile(r"^(?:[A-Z][A-Z0-9_]+|[a-z_.]*[A-Z]{2,}.*)$|[\[\]|]|\.\.\.")


def readme_commands(text: str) -> list[str]:
    """The `grammarc` commands of a page that run as written: in shell blocks (after `&&`
    too) and in backticks, without words the reader chooses (FILE, SPEC, [--opt]) and
    with a path of the repository to work on."""
    found = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            found += [part.strip() for part in line.split("&&")]
    found += re.findall(r"`((?:\.venv/bin/)?grammarc [^`]+)`", text)
    out = []
    for cmd in found:
        cmd = cmd.removeprefix(".venv/bin/")
        words = cmd.split()
        if (words[:1] == ["grammarc"] and len(words) > 2
                and not any(_PLACEHOLDER_WORD.search(w) for w in words)
                and any("/" in w for w in words)):
            out.append(cmd)
    return list(dict.fromkeys(out))


def test_readme_commands_finds_what_a_reader_can_run() -> None:
    text = ("`grammarc check FILE...` and `grammarc run specs/x.hgd --scenario specs/x.toml`\n"
            "```sh\npython3 -m venv .venv && .venv/bin/grammarc check specs/a.hgd\n"
            "grammarc run SPEC --scenario FILE\ngrammarc check\n```\n")
    assert readme_commands(text) == ["grammarc check specs/a.hgd",
                                     "grammarc run specs/x.hgd --scenario specs/x.toml"]


def test_the_readme_commands_work_as_written(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """Every command of the README that names files of the repository runs as written, in
    order (a command may read what one before it wrote), from a folder where the
    repository's specs/ and tests/ are: exit 0 (1 for the README's example of a file with
    errors; 2 for a PNG when Graphviz is not installed, saying so)."""
    import contextlib
    import io
    import shlex
    import shutil

    from grammarc.cli import main

    commands = readme_commands((ROOT / "README.md").read_text("utf-8"))
    assert len(commands) >= 6, commands
    for name in ("specs", "tests"):
        (tmp_path / name).symlink_to(ROOT / name)
    monkeypatch.chdir(tmp_path)
    for cmd in commands:
        words = shlex.split(cmd)
        target = None
        if ">" in words:
            words, target = words[:words.index(">")], words[words.index(">") + 1]
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(words[1:])
        if target is not None:
            (tmp_path / target).write_text(out.getvalue(), encoding="utf-8")
        expected = 1 if "golden/e" in cmd else 0
        if cmd.endswith(".png") and shutil.which("dot") is None:
            expected = 2
            assert "Graphviz" in err.getvalue()
        assert status == expected, (cmd, err.getvalue()[-2000:])


def test_every_machine_of_specs_has_its_scenarios_in_the_readme() -> None:
    """The README's table of specs/ names every machine with scenarios that fit it."""
    import hlsa

    import grammarc

    readme = (ROOT / "README.md").read_text("utf-8")
    rows = {m.group(1): m.group(2) for m in
            re.finditer(r"^\| `(specs/[\w.]+\.hgd)` \| (.*?) \|", readme, re.M)}
    assert set(rows) == {f"specs/{p.name}" for p in (ROOT / "specs").glob("*.hgd")}
    for spec, cell in rows.items():
        same = re.search(r"the same as `([\w.]+\.hgd)`", cell)
        if same:
            cell = rows[f"specs/{same.group(1)}"]
        scenarios = re.findall(r"`(specs/[\w.]+\.toml)`", cell)
        assert scenarios, spec
        machine = grammarc.compile_file(ROOT / spec)
        for sc in scenarios:
            hlsa.Scenario.load(ROOT / sc, machine)
