"""Bounded error reports: a file with thousands of problems gets a short message, in linear time.

:func:`vnsim.config.errors.format_validation_error` spends, per problem, a search of the
file's text for the key's line and a fuzzy match of its neighbours: fine for the few problems
of a real file, quadratic for a file of 50 000 unknown keys (an outside audit: 2 000 keys
took 11.6 s and made one 79 814-character line; 50 000 did not finish in 120 s).
:func:`bounded` keeps the first :data:`MAX_PROBLEMS` problems of a
:class:`~pydantic.ValidationError` and replaces the rest by one problem that counts them, so
the report costs the same whatever the file holds.
"""

from __future__ import annotations

from collections import Counter

from pydantic_core import ValidationError

#: How many problems a message names; the others are counted.
MAX_PROBLEMS = 5
#: The longest key or value shown in a message (a longer one is cut, with "…").
MAX_SHOWN = 80


def _short(v):
    s = str(v)
    return s if len(s) <= MAX_SHOWN else s[:MAX_SHOWN] + "…"


def _is_count(err) -> bool:
    """Whether ``err`` is the problem :func:`bounded` adds to count the others."""
    return (err.get("type") == "value_error" and err.get("loc") == ()
            and str(err.get("msg", "")).removeprefix("Value error, ").startswith("and ")
            and "more problems (" in str(err.get("msg", "")))


def bounded(exc: ValidationError, most: int = MAX_PROBLEMS) -> ValidationError:
    """``exc`` with at most ``most`` problems, then one that counts the others by kind.

    Parameters
    ----------
    exc : what pydantic raised
    most : how many problems to keep as they are

    Returns
    -------
    ValidationError
        ``exc`` itself when it has at most ``most`` problems; else a new one with the first
        ``most`` (long keys and inputs cut to :data:`MAX_SHOWN` characters) and a last,
        top-level problem "and N more problems (K unknown keys, …)". Linear in the number of
        problems.
    """
    errors = exc.errors()
    if len(errors) <= most or (len(errors) == most + 1 and _is_count(errors[-1])):
        return exc  # short already, or bounded already (so that a second call changes nothing)
    kept = []
    for e in errors[:most]:
        d = {"type": e["type"], "loc": tuple(_short(p) if isinstance(p, str) else p for p in e["loc"]),
             "input": e.get("input")}
        if e.get("ctx"):
            d["ctx"] = e["ctx"]
        kept.append(d)
    rest = Counter("unknown key" if e["type"] == "extra_forbidden" else "other" for e in errors[most:])
    what = ", ".join(f"{n} {k}{'s' if n != 1 else ''}" for k, n in sorted(rest.items()) if k != "other")
    if rest.get("other"):
        what += (", " if what else "") + f"{rest['other']} other"
    kept.append({"type": "value_error", "loc": (), "input": {},  # a dict: no "(got …)" in the message
                 "ctx": {"error": ValueError(f"and {len(errors) - most} more problems ({what})")}})
    try:
        return ValidationError.from_exception_data(exc.title, kept)
    except (TypeError, ValueError, KeyError):  # a problem type that cannot be rebuilt: keep the count only
        return ValidationError.from_exception_data(exc.title, kept[-1:])
