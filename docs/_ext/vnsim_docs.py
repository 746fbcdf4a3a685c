"""Sphinx helpers of vnsim's documentation site (docs/conf.py loads this file).

* The pages of this folder mark anchors the way GitHub renders them, ``<a id="NAME"></a>`` (MyST
  splits it into two raw nodes; the opening tag is enough)
  (tests/test_citations.py checks every citation of a page and anchor against them). MyST sees raw HTML
  only, so a link ``[...](decisions.md#calibrated-c)`` would be a missing cross-reference: this
  extension records each such anchor as a label of its page, and the HTML keeps the ``<a id>``
  itself, so the link lands on it.
* vnsim's numpydoc sections often write ``name : what it is`` (a description where numpydoc puts
  a type); napoleon would print that description as the type, in parentheses. Such an entry is
  rewritten as ``name`` with the text as its description (a short type, ``dt : float``, stays).
* Docstrings write norms as ``|x|``, which reStructuredText reads as a substitution reference
  (an error under ``-W``): they are escaped before autodoc parses them (the source files are
  not changed).
"""

from __future__ import annotations

import re

from docutils import nodes

ANCHOR = re.compile(r'<a id="([\w-]+)"\s*>')


def _register_anchors(app, doctree):
    env = app.env
    std = env.domaindata.setdefault("std", {})
    anon = std.setdefault("anonlabels", {})
    for raw in doctree.findall(nodes.raw):
        if raw.get("format") != "html":
            continue
        for name in ANCHOR.findall(raw.astext()):
            # keyed per page: several pages use the same anchor name
            anon[f"html-anchor:{env.docname}:{name}"] = (env.docname, name)


#: ``|e_i|``, ``|x(t)|``: a bar, text without a bar or a line end, a bar; not a table's ``| a |``
NORM = re.compile(r"(?<![|\\`])\|(?=[^\s|])([^|\n`]*?[^\s|\\])\|(?![|_\w])")


def _escape_norms(app, what, name, obj, options, lines):
    for i, line in enumerate(lines):
        if "|" in line and "``" not in line:
            lines[i] = NORM.sub(r"\\|\1\\|", line)


SECTIONS = {"parameters", "returns", "yields", "raises", "attributes", "other parameters"}
ENTRY = re.compile(r"^(?P<ind>\s*)(?P<name>[\w*][\w*, ]*?) : (?P<text>\S.*)$")


def _is_type(text: str) -> bool:
    """``float``, ``str, optional``, ``np.ndarray``: short, no sentence, no parenthesis."""
    return len(text.split()) <= 3 and not re.search(r"[()`'\"=;]|\b(the|a|an|of|per|in|by)\b", text)


def _descriptions_out_of_types(app, what, name, obj, options, lines):
    section, indent = None, None
    for i, line in enumerate(list(lines)):
        stripped = line.strip()
        if i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip() or "x"):
            section = stripped.lower() if stripped.lower() in SECTIONS else None
            indent = len(line) - len(line.lstrip())
            continue
        if section is None:
            continue
        m = ENTRY.match(line)
        if m and len(m["ind"]) == indent and not _is_type(m["text"]):
            lines[i] = f"{m['ind']}{m['name']}\n{m['ind']}    {m['text']}"
    # entries split in two: re-split the list in place
    flat = [part for ln in lines for part in ln.split("\n")]
    lines[:] = flat


def _purge(app, env, docname):
    anon = env.domaindata.get("std", {}).get("anonlabels", {})
    for key in [k for k in anon if k.startswith(f"html-anchor:{docname}:")]:
        del anon[key]


def setup(app):
    app.connect("doctree-read", _register_anchors)
    app.connect("env-purge-doc", _purge)
    app.connect("autodoc-process-docstring", _escape_norms)
    app.connect("autodoc-process-docstring", _descriptions_out_of_types, priority=400)  # before napoleon
    return {"version": "1", "parallel_read_safe": False, "parallel_write_safe": True}
