"""The documentation site (docs/, Sphinx + MyST-NB) and the README's promises about it.

* the README is short, and the blocks it shares with the site are the same text (so the README's
  tests, tests/test_newcomer.py, test the site's copies too);
* every code block of the site's pages is run here, is the README's, or says why not;
* the site builds with warnings as errors (``-W``) without executing the tutorials (a quick check
  of every page, cross-reference and docstring; CI's ``.ci/run`` builds it with them executed);
* the build command written in the README is the one the site and CI use.

The browser check of the built site is tests/test_docs_browser.py.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
BUILD = "python -m sphinx -W -b html docs docs/_build/html"
FENCE = re.compile(r"^```(\w+)\n(.*?)^```", flags=re.S | re.M)


def blocks(path: Path, lang: str) -> list[str]:
    return [body for kind, body in FENCE.findall(path.read_text(encoding="utf-8")) if kind == lang]


def section(text: str, heading: str) -> str:
    start = text.index(heading)
    nxt = re.search(r"^#{1,3} ", text[start + len(heading):], flags=re.M)
    return text[start: start + len(heading) + (nxt.start() if nxt else len(text))]


README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_the_readme_is_read_in_five_minutes():
    assert len(README.splitlines()) <= 250
    for must in ("## Set-up", "## Quickstart", "### From Python", "## How to cite", "## Licence",
                 "## Tests and benchmark", BUILD, "docs/figures/paper-states-summary.png"):
        assert must in README, must


def test_the_readme_links_into_the_site():
    links = re.findall(r"\]\((docs/[\w./-]+?\.md)(#[\w-]+)?\)", README)
    assert len(links) >= 15
    for page, _ in links:
        assert (ROOT / page).is_file(), page  # anchors: tests/test_citations.py


def test_shared_blocks_are_the_same_text():
    """The Quickstart and the Python snippet are tested in the README (tests/test_newcomer.py);
    the site's copies must be the same, character for character."""
    gs = (DOCS / "getting-started.md").read_text(encoding="utf-8")
    quick = lambda t: FENCE.search(section(t, "## Quickstart")).group(2)  # noqa: E731
    assert quick(gs) == quick(README)
    py_readme = FENCE.search(section(README, "### From Python")).group(2)
    assert blocks(DOCS / "python.md", "python")[0] == py_readme
    setup = [b for b in blocks(ROOT / "README.md", "bash") if "python3 -m venv" in b]
    assert setup and all(b in blocks(DOCS / "getting-started.md", "bash") for b in setup)


def test_the_build_command_is_the_one_everyone_uses():
    assert BUILD in (DOCS / "index.md").read_text(encoding="utf-8")
    assert BUILD in (DOCS / "conf.py").read_text(encoding="utf-8")
    assert BUILD in (ROOT / ".ci" / "run").read_text()


#: Code blocks of the site that this test does not run, and why. Every other block is run
#: (``python``), or is the README's (tested there), or a tutorial (executed by the build).
NOT_RUN = {
    ("sweeps.md", "from dask_jobqueue import SLURMCluster"): "needs dask-jobqueue and a SLURM cluster",
    ("sweeps.md", "vnsim sweep alphad-sigma.toml --out sweep/ --executor dask --scheduler"): "needs a running "
                                                                                             "cluster",
    ("architecture.md", "class ScalarSchema"): "a fragment of tests/plugin_pkg (elided with ...)",
    ("architecture.md", "def register():"): "tests/plugin_pkg's entry point, run by tests/test_plugin.py",
    ("architecture.md", "report = vnsim.check_model(Scalar())"): "tests/plugin_pkg's model; test_plugin.py "
                                                                 "runs the check",
    ("robots.md", "vnsim robots --out out/robots"): "the MuJoCo experiment (20 s simulated, minutes); "
                                                    "tests/test_robots.py runs it short",
    ("index.md", BUILD): "the site's build: .ci/run runs it, test_the_site_builds below without execution",
}


def _not_run(page: str, body: str) -> str | None:
    return next((why for (p, start), why in NOT_RUN.items() if p == page and start in body), None)


def _site_blocks():
    readme_blocks = {b for _, b in FENCE.findall(README)}
    for page in sorted(DOCS.glob("*.md")):
        for lang, body in FENCE.findall(page.read_text(encoding="utf-8")):
            if lang in ("python", "bash") and body not in readme_blocks:
                yield page.name, lang, body


def test_every_code_block_of_the_site_is_run_or_says_why_not():
    unexplained = [(p, body[:60]) for p, lang, body in _site_blocks() if lang == "bash" and not _not_run(p, body)]
    assert not unexplained, f"bash blocks neither the README's nor in NOT_RUN: {unexplained}"
    for (page, start) in NOT_RUN:  # no stale entry
        assert any(p == page and start in body for p, _, body in _site_blocks()), (page, start)


@pytest.mark.parametrize("page,body", [(p, b) for p, lang, b in _site_blocks() if lang == "python"],
                         ids=lambda v: v if isinstance(v, str) and v.endswith(".md") else None)
def test_python_blocks_of_the_site_run(page, body, tmp_path, monkeypatch):
    why = _not_run(page, body)
    if why:
        pytest.skip(why)
    if "gymnasium" in body and importlib.util.find_spec("gymnasium") is None:
        pytest.skip("needs the learn extra (gymnasium)")
    monkeypatch.chdir(tmp_path)
    exec(compile(body, f"docs/{page}", "exec"), {})  # noqa: S102


@pytest.mark.skipif(importlib.util.find_spec("myst_nb") is None, reason="needs the docs extra: pip install '.[docs]'")
def test_the_site_builds_with_warnings_as_errors_without_executing(tmp_path):
    """Every page, cross-reference and docstring of the API reference, with ``-W``; the tutorials
    are not executed here (``VNSIM_DOCS_EXECUTE=off``): CI builds the site with them."""
    env = {**os.environ, "VNSIM_DOCS_EXECUTE": "off"}
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", "-d", str(tmp_path / "doctrees"),
                        "docs", str(tmp_path / "html")], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-4000:]
    html = tmp_path / "html"
    for page in ("index", "getting-started", "concepts", "api", "benchmarks", "claims", "tutorials/states"):
        assert (html / f"{page}.html").is_file(), page
    api = (html / "api.html").read_text(encoding="utf-8")
    import vnsim

    for name in vnsim.__all__:
        if name != "__version__":
            assert f"vnsim.{name}" in api, name
    assert "SD-EBB: state-dependent exponentially bounded burstiness" in (html / "concepts.html").read_text()
