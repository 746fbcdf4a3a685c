"""Sphinx helpers of vnsim's documentation site (docs/conf.py loads this file).

* The pages of this folder mark anchors the way GitHub renders them, ``<a id="NAME"></a>`` (MyST
  splits it into two raw nodes; the opening tag is enough)
  (tests/test_citations.py checks every citation of a page and anchor against them). MyST sees raw HTML
  only, so a link ``[...](decisions.md#calibrated-c)`` would be a missing cross-reference: this
  extension records each such anchor as a label of its page, and the HTML keeps the ``<a id>``
  itself, so the link lands on it.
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


def _purge(app, env, docname):
    anon = env.domaindata.get("std", {}).get("anonlabels", {})
    for key in [k for k in anon if k.startswith(f"html-anchor:{docname}:")]:
        del anon[key]


def setup(app):
    app.connect("doctree-read", _register_anchors)
    app.connect("env-purge-doc", _purge)
    app.connect("autodoc-process-docstring", _escape_norms)
    return {"version": "1", "parallel_read_safe": False, "parallel_write_safe": True}
