"""Run until a confidence target: blocks of paths until every named 95% CI is narrow enough.

``vnsim run SCN --ci-target tracking_error.alpha_deg=0.05 --max-runs 50000`` and
``vnsim.simulate(scn, ci_target={...}, max_runs=...)`` run each scheme in blocks
of ``block`` paths (default: the scenario's ``runs``): paths ``0..B−1``, then
``B..2B−1``, … and stop a scheme as soon as the 95% CI half-width of every named
metric is at most its target, or when ``max_runs`` paths are done. Each scheme
stops on its own. Because every draw depends only on ``(seed, path, counter)``
and the sums are exact, the result is bit for bit the result of a fixed-runs run
with the same number of runs (tested).

Metrics with a CI (half-widths in the units of ``summary.json``):

``tracking_error.<output>``
    e.g. ``tracking_error.alpha_deg`` (degrees), ``tracking_error.L`` (m): the
    normal interval ``1.96 s / √n`` over surviving runs.
``interval.frac_below_10ms``
    Wilson interval over the pooled intervals (treats intervals as independent).
``stability.E1.sup``, ``stability.E1.final`` (``E2`` alike)
    the curve ``E|x̄(t)|`` (:mod:`vnsim.theory.stability`), in the norm's units.
``stability.P1`` / ``stability.P1[TAU,EPS]``, ``stability.P2`` / ``stability.P2[EPS]``
    Wilson intervals; without brackets every entry of the table must meet the
    target. ``TAU`` and ``EPS`` must be values of the ``[stability]`` settings.

A half-width that is not defined yet (fewer than 2 runs, no intervals) does not
meet its target.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from typing import Iterable, Mapping

import numpy as np

from vnsim.metrics import SchemeStats, stability_setup

#: The cap on paths per scheme when ``max_runs`` is not given.
DEFAULT_MAX_RUNS = 100_000

_P1 = re.compile(r"^stability\.P1\[\s*([^,\]]+?)\s*,\s*([^\]]+?)\s*\]$")
_P2 = re.compile(r"^stability\.P2\[\s*([^\]]+?)\s*\]$")
_E = re.compile(r"^stability\.E[12]\.(sup|final)$")
_NAMES = ("tracking_error.<output>", "interval.frac_below_10ms", "stability.E1.sup", "stability.E1.final",
          "stability.P1", "stability.P1[TAU,EPS]", "stability.P2", "stability.P2[EPS]")


def parse_cli(items: Iterable[str]) -> dict[str, float]:
    """``["METRIC=HALFWIDTH", …]`` (the ``--ci-target`` options) as a dict; ``ValueError`` names the bad item."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.rpartition("=")
        if not sep or not name.strip():
            raise ValueError(f"--ci-target: expected METRIC=HALFWIDTH, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--ci-target: {name.strip()}: the half-width must be a number (got {value!r})") from None
    return out


def _output_keys(scn) -> dict[str, int]:
    m = scn.model
    return {(f"{n}_deg" if u == "rad" else n): j for j, (n, u) in enumerate(zip(m.output_names, m.output_units))}


def _match(value: str, choices, what: str, name: str) -> float:
    try:
        v = float(value)
    except ValueError:
        raise ValueError(f"ci_target: {name}: {what} {value!r} is not a number") from None
    for c in choices:
        if abs(c - v) <= 1e-9 * max(1.0, abs(c)):
            return c
    raise ValueError(f"ci_target: {name}: {what} = {v:g} is not one of the [stability] values {list(choices)}")


def check_targets(scn, targets: Mapping[str, float]) -> dict[str, float]:
    """Validate ``targets`` (metric name → half-width > 0) against ``scn``; ``ValueError`` names the metric."""
    if not targets:
        raise ValueError("ci_target: give at least one METRIC=HALFWIDTH")
    setup = stability_setup(scn)
    out = {}
    for name, hw in targets.items():
        name = str(name).strip()
        if isinstance(hw, bool) or not isinstance(hw, (int, float)) or not (math.isfinite(hw) and hw > 0):
            raise ValueError(f"ci_target: {name}: the half-width must be a number > 0 (got {hw!r})")
        if name.startswith("tracking_error."):
            key = name.removeprefix("tracking_error.")
            if key not in _output_keys(scn):
                raise ValueError(f"ci_target: {name}: unknown output {key!r}; allowed: "
                                 f"{', '.join('tracking_error.' + k for k in _output_keys(scn))}")
        elif name in ("interval.frac_below_10ms", "stability.P1", "stability.P2") or _E.match(name):
            pass
        elif (m := _P1.match(name)):
            _match(m.group(1), setup.tau, "tau", name)
            _match(m.group(2), setup.eps, "eps", name)
        elif (m := _P2.match(name)):
            _match(m.group(1), setup.eps, "eps", name)
        else:
            raise ValueError(f"ci_target: unknown metric {name!r}; allowed: {', '.join(_NAMES)}")
        out[name] = float(hw)
    return out


def half_width(stats: SchemeStats, name: str) -> float:
    """The 95% CI half-width of metric ``name`` (see the module docstring) in ``stats``; NaN if undefined."""
    from vnsim.theory.stability import estimate, proportion

    if name.startswith("tracking_error."):
        key = name.removeprefix("tracking_error.")
        keys = {(f"{n}_deg" if u == "rad" else n): (j, u == "rad")
                for j, (n, u) in enumerate(zip(stats.output_names, stats.output_units))}
        j, rad = keys[key]
        _, ci = stats.tracking_error()
        return float(np.degrees(ci[j]) if rad else ci[j])
    if name == "interval.frac_below_10ms":
        return proportion(int(stats.interval_hist[0]), stats.n_intervals).half_width
    est = estimate(stats)
    if est is None:
        return float("nan")
    if (m := _E.match(name)):
        return (est.sup if m.group(1) == "sup" else est.final).half_width
    if name == "stability.P1":
        return max((p.half_width for p in est.P1.values()), default=float("nan"))
    if name == "stability.P2":
        return max((p.half_width for p in est.P2.values()), default=float("nan"))
    if (m := _P1.match(name)):
        s = est.setup
        return est.P1[(_match(m.group(1), s.tau, "tau", name), _match(m.group(2), s.eps, "eps", name))].half_width
    if (m := _P2.match(name)):
        return est.P2[_match(m.group(1), est.setup.eps, "eps", name)].half_width
    raise ValueError(f"ci_target: unknown metric {name!r}")


def report(stats: SchemeStats, targets: Mapping[str, float], max_runs: int, block: int) -> dict:
    """The ``"ci_target"`` entry of a scheme in ``summary.json``."""
    hw = {k: half_width(stats, k) for k in targets}
    met = {k: bool(hw[k] <= t) for k, t in targets.items()}  # NaN (undefined) is never met
    return {"targets": dict(targets), "half_width": hw, "met": met, "all_met": all(met.values()),
            "runs_used": stats.runs, "max_runs": int(max_runs), "block": int(block)}


def run_to_target(run_chunk, scn, trigger, targets: Mapping[str, float], max_runs: int | None = None,
                  block: int | None = None, chunk: int | None = None, on_chunk=None) -> SchemeStats:
    """One scheme, in blocks of ``block`` paths, until every target is met or ``max_runs`` paths are done.

    Parameters
    ----------
    run_chunk, scn, trigger, chunk : as :func:`vnsim.engine.run_in_chunks`
    targets : metric name → 95% CI half-width (checked with :func:`check_targets`)
    max_runs : the most paths to run (default :data:`DEFAULT_MAX_RUNS`)
    block : paths between checks (default ``scn.runs``); the runs used are a multiple of it, or ``max_runs``
    on_chunk : ``on_chunk(stats_so_far, chunk_stats)`` after every chunk, ``stats_so_far`` over all blocks

    Returns
    -------
    SchemeStats
        with ``ci_target`` = :func:`report` (targets, half-widths, met, runs used).
    """
    from vnsim.engine import run_in_chunks

    targets = check_targets(scn, targets)
    max_runs = DEFAULT_MAX_RUNS if max_runs is None else int(max_runs)
    block = scn.runs if block is None else int(block)
    if max_runs < 1:
        raise ValueError(f"max_runs: must be >= 1 (got {max_runs})")
    if block < 1:
        raise ValueError(f"block: must be >= 1 (got {block})")
    stats = None
    while True:
        done = 0 if stats is None else stats.runs
        paths = range(done, min(done + block, max_runs))
        base = stats

        def keep(so_far, part, base=base):
            if on_chunk is not None:
                on_chunk(so_far if base is None else base.merge(so_far), part)

        part = run_in_chunks(run_chunk, scn, trigger, chunk=chunk, on_chunk=keep, paths=paths)
        stats = part if stats is None else stats.merge(part)
        rep = report(stats, targets, max_runs, block)
        if rep["all_met"] or stats.runs >= max_runs:
            return replace(stats, ci_target=rep)
