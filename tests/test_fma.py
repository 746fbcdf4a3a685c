"""vnsim.kernel.fma: one correctly rounded fused multiply-add, the same bits with and without an FMA unit.

The elementary functions (:mod:`vnsim.kernel.trig`, :mod:`vnsim.kernel.explog`) are built on it. On a
CPU with FMA it is a ``vfmadd`` instruction; compiled for a CPU without (``NUMBA_CPU_NAME=generic``)
LLVM calls the C library's ``fma``: the slow test checks that both give the same bits, for the
functions and for a short simulation.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from vnsim.kernel import binding
from vnsim.kernel.fma import FMAWarning, compiled_has_fma, fma

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _bits(a):
    return np.asarray(a, np.float64).view(np.uint64)


def _exact_fma(a, b, c) -> float:
    """round(a*b + c) by rational arithmetic (Python's float() of a Fraction rounds to nearest, ties to even)."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def _cases(n, seed=0):
    rng = np.random.default_rng(seed)
    a, b = rng.standard_normal((2, n)) * np.exp2(rng.integers(-60, 60, (2, n)))
    p = a * b
    # c = -a*b rounded: the result is the product's rounding error (the case the functions use most)
    c = np.where(rng.random(n) < 0.5, -p, rng.standard_normal(n) * np.exp2(rng.integers(-120, 120, n)))
    return a, b, c


def test_fma_is_correctly_rounded():
    a, b, c = _cases(3000)
    got = fma(a, b, c)
    want = np.array([_exact_fma(*t) for t in zip(a.tolist(), b.tolist(), c.tolist())])
    assert np.array_equal(_bits(got), _bits(want))
    # one rounding, not two: the exact error of a product is not zero where a*b rounds
    assert np.count_nonzero(fma(a, b, -(a * b))) > 1000
    assert fma(1.0 + 2.0**-30, 1.0 - 2.0**-30, -1.0) == -(2.0**-60)  # a*b + c in two roundings: 0
    assert isinstance(fma(2.0, 3.0, 1.0), np.float64) and fma(2.0, 3.0, 1.0) == 7.0


def test_fma_special_values_and_no_warning():
    inf, nan = np.inf, np.nan
    a = np.array([inf, 0.0, 1e308, -0.0, 5e-324, 1.0])
    b = np.array([1.0, 1.0, 10.0, 1.0, 0.5, nan])
    c = np.array([-1.0, -0.0, -1e308, 0.0, 0.0, 1.0])
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        got = fma(a, b, c)
    # inf; +0 + -0 = +0; 9e308 overflows; -0 + 0 = +0; 2**-1075 is a tie, rounded to even: 0; NaN
    assert np.array_equal(_bits(got[:5]), _bits([inf, 0.0, inf, 0.0, 0.0])) and np.isnan(got[5])
    with np.errstate(all="raise"):  # a finite, exact case raises nothing
        assert fma(np.array([3.0]), np.array([4.0]), np.array([5.0]))[0] == 17.0


def test_fma_numba_equals_numpy():
    from numba import njit

    binding.install_numba_overloads()

    @njit(error_model="numpy")
    def loop(a, b, c, out):
        for i in range(a.shape[0]):
            out[i] = fma(a[i], b[i], c[i])

    a, b, c = _cases(100_000, seed=1)
    out = np.empty_like(a)
    loop(a, b, c, out)
    assert np.array_equal(_bits(out), _bits(fma(a, b, c)))
    asm = loop.inspect_asm(loop.signatures[0])
    if compiled_has_fma():  # one packed instruction, vectorised
        assert "vfmadd" in asm and ("%ymm" in asm or "%zmm" in asm)


# --- the same bits without an FMA unit -------------------------------------------------------------
_GENERIC_SCRIPT = r"""
import json, sys, warnings
import numpy as np
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    from numba import njit
    from vnsim.kernel import binding, explog, trig
    from vnsim.kernel.fma import FMAWarning, fma, install_fma_overloads
    binding.install_numba_overloads()
    install_fma_overloads()
    binding.install_numba_overloads()

    def loop_of(f, arity):
        if arity == 2:
            def loop(a, b, out):
                for i in range(a.shape[0]):
                    out[i] = f(a[i], b[i])
        else:
            def loop(a, out):
                for i in range(a.shape[0]):
                    out[i] = f(a[i])
        return njit(error_model="numpy")(loop)

    args = dict(np.load(sys.argv[1]))
    out, asm_fma = {}, 0
    for name in sys.argv[2].split(","):
        mod = trig if hasattr(trig, name) else explog
        a = [args[name + "_0"]] + ([args[name + "_1"]] if name + "_1" in args else [])
        lanes = loop_of(binding.bind(getattr(mod, name), binding.SCALAR, {},
                                     jit=njit(error_model="numpy", inline="always")), len(a))
        o = np.empty_like(a[0])
        lanes(*a, o)
        asm_fma += lanes.inspect_asm(lanes.signatures[0]).count("vfmadd")
        with np.errstate(all="ignore"):
            out[name + "_lanes"] = o
            out[name + "_numpy"] = getattr(mod, name)(*a)                   # NumPy over arrays (the fma ufunc)
            out[name + "_reference"] = getattr(binding.LIBM, name)(*a)      # the reference engine's ufunc
    sim = None
    if sys.argv[3] == "1":
        sys.path.insert(0, sys.argv[4])
        import test_lanes
        sim = test_lanes.golden_bits(test_lanes.scenario(), test_lanes.PER)
    np.savez(sys.argv[5], **out)
n_warn = sum(issubclass(w.category, FMAWarning) for w in caught)
print(json.dumps({"fma_warnings": n_warn, "asm_vfmadd": asm_fma, "sim": sim}))
"""

GENERIC_NAMES = ("sin", "cos", "arctan2", "exp", "expm1", "log", "log1p", "power")


def _generic_arguments(n):
    """``n`` arguments per function: each accuracy sampler's mix and random bit patterns (NaN, inf, subnormals)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("elementary_accuracy", ROOT / "benchmarks" / "elementary_accuracy.py")
    acc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(acc)
    rng = np.random.default_rng(28)
    args = {}
    for name in GENERIC_NAMES:
        sampled = acc.ALL_FUNCTIONS[name][2](rng, n - n // 5)
        sampled = (sampled,) if isinstance(sampled, np.ndarray) else sampled
        for j, a in enumerate(sampled):
            noise = rng.integers(-2**63, 2**63 - 1, n // 5, dtype=np.int64, endpoint=True).view(np.float64)
            args[f"{name}_{j}"] = np.concatenate([np.asarray(a, np.float64), noise])
    return args


@pytest.mark.slow
def test_generic_cpu_gives_the_same_bits(tmp_path):
    """Compiled with ``NUMBA_CPU_NAME=generic`` (no FMA instruction: LLVM calls libm's ``fma``; a fresh
    numba cache), the elementary functions give the host build's bits on 10^5 arguments each, in every
    form (lane loop, NumPy over arrays, the reference engine's ufuncs), the FMA warning comes once, and a
    short fast-engine simulation (fig:states' α–L × Gilbert–Elliott, periodic, 11 paths × 0.5 s) gives
    the golden bits that ``tests/test_lanes.py`` pins for the host."""
    import test_lanes

    args = _generic_arguments(100_000)
    np.savez(tmp_path / "args.npz", **args)
    env = dict(os.environ, NUMBA_CPU_NAME="generic", NUMBA_CACHE_DIR=str(tmp_path / "numba_cache"))
    env.pop("NUMBA_CPU_FEATURES", None)
    proc = subprocess.run([sys.executable, "-c", _GENERIC_SCRIPT, str(tmp_path / "args.npz"), ",".join(GENERIC_NAMES),
                           "1", str(HERE), str(tmp_path / "out.npz")], env=env, capture_output=True, text=True,
                          timeout=1500, cwd=str(ROOT))
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["fma_warnings"] == 1, report          # said once, however often the overloads are installed
    assert report["asm_vfmadd"] == 0, report            # really no FMA instruction: libm's fma
    assert report["sim"] == test_lanes.GOLDEN["P"], report["sim"]
    got = np.load(tmp_path / "out.npz")
    for name in GENERIC_NAMES:
        a = [args[f"{name}_{j}"] for j in range(2) if f"{name}_{j}" in args]
        with np.errstate(all="ignore"):
            host = binding.ELEMENTARY[name](*a)  # NumPy over arrays on the host
        assert np.unique(host[np.isfinite(host)]).size > 10_000  # a comparison that can fail
        for form in ("lanes", "numpy", "reference"):
            differ = np.flatnonzero(_bits(got[f"{name}_{form}"]) != _bits(host))
            assert differ.size == 0, (name, form, differ.size, [x[differ[0]] for x in a])
