"""Run until a confidence target, with Stein's two-stage rule.

``vnsim run SCN --ci-target tracking_error.alpha_deg=0.05 --max-runs 50000`` and
``vnsim.simulate(scn, ci_target={...}, max_runs=...)`` run each scheme in two stages:

1. **Pilot**: paths ``0..n0−1`` (``n0 = block``, default the scenario's ``runs``). From
   it, for every named metric, the 95% half-width ``h0`` at ``n0`` paths.
2. **Second stage**: ``N2`` further paths ``n0..n0+N2−1``, with
   ``N2 = max(n0, ⌈n0 (h0/h)² (t_{n0−1}/1.96)²⌉)`` for the metric that needs most
   (:func:`stage_two_runs`; ``h`` the target, ``t_{n0−1}`` the 0.975 Student quantile,
   which pads for the pilot's own error in ``h0``), capped at ``max_runs − n0``. An
   undefined ``h0`` (fewer than 2 surviving pilot runs) asks for the cap.

**The interval reported is computed from the second stage alone** (``"estimate"``,
``"ci"`` and ``"half_width"`` of the ``"ci_target"`` entry), with the same formula as a
fixed-runs run. Because ``N2`` is a function of the pilot only, and every path is
independent of every other, the second-stage paths are, given ``N2``, an i.i.d. sample
of a size fixed in advance: the interval's coverage is exactly that of the fixed-``n``
interval at ``n = N2`` (Stein 1945; no sequential look at the data that the interval
uses). This is what the first version (stop at the first block whose CI is narrow enough)
did not have: it stopped when the spread happened to be small, and covered a lognormal
mean 82% of the time (an audit's simulation of the old rule). Assumptions: independent paths (true by construction)
and a fixed-``n`` interval that is right at ``n = N2``: the normal interval
``1.96 s/√n`` is a CLT approximation (for a strongly skewed metric it needs thousands of
paths: the coverage study ``benchmarks/ci_coverage.py`` measures it), Wilson for the
proportions. ``"met"`` says whether the second-stage half-width is at most the target: the
pilot estimates the spread, so it can fall short by chance (then the interval is still
valid, only wider than asked); no third stage is run, because choosing to stop on the
data the interval uses is what breaks coverage.

The statistics returned (``summary.json`` apart from ``"ci_target"``) are over all
``n0 + N2`` paths, bit for bit a fixed-runs run with that many runs (tested); their
intervals are fixed-``n`` intervals computed on data that chose ``n`` (through the
pilot), so quote the ``"ci_target"`` interval when coverage matters. With
``max_runs <= block`` there is no second stage: the run is a fixed-runs run of
``max_runs`` paths and its interval is reported.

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
    target (no single estimate is reported for them).
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from typing import Iterable, Mapping

import numpy as np

from vnsim.config.errors import ConfigError
from vnsim.metrics import SchemeStats, stability_setup

#: The cap on paths per scheme when ``max_runs`` is not given.
DEFAULT_MAX_RUNS = 100_000

_P1 = re.compile(r"^stability\.P1\[\s*([^,\]]+?)\s*,\s*([^\]]+?)\s*\]$")
_P2 = re.compile(r"^stability\.P2\[\s*([^\]]+?)\s*\]$")
_E = re.compile(r"^stability\.E[12]\.(sup|final)$")
_NAMES = ("tracking_error.<output>", "interval.frac_below_10ms", "stability.E1.sup", "stability.E1.final",
          "stability.P1", "stability.P1[TAU,EPS]", "stability.P2", "stability.P2[EPS]")


def parse_cli(items: Iterable[str]) -> dict[str, float]:
    """``["METRIC=HALFWIDTH", …]`` (the ``--ci-target`` options) as a dict; :class:`~vnsim.config.ConfigError` names the bad item."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.rpartition("=")
        if not sep or not name.strip():
            raise ConfigError(f"--ci-target: expected METRIC=HALFWIDTH, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ConfigError(f"--ci-target: {name.strip()}: the half-width must be a number (got {value!r})") from None
    return out


def _output_keys(scn) -> dict[str, int]:
    m = scn.model
    return {(f"{n}_deg" if u == "rad" else n): j for j, (n, u) in enumerate(zip(m.output_names, m.output_units))}


def _match(value: str, choices, what: str, name: str) -> float:
    try:
        v = float(value)
    except ValueError:
        raise ConfigError(f"ci_target: {name}: {what} {value!r} is not a number") from None
    for c in choices:
        if abs(c - v) <= 1e-9 * max(1.0, abs(c)):
            return c
    raise ConfigError(f"ci_target: {name}: {what} = {v:g} is not one of the [stability] values {list(choices)}")


def check_targets(scn, targets: Mapping[str, float]) -> dict[str, float]:
    """Validate ``targets`` (metric name → half-width > 0) against ``scn``; :class:`~vnsim.config.ConfigError` (a ``ValueError``) names the metric."""
    if not targets:
        raise ConfigError("ci_target: give at least one METRIC=HALFWIDTH")
    if scn.runs < 2:
        raise ConfigError(f"ci_target: the pilot is --runs paths and needs at least 2 to estimate a spread "
                         f"(got {scn.runs})")
    setup = stability_setup(scn)
    out = {}
    for name, hw in targets.items():
        name = str(name).strip()
        if isinstance(hw, bool) or not isinstance(hw, (int, float)) or not (math.isfinite(hw) and hw > 0):
            raise ConfigError(f"ci_target: {name}: the half-width must be a number > 0 (got {hw!r})")
        if name.startswith("tracking_error."):
            key = name.removeprefix("tracking_error.")
            if key not in _output_keys(scn):
                raise ConfigError(f"ci_target: {name}: unknown output {key!r}; allowed: "
                                 f"{', '.join('tracking_error.' + k for k in _output_keys(scn))}")
        elif name in ("interval.frac_below_10ms", "stability.P1", "stability.P2") or _E.match(name):
            pass
        elif (m := _P1.match(name)):
            _match(m.group(1), setup.tau, "tau", name)
            _match(m.group(2), setup.eps, "eps", name)
        elif (m := _P2.match(name)):
            _match(m.group(1), setup.eps, "eps", name)
        else:
            raise ConfigError(f"ci_target: unknown metric {name!r}; allowed: {', '.join(_NAMES)}")
        out[name] = float(hw)
    return out


def intervals(stats: SchemeStats, name: str) -> list[tuple[float, float, float]]:
    """``[(estimate, ci_low, ci_high), …]`` of metric ``name`` in ``stats`` (one entry, or one per
    table entry for ``stability.P1`` / ``stability.P2``); NaN where undefined."""
    from vnsim.theory.stability import stability_estimate, proportion

    nan = (float("nan"),) * 3
    if name.startswith("tracking_error."):
        key = name.removeprefix("tracking_error.")
        keys = {(f"{n}_deg" if u == "rad" else n): (j, u == "rad")
                for j, (n, u) in enumerate(zip(stats.output_names, stats.output_units))}
        j, rad = keys[key]
        mean, ci = stats.tracking_error()
        m, h = (float(np.degrees(mean[j])), float(np.degrees(ci[j]))) if rad else (float(mean[j]), float(ci[j]))
        return [(m, m - h, m + h)]
    if name == "interval.frac_below_10ms":
        p = proportion(int(stats.interval_hist[0]), stats.n_intervals)
        return [(p.p, *p.wilson)]
    est = stability_estimate(stats)
    if est is None:
        return [nan]
    if (m := _E.match(name)):
        pt = est.sup if m.group(1) == "sup" else est.final
        return [(pt.value, *pt.ci95)]
    if name in ("stability.P1", "stability.P2"):
        table = est.P1 if name == "stability.P1" else est.P2
        return [(p.p, *p.wilson) for p in table.values()] or [nan]
    s = est.setup
    if (m := _P1.match(name)):
        p = est.P1[(_match(m.group(1), s.tau, "tau", name), _match(m.group(2), s.eps, "eps", name))]
    elif (m := _P2.match(name)):
        p = est.P2[_match(m.group(1), s.eps, "eps", name)]
    else:
        raise ConfigError(f"ci_target: unknown metric {name!r}")
    return [(p.p, *p.wilson)]


def half_width(stats: SchemeStats, name: str) -> float:
    """The 95% CI half-width of metric ``name`` (see the module docstring) in ``stats``; NaN if undefined.

    For ``stability.P1`` / ``stability.P2`` the largest over the table.
    """
    hw = [0.5 * (hi - lo) for _, lo, hi in intervals(stats, name)]
    return float("nan") if any(not np.isfinite(h) for h in hw) else float(max(hw))


def stage_two_runs(n0: int, h0: float, target: float, room: int) -> int:
    """Stein's second-stage size (module docstring): ``max(n0, ⌈n0 (h0/h)² (t_{n0−1}/1.96)²⌉)``, at most ``room``.

    ``h0`` is the pilot's half-width at ``n0`` paths; NaN (undefined) asks for ``room``. The one copy
    of the rule, used by :func:`run_to_target` and by ``benchmarks/ci_coverage.py``.
    """
    from scipy.special import stdtrit

    if room <= 0:
        return 0
    if not np.isfinite(h0):
        return int(room)
    t = float(stdtrit(max(n0 - 1, 1), 0.975))
    need = math.ceil(n0 * (h0 / target) ** 2 * (t / 1.96) ** 2 - 1e-9)
    return int(min(room, max(n0, need)))


def report(stats: SchemeStats, targets: Mapping[str, float], max_runs: int, block: int,
           pilot: SchemeStats | None = None) -> dict:
    """The ``"ci_target"`` entry of a scheme in ``summary.json``.

    ``stats`` are the paths the interval is computed from (the second stage; the only stage when
    there is none), ``pilot`` the pilot (``None``: no second stage was run).
    """
    hw = {k: half_width(stats, k) for k in targets}
    met = {k: bool(hw[k] <= t) for k, t in targets.items()}  # NaN (undefined) is never met
    one = {k: intervals(stats, k) for k in targets}
    n0 = pilot.runs if pilot is not None else stats.runs
    return {"procedure": "two-stage (Stein)" if pilot is not None else "fixed runs (max_runs <= block)",
            "targets": dict(targets), "half_width": hw, "met": met, "all_met": all(met.values()),
            "estimate": {k: (v[0][0] if len(v) == 1 else None) for k, v in one.items()},
            "ci": {k: ([v[0][1], v[0][2]] if len(v) == 1 else None) for k, v in one.items()},
            "pilot_runs": int(n0), "pilot_half_width": {k: half_width(pilot, k) for k in targets} if pilot else hw,
            "interval_runs": int(stats.runs) if pilot is not None else int(n0),
            "runs_used": int(n0 + (stats.runs if pilot is not None else 0)),
            "max_runs": int(max_runs), "block": int(block)}


def run_to_target(run_chunk, scn, trigger, targets: Mapping[str, float], max_runs: int | None = None,
                  block: int | None = None, chunk: int | None = None, on_chunk=None) -> SchemeStats:
    """One scheme by Stein's two-stage rule (module docstring): a pilot of ``block`` paths, then ``N2``.

    Parameters
    ----------
    run_chunk, scn, trigger, chunk : as :func:`vnsim.engine.run_in_chunks`
    targets : metric name → 95% CI half-width (checked with :func:`check_targets`)
    max_runs : the most paths to run, pilot included (default :data:`DEFAULT_MAX_RUNS`)
    block : the pilot's paths (default ``scn.runs``; at least 2, so that it can show a spread)
    on_chunk : ``on_chunk(stats_so_far, chunk_stats)`` after every chunk, ``stats_so_far`` over both stages

    Returns
    -------
    SchemeStats
        over all paths run, with ``ci_target`` = :func:`report` (the second stage's interval).
    """
    from vnsim.engine import run_in_chunks

    targets = check_targets(scn, targets)
    max_runs = DEFAULT_MAX_RUNS if max_runs is None else int(max_runs)
    block = scn.runs if block is None else int(block)
    if max_runs < 1:
        raise ConfigError(f"max_runs: must be >= 1 (got {max_runs})")
    if block < 2:
        raise ConfigError(f"block: the pilot needs at least 2 paths to estimate a spread (got {block})")

    def run(paths, base):
        def keep(so_far, part):
            if on_chunk is not None:
                on_chunk(so_far if base is None else base.merge(so_far), part)
        return run_in_chunks(run_chunk, scn, trigger, chunk=chunk, on_chunk=keep, paths=paths)

    n0 = min(block, max_runs)
    pilot = run(range(0, n0), None)
    n2 = max((stage_two_runs(n0, half_width(pilot, k), t, max_runs - n0) for k, t in targets.items()), default=0)
    if n2 == 0:  # max_runs <= block: a fixed-runs run, its own interval
        return replace(pilot, ci_target=report(pilot, targets, max_runs, block))
    second = run(range(n0, n0 + n2), pilot)
    return replace(pilot.merge(second), ci_target=report(second, targets, max_runs, block, pilot))
