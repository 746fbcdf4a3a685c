"""Accuracy of vnsim's elementary functions against mpmath: max and mean ulp error, 10^6 arguments each.

Run ``python benchmarks/elementary_accuracy.py`` (``--n`` arguments per function, default
10^6; ``--processes``, default 2; a few minutes). It prints a markdown table and writes
``benchmarks/elementary_accuracy.json``.

The error of a result ``got`` is ``|got - exact| / ulp(exact)`` with ``exact`` from
mpmath at 120 bits and ``ulp(exact) = 2**(floor(log2|exact|) - 52)``, floored at the
smallest subnormal ``2**-1074``. Where the correctly rounded result is ``±inf`` (overflow)
or NaN, the error is 0 if ``got`` is the same and infinite otherwise.

:data:`FUNCTIONS` maps a name to ``(vnsim_fn, mpmath_fn, sampler)``: ``vnsim_fn`` takes
float64 arrays, ``mpmath_fn`` the same number of ``mpf`` and returns an ``mpf``, and
``sampler(rng, n)`` returns a tuple of ``n`` float64 arguments per parameter, a mixture of
the regimes where the function is hard (near 0, near 1, large, near overflow and
underflow, subnormal). A module ``elementary_accuracy_trig.py`` beside this one, when
present, adds its ``TRIG_FUNCTIONS`` (same format), so one run measures all.
The same samplers and error measure serve ``tests/test_elementary_explog.py``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import time
from multiprocessing import Pool

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if os.path.join(HERE, "..", "src") not in sys.path:
    sys.path.insert(0, os.path.join(HERE, "..", "src"))

from vnsim.kernel import explog  # noqa: E402

PREC = 120
DBL_MAX = np.finfo(np.float64).max


# --- samplers: rng, n -> tuple of float64 arrays ---------------------------------------------------
def _mix(rng, n, parts):
    """``n`` values, an equal share from each ``part(rng, m)``, shuffled."""
    m = -(-n // len(parts))
    out = np.concatenate([p(rng, m) for p in parts])[:n]
    return rng.permutation(out)


def _signed_logu(rng, m, lo, hi):
    """``±10**u``, ``u`` uniform in ``[lo, hi]``."""
    return rng.choice([-1.0, 1.0], m) * 10.0 ** rng.uniform(lo, hi, m)


def _positive_bits(rng, m):
    """Positive finite doubles with uniformly random bits: every binade equally often, subnormals included."""
    return rng.integers(1, 0x7FEFFFFFFFFFFFFF, m, dtype=np.int64, endpoint=True).view(np.float64)


def sample_exp(rng, n):
    return (_mix(rng, n, [
        lambda r, m: r.uniform(-1.0, 1.0, m),
        lambda r, m: r.uniform(-745.2, 709.8, m),                # whole range, both ends
        lambda r, m: r.uniform(700.0, 709.78, m),                # near overflow
        lambda r, m: r.uniform(-745.13, -708.4, m),              # subnormal results
        lambda r, m: _signed_logu(r, m, -300.0, 0.0),            # near 0
    ]),)


def sample_expm1(rng, n):
    return (_mix(rng, n, [
        lambda r, m: r.uniform(-1.0, 1.0, m),
        lambda r, m: _signed_logu(r, m, -300.0, 0.0),            # near 0
        lambda r, m: r.uniform(-40.0, 709.78, m),                # far
        lambda r, m: r.uniform(-3.0, 3.0, m),                    # k = -4 .. 4, every recombination
        lambda r, m: r.uniform(13.0, 40.0, m),                   # 20 <= k <= 56
    ]),)


def sample_log(rng, n):
    return (_mix(rng, n, [
        _positive_bits,                                          # whole range, subnormals included
        lambda r, m: r.uniform(0.5, 2.0, m),
        lambda r, m: 1.0 + r.uniform(-1e-3, 1e-3, m),            # near 1
        lambda r, m: r.uniform(0.0, 2.2250738585072014e-308, m),  # subnormal
    ]),)


def sample_log1p(rng, n):
    return (_mix(rng, n, [
        lambda r, m: _signed_logu(r, m, -300.0, -0.5),           # near 0
        lambda r, m: r.uniform(-1.0, 1.0, m),
        lambda r, m: -1.0 + 10.0 ** r.uniform(-16.0, -1.0, m),   # near -1
        _positive_bits,                                          # far
    ]),)


def _power_in_range(rng, m):
    """``x`` over the whole positive range, ``y`` so that ``y ln x`` is uniform over the finite results."""
    x = _positive_bits(rng, m)
    x = np.where(x == 1.0, 2.0, x)
    return x, rng.uniform(-744.0, 709.0, m) / np.log(x)


def sample_power(rng, n):
    parts = [
        lambda r, m: (r.uniform(0.0, 10.0, m), r.uniform(-10.0, 10.0, m)),
        _power_in_range,
        lambda r, m: (1.0 + r.uniform(-1e-5, 1e-5, m), r.uniform(-1e6, 1e6, m)),      # large |y|
        lambda r, m: (-(r.integers(1, 40, m) + r.uniform(0.0, 1.0, m)),               # x < 0, integer y
                      r.integers(-150, 150, m) * 1.0),
        lambda r, m: (np.full(m, 2.0), r.integers(-1074, 1024, m) * 1.0),             # exact powers of 2
    ]
    m = -(-n // len(parts))
    xs, ys = zip(*[p(rng, m) for p in parts])
    order = rng.permutation(m * len(parts))[:n]
    return np.concatenate(xs)[order], np.concatenate(ys)[order]


def _mp():
    import mpmath
    return mpmath


FUNCTIONS = {
    "exp": (explog.exp, lambda x: _mp().exp(x), sample_exp),
    "expm1": (explog.expm1, lambda x: _mp().expm1(x), sample_expm1),
    "log": (explog.log, lambda x: _mp().log(x), sample_log),
    "log1p": (explog.log1p, lambda x: _mp().log1p(x), sample_log1p),
    "power": (explog.power, lambda x, y: _mp().power(x, y), sample_power),
}


def _load_trig():
    path = os.path.join(HERE, "elementary_accuracy_trig.py")
    if not os.path.exists(path):
        return {}
    spec = importlib.util.spec_from_file_location("elementary_accuracy_trig", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return dict(mod.TRIG_FUNCTIONS)


# --- the error measure --------------------------------------------------------------------------
def ulp_errors(got, mp_fn, args) -> np.ndarray:
    """``|got - exact| / ulp(exact)`` per element, ``exact = mp_fn(*args)`` at :data:`PREC` bits.

    ``exact`` is carried as ``hi + lo`` (``hi`` its correct rounding, ``lo`` the rest), so the
    measure itself is vectorised; below the normal range it is computed in mpmath.
    """
    mpmath = _mp()
    got = np.asarray(got, np.float64)
    n = len(got)
    hi, lo, tiny_err = np.empty(n), np.zeros(n), np.full(n, np.nan)
    smallest_normal = mpmath.ldexp(1, -1022)
    mpf, mpc, columns = mpmath.mpf, mpmath.mpc, [np.asarray(a, np.float64).tolist() for a in args]
    with mpmath.workprec(PREC):
        for i, row in enumerate(zip(*columns)):
            exact = mp_fn(*map(mpf, row))
            if isinstance(exact, mpc):
                exact = exact.real if exact.imag == 0 else mpmath.nan
            h = float(exact)                                     # ±inf beyond the float range
            hi[i] = h
            if np.isfinite(h):
                if abs(exact) < smallest_normal:
                    tiny_err[i] = float(abs(mpmath.mpf(float(got[i])) - exact) * mpmath.ldexp(1, 1074))
                else:
                    lo[i] = float(exact - h)
    m, e = np.frexp(hi)
    below = (np.abs(m) == 0.5) & (np.sign(lo) == -np.sign(hi))  # |exact| just under the power of 2 hi
    ulp = np.ldexp(1.0, np.maximum(e - 1 - below - 52, -1074))
    with np.errstate(invalid="ignore", over="ignore"):
        err = np.abs((got - hi) - lo) / ulp
    err = np.where(np.isnan(tiny_err), err, tiny_err)
    same = (got == hi) | (np.isnan(got) & np.isnan(hi))
    special = ~np.isfinite(hi) | ~np.isfinite(got)
    return np.where(special, np.where(same, 0.0, np.inf), err)


def _measure_chunk(job):
    name, seed, n = job
    fn, mp_fn, sampler = ALL_FUNCTIONS[name]
    args = sampler(np.random.default_rng(seed), n)
    args = (args,) if isinstance(args, np.ndarray) else tuple(args)   # or a bare array for one argument
    err = ulp_errors(fn(*args), mp_fn, args)
    worst = int(np.argmax(err))
    return name, float(err.max()), float(err.sum()), len(err), [float(a[worst]) for a in args]


ALL_FUNCTIONS = {**FUNCTIONS, **_load_trig()}


def measure(n: int, processes: int, seed: int = 20261217, chunk: int = 50_000, names=None) -> dict:
    """Max and mean ulp error of every function (or of ``names``) on ``n`` sampled arguments, in ``processes``
    workers."""
    names = list(ALL_FUNCTIONS) if names is None else list(names)
    jobs = [(name, [seed, j, sum(map(ord, name))], min(chunk, n - start))
            for name in names for j, start in enumerate(range(0, n, chunk))]
    with Pool(processes) as pool:
        parts = pool.map(_measure_chunk, jobs)
    out = {}
    for name in names:
        mine = [p for p in parts if p[0] == name]
        worst = max(mine, key=lambda p: p[1])
        out[name] = {"n": sum(p[3] for p in mine), "max_ulp": worst[1],
                     "mean_ulp": sum(p[2] for p in mine) / sum(p[3] for p in mine),
                     "worst_args": worst[4]}
    return out


def table(results: dict) -> str:
    lines = ["| function | arguments | max ulp | mean ulp | worst argument |", "|---|---|---|---|---|"]
    for name, r in results.items():
        args = ", ".join(repr(a) for a in r["worst_args"])
        lines.append(f"| {name} | {r['n']:.0e} | {r['max_ulp']:.3f} | {r['mean_ulp']:.4f} | {args} |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1_000_000, help="arguments per function")
    p.add_argument("--processes", type=int, default=2)
    p.add_argument("--functions", default=",".join(ALL_FUNCTIONS),
                   help="comma-separated names (default all; the trigonometric ones also have their own script)")
    p.add_argument("--out", default=os.path.join(HERE, "elementary_accuracy.json"))
    a = p.parse_args(argv)
    t0 = time.time()
    results = measure(a.n, a.processes, names=a.functions.split(","))
    import mpmath
    doc = {"reference": f"mpmath {mpmath.__version__} at {PREC} bits", "numpy": np.__version__,
           "seconds": round(time.time() - t0, 1), "functions": results}
    with open(a.out, "w") as f:
        json.dump(doc, f, indent=1)
    print(table(results))
    print(f"\n{a.n} arguments per function, {doc['seconds']} s; written to {a.out}")


if __name__ == "__main__":
    main()
