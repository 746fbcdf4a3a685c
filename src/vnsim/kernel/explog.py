"""Exponential, logarithm and power in float64: branch-free, table-free, on one fma, the same bits everywhere.

``exp``, ``expm1``, ``log``, ``log1p`` and ``power`` follow the methods of the Sun
fdlibm library (Cody–Waite reduction by ``ln 2``, a rational or polynomial kernel in
the reduced argument, a double-double ``log2`` for ``power``) with its published
minimax coefficients, rewritten so that every lane runs the same instructions:

* no ``if``, loop or table on a value: every case is computed and the right one kept
  with ``np.where`` (the kernels of the cases are short, so this costs little, and a
  SIMD unit runs all lanes at once);
* the integer parts are int64 arithmetic on the bits (:func:`float_bits`,
  :func:`bits_float`); ``float → int`` and ``int → float`` go through the
  "magic number" ``1.5·2**52`` (``x + 1.5·2**52`` holds ``rint(x)`` in its low bits),
  because AVX2 has no packed conversion between double and int64;
* ``2**k`` is built from exponent bits, in two factors ``2**(k>>1) · 2**(k-(k>>1))``,
  so that a subnormal result is rounded once and an overflow gives ``inf``;
* the last steps are carried in double-double (exact errors of products by one fused
  multiply-add, ``fma(a, b, -a*b)``, Fast2Sum and TwoSum), so that only the final addition
  rounds noticeably: the worst error is below 0.65 ulp, where fdlibm's own arrangement
  reaches 0.8-0.9 ulp; the polynomials are Horner steps of fma (one rounding a step);
* only ``+ - * /``, the correctly rounded :data:`~vnsim.kernel.fma.fma`, comparisons,
  ``np.where``, ``np.abs``, ``np.floor`` and the bit helpers: no approximation from the C
  library, no fastmath. IEEE arithmetic then fixes every bit (``fma`` too: one rounding,
  an instruction or the C library's ``fma``), so NumPy over arrays, Python scalars and
  numba-compiled code (scalar or vectorised) give bitwise equal results, on every machine.

Unused cases are computed on harmless substitutes (e.g. ``1.0`` for a NaN or an
infinity) and discarded, so NumPy never raises a floating-point warning. Accuracy
(measured against mpmath, see ``docs/elementary.md`` and
``benchmarks/elementary_accuracy.py``) is below one ulp for every function on its
whole domain; special values follow C99 (Annex F).
"""

from __future__ import annotations

import numpy as np

from vnsim.kernel.bits import bits_float, float_bits
from vnsim.kernel.fma import fma

# --- shared constants ---------------------------------------------------------------------------
_MAGIC = 6755399441055744.0                 # 1.5 * 2**52: x + _MAGIC holds rint(x) in its low bits
_MAGIC_BITS = 4843621399236968448           # float_bits(_MAGIC)
_HIGH = -4294967296                         # 0xFFFFFFFF00000000: keeps the high 32 bits
_LOW = 4294967295                           # 0x00000000FFFFFFFF
_MANT = 4503599627370495                    # 0x000FFFFFFFFFFFFF: the 52 mantissa bits
_TINY = 2.2250738585072014e-308             # smallest normal
_TWO54 = 18014398509481984.0
_TWO53 = 9007199254740992.0

_INVLN2 = 1.44269504088896338700e+00        # 0x3FF71547 652B82FE
_LN2HI = 6.93147180369123816490e-01         # 0x3FE62E42 FEE00000: k * _LN2HI is exact for |k| < 2**21
_LN2LO = 1.90821492927058770002e-10         # 0x3DEA39EF 35793C76

# log, log1p: log(1+f) = 2s + s*R(s^2), s = f/(2+f), R minimax on [0, 0.1716^2]
_LG1 = 6.666666666666735130e-01             # 0x3FE55555 55555593
_LG2 = 3.999999999940941908e-01             # 0x3FD99999 9997FA04
_LG3 = 2.857142874366239149e-01             # 0x3FD24924 94229359
_LG4 = 2.222219843214978396e-01             # 0x3FCC71C5 1D8E78AF
_LG5 = 1.818357216161805012e-01             # 0x3FC74664 96CB03DE
_LG6 = 1.531383769920937332e-01             # 0x3FC39A09 D078C69F
_LG7 = 1.479819860511658591e-01             # 0x3FC2F112 DF3E5244

# expm1: minimax of the rational kernel in r^2/2 on |r| <= ln2/2
_Q1 = -3.33333333333331316428e-02           # 0xBFA11111 111110F4
_Q2 = 1.58730158725481460165e-03            # 0x3F5A01A0 19FE5585
_Q3 = -7.93650757867487942473e-05           # 0xBF14CE19 9EAADBB7
_Q4 = 4.00821782732936239552e-06            # 0x3ED0CFCA 86E65239
_Q5 = -2.01099218183624371326e-07           # 0xBE8AFDB7 6E09C32D

# power: log2 in double-double, (3/2)(log(x) - 2s - 2/3 s^3) = s^4 (L1 + L2 s^2 + ...)
_L1 = 5.99999999999994648725e-01            # 0x3FE33333 33333303
_L2 = 4.28571428578550184252e-01            # 0x3FDB6DB6 DB6FABFF
_L3 = 3.33333329818377432918e-01            # 0x3FD55555 518F264D
_L4 = 2.72728123808534006489e-01            # 0x3FD17460 A91D4101
_L5 = 2.30660745775561754067e-01            # 0x3FCD864A 93C9DB65
_L6 = 2.06975017800338417784e-01            # 0x3FCA7E28 4A454EEF
_LG2F = 6.93147180559945286227e-01          # 0x3FE62E42 FEFA39EF = ln 2
_LG2F_T = 2.3190468138462996e-17            # 0x3C7ABC9E 3B39803F = ln 2 - _LG2F (mpmath)
_CP = 9.61796693925975554329e-01            # 0x3FEEC709 DC3A03FD = 2/(3 ln 2)
_CP_H = 9.61796700954437255859e-01          # 0x3FEEC709 E0000000
_CP_L = -7.02846165095275826516e-09         # 0xBE3E2FE0 145B01F5
_DP_H = 5.84962487220764160156e-01          # 0x3FE2B803 40000000 = log2(1.5), high part
_DP_L = 1.35003920212974897128e-08          # 0x3E4CFDEB 43CFD006, its tail
_Y_HUGE = 1.8446744073709552e19             # 2**64: |y| beyond it over/underflows for every x != 1


def _two_sum(a, b):
    """``(s, e)`` with ``s = fl(a + b)`` and ``s + e = a + b`` exactly (Knuth; any magnitudes)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


# --- integer helpers ----------------------------------------------------------------------------
def _rint(t):
    """``(rint(t), int64(rint(t)))`` for ``|t| < 2**51``, without a double→int conversion instruction."""
    m = t + _MAGIC
    return m - _MAGIC, float_bits(m) - _MAGIC_BITS


def _to_float(k):
    """``float(k)`` for an int64 ``|k| < 2**51`` (exact; bit operations only, which vectorise)."""
    return bits_float(k + _MAGIC_BITS) - _MAGIC


def _high(x):
    """``x`` with its low 32 mantissa bits cleared (a head whose products are exact)."""
    return bits_float(float_bits(x) & _HIGH)


def _ldexp(y, k):
    """``y * 2**k`` rounded once, for ``0.5 <= y < 2`` and ``|k| <= 1100``; ``inf`` on overflow.

    The factor is split in two normal powers of two, so that a subnormal result is
    rounded only by the last product; an overflow is detected from the exponents and
    selected, so that NumPy never sees one happen.
    """
    over = k + ((float_bits(y) >> 52) - 1023) >= 1024
    ks = np.where(over, 0, k)
    k1 = ks >> 1
    r = y * bits_float((k1 + 1023) << 52) * bits_float((ks - k1 + 1023) << 52)
    return np.where(over, np.inf, r)


def _ldexp_dd(s, t, k):
    """``(s + t) * 2**k`` for a double-double ``s + t`` in ``[0.5, 2)``, ``|k| <= 1100``, rounded once.

    Normal results: ``s + t`` rounded, then :func:`_ldexp`. Subnormal results would be
    rounded twice that way (to 53 bits, then to the subnormal grid), so there the sum is
    first scaled by ``2**(k + 1022)`` (exact) and rounded once to a multiple of ``2**-52``
    by adding 1; the bits of that sum less those of 1.0 are the bits of the subnormal
    result. (No subnormal arithmetic: a subnormal operand or result costs a microcode
    assist, ~100 cycles, in every lane that computes it, also where it is thrown away.)
    """
    y = s + t
    sub = k + ((float_bits(y) >> 52) - 1023) < -1022
    sc = bits_float((np.where(sub, k + 1022, 0) + 1023) << 52)
    ys = s * sc
    h = 1.0 + ys
    v = bits_float(float_bits(h + (((1.0 - h) + ys) + t * sc)) - 4607182418800017408)   # - float_bits(1.0)
    return np.where(sub, v, _ldexp(y, np.where(sub, 0, k)))


def _reduce_ln2(x, lowest):
    """Cody–Waite ``x = k ln2 + r + c`` for ``x`` clamped to ``[lowest, 709.8]`` (NaN: 0): ``k`` (int64),
    ``r`` with ``|r| <= ln2/2`` and ``c`` the rounding error of ``r`` (``ln2`` in two parts, ``k _LN2HI`` exact,
    each step one fma)."""
    xs = np.where(x > 709.8, 709.8, np.where(x < lowest, lowest, x))
    xs = np.where(xs == xs, xs, 0.0)
    kf, k = _rint(xs * _INVLN2)
    hi = fma(-kf, _LN2HI, xs)                                   # exact (the product is; Sterbenz)
    r = fma(-kf, _LN2LO, hi)
    return k, r, fma(-kf, _LN2LO, hi - r)                       # hi - r is exact


# --- exp --------------------------------------------------------------------------------------
def exp(x):
    """``e**x`` in float64, below one ulp; ``exp(-inf) = 0``, ``exp(inf) = inf``, NaN stays NaN.

    Cody–Waite reduction ``x = k ln2 + r``, ``|r| <= ln2/2`` (``ln2`` in two parts, the
    rounding error of ``r`` kept), ``e**r = 1 + em`` with ``em`` from
    :func:`_expm1_kernel` as an exact double-double, and ``2**k`` from exponent bits
    (:func:`_ldexp_dd`: one rounding, subnormal results included; overflow to ``inf``).
    """
    k, r, c = _reduce_ln2(x, -745.2)
    p, small = _expm1_kernel(r, c)
    s = 1.0 + p                                                 # e**r = s + t exactly as a double-double
    return np.where(x == x, _ldexp_dd(s, ((1.0 - s) + p) + small, k), x)


def _expm1_kernel(r, c):
    """``e**(r + c) - 1 = p + small`` as a double-double, for ``|r| <= 0.35`` and a tiny ``c``.

    fdlibm's rational kernel for ``expm1`` (minimax in ``r**2/2``) gives
    ``e**r - 1 = r + r**2/2 - r e``; ``r**2/2 = hxs + hl`` exactly (``hl`` the product error,
    one fma), ``r + hxs`` is summed with its error kept (Fast2Sum), the rest goes into
    ``small``, with ``c (1 + p)`` for the tail ``c`` of the argument.
    """
    hfx = 0.5 * r
    hxs = r * hfx
    hl = fma(r, hfx, -hxs)                                      # r**2/2 = hxs + hl exactly
    r1 = fma(hxs, fma(hxs, fma(hxs, fma(hxs, fma(hxs, _Q5, _Q4), _Q3), _Q2), _Q1), 1.0)
    t = fma(-r1, hfx, 3.0)
    e = hxs * ((r1 - t) / fma(-r, t, 6.0))
    p = r + hxs
    return p, ((r - p) + hxs) + fma(c, 1.0 + p, fma(-r, e, hl))


def expm1(x):
    """``e**x - 1`` in float64, below one ulp, accurate near 0; ``expm1(-inf) = -1``, ``expm1(±0) = ±0``.

    ``x = k ln2 + r`` (``c`` the rounding error of ``r``), fdlibm's rational kernel for
    ``em = e**r - 1`` carried as a double-double (``r + r**2/2`` with an exact head of
    ``r**2/2``, the rest and the ``c`` correction in a small tail), then
    ``e**x - 1 = (2**k - 1) + 2**k em`` with ``2**k - 1`` and the leading sum exact
    (TwoSum, Fast2Sum), so only the last sum rounds. For ``k > 56`` the ``-1`` no longer
    matters: ``2**k (1 + em) - 1``.
    """
    k, r, c = _reduce_ln2(x, -40.0)
    p, small = _expm1_kernel(r, c)
    two_k = bits_float((np.where(k > 56, 0, k) + 1023) << 52)
    a = two_k - 1.0
    bb = a - two_k
    ae = (two_k - (a - bb)) + (-1.0 - bb)                       # 2**k - 1 = a + ae exactly (TwoSum)
    b = two_k * p                                               # exact
    sm = a + b
    se = (a - sm) + b                                           # exact: |a| >= |b| for every k
    res = sm + (se + (ae + two_k * small))
    s = 1.0 + p
    res = np.where(k > 56, _ldexp_dd(s, ((1.0 - s) + p) + small, k) - 1.0, res)
    res = np.where(np.abs(x) < 5.551115123125783e-17, x, res)   # |x| < 2**-54: x itself (keeps -0)
    return np.where(x == x, res, x)


# --- log ---------------------------------------------------------------------------------------
def _log_kernel(f, k, c):
    """``k ln2 + log(1 + f) + c`` for ``sqrt(2)/2 - 1 <= f < sqrt(2) - 1``.

    ``log(1 + f) = f - f**2/2 + s (f**2/2 + R(s**2))``, ``s = f/(2 + f)``, ``R`` fdlibm's
    minimax. ``f**2/2 = hh + hl`` exactly (``hl`` the product error, one fma), ``f - hh`` and
    ``k ln2_hi + (f - hh)`` are kept as exact double-doubles, and every rounding error below
    the last sum is a small fraction of an ulp.
    """
    dk = _to_float(k)
    s = f / (2.0 + f)
    z = s * s
    R = z * fma(z, fma(z, fma(z, fma(z, fma(z, fma(z, _LG7, _LG6), _LG5), _LG4), _LG3), _LG2), _LG1)
    hf = 0.5 * f
    hh = hf * f
    hl = fma(hf, f, -hh)                                        # f**2/2 = hh + hl exactly
    p = f - hh
    pe = (f - p) - hh                                           # exact error of p (|hh| < |f|)
    corr = fma(s, (hh + hl) + R, -hl)
    a = dk * _LN2HI                                             # exact
    sm = a + p
    se = (a - sm) + p                                           # exact error of sm (|p| < |a| or a = 0)
    return sm + (se + ((pe + corr) + fma(dk, _LN2LO, c)))


def _split_sqrt2(b):
    """``k`` and the bits of ``m`` in ``[sqrt(2)/2, sqrt(2))``, ``2**k m`` the float (> 0) of bits ``b``."""
    mant = b & _MANT
    up = mant >= 1865452045155277                       # mantissa bits of sqrt(2): m >= sqrt(2), take m/2
    k = (b >> 52) - 1023 + np.where(up, 1, 0)
    return k, mant | np.where(up, 4602678819172646912, 4607182418800017408)   # exponent of 0.5 or of 1


def log(x):
    """Natural logarithm in float64, below one ulp, subnormal inputs included.

    ``log(±0) = -inf``, ``log(x < 0) = nan``, ``log(inf) = inf``, ``log(1) = +0``.
    ``x = 2**k m``, ``m`` in ``[sqrt(2)/2, sqrt(2))``, ``log(m) = 2s + s R(s**2)`` with
    ``s = (m-1)/(m+1)`` and fdlibm's minimax ``R``.
    """
    ok = (x > 0.0) & (x < np.inf)
    xs = np.where(ok, x, 1.0)
    sub = xs < _TINY
    xs = xs * np.where(sub, _TWO54, 1.0)         # scale a subnormal up (exact)
    k, mb = _split_sqrt2(float_bits(xs))
    k = k - np.where(sub, 54, 0)
    res = _log_kernel(bits_float(mb) - 1.0, k, 0.0)
    res = np.where(x == 0.0, -np.inf, np.where(x < 0.0, np.nan, res))
    return np.where(x == np.inf, x, np.where(x == x, res, x))


def log1p(x):
    """``log(1 + x)`` in float64, below one ulp, accurate near 0.

    ``log1p(-1) = -inf``, ``log1p(x < -1) = nan``, ``log1p(inf) = inf``, ``log1p(±0) = ±0``.
    ``u = 1 + x`` is split like :func:`log`'s argument and the rounding error of the sum,
    ``c = (x - (u - 1)) / u``, is added back; where ``1 + x`` is already in
    ``[sqrt(2)/2, sqrt(2))``, ``f = x`` exactly.
    """
    ok = (x > -1.0) & (x < np.inf)
    xs = np.where(ok, x, 0.0)
    u = 1.0 + xs
    k, mb = _split_sqrt2(float_bits(u))
    # the rounding error of 1 + x, exactly (Sterbenz): u - x is exact for u >= 2, u - 1 below
    c = np.where(u >= 2.0, 1.0 - (u - xs), xs - (u - 1.0)) / u
    near = k == 0
    f = np.where(near, xs, bits_float(mb) - 1.0)
    res = _log_kernel(f, k, np.where(near, 0.0, c))
    res = np.where(np.abs(x) < 5.551115123125783e-17, x, res)   # |x| < 2**-54: x itself (keeps -0)
    res = np.where(x == -1.0, -np.inf, np.where(x < -1.0, np.nan, res))
    return np.where(x == np.inf, x, np.where(x == x, res, x))


# --- power -------------------------------------------------------------------------------------
def _log2_dd(ax):
    """``log2(ax) = t1 + t2`` in double-double for finite ``ax > 0`` (fdlibm's ``pow`` reduction).

    ``ax = 2**n m`` with ``m`` in ``[1, sqrt(3))`` and ``s = (m - b)/(m + b)``, ``b`` = 1 or
    1.5 (``log2(1.5)`` in two parts), the series part in double and the leading terms
    as exact head × head products; ``t1`` has its low 32 bits zero.
    """
    sub = ax < _TINY
    ax = ax * np.where(sub, _TWO53, 1.0)         # scale a subnormal up (exact)
    b = float_bits(ax)
    ix = b >> 32
    n = (ix >> 20) - 1023 - np.where(sub, 53, 0)
    j = ix & 1048575                                           # 0x000FFFFF
    mid = (j > 235662) & (j < 767610)                          # 0x3988E < j < 0xBB67A: 1.22 <= m < 1.73
    big = j >= 767610                                          # m >= sqrt(3): use m/2
    n = n + np.where(big, 1, 0)
    ix = j | np.where(big, 1071644672, 1072693248)             # high word of m: exponent of 0.5 or of 1
    ax = bits_float((ix << 32) | (b & _LOW))
    bp = np.where(mid, 1.5, 1.0)
    dp_h = np.where(mid, _DP_H, 0.0)
    dp_l = np.where(mid, _DP_L, 0.0)
    u = ax - bp
    v = 1.0 / (ax + bp)
    ss = u * v
    s_h = _high(ss)
    t_h = bits_float((((ix >> 1) | 536870912) + 524288 + np.where(mid, 262144, 0)) << 32)   # head of ax + bp
    t_l = ax - (t_h - bp)
    s_l = v * ((u - s_h * t_h) - s_h * t_l)
    s2 = ss * ss
    r = s2 * s2 * fma(s2, fma(s2, fma(s2, fma(s2, fma(s2, _L6, _L5), _L4), _L3), _L2), _L1)
    r = r + s_l * (s_h + ss)
    s2 = s_h * s_h
    t_h = _high(3.0 + s2 + r)
    t_l = r - ((t_h - 3.0) - s2)
    u = s_h * t_h
    v = s_l * t_h + t_l * ss
    p_h = _high(u + v)
    p_l = v - (p_h - u)
    z_h = _CP_H * p_h
    z_l = _CP_L * p_h + p_l * _CP + dp_l
    t = _to_float(n)
    t1 = _high(((z_h + z_l) + dp_h) + t)
    t2 = z_l - (((t1 - t) - dp_h) - z_h)
    return t1, t2


def _exp2_dd(p_h, p_l):
    """``2**(p_h + p_l)`` for ``|p_h + p_l| <= 1100`` (0 or ``inf`` beyond the float range).

    ``n = rint(p_h + p_l)``, the rest ``t + te`` a double-double (TwoSum), times ``ln 2`` (a
    double-double too) with the exact product error of the head (one fma), then the kernel.
    """
    nf, n = _rint(p_h + p_l)
    t, te = _two_sum(p_h - nf, p_l)                            # p_h - nf is exact: nf is next to p_h
    z = t * _LG2F
    w = fma(t, _LG2F, -z) + fma(t, _LG2F_T, te * _LG2F)        # (p_h + p_l - nf) ln 2 = z + w
    q, small = _expm1_kernel(z, w)
    s = 1.0 + q
    return _ldexp_dd(s, ((1.0 - s) + q) + small, n)


def power(x, y):
    """``x**y`` in float64 (C99 ``pow``), below one ulp.

    ``|x|**y = 2**(y log2|x|)`` with ``log2`` and the product in double-double, so the
    error stays below one ulp however large ``y log|x|`` is; for ``x < 0`` and an
    integer ``y`` the sign is ``(-1)**y``, for ``x < 0`` and a non-integer ``y`` the
    result is NaN. Integer powers of 2 are exact (``power(2.0, -r)``). Special values as
    C99: ``x**±0 = 1`` and ``1**y = 1`` (also for NaN), ``±0**y`` is ``±0``/``+0`` for
    ``y > 0`` and ``±inf``/``+inf`` for ``y < 0`` (sign kept for odd integer ``y``),
    ``(-1)**±inf = 1``, ``x**±inf`` and ``±inf**y`` by ``|x| <> 1`` and the sign of ``y``.
    """
    ax0 = np.abs(x)
    ay = np.abs(y)
    y_int = np.floor(y) == y
    y_odd = y_int & (np.floor(y * 0.5) != y * 0.5)
    neg = float_bits(x) < 0                                    # the sign bit: -0.0 counts (C99)
    finite_x = (ax0 > 0.0) & (ax0 < np.inf)
    ys = np.where(ay < _Y_HUGE, y, np.where(y > 0.0, _Y_HUGE, -_Y_HUGE))
    t1, t2 = _log2_dd(np.where(finite_x, ax0, 1.0))
    p_h = ys * t1
    p_l = fma(ys, t2, fma(ys, t1, -p_h))                       # y log2|x| = p_h + p_l (the product error exact)
    z = p_l + p_h
    huge = z > 1100.0
    tiny = z < -1100.0
    keep = (z <= 1100.0) & (z >= -1100.0)
    mag = _exp2_dd(np.where(keep, p_h, 0.0), np.where(keep, p_l, 0.0))
    mag = np.where(huge, np.inf, np.where(tiny, 0.0, mag))
    # |x| = 0 or inf: 0 or inf by the sign of y (and of log|x|)
    zero_inf = np.where((y < 0.0) == (ax0 == 0.0), np.inf, 0.0)
    mag = np.where(finite_x, mag, zero_inf)
    res = np.where(neg & y_odd, -mag, mag)
    res = np.where(neg & (np.floor(y) != y) & finite_x, np.nan, res)
    # y = ±inf: 1 for |x| = 1, else 0 or inf by |x| <> 1 and the sign of y
    y_inf = np.where(ax0 == 1.0, 1.0, np.where((ax0 > 1.0) == (y > 0.0), np.inf, 0.0))
    res = np.where(ay == np.inf, y_inf, res)
    res = np.where(y != y, y, res)
    res = np.where(x != x, x, res)
    return np.where((x == 1.0) | (y == 0.0), 1.0, res)
