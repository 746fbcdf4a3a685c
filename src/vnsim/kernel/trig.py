"""vnsim's own sin, cos, sincos and arctan2: branch-free, table-free float64.

Every function here is plain IEEE arithmetic (``+ - * /``), comparisons, ``np.where``,
``np.abs``, ``np.floor`` and ``np.copysign``: no branch on a value, no table indexed by
a computed value, no call of the C library, no fused multiply-add. So

* every SIMD lane runs the same instructions (a numba loop over an array vectorises
  into packed AVX2 code), and
* NumPy on arrays, NumPy or Python on scalars and numba-compiled code (scalar or
  vectorised) do the same operations in the same order on the same values: their
  results agree to the bit, on any machine with IEEE double arithmetic in
  round-to-nearest, whatever its libm.

Methods (see ``docs/elementary.md`` for the measured accuracy):

* ``sin``/``cos``/``sincos``: Cody--Waite reduction ``x = k*pi/2 + r`` with ``pi/2``
  split into three 31-bit parts and a 53-bit tail (``k*part`` is exact for
  ``|k| <= 2**22``) and the reduced argument carried as a double-double ``(hi, lo)``;
  then the minimax polynomials of fdlibm's ``__kernel_sin``/``__kernel_cos``
  (FreeBSD's branch-free versions; the coefficients are the published numbers) on
  ``|r| <= pi/4``, both evaluated, the quadrant picked with ``np.where``. At most
  1 ulp for ``|x| <= 2**21 * pi`` (:data:`SIN_COS_EXACT_DOMAIN`); beyond it the value
  stays finite and in ``[-1, 1]`` (the reduction loses accuracy: see the docs).
* ``arctan2``: ``|y|, |x|`` ordered into ``n <= d``; ``atan(n/d)`` on ``[0, 1]`` by
  fdlibm's three sub-intervals ``atan(c) + atan((n - c d)/(d + c n))`` with
  ``c`` in ``{0, 1/2, 1}``, the quotient carried as a double-double (an exact product
  by Dekker's splitting gives its remainder), fdlibm's ``atan`` polynomial on the
  reduced argument, then ``pi/2 -``, ``pi -`` and the sign of ``y`` in double-double.
  At most 1 ulp everywhere, C99 Annex F special values.

Non-finite inputs are replaced by safe substitutes before any arithmetic, and the
answer is selected afterwards, so NumPy never warns (overflow, invalid) for any input.
"""

from __future__ import annotations

import numpy as np

#: |x| up to which sin and cos are within 1 ulp (k = rint(x * 2/pi) <= 2**22: every k*part exact)
SIN_COS_EXACT_DOMAIN = 2.0**21 * 3.141592653589793

# pi/2 = _PIO2_1 + _PIO2_2 + _PIO2_3 + _PIO2_4 to about 2**-160; the first three have 31
# significant bits, so k * _PIO2_i is exact for |k| <= 2**22 (computed with mpmath, see the docs)
_PIO2_1 = 1.5707963267341256  # 0x1.921fb544p+0
_PIO2_2 = 6.077100509014471e-11  # 0x1.0b4611a8p-34
_PIO2_3 = -2.5082788063426444e-20  # -0x1.d9cceba4p-66
_PIO2_4 = 8.4784276603689e-32  # 0x1.b839a252049c1p-104
_TWO_OVER_PI = 0.6366197723675814
# (t + _RINT) - _RINT rounds t to the nearest integer (ties to even) for |t| < 2**51
_RINT = 6755399441055744.0  # 1.5 * 2**52
# a reduced argument beyond this can only come from |x| far outside the domain (the exact
# reduction stays below pi/4 + 2**-30): it is clamped so the polynomials stay bounded
_R_CLAMP = 0.79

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

# Veltkamp's splitting constant 2**27 + 1: a = hi + lo with 26-bit halves, so products of halves are exact
_SPLIT = 134217729.0


def _two_sum(a, b):
    """``(s, e)`` with ``s = fl(a + b)`` and ``s + e = a + b`` exactly (Knuth; any magnitudes)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _two_prod(a, b):
    """``(p, e)`` with ``p = fl(a * b)`` and ``p + e = a * b`` exactly (Dekker, no FMA).

    Needs ``|a|, |b| < 2**996`` (the split must not overflow) and no underflow in the
    products of the halves.
    """
    p = a * b
    ta = _SPLIT * a
    ah = ta - (ta - a)
    al = a - ah
    tb = _SPLIT * b
    bh = tb - (tb - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _reduce_pio2(x):
    """``(hi, lo, k)`` with ``x = k*pi/2 + hi + lo``, ``|hi + lo| <~ pi/4``, for finite ``x``.

    Exact to about 2**-120 absolute for ``|k| <= 2**22``: ``x - k*_PIO2_1`` is exact (the
    product has at most 53 bits, the difference by Sterbenz's lemma), the next two
    subtractions keep their rounding errors (two-sum), the tail term only needs a
    relative 2**-53. Far outside that domain ``hi`` is clamped to ``±_R_CLAMP``.
    """
    k = (x * _TWO_OVER_PI + _RINT) - _RINT
    r1 = x - k * _PIO2_1
    s1, e1 = _two_sum(r1, -(k * _PIO2_2))
    s2, e2 = _two_sum(s1, -(k * _PIO2_3))
    lo = (e1 + e2) - k * _PIO2_4
    hi = s2 + lo
    lo = lo - (hi - s2)  # |s2| >= |lo|: the fast two-sum is exact
    big = np.abs(hi) > _R_CLAMP
    hi = np.where(big, np.where(hi > 0.0, _R_CLAMP, -_R_CLAMP), hi)
    lo = np.where(big, 0.0, lo)
    return hi, lo, k


def _kernel_sin(x, y):
    """``sin(x + y)`` for ``|x| <= pi/4``, ``|y|`` below half an ulp of ``x`` (fdlibm's form)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


def _kernel_cos(x, y):
    """``cos(x + y)`` for ``|x| <= pi/4``, ``|y|`` below half an ulp of ``x`` (FreeBSD's branch-free form)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    # 1 - hz rounds; ((1 - w) - hz) is that rounding error, added back with the small terms
    return w + (((1.0 - w) - hz) + (z * r - x * y))


def sincos(x):
    """Sine and cosine of ``x`` (radians) from one shared range reduction.

    Parameters
    ----------
    x : float or ndarray of float64
        Angle in radians.

    Returns
    -------
    (s, c) : tuple
        ``sin(x)`` and ``cos(x)``, each within 1 ulp for ``|x| <= 2**21 * pi``; finite and
        in ``[-1, 1]`` for every finite ``x``; ``sin(±0) = ±0``, ``cos(±0) = 1``;
        ``nan`` for ``±inf`` and ``nan``.
    """
    finite = np.abs(x) < np.inf
    xs = np.where(finite, x, 0.0)  # inf - inf in the reduction would warn: reduce 0 instead
    hi, lo, k = _reduce_pio2(xs)
    s = _kernel_sin(hi, lo)
    c = _kernel_cos(hi, lo)
    # quadrant k mod 4 in float arithmetic (exact for every integer-valued k)
    q = k - 4.0 * np.floor(k * 0.25)
    odd = (q - 2.0 * np.floor(q * 0.5)) == 1.0
    sv = np.where(odd, c, s)
    sv = np.where(q >= 2.0, -sv, sv)  # quadrants 2, 3: -sin r, -cos r
    cv = np.where(odd, s, c)
    cv = np.where(np.abs(q - 1.5) < 1.0, -cv, cv)  # quadrants 1, 2: -sin r, -cos r
    sv = np.where(x == 0.0, x, sv)  # the reduction turns -0 into +0; sin(-0) = -0
    return np.where(finite, sv, np.nan), np.where(finite, cv, np.nan)


def sin(x):
    """Sine of ``x`` (radians): within 1 ulp for ``|x| <= 2**21 * pi``; see :func:`sincos`."""
    s, c = sincos(x)
    return s


def cos(x):
    """Cosine of ``x`` (radians): within 1 ulp for ``|x| <= 2**21 * pi``; see :func:`sincos`."""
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
    # scale by a power of two (exact) so that Dekker's split neither overflows nor underflows
    sc = np.where(d > 2.0**600, 2.0**-700, np.where(d < 2.0**-300, 2.0**600, 1.0))
    ns = n * sc
    ds = d * sc
    num = ns - c * ds  # exact: Sterbenz's lemma holds on each sub-interval
    den, den_lo = _two_sum(ds, c * ns)
    u = num / den
    p, pe = _two_prod(u, den)
    # u + u_lo = num / (den + den_lo) to about 2**-104 relative
    u_lo = (((num - p) - pe) - u * den_lo) / den
    # a quotient below 2**-27 is its own arctangent to 0.08 ulp; there the scaled numerator may
    # have lost bits to underflow, so take the unscaled quotient and no remainder
    tiny = q0 < 2.0**-27
    u = np.where(tiny, q0, u)
    u_lo = np.where(tiny, 0.0, u_lo)

    z = u * u
    w = z * z
    s1 = z * (_T0 + w * (_T2 + w * (_T4 + w * (_T6 + w * (_T8 + w * _T10)))))
    s2 = w * (_T1 + w * (_T3 + w * (_T5 + w * (_T7 + w * _T9))))
    # atan(u + u_lo) - u = u_lo / (1 + z) - u (s1 + s2); the first term to 3 terms of its series
    tail = u_lo * (1.0 - z * (1.0 - z)) - u * (s1 + s2)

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
