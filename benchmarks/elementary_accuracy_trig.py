"""Accuracy of vnsim's own sin, cos and arctan2 (:mod:`vnsim.kernel.trig`) against mpmath.

Run ``python benchmarks/elementary_accuracy_trig.py`` (10^6 arguments per function, and
3·10^5 hard cases near multiples of pi/2 for sin and cos, two processes, a few minutes; ``--n``
and ``--n-hard`` for other counts). Prints a markdown table of the max and mean error in ulps
and writes ``benchmarks/elementary_accuracy_trig.json``; with ``--speed`` it also times each
function (ns per element, see :func:`speed`), ``--speed-only`` only that.

The error of a result ``got`` for the exact value ``e`` (mpmath at :data:`MP_PREC` bits) is
``|got - e| / ulp(e)``, ``ulp(e) = 2**(floor(log2|e|) - 52)``, and at least the smallest
subnormal ``2**-1074``. :data:`TRIG_FUNCTIONS` maps each name to ``(vnsim function, mpmath
function, sampler)``; a sampler ``sampler(rng, n)`` returns the tuple of float64 argument
arrays of ``n`` arguments, a fixed mix of the kinds below (so the exp/log half can be merged
into one table, and ``tests/test_elementary_trig.py`` draws its arguments from the same mix).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import re
import sys
import time
from pathlib import Path

import numpy as np

from vnsim.kernel import trig

#: working precision of the exact values (bits); mpmath raises it internally where sin/cos cancel
MP_PREC = 160

#: the doubles closest to k*pi/2 for |k| <= 2**22 with the most cancellation in x - k*pi/2
#: (73 to 75 bits; from an exhaustive search over k with 250-bit integer arithmetic; the domain
#: is larger now, 2**48: :func:`sample_hard_pio2` draws hard cases from all of it)
HARD_REDUCTION = (3397346.5699258847, 1698673.2849629424, 4269136.960500726, 5922902.749276929,
                  5140927.351075566, 2570463.675537783, 1285231.8377688916, 642615.9188844458,
                  321307.9594422229, 6012717.741650407, 5051112.358702088, 3442254.066112624,
                  2525556.179351044, 6102532.734023886, 5833087.75690345, 5230742.343449045)


def _signs(rng, n):
    return rng.choice([-1.0, 1.0], n)


def _loguniform(rng, lo, hi, n):
    return np.exp(rng.uniform(np.log(lo), np.log(hi), n))


def _split(n, weights):
    """``n`` split into counts proportional to ``weights`` (the last takes the rest)."""
    counts = [int(n * w) for w in weights[:-1]]
    return counts + [n - sum(counts)]


#: pi/2 * 2**_PIO2_SHIFT, rounded down: kπ/2 to about 2**-240 for every k of the domain (integer arithmetic)
_PIO2_SHIFT = 300
_PIO2_FIXED = None


def _pio2_fixed() -> int:
    global _PIO2_FIXED
    if _PIO2_FIXED is None:
        import mpmath

        with mpmath.workprec(_PIO2_SHIFT + 64):
            _PIO2_FIXED = int(mpmath.floor(mpmath.pi / 2 * mpmath.mpf(2) ** _PIO2_SHIFT))
    return _PIO2_FIXED


def nearest_to_k_pio2(k) -> tuple:
    """``(x, bits)``: the double nearest ``k*pi/2`` for each integer ``k >= 1`` and how many bits cancel in
    ``x - k*pi/2`` (``log2(x / |x - k pi/2|)``), by integer arithmetic on ``pi/2`` to 300 bits."""
    P = _pio2_fixed()
    xs, bits = np.empty(len(k)), np.empty(len(k))
    for i, kk in enumerate(int(v) for v in k):
        v = kk * P
        e = v.bit_length() - 53
        mant = (v + (1 << (e - 1))) >> e                     # round to 53 bits (a tie has probability 0)
        xs[i] = np.ldexp(float(mant), e - _PIO2_SHIFT)
        diff = abs((mant << e) - v)
        bits[i] = v.bit_length() - diff.bit_length() if diff else 300.0
    return xs, bits


def sample_hard_pio2(rng, n, pick: int = 16):
    """``n`` hard arguments of sin and cos: the doubles nearest ``k*pi/2``, ``k`` log-uniform over the whole
    domain (up to ``2**48 * 2/pi``), the ``1/pick`` with the most cancellation out of ``pick * n`` candidates
    (about 57 bits and more, where ``x - k*pi/2`` is smallest), both signs, and each one's neighbours."""
    kmax = trig.SIN_COS_EXACT_DOMAIN / 1.5707963267948966
    k = np.unique(np.floor(_loguniform(rng, 1.0, kmax, pick * n)))
    x, bits = nearest_to_k_pio2(k)
    x = x[np.argsort(-bits, kind="stable")[:max(1, n // 3)]]
    x = np.concatenate([x, np.nextafter(x, 0.0), np.nextafter(x, np.inf)])
    x = np.resize(x[rng.permutation(x.size)], n)
    return (np.clip(_signs(rng, n) * x, -trig.SIN_COS_EXACT_DOMAIN, trig.SIN_COS_EXACT_DOMAIN),)


def sample_sincos(rng, n):
    """Arguments of sin and cos: medium, small, tiny, large, near multiples of pi/2 (within the domain)."""
    dom = trig.SIN_COS_EXACT_DOMAIN
    c_med, c_small, c_tiny, c_large, c_near, c_hard = _split(n, [0.3, 0.15, 0.05, 0.2, 0.25, 0.05])
    med = rng.uniform(-10.0, 10.0, c_med)
    small = _signs(rng, c_small) * _loguniform(rng, 2.0**-30, 1.0, c_small)
    tiny = _signs(rng, c_tiny) * _loguniform(rng, 5e-324, 2.0**-30, c_tiny)
    c_log = c_large - c_large // 2
    large = np.concatenate([rng.uniform(-dom, dom, c_large // 2),
                            _signs(rng, c_log) * _loguniform(rng, 10.0, dom, c_log)])
    # k*pi/2 in double is within an ulp of the nearest double (k < 2**48: within 0.2 ulp): a few
    # ulps either side cover it; half the k up to 2**22, half over the whole domain
    k = np.floor(np.concatenate([_loguniform(rng, 1.0, 2.0**22, c_near // 2),
                                 _loguniform(rng, 1.0, dom / 1.5707963267948966, c_near - c_near // 2)]))
    x0 = k * 1.5707963267948966
    near = _signs(rng, c_near) * (x0 + rng.integers(-3, 4, c_near) * np.spacing(x0))
    c_old = c_hard // 2
    hard = np.resize(np.array(HARD_REDUCTION), c_old)
    hard = _signs(rng, c_old) * (hard + rng.integers(-1, 2, c_old) * np.spacing(hard))
    hard = np.concatenate([hard, sample_hard_pio2(rng, c_hard - c_old)[0]])
    x = np.concatenate([med, small, tiny, large, near, hard])
    return (np.clip(x, -dom, dom),)


def sample_arctan2(rng, n):
    """Arguments ``(y, x)`` of arctan2: moderate, all exponents, sub-interval ends, near the axes."""
    c_mod, c_wide, c_edge, c_axis, c_unit = _split(n, [0.3, 0.2, 0.2, 0.1, 0.2])
    ym = rng.standard_normal(c_mod) * _loguniform(rng, 1e-4, 1e4, c_mod)
    xm = rng.standard_normal(c_mod) * _loguniform(rng, 1e-4, 1e4, c_mod)
    yw = _signs(rng, c_wide) * np.ldexp(rng.uniform(1.0, 2.0, c_wide), rng.integers(-1074, 1024, c_wide))
    xw = _signs(rng, c_wide) * np.ldexp(rng.uniform(1.0, 2.0, c_wide), rng.integers(-1074, 1024, c_wide))
    # |y|/|x| close to the ends of atan's sub-intervals (7/16, 11/16, 1) and of the tiny-quotient path
    xe = rng.uniform(0.5, 2.0, c_edge)
    ye = xe * rng.choice([0.4375, 0.6875, 1.0, 2.0**-27], c_edge) * (1.0 + rng.uniform(-1e-6, 1e-6, c_edge))
    swap = rng.random(c_edge) < 0.5
    ye, xe = np.where(swap, xe, ye), np.where(swap, ye, xe)
    ye, xe = _signs(rng, c_edge) * ye, _signs(rng, c_edge) * xe
    xa = rng.uniform(0.5, 2.0, c_axis)
    ya = xa * _loguniform(rng, 2.0**-60, 2.0**-20, c_axis)
    swap = rng.random(c_axis) < 0.5
    ya, xa = np.where(swap, xa, ya), np.where(swap, ya, xa)
    ya, xa = _signs(rng, c_axis) * ya, _signs(rng, c_axis) * xa
    yu = rng.uniform(-1.0, 1.0, c_unit)
    xu = rng.uniform(-1.0, 1.0, c_unit)
    return np.concatenate([ym, yw, ye, ya, yu]), np.concatenate([xm, xw, xe, xa, xu])


def _mp_sin(x):
    import mpmath
    return mpmath.sin(x)


def _mp_cos(x):
    import mpmath
    return mpmath.cos(x)


def _mp_atan2(y, x):
    import mpmath
    return mpmath.atan2(y, x)


#: name -> (vnsim function, mpmath function of mpf arguments, sampler(rng, n) -> tuple of arrays)
TRIG_FUNCTIONS = {
    "sin": (trig.sin, _mp_sin, sample_sincos),
    "cos": (trig.cos, _mp_cos, sample_sincos),
    "arctan2": (trig.arctan2, _mp_atan2, sample_arctan2),
}
#: the same for the hard cases near multiples of pi/2 alone (measured with ``--n-hard`` arguments each)
HARD_FUNCTIONS = {
    "sin, hard k·π/2": (trig.sin, _mp_sin, sample_hard_pio2),
    "cos, hard k·π/2": (trig.cos, _mp_cos, sample_hard_pio2),
}


def ulp_errors(got, args, mp_fn, prec: int = MP_PREC) -> np.ndarray:
    """``|got - exact| / ulp(exact)`` per element; ``exact = mp_fn(*args)`` at ``prec`` bits."""
    import mpmath

    out = np.empty(len(got))
    tiny = mpmath.mpf(2) ** -1074
    with mpmath.workprec(prec):
        for i, g in enumerate(got):
            e = mp_fn(*(mpmath.mpf(float(a[i])) for a in args))
            if e == 0:
                ulp = tiny
            else:
                ulp = max(mpmath.ldexp(1, int(mpmath.frexp(e)[1]) - 53), tiny)  # frexp: 2**(exp-1) <= |e|
            out[i] = float(abs(mpmath.mpf(float(g)) - e) / ulp)
    return out


def _measure_chunk(job):
    name, seed, n = job
    fn, mp_fn, sampler = {**TRIG_FUNCTIONS, **HARD_FUNCTIONS}[name]
    args = sampler(np.random.default_rng(seed), n)
    err = ulp_errors(fn(*args), args, mp_fn)
    i = int(np.argmax(err))
    return name, n, float(err.max()), float(err.sum()), [float(a[i]) for a in args]


def measure(n: int = 10**6, processes: int = 2, chunk: int = 50_000, seed: int = 20261217,
            n_hard: int = 300_000) -> dict:
    """Max and mean ulp error of each function on ``n`` sampled arguments, and of sin and cos on ``n_hard``
    hard cases near multiples of pi/2 (:data:`HARD_FUNCTIONS`), in ``processes`` workers."""
    counts = {**{name: n for name in TRIG_FUNCTIONS}, **{name: n_hard for name in HARD_FUNCTIONS}}
    jobs = [(name, seed + 1000 * j + i, min(chunk, m - i * chunk))
            for j, (name, m) in enumerate(counts.items()) for i in range((m + chunk - 1) // chunk)]
    t0 = time.time()
    with multiprocessing.get_context("spawn").Pool(processes) as pool:
        parts = pool.map(_measure_chunk, jobs)
    rows = {}
    for name, cnt, mx, total, worst in parts:
        r = rows.setdefault(name, {"n": 0, "max_ulp": -1.0, "sum": 0.0, "worst_args": None})
        r["n"] += cnt
        r["sum"] += total
        if mx > r["max_ulp"]:
            r["max_ulp"], r["worst_args"] = mx, worst
    for r in rows.values():
        r["mean_ulp"] = r.pop("sum") / r["n"]
    dom = f"abs(x) <= 2^48 = {trig.SIN_COS_EXACT_DOMAIN:.6g}"
    domains = {"sin": dom, "cos": dom, "arctan2": "all finite (y, x)", **{k: dom for k in HARD_FUNCTIONS}}
    for name, r in rows.items():
        r["domain"] = domains[name]
    return {"functions": rows, "mp_prec_bits": MP_PREC, "seed": seed, "seconds": time.time() - t0,
            "numpy": np.__version__, "python": sys.version.split()[0], "machine": platform.machine()}


#: |x| ranges beyond the domain whose sin/cos error :func:`beyond_domain` measures
BEYOND_RANGES = ((trig.SIN_COS_EXACT_DOMAIN, 2.0**50), (2.0**50, 2.0**52), (2.0**52, 2.0**60),
                 (2.0**60, 1.7e308))


def beyond_domain(n: int = 2000, seed: int = 3) -> list:
    """Max absolute and ulp error of sin and cos on ``n`` log-uniform ``|x|`` per :data:`BEYOND_RANGES`."""
    import mpmath

    rng = np.random.default_rng(seed)
    rows = []
    for lo, hi in BEYOND_RANGES:
        x = _signs(rng, n) * _loguniform(rng, lo, hi, n)
        s, c = trig.sincos(x)
        row = {"lo": lo, "hi": hi, "n": n}
        for name, got, mp_fn in (("sin", s, _mp_sin), ("cos", c, _mp_cos)):
            with mpmath.workprec(MP_PREC):
                exact = [mp_fn(mpmath.mpf(float(v))) for v in x]
                row[name + "_max_abs"] = max(float(abs(mpmath.mpf(float(g)) - e)) for g, e in zip(got, exact))
            row[name + "_max_ulp"] = float(ulp_errors(got, (x,), mp_fn).max())
        row["max_abs_value"] = float(max(np.abs(s).max(), np.abs(c).max()))
        rows.append(row)
    return rows


def _best_ns(f, args, n, repeat=30):
    f(*args)
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        f(*args)
        best = min(best, time.perf_counter() - t)
    return best / n * 1e9


#: packed double arithmetic in x86 assembly: vaddpd, vmulpd, ... and the fmas (vfmadd231pd, vfnmadd213pd, ...)
PACKED_OP = re.compile(r"\bv(?:add|sub|mul|div|fn?m(?:add|sub)\d{3})pd\b")


def speed(n: int = 100_003, seed: int = 1) -> dict:
    """ns per element (best of 30) of each function in the forms the engines use.

    ``numpy``: NumPy's own ufunc (``np.sin``, ``np.cos``, ``np.arctan2``: SIMD, its own or the
    C library's); ``numpy_vnsim``: ours evaluated by NumPy on arrays (the reference engine);
    ``numba_libm``: a numba loop calling ``np.sin`` etc. (the C library, one call per
    element); ``numba_vnsim_scalar``: a numba loop calling ours bound as the engines bind it
    (``njit(error_model="numpy")``: LLVM does not inline the function, so scalar code);
    ``numba_vnsim_lanes``: the same loop with ours bound with ``inline="always"`` (numba
    inlines it, LLVM vectorises the loop: packed AVX2 or AVX-512). Also, in the lanes loop's
    assembly, the count of packed double arithmetic instructions (:data:`PACKED_OP`, the fused
    multiply-adds included), of the packed fmas alone and of uses of 256- and 512-bit registers.
    """
    from numba import njit

    from vnsim.kernel import binding

    binding.install_numba_overloads()
    rng = np.random.default_rng(seed)
    x = rng.uniform(-10.0, 10.0, n)
    y = rng.standard_normal(n)
    out = np.empty(n)
    libm = {"sin": np.sin, "cos": np.cos, "arctan2": np.arctan2}

    def loop_of(f, two):
        if two:
            @njit(error_model="numpy")
            def loop2(y, x, out):
                for i in range(x.shape[0]):
                    out[i] = f(y[i], x[i])
            return loop2

        @njit(error_model="numpy")
        def loop1(x, out):
            for i in range(x.shape[0]):
                out[i] = f(x[i])
        return loop1

    rows = {}
    for name in ("sin", "cos", "arctan2"):
        two = name == "arctan2"
        args = (y, x) if two else (x,)
        fn = getattr(trig, name)
        nj = njit(error_model="numpy")  # as the engines bind
        lanes = loop_of(binding.bind(fn, binding.SCALAR, {}, jit=njit(error_model="numpy", inline="always")), two)
        r = {"numpy": _best_ns(libm[name], args, n), "numpy_vnsim": _best_ns(fn, args, n, repeat=5),
             "numba_libm": _best_ns(loop_of(libm[name], two), args + (out,), n),
             "numba_vnsim_scalar": _best_ns(loop_of(binding.bind(fn, binding.SCALAR, {}, jit=nj), two),
                                            args + (out,), n),
             "numba_vnsim_lanes": _best_ns(lanes, args + (out,), n)}
        asm = lanes.inspect_asm(lanes.signatures[0])
        ops = PACKED_OP.findall(asm)
        r["lanes_packed"], r["lanes_fma"] = len(ops), sum(op.startswith("vf") for op in ops)
        r["lanes_wide_registers"] = asm.count("%ymm") + asm.count("%zmm")
        rows[name] = r
    return {"n": n, "ns_per_element": rows}


def table(result: dict) -> str:
    """Markdown tables of a result: accuracy (:func:`measure`), beyond the domain, speed (:func:`speed`)."""
    lines = []
    if "functions" in result:
        lines += ["| function | domain | arguments | max ulp | mean ulp |", "|---|---|---|---|---|"]
        for name, r in result["functions"].items():
            lines.append(f"| {name} | {r['domain']} | {r['n']:,} | {r['max_ulp']:.3f} "
                         f"| {r['mean_ulp']:.3f} |")
    if "speed" in result:
        cols = ["numpy", "numba_libm", "numpy_vnsim", "numba_vnsim_scalar", "numba_vnsim_lanes"]
        lines += ["", "| ns / element | " + " | ".join(cols) + " | lanes: packed ops / fmas / ymm+zmm |",
                  "|---" * (len(cols) + 2) + "|"]
        for name, r in result["speed"]["ns_per_element"].items():
            lines.append(f"| {name} | " + " | ".join(f"{r[c]:.1f}" for c in cols)
                         + f" | {r['lanes_packed']} / {r['lanes_fma']} / {r['lanes_wide_registers']} |")
    if "beyond_domain" in result:
        lines += ["", "| sin, cos beyond the domain: abs(x) in | max abs error sin / cos "
                  "| max ulp sin / cos | max abs value |", "|---|---|---|---|"]
        for r in result["beyond_domain"]:
            lines.append(f"| [{r['lo']:.3g}, {r['hi']:.3g}] "
                         f"| {r['sin_max_abs']:.2g} / {r['cos_max_abs']:.2g} "
                         f"| {r['sin_max_ulp']:.2g} / {r['cos_max_ulp']:.2g} | {r['max_abs_value']:.17g} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10**6, help="arguments per function (default 10^6)")
    ap.add_argument("--n-hard", type=int, default=300_000,
                    help="hard cases near k pi/2 for sin and cos each (default 3*10^5)")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--speed", action="store_true", help="also time each function (ns per element)")
    ap.add_argument("--speed-only", action="store_true", help="only time; keep the accuracy in --out")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("elementary_accuracy_trig.json"))
    a = ap.parse_args(argv)
    if a.speed_only:
        result = json.loads(a.out.read_text()) if a.out.exists() else {}
    else:
        result = measure(a.n, a.processes, n_hard=a.n_hard)
        result["beyond_domain"] = beyond_domain()
    if a.speed or a.speed_only:
        result["speed"] = speed()
        result["speed"]["load_average"] = list(os.getloadavg())
    print(table(result))
    a.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
