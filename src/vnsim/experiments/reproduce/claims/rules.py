"""What a claim's verdict is made of: :class:`Rule` (a claim and the rule that judges it), :class:`Claim`
(one verdict row), the verdicts, and the dates of each rule's versions.

The rules themselves are in :mod:`.paper` (C1–C7), :mod:`.robots` (C8) and :mod:`.findings` (A1, A2, T1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

HOLDS, PARTLY, FAILS, NOT_RUN = "holds", "partly", "does not hold", "not run"
#: The measured value is fixed by how the scenario was set up (a calibration, a grid), not by the system.
BY_CONSTRUCTION = "by construction"
VERDICTS = (HOLDS, PARTLY, FAILS, BY_CONSTRUCTION, NOT_RUN)

#: How a statistic over all runs counts a failed run (docs/semantics.md#one-path keeps statistics over survivors; we show both).
ALL_RUNS = ("all runs: a failed run counts with what it did up to its failure time (its intervals, its "
            "error integral), and its |x − x^d| held at the value it had when it failed until the end of "
            "the horizon — the last measured cost of a run that lost the link, not a bound on it")


#: The first claims table (README, commit cbd5ab0, 2026-12-13 22:58 UTC): after it, results had been seen.
FIRST_TABLE = "cbd5ab0, 2026-12-13 22:58 UTC"
_AFTER = "after results were seen (the first claims table was generated before)"
_BEFORE = "before any claims table"
_I19 = ("the audit of the estimates", "2026-12-17")


@dataclass(frozen=True)
class Rule:
    """One claim of the paper (or finding) and the rule that gives its verdict.

    ``evaluate(inputs, st_schemes, et)`` returns its verdict rows (:class:`Claim`), one per
    self-triggered variant where the rule compares one (C6 adds ET's row first; A1 and C8 give one
    row; C8 reads ``inputs["robots"]``, the ``vnsim robots`` summaries). ``history``: the rule's
    versions, ``(commit, date, what changed, seen)``, the one in force last.
    """

    id: str
    statement: str
    rule_text: str
    evaluate: Callable[[dict, tuple, str], list]
    figure: str
    history: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "history", tuple(self.history))


def _history_line(history) -> str:
    """One line per version in a rule's ``history`` (``(commit, date, what changed, seen)``), the one in
    force last."""
    return "; ".join(f"{c} {d}: {what} — {seen}" for c, d, what, seen in history)


def _fixed_at(history) -> str:
    """The commit and date at which the rule in force (the last version of ``history``) was fixed."""
    return f"{history[-1][0]}, {history[-1][1]}" if history else "—"


@dataclass(frozen=True)
class Claim:
    """One verdict row: the claim, for which scheme, what we measured and why the verdict."""

    id: str
    scheme: str
    statement: str
    measured: str
    value: float | None
    ci: tuple | None
    verdict: str
    why: str
    rule: str
    figure: str
    #: the rule's versions (:func:`rule_history`) and when the one in force was fixed (:func:`rule_fixed`)
    history: str = ""
    fixed: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["value"] = _num(self.value)
        d["ci"] = None if self.ci is None else [_num(v) for v in self.ci]
        return d


def _num(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _dated(rule: Rule) -> dict:
    """A row's ``history`` and ``fixed`` (:class:`Claim`) from its rule's versions."""
    return {"history": _history_line(rule.history), "fixed": _fixed_at(rule.history)}


def _mk(rule: Rule, scheme, measured, value, ci, verdict, why):
    # the row takes its texts and dates from its rule object (no look-up by id: the rules live in the
    # modules that import this one)
    return Claim(rule.id, scheme, rule.statement, measured, value, ci, verdict, why, rule.rule_text,
                 rule.figure, **_dated(rule))


def _failed_note(d) -> str:
    """``"; k of n runs failed (not in this statistic)"`` or ``""``: every survivor statistic shows its failures."""
    k = int(d.get("failed", 0))
    return f"; {k} of {int(d['runs'])} runs failed (not in this statistic)" if k else ""


def _alphads(inputs) -> list[str]:
    return sorted(inputs.get("alphad", {}), key=float)


# --- how a rule's function gives its rows (Rule.evaluate) ------------------------------------
def _each_st(fn):
    """``fn(inputs, st)`` once per self-triggered variant."""
    return lambda inputs, st_schemes, et: [fn(inputs, st) for st in st_schemes]


def _each_st_et(fn):
    """``fn(inputs, st, et)`` once per self-triggered variant."""
    return lambda inputs, st_schemes, et: [fn(inputs, st, et) for st in st_schemes]
