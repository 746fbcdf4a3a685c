"""vnsim's own sin, cos, sincos and arctan2: branch-free, table-free float64 on one correctly rounded fma.

Every function here is plain IEEE arithmetic (``+ - * /`` and the fused multiply-add
:data:`~vnsim.kernel.fma.fma`, one rounding of ``a*b + c``), comparisons, ``np.where``,
``np.abs``, ``np.floor``, ``np.copysign`` and the bit casts of :mod:`vnsim.kernel.bits`:
no branch on a value, no table indexed by a computed value, no approximation from the C
library. IEEE 754 defines each of these operations to the bit (``fma`` included: one
rounding, whether it is a ``vfmadd`` instruction or the C library's correctly rounded
``fma``). So

* every SIMD lane runs the same instructions (a numba loop over an array vectorises
  into packed AVX2/AVX-512 code), and
* NumPy on arrays, NumPy or Python on scalars and numba-compiled code (scalar or
  vectorised) do the same operations in the same order on the same values: their
  results agree to the bit, on any machine with IEEE double arithmetic in
  round-to-nearest, whatever its libm and whether or not it has an FMA unit.

Methods (see ``docs/elementary.md`` for the measured accuracy):

* ``sin``/``cos``/``sincos``: computed on ``|x|`` (``sin`` takes the sign of ``x`` back: odd
  and even to the bit for every ``x``). Cody--Waite reduction ``|x| = k*pi/2 + r`` with
  ``k`` from the rounding constant ``1.5*2**52`` (``fma(|x|, 2/pi, 1.5*2**52)``, whose two
  low bits are ``k mod 4``), ``pi/2`` in three 53-bit parts, ``|x| - k*part1`` exact in one
  fma and ``k*part2`` an exact product (``fma(k, part2, -p)``), the reduced argument a
  double-double ``(hi, lo)``; then the minimax polynomials of fdlibm's
  ``__kernel_sin``/``__kernel_cos`` (the published coefficients) on ``|r| <= pi/4`` by fma
  Horner steps, with the exact error of ``r**2`` kept, both evaluated, the quadrant picked
  with ``np.where``. Below 1 ulp for ``|x| <= 2**48`` (:data:`SIN_COS_EXACT_DOMAIN`);
  beyond it the value stays finite and in ``[-1, 1]`` (the reduction loses accuracy).
* ``arctan2``: ``|y|, |x|`` ordered into ``n <= d``; ``atan(n/d)`` on ``[0, 1]`` by
  fdlibm's three sub-intervals ``atan(c) + atan((n - c d)/(d + c n))`` with
  ``c`` in ``{0, 1/2, 1}``, the quotient carried as a double-double (one fma gives its exact
  remainder), fdlibm's ``atan`` polynomial by fma Horner steps on the reduced argument, then
  ``pi/2 -``, ``pi -`` and the sign of ``y`` in double-double. At most 1 ulp everywhere,
  C99 Annex F special values.

Non-finite inputs are replaced by safe substitutes before any arithmetic, and the
answer is selected afterwards, so NumPy never warns (overflow, invalid) for any input.
"""

from __future__ import annotations

import numpy as np

from vnsim.kernel.bits import float_bits
from vnsim.kernel.fma import fma

#: |x| up to which sin and cos are below 1 ulp: the product error of k*_PIO2_2 (k < 2**47.5) stays
#: below 2**-60, a small fraction of the smallest reduced argument there (see the docs)
SIN_COS_EXACT_DOMAIN = 2.0**48

# pi/2 = _PIO2_1 + _PIO2_2 + _PIO2_3 to about 2**-163, each part the double nearest to what is left
# (computed with mpmath, see the docs): |x| - k*_PIO2_1 is exact in one fma (a multiple of 2**-52 below 2)
_PIO2_1 = 1.5707963267948966  # 0x1.921fb54442d18p+0
_PIO2_2 = 6.123233995736766e-17  # 0x1.1a62633145c07p-54
_PIO2_3 = -1.4973849048591698e-33  # -0x1.f1976b7ed8fbcp-110
_TWO_OVER_PI = 0.6366197723675814
# fma(t, s, _RINT) - _RINT is the integer nearest t*s (ties to even) for |t*s| < 2**51, and the low
# bits of fma(t, s, _RINT) are that integer's (the ulp of 1.5 * 2**52 is 1)
_RINT = 6755399441055744.0  # 1.5 * 2**52
# in the domain |r| <= pi/4 + 2**48 |2/pi - _TWO_OVER_PI| pi/2 < 0.803 (k is the integer nearest |x| times the
# rounded 2/pi; fdlibm's polynomials stay accurate that far); a larger reduced argument only comes from |x|
# far outside the domain, and is clamped so that the polynomials stay bounded
_R_CLAMP = 0.81

# fdlibm __kernel_sin: sin(r) ~ r + S1 r^3 + ... + S6 r^13 on |r| <= pi/4 (published coefficients)
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
# fdlibm __kernel_cos: cos(r) ~ 1 - r^2/2 + C1 r^4 + ... + C6 r^14 on |r| <= pi/4
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11

# fdlibm atan: atan(u) ~ u - u (T0 u^2 + T1 u^4 + ... + T10 u^22) on |u| <= 7/16
_T0 = 3.33333333333329318027e-01
_T1 = -1.99999999998764832476e-01
_T2 = 1.42857142725034663711e-01
_T3 = -1.11111104054623557880e-01
_T4 = 9.09088713343650656196e-02
_T5 = -7.69187620504482999495e-02
_T6 = 6.66107313738753120669e-02
_T7 = -5.83357013379057348645e-02
_T8 = 4.97687799461593236017e-02
_T9 = -3.65315727442169155270e-02
_T10 = 1.62858201153657823623e-02

# atan(1/2), pi/4, pi/2, pi as double-doubles (hi + lo, computed with mpmath)
_ATAN_HALF_HI, _ATAN_HALF_LO = 0.4636476090008061, 2.2698777452961687e-17
_PIO4_HI, _PIO4_LO = 0.7853981633974483, 3.061616997868383e-17
_PIO2_HI, _PIO2_LO = 1.5707963267948966, 6.123233995736766e-17
_PI_HI, _PI_LO = 3.141592653589793, 1.2246467991473532e-16


def _two_sum(a, b):
    """``(s, e)`` with ``s = fl(a + b)`` and ``s + e = a + b`` exactly (Knuth; any magnitudes)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _reduce_pio2(ax):
    """``(hi, lo, q)`` with ``ax = k*pi/2 + hi + lo``, ``|hi + lo| < 0.803``, ``q`` an int64 whose two low bits
    are ``k mod 4``, for finite ``ax >= 0``.

    ``ax - k*_PIO2_1`` is exact (one fma; the difference is a multiple of 2**-52 below 2),
    ``k*_PIO2_2 = p2 + e2`` exactly, the difference with ``p2`` is a two-sum, so only the small
    terms ``e2`` and ``k*_PIO2_3`` round: about 2**-112 absolute for ``|x| <= 2**48``. Far
    outside that domain ``hi`` is clamped to ``±_R_CLAMP``.
    """
    m = fma(ax, _TWO_OVER_PI, _RINT)
    k = m - _RINT
    r1 = fma(-k, _PIO2_1, ax)
    p2 = k * _PIO2_2
    e2 = fma(k, _PIO2_2, -p2)
    s, t = _two_sum(r1, -p2)
    # where r is tiny r1 - p2 is exact (Sterbenz: t = 0), so this is one rounding of e2 + k*_PIO2_3
    lo = fma(-k, _PIO2_3, t - e2)
    hi = s + lo
    lo = lo - (hi - s)  # |s| >= |lo| in the domain: the fast two-sum is exact
    big = np.abs(hi) > _R_CLAMP
    hi = np.where(big, np.where(hi > 0.0, _R_CLAMP, -_R_CLAMP), hi)
    lo = np.where(big, 0.0, lo)
    return hi, lo, float_bits(m)


def _kernel_sin(x, y, z, ze):
    """``sin(x + y)`` for ``|x| <= pi/4``, ``|y|`` below an ulp of ``x``, ``x*x = z + ze`` exactly (fdlibm's form).

    ``sin(x + y) ~ x + S1 v + v z R(z) + y (1 - z/2)`` with ``v = x**3``; the rounding errors of
    ``v`` (``ve``, from the exact ``ze`` and the product error of ``z*x``) go into the small terms.
    """
    v = z * x
    ve = fma(ze, x, fma(z, x, -v))
    r = fma(z, fma(z, fma(z, fma(z, _S6, _S5), _S4), _S3), _S2)
    return x - fma(-v, _S1, fma(z, fma(-v, r, 0.5 * y), fma(-ve, _S1, -y)))


def _kernel_cos(x, y, z, ze):
    """``cos(x + y)`` for ``|x| <= pi/4``, ``|y|`` below an ulp of ``x``, ``x*x = z + ze`` exactly (FreeBSD's form).

    ``cos(x + y) ~ 1 - (z + ze)/2 + z**2 P(z) - x y``: ``1 - z/2`` rounds, its rounding error
    ``(1 - w) - z/2`` and the exact ``ze/2`` are added back with the small terms.
    """
    p = fma(z, fma(z, fma(z, fma(z, fma(z, _C6, _C5), _C4), _C3), _C2), _C1)
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + fma(z * z, p, -fma(x, y, 0.5 * ze)))


def sincos(x):
    """Sine and cosine of ``x`` (radians) from one shared range reduction.

    Parameters
    ----------
    x : float or ndarray of float64
        Angle in radians.

    Returns
    -------
    (s, c) : tuple
        ``sin(x)`` and ``cos(x)``, each below 1 ulp for ``|x| <= 2**48``; finite and in
        ``[-1, 1]`` for every finite ``x``; ``sin(-x) = -sin(x)`` and ``cos(-x) = cos(x)`` to
        the bit for every ``x``; ``sin(±0) = ±0``, ``cos(±0) = 1``; ``nan`` for ``±inf`` and ``nan``.
    """
    ax = np.abs(x)
    finite = ax < np.inf
    xs = np.where(finite, ax, 0.0)  # inf - inf in the reduction would warn: reduce 0 instead
    hi, lo, q = _reduce_pio2(xs)
    z = hi * hi
    ze = fma(hi, hi, -z)
    s = _kernel_sin(hi, lo, z, ze)
    c = _kernel_cos(hi, lo, z, ze)
    odd = (q & 1) == 1
    sv = np.where(odd, c, s)
    sv = np.where((q & 2) == 2, -sv, sv)  # quadrants 2, 3: -sin r, -cos r
    cv = np.where(odd, s, c)
    cv = np.where(((q + 1) & 2) == 2, -cv, cv)  # quadrants 1, 2: -sin r, -cos r
    sv = np.where(float_bits(x) < 0, -sv, sv)  # sin(-x) = -sin(x), -0 included (the sign bit)
    return np.where(finite, sv, np.nan), np.where(finite, cv, np.nan)


def sin(x):
    """Sine of ``x`` (radians): below 1 ulp for ``|x| <= 2**48``; see :func:`sincos`."""
    s, c = sincos(x)
    return s


def cos(x):
    """Cosine of ``x`` (radians): below 1 ulp for ``|x| <= 2**48``; see :func:`sincos`."""
    s, c = sincos(x)
    return c


def arctan2(y, x):
    """The angle of the point ``(x, y)``, in ``[-pi, pi]``: C99 ``atan2(y, x)``.

    Parameters
    ----------
    y, x : float or ndarray of float64
        Ordinate and abscissa (broadcast together).

    Returns
    -------
    float or ndarray
        Within 1 ulp of the exact angle for all finite and infinite arguments. Special
        values follow C99 Annex F: ``atan2(±0, +0) = ±0``, ``atan2(±0, -0) = ±pi``,
        ``atan2(±0, x<0) = ±pi``, ``atan2(y>0, ±0) = pi/2``, ``atan2(±inf, +inf) = ±pi/4``,
        ``atan2(±inf, -inf) = ±3pi/4``, ``atan2(±y, -inf) = ±pi`` for finite ``y > 0``,
        ``atan2(±inf, x) = ±pi/2`` for finite ``x``; ``nan`` if either is ``nan``.
    """
    ax = np.abs(x)
    ay = np.abs(y)
    isnan = (ax != ax) | (ay != ay)
    swap = ay > ax  # angle = pi/2 - atan(|x|/|y|)
    n = np.where(swap, ax, ay)
    d = np.where(swap, ay, ax)
    # substitutes: (inf, inf) -> (1, 1) (pi/4); (finite, inf), (0, 0), nan -> (0, 1)
    good = (d > 0.0) & (d < np.inf) & (n == n)
    n = np.where(good, n, np.where(n == np.inf, 1.0, 0.0))
    d = np.where(good, d, 1.0)

    q0 = n / d  # in [0, 1], correctly rounded
    # sub-interval: atan(q) = atan(c) + atan((q - c)/(1 + c q)), |reduced| <= 7/16
    c = np.where(q0 < 0.4375, 0.0, np.where(q0 < 0.6875, 0.5, 1.0))
    # scale by a power of two (exact) so that d + c n cannot overflow nor the remainder underflow
    sc = np.where(d > 2.0**600, 2.0**-700, np.where(d < 2.0**-300, 2.0**600, 1.0))
    ns = n * sc
    ds = d * sc
    num = ns - c * ds  # exact: Sterbenz's lemma holds on each sub-interval
    den, den_lo = _two_sum(ds, c * ns)
    u = num / den
    # u + u_lo = num / (den + den_lo) to about 2**-104 relative; num - u den is exact in one fma
    u_lo = fma(-u, den_lo, fma(-u, den, num)) / den
    # a quotient below 2**-27 is its own arctangent to 0.08 ulp; there the scaled numerator may
    # have lost bits to underflow, so take the unscaled quotient and no remainder
    tiny = q0 < 2.0**-27
    u = np.where(tiny, q0, u)
    u_lo = np.where(tiny, 0.0, u_lo)

    z = u * u
    w = z * z
    s1 = z * fma(w, fma(w, fma(w, fma(w, fma(w, _T10, _T8), _T6), _T4), _T2), _T0)
    s2 = w * fma(w, fma(w, fma(w, fma(w, _T9, _T7), _T5), _T3), _T1)
    # atan(u + u_lo) - u = u_lo / (1 + z) - u (s1 + s2); the first term to 3 terms of its series
    tail = fma(-u, s1 + s2, u_lo * fma(-z, 1.0 - z, 1.0))

    # angle = A + sigma * (atan(c) + atan(u)); A, sigma from the octant (x < 0 includes -0)
    xneg = np.copysign(1.0, x) < 0.0
    sigma = np.where(swap == xneg, 1.0, -1.0)
    a_hi = np.where(swap, _PIO2_HI, np.where(xneg, _PI_HI, 0.0))
    a_lo = np.where(swap, _PIO2_LO, np.where(xneg, _PI_LO, 0.0))
    c_hi = np.where(c == 0.0, 0.0, np.where(c == 0.5, _ATAN_HALF_HI, _PIO4_HI))
    c_lo = np.where(c == 0.0, 0.0, np.where(c == 0.5, _ATAN_HALF_LO, _PIO4_LO))
    k_hi, k_e = _two_sum(a_hi, sigma * c_hi)
    k_lo = k_e + (a_lo + sigma * c_lo)
    t_hi, t_e = _two_sum(k_hi, sigma * u)
    angle = t_hi + (k_lo + t_e + sigma * tail)
    return np.where(isnan, np.nan, np.copysign(angle, y))
