"""Every citation in the code, the README, the docs and the bundled scenarios points to a section
that exists in this repository: ``docs/NAME.md#anchor`` must name a file of ``docs/`` and an
anchor in it (an explicit ``<a id="...">`` or a heading), and no text may cite what a reader of
the repository cannot open (the project's SPEC.md or STYLE.md, issue numbers)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: What is scanned: the package, the README, the docs, the bundled scenarios (shown by `vnsim scenarios --show`).
SCANNED = ("src/**/*.py", "README.md", "docs/**/*.md", "docs/**/*.py", "scenarios/**/*.toml")
#: Citations of documents outside the repository, and issue numbers (say the reason instead).
LEGACY = re.compile(r"\bSPEC\b|\bSTYLE(?:\.md)?\b|\b[Ii]ssues? #?\d+\b")
DOC_REF = re.compile(r"docs/([\w./-]+?\.md)(#[\w-]+)?")
REL_REF = re.compile(r"\]\((?!https?:)([\w./-]*?\.md)?(#[\w-]+)?\)")


def _files():
    seen = set()
    for pattern in SCANNED:
        for p in sorted(ROOT.glob(pattern)):
            if p.is_file() and "__pycache__" not in p.parts and p not in seen:
                seen.add(p)
                yield p


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    s = re.sub(r"[`*_]", "", heading.strip().lower())
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(md: Path) -> set[str]:
    text = md.read_text(encoding="utf-8")
    out = set(re.findall(r"<a id=\"([\w-]+)\"", text))
    out |= {_slug(m) for m in re.findall(r"^#+\s+(.*)$", text, flags=re.M)}
    return out


def _check_ref(target: Path, anchor: str | None, where: str, problems: list):
    if not target.is_file():
        problems.append(f"{where}: {target.relative_to(ROOT)} does not exist")
    elif anchor and anchor.lstrip("#") not in anchors(target):
        problems.append(f"{where}: no section {anchor} in {target.relative_to(ROOT)}")


def citation_problems() -> list[str]:
    """One line per citation that does not resolve: ``path:line: what is wrong: the line``."""
    problems: list[str] = []
    for p in _files():
        rel = p.relative_to(ROOT)
        for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
            where = f"{rel}:{n}"
            for m in LEGACY.finditer(line):
                problems.append(f"{where}: cites {m.group(0)!r}, which is not in the repository: {line.strip()}")
            for m in DOC_REF.finditer(line):
                _check_ref(ROOT / "docs" / m.group(1), m.group(2), where, problems)
            if p.suffix == ".md":  # markdown links relative to the file
                for m in REL_REF.finditer(line):
                    target = (p.parent / m.group(1)) if m.group(1) else p
                    if target.suffix == ".md":
                        _check_ref(target.resolve(), m.group(2), where, problems)
    return problems


def test_every_citation_resolves():
    problems = citation_problems()
    assert not problems, (f"{len(problems)} citation(s) that do not resolve (cite docs/semantics.md, "
                          "docs/decisions.md or docs/claims.md by anchor, and say the reason instead of an "
                          "issue number):\n" + "\n".join(problems))


def test_the_checker_catches_what_it_must(tmp_path):
    md = ROOT / "docs" / "decisions.md"
    assert "calibrated-c" in anchors(md) and "antenna-bound" in anchors(md)
    assert _slug("## 1. The margin `c` is calibrated".lstrip("# ")) == "1-the-margin-c-is-calibrated"
    problems: list = []
    _check_ref(md, "#no-such-anchor", "x:1", problems)
    _check_ref(ROOT / "docs" / "nope.md", None, "x:2", problems)
    assert len(problems) == 2
    assert LEGACY.search("see SPEC 8.1") and LEGACY.search("(issue 12)") and LEGACY.search("STYLE: never")
    assert not LEGACY.search("_STYLES = {") and not LEGACY.search("StabilitySpec")
