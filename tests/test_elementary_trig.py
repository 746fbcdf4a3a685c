"""vnsim's sin, cos, sincos, arctan2 (:mod:`vnsim.kernel.trig`): accuracy, C99 specials, bitwise equality.

The arguments of the accuracy tests come from the samplers of
``benchmarks/elementary_accuracy_trig.py`` (one copy of the mix: medium, small, tiny, large,
near multiples of pi/2 and the hardest reductions of the domain; for arctan2 the whole
exponent range, the ends of atan's sub-intervals and the axes).
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vnsim.kernel import trig

_BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "elementary_accuracy_trig.py"
_spec = importlib.util.spec_from_file_location("elementary_accuracy_trig", _BENCH)
acc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(acc)

DOM = trig.SIN_COS_EXACT_DOMAIN
NAMES = ("sin", "cos", "sincos", "arctan2")
SPECIALS = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300,
                     2.0**-27, 1.0, -1.0, np.pi / 4, np.pi / 2, np.pi, 1e7, -1e15, 2.0**52, 1e300,
                     1.7976931348623157e308, -1.7976931348623157e308])


def bits(a):
    return np.asarray(a, dtype=np.float64).view(np.uint64)


def no_fp_warnings():
    """NumPy must not warn for any input (underflow is no error: subnormal results are expected)."""
    return np.errstate(over="raise", invalid="raise", divide="raise", under="ignore")


# ---------------------------------------------------------------- compiled forms, as the engines bind them


def _loop1(f):
    from numba import njit

    @njit(error_model="numpy")
    def loop(x, out):
        for i in range(x.shape[0]):
            out[i] = f(x[i])
    return loop


def _loop_sincos(f):
    from numba import njit

    @njit(error_model="numpy")
    def loop(x, out_s, out_c):
        for i in range(x.shape[0]):
            s, c = f(x[i])
            out_s[i] = s
            out_c[i] = c
    return loop


def _loop2(f):
    from numba import njit

    @njit(error_model="numpy")
    def loop(y, x, out):
        for i in range(x.shape[0]):
            out[i] = f(y[i], x[i])
    return loop


@pytest.fixture(scope="module")
def compiled():
    """``scalar[name]``: bound and compiled as the engines do; ``loops[name]``: a compiled loop
    over an array calling it (not inlined: scalar code); ``lanes[name]``: the same loop calling
    the function bound with numba's inlining, so that LLVM vectorises it."""
    from numba import njit

    from vnsim.kernel import binding

    binding.install_numba_overloads()
    scalar = {n: binding.bind(getattr(trig, n), binding.SCALAR, {}, jit=njit(error_model="numpy")) for n in NAMES}
    inl = {n: binding.bind(getattr(trig, n), binding.SCALAR, {}, jit=njit(error_model="numpy", inline="always"))
           for n in NAMES}
    def loops(f):
        return {"sin": _loop1(f["sin"]), "cos": _loop1(f["cos"]), "sincos": _loop_sincos(f["sincos"]),
                "arctan2": _loop2(f["arctan2"])}
    return scalar, loops(scalar), loops(inl)


def _args(name, n, seed):
    rng = np.random.default_rng(seed)
    if name == "arctan2":
        y, x = acc.sample_arctan2(rng, n)
        ys, xs = np.meshgrid(SPECIALS, SPECIALS)
        return np.concatenate([ys.ravel(), y]), np.concatenate([xs.ravel(), x])
    (x,) = acc.sample_sincos(rng, n)
    far = acc._signs(rng, 1000) * acc._loguniform(rng, DOM, 1.7e308, 1000)  # beyond the domain: still equal
    return (np.concatenate([SPECIALS, far, x]),)


def _run_lanes(name, loop, args):
    if name == "sincos":
        s, c = np.empty_like(args[0]), np.empty_like(args[0])
        loop(*args, s, c)
        return s, c
    out = np.empty_like(args[0])
    loop(*args, out)
    return out


# ---------------------------------------------------------------- (1) accuracy against mpmath


@pytest.mark.parametrize("name", list(acc.TRIG_FUNCTIONS))
def test_accuracy_vs_mpmath(name):
    pytest.importorskip("mpmath")
    fn, mp_fn, sampler = acc.TRIG_FUNCTIONS[name]
    args = sampler(np.random.default_rng(7), 20_000)
    if name != "arctan2":
        assert np.all(np.abs(args[0]) <= DOM)
    err = acc.ulp_errors(fn(*args), args, mp_fn)
    assert err.max() <= 1.0, (name, err.max(), [a[np.argmax(err)] for a in args])
    assert err.max() < 0.8 and err.mean() < 0.3  # measured 0.74 / 0.2 on 10^6: a regression shows here first


def test_hardest_reductions_vs_mpmath():
    """The doubles of the domain closest to multiples of pi/2 (73-75 bits cancel in x - k pi/2)."""
    pytest.importorskip("mpmath")
    x = np.array(acc.HARD_REDUCTION)
    x = np.concatenate([x, -x, np.nextafter(x, np.inf), np.nextafter(x, 0.0)])
    s, c = trig.sincos(x)
    for got, mp_fn in ((s, acc._mp_sin), (c, acc._mp_cos)):
        assert acc.ulp_errors(got, (x,), mp_fn).max() <= 1.0


def test_hard_cases_near_k_pio2_up_to_2_48_vs_mpmath():
    """Doubles nearest k pi/2 for k over the whole domain (up to 2**48), those with the most cancellation: the
    reduction's product error e2 and tail k*_PIO2_3 still leave a fraction of an ulp (measured 0.503 on 3e5)."""
    pytest.importorskip("mpmath")
    (x,) = acc.sample_hard_pio2(np.random.default_rng(13), 6000)
    assert np.abs(x).max() > 2.0**40  # the large end of the domain is in the sample
    _, bits = acc.nearest_to_k_pio2(np.array([2 ** 46 + 12345]))
    assert 50 < bits[0] < 90
    s, c = trig.sincos(x)
    for got, mp_fn in ((s, acc._mp_sin), (c, acc._mp_cos)):
        err = acc.ulp_errors(got, (x,), mp_fn)
        assert err.max() < 0.75, (err.max(), x[np.argmax(err)])


# ---------------------------------------------------------------- (2) 10^6 arguments against long double


def _ld_ulp_errors(got, exact):
    """Ulp error of doubles ``got`` against long-double ``exact`` (64-bit mantissa: 2**-11 double ulp)."""
    _, e = np.frexp(exact)
    ulp = np.ldexp(np.longdouble(1.0), e - 53)
    ulp = np.where((exact == 0) | (ulp < 2.0**-1074), np.longdouble(2.0**-1074), ulp)
    return np.asarray(np.abs(got.astype(np.longdouble) - exact) / ulp, dtype=np.float64)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sin", "cos", "arctan2"])
def test_accuracy_1e6_vs_longdouble(name):
    if np.finfo(np.longdouble).nmant < 63:
        pytest.skip("long double has no 64-bit mantissa on this platform")
    fn, _, sampler = acc.TRIG_FUNCTIONS[name]
    args = sampler(np.random.default_rng(11), 10**6)
    with no_fp_warnings():
        got = fn(*args)
    exact = getattr(np, name)(*(a.astype(np.longdouble) for a in args))
    err = _ld_ulp_errors(got, exact)
    assert err.max() <= 1.0, (name, err.max(), [a[np.argmax(err)] for a in args])
    assert err.mean() < 0.3


# ---------------------------------------------------------------- (3) special values (C99 Annex F)


def test_sin_cos_special_values():
    x = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 1e-300, -2.2250738585072014e-308])
    with no_fp_warnings():
        s, c = trig.sincos(x)
    tiny = [0, 1, 5, 6, 7, 8]
    np.testing.assert_array_equal(bits(s[tiny]), bits(x[tiny]))  # sin x = x, sign kept
    assert np.all(np.isnan(s[2:5])) and np.all(np.isnan(c[2:5]))
    np.testing.assert_array_equal(bits(c[tiny]), bits(np.ones(6)))
    np.testing.assert_array_equal(bits(trig.sin(x)), bits(s))
    np.testing.assert_array_equal(bits(trig.cos(x)), bits(c))


def test_sin_cos_huge_arguments_are_finite_and_bounded():
    rng = np.random.default_rng(3)
    far = acc._signs(rng, 10_000) * acc._loguniform(rng, DOM, 1.79e308, 10_000)
    x = np.concatenate([SPECIALS[np.isfinite(SPECIALS)], far])
    with no_fp_warnings():
        s, c = trig.sincos(x)
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(c))
    assert np.all(np.abs(s) <= 1.0) and np.all(np.abs(c) <= 1.0)
    assert np.max(np.abs(s * s + c * c - 1.0)) <= 4 * 2.0**-52


PI, PIO2, PIO4, TPIO4 = 3.141592653589793, 1.5707963267948966, 0.7853981633974483, 2.356194490192345
INF, NAN = np.inf, np.nan
ATAN2_C99 = [  # (y, x, atan2(y, x)), C99 F.9.1.4, each value correctly rounded
    (0.0, 0.0, 0.0), (-0.0, 0.0, -0.0), (0.0, -0.0, PI), (-0.0, -0.0, -PI),
    (0.0, -1.0, PI), (-0.0, -1.0, -PI), (0.0, 1.0, 0.0), (-0.0, 1.0, -0.0),
    (0.0, -5e-324, PI), (-0.0, 5e-324, -0.0), (1.0, 0.0, PIO2), (1.0, -0.0, PIO2), (-1.0, 0.0, -PIO2),
    (-1.0, -0.0, -PIO2), (5e-324, -0.0, PIO2), (1.0, -INF, PI), (-1.0, -INF, -PI), (1.0, INF, 0.0),
    (-1.0, INF, -0.0), (1e308, -INF, PI), (-0.0, INF, -0.0), (0.0, -INF, PI), (INF, 1.0, PIO2),
    (-INF, 1.0, -PIO2),
    (INF, -1.0, PIO2), (INF, 0.0, PIO2), (-INF, -0.0, -PIO2), (INF, INF, PIO4), (-INF, INF, -PIO4),
    (INF, -INF, TPIO4), (-INF, -INF, -TPIO4), (1.0, 1.0, PIO4), (-1.0, -1.0, -TPIO4),
    (1.7976931348623157e308, 1.7976931348623157e308, PIO4), (5e-324, 5e-324, PIO4),
    (5e-324, 1.7976931348623157e308, 0.0), (1.7976931348623157e308, 5e-324, PIO2),
    (-5e-324, -1.7976931348623157e308, -PI), (5e-324, 1.0, 5e-324), (1e-300, 1e10, 1e-310),
]


@pytest.mark.parametrize("y, x, expected", ATAN2_C99)
def test_arctan2_special_values(y, x, expected):
    with no_fp_warnings():
        got = trig.arctan2(np.array([y]), np.array([x]))[0]
    assert bits(got) == bits(expected), (y, x, got, expected)


def test_arctan2_nan():
    v = np.array([NAN, 0.0, -0.0, 1.0, -INF, INF, 1e300])
    y, x = np.meshgrid(v, v)
    with no_fp_warnings():
        a = trig.arctan2(y.ravel(), x.ravel())
    has_nan = np.isnan(y.ravel()) | np.isnan(x.ravel())
    assert np.all(np.isnan(a[has_nan])) and not np.any(np.isnan(a[~has_nan]))


#: bit patterns of a few results (here all the correctly rounded values): the same on every machine. Checked
#: again after the fma rewrite: unchanged, since both versions round these correctly; 1e14 (correctly rounded
#: too) added for the larger domain (2**48; the old reduction was inexact there)
GOLDEN = {
    ("sin", 1.0): 0x3FEAED548F090CEE, ("cos", 1.0): 0x3FE14A280FB5068C,
    ("sin", 1e14): 0xBFCACDE4341A9EE7, ("cos", 1e14): 0xBFEF4A5E8CBDB66A,
    ("sin", 1e6): 0xBFD6664B2568D867, ("sin", 6.5e6): 0x3FE7572390DF4F31,
    ("sin", 3397346.5699258847): 0xBC9D0AFA32C646CA, ("cos", 3397346.5699258847): 0xBFF0000000000000,
    ("cos", 0.7853981633974483): 0x3FE6A09E667F3BCD, ("arctan2", (1.0, 3.0)): 0x3FD4978FA3269EE1,
}


@pytest.mark.parametrize("key", list(GOLDEN))
def test_golden_bits(key):
    name, arg = key
    got = getattr(trig, name)(*(np.array([a]) for a in np.atleast_1d(arg)))[0]
    assert int(bits(got)) == GOLDEN[key], hex(int(bits(got)))


# ---------------------------------------------------------------- (4) bitwise equality across the forms


@pytest.mark.parametrize("name", NAMES)
def test_bitwise_equal_numpy_scalars_numba_lanes(name, compiled):
    scalar, loops, lanes = compiled
    fn = getattr(trig, name)
    args = _args(name, 100_000, seed=5)
    with no_fp_warnings():
        ref = fn(*args)  # NumPy on arrays: the reference engine's form
    want = np.stack(ref, axis=-1) if name == "sincos" else ref

    def stacked(got):
        return np.stack(got, axis=-1) if name == "sincos" else got

    for loop in (lanes[name], loops[name]):  # vectorised, then scalar compiled code
        np.testing.assert_array_equal(bits(stacked(_run_lanes(name, loop, args))), bits(want))
    # bound to the reference engine's namespace (its `where` keeps scalars scalar)
    from vnsim.kernel import binding

    ref_bound = binding.bind(fn, binding.LIBM, {})
    with no_fp_warnings():
        np.testing.assert_array_equal(bits(stacked(ref_bound(*args))), bits(want))
    # called one value at a time: from Python into numba, and NumPy / Python scalars (slow: a
    # subset, the special values first)
    m = 600 if name == "arctan2" else 400
    with no_fp_warnings():
        for conv, f in ((np.float64, scalar[name]), (np.float64, fn), (float, fn), (float, ref_bound)):
            got = np.array([np.asarray(f(*(conv(a[i]) for a in args)), dtype=np.float64) for i in range(m)])
            np.testing.assert_array_equal(bits(got), bits(want[:m]))


def _features() -> list:
    """The CPU features numba compiles for (``NUMBA_CPU_FEATURES``, or the host's)."""
    from llvmlite import binding as llvm
    from numba.core import config

    f = config.CPU_FEATURES if config.CPU_FEATURES is not None else llvm.get_host_cpu_features().flatten()
    return f.split(",")


def _has_avx2() -> bool:
    return "+avx2" in _features()


#: packed double arithmetic in x86 assembly (the fused multiply-adds included: vfmadd231pd, vfnmadd213pd, ...)
PACKED_OP = re.compile(r"\bv(?:add|sub|mul|div|fn?m(?:add|sub)\d{3})pd\b")


def packed_ops(asm: str) -> tuple:
    """``(packed double ops, packed fmas, uses of a 256- or 512-bit register)`` in ``asm``."""
    ops = PACKED_OP.findall(asm)
    return len(ops), sum(op.startswith(("vfmadd", "vfnmadd", "vfmsub", "vfnmsub")) for op in ops), \
        asm.count("%ymm") + asm.count("%zmm")


@pytest.mark.parametrize("name", ["sin", "arctan2"])
def test_lane_loop_vectorises(name, compiled):
    """Branch-free code: LLVM turns the lane loop into packed AVX2 (or AVX-512) arithmetic, its fmas into
    packed vfmadd instructions (4 or 8 doubles a ymm or zmm register)."""
    if not _has_avx2():
        pytest.skip("no AVX2 on this CPU")
    loop = compiled[2][name]
    args = _args(name, 100, seed=1)
    _run_lanes(name, loop, args)
    asm = loop.inspect_asm(loop.signatures[0])
    ops, fmas, wide = packed_ops(asm)
    assert ops >= 30 and wide >= 100, (ops, fmas, wide)
    if "+fma" in _features():
        assert fmas >= 10, (ops, fmas, wide)


# ---------------------------------------------------------------- (5) properties


finite_in_domain = st.floats(-DOM, DOM, allow_nan=False)
any_float = st.floats(allow_nan=True, allow_infinity=True)


@given(finite_in_domain)
def test_pythagoras_and_symmetry(x):
    s, c = trig.sincos(np.array([x, -x]))
    assert abs(s[0] * s[0] + c[0] * c[0] - 1.0) <= 4 * 2.0**-52
    assert bits(s[1]) == bits(-s[0])  # odd, to the bit
    assert bits(c[1]) == bits(c[0])  # even, to the bit
    assert bits(trig.sin(np.array([x]))[0]) == bits(s[0]) and bits(trig.cos(np.array([x]))[0]) == bits(c[0])


@given(any_float)
def test_sin_odd_cos_even_for_every_x(x):
    """sin(-x) = -sin(x) and cos(-x) = cos(x) to the bit for every double, beyond the domain too (both are
    computed on |x|), NaN for inf and NaN."""
    with no_fp_warnings():
        s, c = trig.sincos(np.array([x, -x]))
    if not np.isfinite(x):
        assert np.isnan(s).all() and np.isnan(c).all()
        return
    assert bits(s[1]) == bits(-s[0]) and bits(c[1]) == bits(c[0])
    assert abs(s[0]) <= 1.0 and abs(c[0]) <= 1.0


def test_sin_odd_beyond_the_domain():
    """The same for 10^4 huge arguments (|x| up to 1.8e308), where the old reduction was not symmetric."""
    rng = np.random.default_rng(4)
    x = acc._loguniform(rng, DOM, 1.79e308, 10_000)
    with no_fp_warnings():
        s, c = trig.sincos(np.concatenate([x, -x]))
    np.testing.assert_array_equal(bits(s[10_000:]), bits(-s[:10_000]))
    np.testing.assert_array_equal(bits(c[10_000:]), bits(c[:10_000]))


@given(any_float, any_float)
def test_arctan2_quadrants(y, x):
    with no_fp_warnings():
        a, b = trig.arctan2(np.array([y, -y]), np.array([x, x]))
    if np.isnan(y) or np.isnan(x):
        assert np.isnan(a) and np.isnan(b)
        return
    assert bits(b) == bits(-a)  # odd in y, to the bit
    assert np.signbit(a) == np.signbit(y)  # the sign of y, also for y = ±0
    assert abs(a) <= PI
    if not np.signbit(x):  # x >= +0: right half-plane
        assert abs(a) <= PIO2
    else:  # x <= -0: left half-plane
        assert abs(a) >= PIO2
