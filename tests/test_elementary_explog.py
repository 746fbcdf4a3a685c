"""vnsim.kernel.explog: accuracy (mpmath, longdouble), C99 special values, bitwise equality across engines."""

import importlib.util
import math
import os
import re
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vnsim.kernel import binding
from vnsim.kernel import bits, explog
from vnsim.kernel.bits import bits_float, float_bits

_ACC_PATH = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "elementary_accuracy.py")
_spec = importlib.util.spec_from_file_location("elementary_accuracy", _ACC_PATH)
acc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(acc)

NAMES = ["exp", "expm1", "log", "log1p", "power"]
INF, NAN = math.inf, math.nan


def _no_warnings(fn, *args):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fn(*args)


def _bits(a):
    return np.asarray(a, np.float64).view(np.uint64)


# --- bit helpers ---------------------------------------------------------------------------------
def test_bits_round_trip_and_scalars():
    x = np.array([0.0, -0.0, 1.0, -2.5, INF, -INF, 5e-324, NAN])
    b = float_bits(x)
    assert b.dtype == np.int64 and b[0] == 0 and b[1] == -2**63 and b[2] == 0x3FF0000000000000
    assert np.array_equal(_bits(bits_float(b)), _bits(x))
    assert isinstance(float_bits(1.0), np.int64) and float_bits(1.0) == 0x3FF0000000000000
    assert isinstance(bits_float(0x4000000000000000), np.float64) and bits_float(0x4000000000000000) == 2.0


def test_bits_compiled():
    from numba import njit

    bits.install_bit_overloads()

    @njit
    def both(x, a):
        return float_bits(x), bits_float(float_bits(x) + 1), float_bits(a), bits_float(float_bits(a))

    x = np.array([1.0, -0.0, INF, 5e-324])
    i, up, ia, back = both(-0.0, x)
    assert i == -2**63 and up == -5e-324
    assert np.array_equal(ia, float_bits(x)) and np.array_equal(_bits(back), _bits(x))


# --- (1) accuracy against mpmath ------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_accuracy_against_mpmath(name):
    fn, mp_fn, sampler = acc.FUNCTIONS[name]
    args = sampler(np.random.default_rng(20261217), 20_000)
    err = acc.ulp_errors(_no_warnings(fn, *args), mp_fn, args)
    worst = int(np.argmax(err))
    assert err.max() < 1.0, (name, err.max(), [a[worst] for a in args])
    assert err.mean() < 0.3, (name, err.mean())


# --- (2) 10^6 arguments against 64-bit-mantissa long double ----------------------------------------
LONGDOUBLE = {"exp": np.exp, "expm1": np.expm1, "log": np.log, "log1p": np.log1p, "power": np.power}


@pytest.mark.slow
@pytest.mark.skipif(np.finfo(np.longdouble).nmant < 63, reason="long double is not the x87 64-bit format")
@pytest.mark.parametrize("name", NAMES)
def test_accuracy_against_longdouble(name):
    fn, _, sampler = acc.FUNCTIONS[name]
    args = sampler(np.random.default_rng(1), 1_000_000)
    got = _no_warnings(fn, *args).astype(np.longdouble)
    with np.errstate(all="ignore"):
        ref = LONGDOUBLE[name](*(a.astype(np.longdouble) for a in args))
        rounded = ref.astype(np.float64)                       # ±inf where the result overflows
        m, e = np.frexp(ref)
        ulp = np.ldexp(np.longdouble(1), np.maximum(e - 1 - 52, -1074))
        err = np.abs(got - ref) / ulp
    special = ~np.isfinite(rounded)
    assert np.array_equal(_bits(got[special].astype(np.float64)), _bits(rounded[special]))
    assert float(err[~special].max()) <= 1.0, (name, float(err[~special].max()))


# --- (3) C99 special values ----------------------------------------------------------------------
TINY = 5e-324
SPECIAL_1 = {
    "exp": [(0.0, 1.0), (-0.0, 1.0), (INF, INF), (-INF, 0.0), (NAN, NAN), (710.0, INF), (-746.0, 0.0),
            (1e308, INF), (-1e308, 0.0), (709.782712893384, 1.7976931348622732e308),
            (-745.1332191019411, TINY),
            (1e-300, 1.0)],
    "expm1": [(0.0, 0.0), (-0.0, -0.0), (INF, INF), (-INF, -1.0), (NAN, NAN), (-50.0, -1.0), (710.0, INF),
              (TINY, TINY), (-TINY, -TINY), (1e-300, 1e-300)],
    "log": [(0.0, -INF), (-0.0, -INF), (1.0, 0.0), (INF, INF), (-INF, NAN), (-1.0, NAN), (-TINY, NAN),
            (NAN, NAN),
            (TINY, -744.4400719213812), (2.0, 0.6931471805599453)],
    "log1p": [(0.0, 0.0), (-0.0, -0.0), (-1.0, -INF), (-1.5, NAN), (-INF, NAN), (INF, INF), (NAN, NAN),
              (TINY, TINY), (-TINY, -TINY), (1.7976931348623157e308, 709.782712893384)],
}
SPECIAL_POWER = [
    # x**±0 = 1 and 1**y = 1, even for NaN
    (NAN, 0.0, 1.0), (NAN, -0.0, 1.0), (INF, 0.0, 1.0), (1.0, NAN, 1.0), (1.0, INF, 1.0), (1.0, -INF, 1.0),
    (NAN, 1.0, NAN), (2.0, NAN, NAN),
    # ±0
    (0.0, 3.0, 0.0), (-0.0, 3.0, -0.0), (-0.0, 2.0, 0.0), (-0.0, 0.5, 0.0), (0.0, -3.0, INF),
    (-0.0, -3.0, -INF),
    (-0.0, -2.0, INF), (-0.0, -0.5, INF), (0.0, INF, 0.0), (0.0, -INF, INF),
    # y = ±inf
    (-1.0, INF, 1.0), (-1.0, -INF, 1.0), (0.5, INF, 0.0), (0.5, -INF, INF), (-0.5, INF, 0.0), (2.0, INF, INF),
    (-2.0, INF, INF), (2.0, -INF, 0.0), (-2.0, -INF, 0.0),
    # x = ±inf
    (INF, 2.0, INF), (INF, -2.0, 0.0), (-INF, 3.0, -INF), (-INF, 2.0, INF), (-INF, 0.5, INF),
    (-INF, -3.0, -0.0),
    (-INF, -2.0, 0.0),
    # x < 0
    (-2.0, 0.5, NAN), (-1.0, 0.5, NAN), (-2.0, 3.0, -8.0), (-2.0, -3.0, -0.125), (-2.0, 2.0, 4.0),
    (-1.0, 1e300, 1.0), (-1.0, 2.0**53 + 2, 1.0), (-3.0, 2.0**53, INF), (-0.5, 2.0**53 + 2, 0.0),
    # over/underflow, huge y, subnormal x
    (10.0, 400.0, INF), (10.0, -400.0, 0.0), (2.0, 1e300, INF), (0.5, 1e300, 0.0), (1.0 + 2**-52, 1e300, INF),
    (TINY, 1.0, TINY), (TINY, 0.5, 2.2227587494850775e-162), (TINY, -1.0, INF), (2.0, -1074.0, TINY),
    (2.0, 1023.0, 8.98846567431158e307), (2.0, 1024.0, INF), (2.0, -1075.0, 0.0), (4.0, 0.5, 2.0),
]


@pytest.mark.parametrize("name", sorted(SPECIAL_1))
def test_special_values(name):
    xs = np.array([c[0] for c in SPECIAL_1[name]])
    want = np.array([c[1] for c in SPECIAL_1[name]])
    got = _no_warnings(getattr(explog, name), xs)
    assert np.array_equal(_bits(got[~np.isnan(want)]), _bits(want[~np.isnan(want)])), (got, want)
    assert np.isnan(got[np.isnan(want)]).all()


def test_special_values_power():
    x, y, want = (np.array(c) for c in zip(*SPECIAL_POWER))
    got = _no_warnings(explog.power, x, y)
    bad = [(a, b, g, w) for a, b, g, w in zip(x, y, got, want)
           if not (np.isnan(g) and np.isnan(w)) and _bits(g) != _bits(w)]
    assert not bad


def test_integer_powers_exact():
    k = np.arange(-1074, 1024) * 1.0
    want = np.ldexp(1.0, np.arange(-1074, 1024))
    assert np.array_equal(_bits(explog.power(np.full(k.shape, 2.0), k)), _bits(want))
    sign = np.where(np.arange(-1074, 1024) % 2 == 1, -1.0, 1.0)
    assert np.array_equal(_bits(explog.power(np.full(k.shape, -2.0), k)), _bits(sign * want))
    # small integers to small integer powers: exact, as C99 pow is expected to be
    b, e = np.meshgrid(np.arange(1.0, 30.0), np.arange(0.0, 11.0))
    assert np.array_equal(explog.power(b, e), b ** e.astype(int))


# --- (4) bitwise equal: NumPy arrays, scalars, numba scalar, numba vectorised loop ------------------
def _arguments():
    rng = np.random.default_rng(5)
    special = np.array([0.0, -0.0, INF, -INF, NAN, 1.0, -1.0, 2.0, 0.5, -0.5, TINY, -TINY,
                        2.2250738585072014e-308, 1.7976931348623157e308, -1.7976931348623157e308,
                        709.782712893384, 709.79, -745.1332191019411, -745.2, -40.0, 1e-300, -1e-300,
                        3.0, -3.0, 1e6, -1e6, 2.0**53, 2.0**64, -2.0**64, 0.25,
                        1.0 - 2**-53, 1.0 + 2**-52])
    raw = rng.integers(-2**63, 2**63 - 1, 40_000, dtype=np.int64)
    nan = (raw & 0x7FF0000000000000) == 0x7FF0000000000000
    raw = np.where(nan, raw | 0x8000000000000, raw)            # signalling NaNs are outside the domain
    xs = np.concatenate([special, raw.view(np.float64), rng.uniform(-800.0, 800.0, 40_000),
                         rng.uniform(-2.0, 2.0, 20_000)])
    gx, gy = np.meshgrid(special, special)
    px = np.concatenate([gx.ravel(), xs[:80_000]])
    py = np.concatenate([gy.ravel(), rng.uniform(-30.0, 30.0, 40_000), rng.integers(-60, 60, 40_000) * 1.0])
    return {name: ((px, py) if name == "power" else (xs,)) for name in NAMES}


ARGS = _arguments()


def _lane_loop(c, arity, njit):
    """``out[i] = c(x[i], ...)`` compiled as a lane loop is (``c`` a frozen global: it can be inlined)."""
    if arity == 2:
        def loop(a, b, out):
            for i in range(a.shape[0]):
                out[i] = c(a[i], b[i])
    else:
        def loop(a, out):
            for i in range(a.shape[0]):
                out[i] = c(a[i])
    return njit(error_model="numpy")(loop)


#: kernels too large for LLVM's inliner: a lane loop vectorises only with numba's inline="always"
NEEDS_INLINE = {"exp", "expm1", "power"}


class _Compiled:
    """Per (function, inline mode): the kernel bound as the compiled engine binds it, and a lane loop.

    Compiled on first use: ``"never"`` (numba's default) in the default tier, ``"always"``
    (what a lane loop of the large kernels needs) in the slow tier.
    """

    def __init__(self):
        self._done = {}

    def __getitem__(self, key):
        if key not in self._done:
            from numba import njit

            binding.install_numba_overloads()
            bits.install_bit_overloads()
            name, inline = key
            jit = njit(error_model="numpy", inline=inline)
            c = binding.bind(getattr(explog, name), binding.SCALAR, {}, jit=jit)
            self._done[key] = (c, _lane_loop(c, 2 if name == "power" else 1, njit))
        return self._done[key]


@pytest.fixture(scope="module")
def compiled():
    return _Compiled()


def _check_engines(name, inline, compiled):
    fn = getattr(explog, name)
    args = ARGS[name]
    ref = _bits(_no_warnings(fn, *args))
    c, loop = compiled[name, inline]
    out = np.empty(args[0].size)
    loop(*args, out)
    assert np.array_equal(_bits(out), ref), ("loop", inline)
    n_c = 6000                                                  # called from Python one by one: a subset
    got = np.array([c(*r) for r in zip(*(a[:n_c].tolist() for a in args))])
    assert np.array_equal(_bits(got), ref[:n_c]), ("scalar", inline)
    return ref


@pytest.mark.parametrize("name", NAMES)
def test_bitwise_equal_across_engines(name, compiled):
    """NumPy arrays = NumPy and Python scalars = the reference binding = numba scalar = numba loop."""
    fn = getattr(explog, name)
    args = ARGS[name]
    ref = _check_engines(name, "never", compiled)
    n_py = 400                                                  # Python calls one by one: specials and some
    for mode, rows in [("numpy scalars", zip(*(a[:n_py] for a in args))),
                       ("python floats", zip(*(a[:n_py].tolist() for a in args)))]:
        got = np.array([_no_warnings(fn, *r) for r in rows])
        assert np.array_equal(_bits(got), ref[:n_py]), mode
    # the reference engine's binding (NumPy with a scalar-keeping where), on arrays and scalars
    ref_bound = binding.bind(fn, binding.LIBM, {})
    assert np.array_equal(_bits(ref_bound(*args)), ref)
    got = np.array([ref_bound(*r) for r in zip(*(a[:n_py].tolist() for a in args))])
    assert np.array_equal(_bits(got), ref[:n_py])


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(NEEDS_INLINE))
def test_bitwise_equal_inlined_lane_loop(name, compiled):
    """The same bits from the vectorised loop over the kernel inlined by numba (inline="always")."""
    _check_engines(name, "always", compiled)


def test_bound_kernels_use_the_bit_overloads(compiled):
    c, _ = compiled["exp", "never"]
    assert c.py_func.__globals__["float_bits"] is float_bits     # left alone by bind: the overload applies


def _host_has_avx2():
    try:
        import llvmlite.binding as llvm
        return bool(llvm.get_host_cpu_features().get("avx2"))
    except Exception:
        return False


def _compiled_has_fma():
    from vnsim.kernel.fma import compiled_has_fma
    return compiled_has_fma()


@pytest.mark.skipif(not _host_has_avx2(), reason="packed-op check written for AVX2")
@pytest.mark.parametrize("name", [n if n not in NEEDS_INLINE else pytest.param(n, marks=pytest.mark.slow)
                                  for n in NAMES])
def test_lane_loop_vectorises(name, compiled):
    """With the kernel inlined into the loop, LLVM emits packed AVX2 (or AVX-512) double ops, fmas included."""
    _, loop = compiled[name, "always" if name in NEEDS_INLINE else "never"]
    if not loop.signatures:  # compiled on first call (another test may have made that call on another worker)
        loop(*ARGS[name], np.empty(ARGS[name][0].size))
    asm = loop.inspect_asm(loop.signatures[0])
    ops = re.findall(r"\bv(?:add|sub|mul|div|fn?m(?:add|sub)\d{3})pd\b", asm)    # fmas included: vfmadd231pd, ...
    fmas = sum(op.startswith(("vfmadd", "vfnmadd", "vfmsub", "vfnmsub")) for op in ops)
    wide = asm.count("%ymm") + asm.count("%zmm")                            # AVX2 or AVX-512 registers
    assert len(ops) >= 8 and wide >= 50, (len(ops), fmas, wide)
    assert fmas >= 4 or not _compiled_has_fma(), (len(ops), fmas, wide)   # the kernel's fmas, packed


# --- (5) properties --------------------------------------------------------------------------------
finite = st.floats(allow_nan=False, allow_infinity=False)


@given(st.floats(-708.0, 709.0))
def test_log_inverts_exp(x):
    """(Normal results only: a subnormal exp(x) carries fewer bits of x.)"""
    assert abs(float(explog.log(explog.exp(x))) - x) <= np.spacing(1.0) + np.spacing(abs(x))


@given(st.floats(-1.0, 709.0))
def test_log1p_inverts_expm1(x):
    assert abs(float(explog.log1p(explog.expm1(x))) - x) <= 3.0 * np.spacing(abs(x))


@pytest.mark.parametrize("name", ["exp", "expm1", "log", "log1p"])
@given(x=finite)
def test_monotone(name, x):
    """Never decreasing from a float to its neighbours (NaN outside the domain of log and log1p)."""
    with np.errstate(over="ignore"):
        xs = np.array([np.nextafter(x, -INF), x, np.nextafter(x, INF)])
    v = _no_warnings(getattr(explog, name), xs)
    v = v[~np.isnan(v)]
    assert np.all(v[:-1] <= v[1:]), v


@given(st.floats(0.0, 1e300), st.floats(0.1, 50.0))
def test_power_monotone_in_x(x, y):
    assert explog.power(x, y) <= explog.power(np.nextafter(x, INF), y)


@given(st.integers(-1074, 1023))
def test_power_of_two_exact(k):
    assert _bits(explog.power(2.0, float(k))) == _bits(math.ldexp(1.0, k))


# --- golden bits: the same on every machine -------------------------------------------------------
def _golden_arguments(name):
    """Deterministic arguments (no RNG stream involved): a Weyl sequence over each function's range."""
    u = (np.arange(1, 4097) * 0.6180339887498949) % 1.0
    lo, hi = {"exp": (-745.2, 709.8), "expm1": (-40.0, 709.7), "log": (-750.0, 709.0),
              "log1p": (-1.0, 3.0), "power": (0.0, 10.0)}[name]
    x = lo + (hi - lo) * u
    if name == "log":
        x = explog.exp(x)                                       # positive, subnormal to huge
    if name == "power":
        return x, 60.0 * u[::-1] - 30.0
    return (x,)


#: regenerated deliberately for the fma rewrite: exact product errors by fma instead of 21/32-bit heads, fma
#: Horner steps and Cody–Waite steps round differently, so 3 (exp), 4 (expm1), 2 (log1p) and 5 (power) of the
#: 4096 results moved by one ulp (on 10^6 arguments 55-59 % of such moves go towards the exact value, see
#: docs/elementary.md); log's 4096 did not change
GOLDEN = {
    "exp": "47e9cade28b95f96492ae39ce6a680a4",
    "expm1": "c2cecdd6055dd3594a2a45b26cb92eae",
    "log": "5b299ae5ccb847c1fd9be5fd066d4725",
    "log1p": "cd90ae77801b9c86359053f4f2669bc0",
    "power": "cdb0d9b01d3fb421f5183065a2633af3",
}


@pytest.mark.parametrize("name", NAMES)
def test_golden_bits(name):
    """sha256 of 4096 results: a change of any bit (another machine, a changed kernel) fails here.

    Changing the functions changes simulation results: update these digests deliberately
    and record the change in the changelog.
    """
    import hashlib

    got = _no_warnings(getattr(explog, name), *_golden_arguments(name))
    assert hashlib.sha256(_bits(got).tobytes()).hexdigest()[:32] == GOLDEN[name]
