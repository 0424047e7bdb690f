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

