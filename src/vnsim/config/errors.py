"""What a bad scenario file is told: :class:`ConfigError`, one line per problem naming the key."""

from __future__ import annotations

import difflib
import os
import re
import typing
from typing import Literal

from pydantic import BaseModel, ValidationError

from vnsim import registry


class ConfigError(ValueError):
    """A scenario file that cannot be used; the message names the key."""


def did_you_mean(word, choices) -> str:
    """``"; did you mean 'x'?"`` for the choice closest to a mistyped ``word`` (difflib), else ``""``."""
    by_lower = {str(c).lower(): str(c) for c in choices}  # case-insensitive: 'Et' finds 'ET'
    w = str(word).lower()
    # a long common start first ('alphad' is 'alphad_deg', not 'K_alpha'), then difflib's ratio
    lead = lambda c: len(os.path.commonprefix([w, c]))  # noqa: E731
    best = max(by_lower, key=lead, default=None)
    if best is not None and lead(best) >= max(3, 0.6 * len(w)):
        return f"; did you mean {by_lower[best]!r}?"
    close = difflib.get_close_matches(w, list(by_lower), n=1, cutoff=0.6)
    return f"; did you mean {by_lower[close[0]]!r}?" if close else ""


def _loc(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in registry.all_tags() or part.startswith(("function-", "constrained-", "literal[")) or part in ("float", "int"):
            continue
        else:
            out += ("." if out else "") + part
    return out or "(top level)"


def _models_in(annotation) -> list:
    """Every pydantic model inside a field's annotation (through unions, lists, ``Annotated``)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in typing.get_args(annotation) for m in _models_in(a)]


def _keys_at(loc, root) -> list[str]:
    """The keys the table at ``loc`` (a pydantic error location, tags included) of the schema ``root`` accepts."""
    models: list = [root]
    for part in loc:
        if isinstance(part, int):
            continue
        tagged = [m for m in models if any(typing.get_origin(f.annotation) is Literal
                                           and part in typing.get_args(f.annotation)
                                           for f in m.model_fields.values())]
        if tagged and part in registry.all_tags():
            models = tagged
            continue
        models = [x for m in models if part in m.model_fields for x in _models_in(m.model_fields[part].annotation)]
    return sorted({k for m in models for k in m.model_fields})


def _key_line(text: str | None, key: str) -> int | None:
    """The line (1-based) of the TOML text where the dotted ``key`` is set, if it can be found.

    tomllib keeps no positions, so the line is found in the text: a line ``leaf = ...`` under a
    header of the key's table (a key's own table header ``[leaf]`` for a table), else the first
    ``leaf = ...`` anywhere.
    """
    if not text:
        return None
    parts = [p for p in re.split(r"\.|\[\d+\]", key) if p]
    if not parts:
        return None
    leaf, table = parts[-1], parts[0] if len(parts) > 1 else None
    assign = re.compile(rf"""^\s*(["']?){re.escape(leaf)}\1\s*=""")
    header = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?")
    current, first = None, None
    for n, line in enumerate(text.splitlines(), 1):
        h = header.match(line)
        if h:
            current = h.group(1).split(".")
            if table is None and current[-1] == leaf:
                return n
            continue
        if assign.match(line):
            if table is None or (current and current[0] == table):
                return n
            first = first or n
    return first


def format_validation_error(exc: ValidationError, root: type[BaseModel], text: str | None = None) -> str:
    """One line per problem: ``key: what is wrong (got VALUE)``; with the file's ``text``, its line.

    Parameters
    ----------
    exc : what pydantic raised
    root : the schema that was validated: it tells an unknown key's neighbours, so a sweep file's
        unknown key is matched against the sweep keys, a scenario file's against the scenario's
        (:func:`vnsim.config.scenario_model`, with the kinds registered now)
    text : the file's text, to name an unknown key's line

    At most a few problems are told, then a count of the rest (:func:`vnsim.config.hints.bounded`).
    """
    from vnsim.config.hints import bounded

    exc = bounded(exc)
    by_key: dict[str, list[str]] = {}
    for err in exc.errors():
        key = _loc(err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            leaf = err["loc"][-1]
            msg = "unknown key" + did_you_mean(leaf, _keys_at(err["loc"][:-1], root))
            line = _key_line(text, key)
            if line is not None:
                msg += f" (line {line})"
        elif err["type"] == "union_tag_invalid":
            bad = err['input'].get(err['ctx']['discriminator'].strip(chr(39)), '?')
            family = registry.family_of_table(key.split("[")[0].split(".")[0])
            msg = (f"unknown value {bad!r}; allowed: {err['ctx']['expected_tags']}"
                   + (did_you_mean(bad, registry.tags(family)) if family else "") + registry.plugin_failures())
        elif err["type"] == "union_tag_not_found":
            tag = err["ctx"]["discriminator"].strip("'")
            family = registry.family_of_table(key.split("[")[0].split(".")[0])
            allowed = ", ".join(map(repr, registry.tags(family))) if family else "?"
            msg = f"missing key {key}.{tag} (allowed: {allowed}){registry.plugin_failures()}"
        got = err.get("input")
        show = "" if err["type"] in ("extra_forbidden", "missing", "union_tag_invalid") or isinstance(got, dict) else f" (got {got!r})"
        msgs = by_key.setdefault(key, [])
        if msg + show not in msgs:
            msgs.append(msg + show)
    # a union (e.g. slot = number | "none") reports one message per branch: join them with "or"
    # a whole-file check names its own key in its message ("trigger[1].T_floor: ...")
    return "; ".join(" or ".join(v) if k == "(top level)" else f"{k}: {' or '.join(v)}"
                     for k, v in by_key.items())

