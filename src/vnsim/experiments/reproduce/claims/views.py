"""The views of the rule objects that ``claims.json`` and the report read: the rule texts, statements,
figures and versions by id, in the report's order."""

from __future__ import annotations

from vnsim.experiments.reproduce.claims.findings import FINDINGS
from vnsim.experiments.reproduce.claims.paper import PAPER_RULES, RULE_C7
from vnsim.experiments.reproduce.claims.robots import RULE_C8
from vnsim.experiments.reproduce.claims.rules import _fixed_at, _history_line

#: The claims' rule texts, in the order the report lists them (C8's rule came in before C7's in this list).
RULES = {r.id: r.rule_text for r in (*PAPER_RULES[:6], RULE_C8, RULE_C7)}
STATEMENTS = {r.id: r.statement for r in (*PAPER_RULES, RULE_C8)}
FIGURES = {r.id: r.figure for r in (*PAPER_RULES, RULE_C8)}
#: Rules of the findings that are not claims of the paper: two arguments computed from the scenario (A1, A2)
#: and one sentence of the text (T1). Same discipline as RULES.
FINDING_RULES = {r.id: r.rule_text for r in FINDINGS}
FINDING_STATEMENTS = {r.id: r.statement for r in FINDINGS}
FINDING_FIGURES = {r.id: r.figure for r in FINDINGS}
#: Per rule, its versions: ``(commit, date, what changed, seen)``; the last one is the rule in force. Found
#: with ``git log -p src/vnsim/experiments/claims.py`` (this package's first place; then
#: ``src/vnsim/experiments/reproduce/claims.py``) and the README's history
#: (``git log -S C2 README.md``).
RULE_HISTORY = {r.id: list(r.history) for r in (*PAPER_RULES, RULE_C8, *FINDINGS)}


def rule_history(cid: str) -> str:
    """One line per version of rule ``cid`` (:data:`RULE_HISTORY`), the rule in force last."""
    return _history_line(RULE_HISTORY.get(cid, []))


def rule_fixed(cid: str) -> str:
    """The commit and date at which the rule in force was fixed."""
    return _fixed_at(RULE_HISTORY.get(cid))
