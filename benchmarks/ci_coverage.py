"""Coverage of ``--ci-target``'s 95% intervals (issue 19, item 1).

For each case, ``REPS`` repetitions of the procedure of :mod:`vnsim.ci_target` (Stein's
two-stage rule: a pilot of ``n0`` draws, :func:`vnsim.ci_target.stage_two_runs` draws more,
the interval from the second stage alone) on draws whose truth is known; the coverage is the
fraction of repetitions whose interval holds the truth (with its Wilson 95% interval, so
"≥ 94%" can be read against the Monte Carlo error). Beside it, the rule it replaced (stop at
the first block of ``n0`` whose interval is narrow enough) on the same kind of draws.

Cases (the intervals are the ones vnsim computes: the normal interval ``1.96 s/√n`` of
:meth:`vnsim.metrics.SchemeStats.tracking_error` for means, :func:`vnsim.stats.wilson_interval`
for proportions; both from :mod:`vnsim.stats`):

* lognormal(0, 1) mean (truth ``e^{1/2}``), pilots of 10 and 100, target ±0.05 (about 7 000
  draws); and a loose target ±0.5 (about 100 draws), where the normal interval itself covers
  under 95% at a fixed n (the CLT is slow for a law this skewed) and no stopping rule can fix it;
* Bernoulli p = 0.1 and p = 0.01 (Wilson), pilot 10 and 100;
* a vnsim metric: ``tracking_error.alpha_deg`` of ET on ``paper/alphad-20`` with a 2 s horizon
  (all of its paths survive at that horizon; checked). The per-path values come from one
  fast-engine run of ``POOL`` = 10^5 paths (captured where the engine reduces them,
  :meth:`SchemeStats.from_paths`), and every repetition **resamples per-path values from that
  pool** instead of rerunning the simulator; the truth is the pool's mean, exact for the
  resampled law and within the pool's own standard error of the simulator's mean.

For the means, every row also has ``"fixed-width (Stein)"``: the coverage of Stein's
fixed-width interval (the mean of all ``n0 + N2`` draws ± the target) on the same draws, and
how often its width is met (always, where ``N2`` was not cut by the cap). Its coverage is
≥ 95% for *normal* draws only: with a skewed law a small pilot's spread is low when its mean is
low, and the interval misses (normal draws: 95.3% with n0 = 10 and with n0 = 100; 2000 repetitions, ``benchmarks/ci_coverage_fixed_width.json``:
lognormal mean 80.1% with n0 = 10, 90.1% with n0 = 100; vnsim's ET ``tracking_error.alpha_deg``
91.5% with n0 = 10, 95.5% with n0 = 100), which is why ``--ci-target`` keeps the
second stage's interval (coverage right, width met only when the pilot's spread was not low).

``python benchmarks/ci_coverage.py`` (``--reps`` 5000 by default) writes
``benchmarks/ci_coverage.json`` and prints the table that the README quotes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from vnsim.ci_target import stage_two_runs  # noqa: E402
from vnsim.stats import Z95, sample_ci, variance_half_width, wilson_interval  # noqa: E402

POOL = 100_000
MAX_RUNS = 100_000


def mean_interval(x):
    """``SchemeStats.tracking_error``'s interval: mean ± 1.96 s/√n (s with ddof = 1)."""
    m, h = sample_ci(x)
    return m, m - h, m + h


def prop_interval(x):
    lo, hi = wilson_interval(int(np.sum(x)), len(x))
    return float(np.mean(x)), lo, hi


def two_stage(draw, interval, n0, target, rng):
    """One run of vnsim's rule; returns (estimate, lo, hi, runs used, met, mean of all draws, fixed).

    ``fixed``: Stein's fixed-width interval (the mean of all ``n0 + N2`` draws ± ``target``)
    applies, i.e. a mean (not a proportion) whose ``N2`` was not cut by ``MAX_RUNS``.
    """
    pilot = draw(rng, n0)
    _, lo, hi = interval(pilot)
    h0 = 0.5 * (hi - lo)
    n2 = stage_two_runs(n0, h0, target, MAX_RUNS - n0)
    second = draw(rng, n2)
    m, lo, hi = interval(second)
    fixed = interval is mean_interval and np.isfinite(h0) and stage_two_runs(n0, h0, target, 10**18) <= n2
    m_all = (float(pilot.sum()) + float(second.sum())) / (n0 + n2)
    return m, lo, hi, n0 + n2, 0.5 * (hi - lo) <= target, m_all, fixed


def first_narrow_block(draw, interval, n0, target, rng):
    """The rule it replaced: blocks of n0 until the interval over all draws so far is narrow enough.

    Running sums (the interval of the first ``k`` blocks is a function of them), so that a long
    run costs one pass; ``interval`` tells which interval: the mean's or Wilson's.
    """
    s = sq = 0.0
    n = 0
    while True:
        x = draw(rng, n0)
        s, sq, n = s + float(x.sum()), sq + float((x * x).sum()), n + n0
        if interval is prop_interval:
            lo, hi = wilson_interval(int(round(s)), n)
            m = s / n
        else:
            m = s / n
            h = float(variance_half_width(max(sq / n - m * m, 0.0) * n / (n - 1), n))
            lo, hi = m - h, m + h
        if 0.5 * (hi - lo) <= target or n >= MAX_RUNS:
            return m, lo, hi, n, 0.5 * (hi - lo) <= target


def study(name, draw, interval, truth, n0, target, reps, seed, old=True):
    out = {"case": name, "n0": n0, "target": target, "truth": truth, "reps": reps}
    rules = {"two-stage": two_stage}
    if old:
        rules["first narrow block (old)"] = first_narrow_block
    for rule, fn in rules.items():
        rng = np.random.default_rng(seed)
        res = np.array([fn(draw, interval, n0, target, rng) for _ in range(reps)], float)
        cov = int(np.sum((res[:, 1] <= truth) & (truth <= res[:, 2])))
        lo, hi = wilson_interval(cov, reps)
        out[rule] = {"coverage": cov / reps, "coverage_ci95": [lo, hi], "bias": float(np.mean(res[:, 0]) - truth),
                     "mean_runs": float(np.mean(res[:, 3])), "met": float(np.mean(res[:, 4]))}
        if rule == "two-stage" and interval is mean_interval:
            # the alternative the rule was asked for: Stein's fixed-width interval, all draws' mean ±
            # target, where it applies (N2 not cut by the cap); else the second stage's interval
            fixed = res[:, 6] > 0
            hit = np.where(fixed, np.abs(res[:, 5] - truth) <= target, (res[:, 1] <= truth) & (truth <= res[:, 2]))
            width = np.where(fixed, True, res[:, 4] > 0)
            fc = int(np.sum(hit))
            out["fixed-width (Stein)"] = {"coverage": fc / reps, "coverage_ci95": list(wilson_interval(fc, reps)),
                                          "bias": float(np.mean(res[:, 5]) - truth), "met": float(np.mean(width)),
                                          "fixed_share": float(np.mean(fixed)),
                                          "mean_runs": float(np.mean(res[:, 3]))}
    return out


def vnsim_pool(n):
    """Per-path ``(1/T)∫|α − α_d| dt`` (degrees) of ET on paper/alphad-20 (2 s), n paths, fast engine."""
    from vnsim import metrics
    from vnsim.api import load_scenario
    from vnsim.engine import fast, run_in_chunks

    scn = load_scenario(ROOT / "scenarios/paper/alphad-20.toml", runs=n, overrides={"scenario.horizon": 2.0,
                                                                                "scenario.sample_paths": 0})
    trig = next(t for t in scn.triggers if t.name == "ET")
    j = list(scn.model.output_names).index("alpha")
    got, failed = [], []
    orig = metrics.SchemeStats.from_paths.__func__

    def capture(cls, meta, acc, fl, *a, **k):
        got.append(np.degrees(acc.abs_error_integral[:, j] / meta["horizon"]))
        failed.append(np.asarray(fl, bool))
        return orig(cls, meta, acc, fl, *a, **k)

    metrics.SchemeStats.from_paths = classmethod(capture)
    try:
        stats = run_in_chunks(fast.run_chunk, scn, trig, runs=n, chunk=5000)
    finally:
        metrics.SchemeStats.from_paths = classmethod(orig)
    vals, fl = np.concatenate(got), np.concatenate(failed)
    assert len(vals) == n and not fl.any(), "the pool must have every path, none failed"
    mean, _ = stats.tracking_error()
    assert abs(np.degrees(mean[j]) - vals.mean()) < 1e-9 * max(1.0, vals.mean())  # what vnsim reports
    return vals


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5000)
    ap.add_argument("--pool", type=int, default=POOL)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "ci_coverage.json"))
    a = ap.parse_args(argv)
    t0 = time.perf_counter()

    def lognormal(rng, n):
        return rng.lognormal(0.0, 1.0, n)

    def bern(p):
        return lambda rng, n: (rng.random(n) < p).astype(float)

    rows = []
    for n0 in (10, 100):
        rows.append(study("lognormal(0,1) mean", lognormal, mean_interval, math.exp(0.5), n0, 0.05, a.reps, 1))
        rows.append(study("Bernoulli p = 0.1", bern(0.1), prop_interval, 0.1, n0, 0.01, a.reps, 2))
        rows.append(study("Bernoulli p = 0.01", bern(0.01), prop_interval, 0.01, n0, 0.002, a.reps, 3))
    # normal draws: where Stein's fixed-width interval has its guarantee (the "fixed-width" entry)
    for n0 in (10, 100):
        rows.append(study("normal(0,1) mean", lambda rng, n: rng.normal(0.0, 1.0, n), mean_interval, 0.0, n0, 0.05,
                          a.reps, 7, old=False))
    # a loose target (about 100 draws): the limit of the normal interval itself on a skewed law
    rows.append(study("lognormal(0,1) mean, loose target", lognormal, mean_interval, math.exp(0.5), 10, 0.5,
                      a.reps, 5))
    # the fixed-n normal interval on the same law (no stopping rule at all), for reference
    fixed = []
    rng = np.random.default_rng(6)
    for n in (20, 100, 1000, 7000):
        cov = sum(int(abs(m - math.exp(0.5)) <= 0.5 * (hi - lo))
                  for m, lo, hi in (mean_interval(lognormal(rng, n)) for _ in range(a.reps)))
        fixed.append({"n": n, "coverage": cov / a.reps, "coverage_ci95": list(wilson_interval(cov, a.reps))})
    t1 = time.perf_counter()
    pool = vnsim_pool(a.pool)
    t_pool = time.perf_counter() - t1
    truth = float(pool.mean())

    def from_pool(rng, n):
        return pool[rng.integers(0, len(pool), n)]

    sd = float(pool.std(ddof=1))
    target = round(Z95 * sd / math.sqrt(2000), 4)  # asks for about 2000 paths
    for n0 in (10, 100):
        rows.append(study("vnsim ET tracking_error.alpha_deg (alphad-20, 2 s; pool of %d paths)" % len(pool),
                          from_pool, mean_interval, truth, n0, target, a.reps, 4))
    doc = {"reps": a.reps, "pool_paths": len(pool), "pool_mean": truth, "pool_sd": sd,
           "pool_seconds": t_pool, "seconds": time.perf_counter() - t0, "rows": rows,
           "lognormal_fixed_n": fixed}
    Path(a.out).write_text(json.dumps(doc, indent=1))
    print("| case | pilot n0 | target ± | two-stage coverage [95% CI] | mean runs | met | bias | old rule coverage |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        s, o = r["two-stage"], r.get("first narrow block (old)")
        print(f"| {r['case']} | {r['n0']} | {r['target']:g} | {s['coverage']:.1%} "
              f"[{s['coverage_ci95'][0]:.1%}, {s['coverage_ci95'][1]:.1%}] | {s['mean_runs']:.0f} | {s['met']:.0%} | "
              f"{s['bias']:+.2g} | " + (f"{o['coverage']:.1%}" if o else "—") + " |")
    print("fixed-n normal interval, lognormal(0,1) mean: " + ", ".join(
        f"n = {f['n']}: {f['coverage']:.1%}" for f in fixed))
    print("Stein's fixed-width interval (mean of all N ± target; not what vnsim reports, see the docstring):")
    for r in rows:
        f = r.get("fixed-width (Stein)")
        if f:
            print(f"| {r['case']} | {r['n0']} | {r['target']:g} | {f['coverage']:.1%} "
                  f"[{f['coverage_ci95'][0]:.1%}, {f['coverage_ci95'][1]:.1%}] | width met {f['met']:.1%} "
                  f"(fixed-width in {f['fixed_share']:.1%}) |")
    print(f"({a.reps} repetitions each; pool {len(pool)} paths in {t_pool:.0f} s; total {doc['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
