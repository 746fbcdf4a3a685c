"""Exact sums over paths: floats as fixed-point integers, so that a statistic does not depend on how
the paths were chunked or merged (docs/semantics.md#one-path)."""

from __future__ import annotations

import numpy as np

#: Sums over paths are kept exactly, as integers in units of 2**-FIXED_BITS, so that the
#: result does not depend on how paths were chunked or merged (docs/semantics.md#one-path); per-path values
#: are rounded to that grid (2**-60 ≈ 9e-19), far below any reported digit.
FIXED_BITS = 60


#: Above this magnitude ``v * 2**FIXED_BITS`` overflows a float; such floats are whole numbers.
_FIXED_BIG = 2.0 ** (1023 - FIXED_BITS)


def _to_fixed(v: float) -> int:
    if abs(v) < _FIXED_BIG:
        return int(round(v * 2.0**FIXED_BITS))  # exact scaling by a power of two, then round
    if not np.isfinite(v):
        raise ValueError(f"exact_sum: non-finite value {v}")
    return int(v) << FIXED_BITS  # a float this large is an integer: exact


def exact_sum(values) -> int:
    """Order-independent sum of finite floats as a fixed-point integer (see ``FIXED_BITS``).

    Exact for every finite float, however large; a non-finite value raises
    ``ValueError`` (:meth:`SchemeStats.from_paths` fails such paths first).
    """
    return sum(_to_fixed(float(v)) for v in np.ravel(values))


def from_fixed(total) -> float:
    """Float value of a fixed-point sum (or a tuple of them, returned as an array); ±inf beyond the float range."""
    if isinstance(total, tuple):
        return np.array([from_fixed(t) for t in total])
    try:
        return total / 2**FIXED_BITS  # int / int: correctly rounded
    except OverflowError:
        return float("inf") if total > 0 else float("-inf")


#: Limb width (bits) of :func:`exact_moments`: limb products stay below 2**48, so int64
#: sums of up to 2**15 rows cannot overflow (three limbs hold any norm below 4096).
_LIMB = 24
_LIMB_ROWS = 1 << 15


def _limbs(k):
    """Non-negative whole-number floats ``k`` as int64 limbs: ``k = Σ_a d_a 2**(_LIMB a)`` (exact)."""
    out = []
    while True:
        hi = np.floor(k * 2.0**-_LIMB)  # scaling by a power of two is exact
        out.append((k - hi * 2.0**_LIMB).astype(np.int64))  # the low bits: representable, so exact
        if not hi.any():
            return out
        k = hi


def exact_moments(values):
    """Per column of ``values`` (rows = paths), exact ``Σ k`` and ``Σ k²`` with ``k = round(v · 2**FIXED_BITS)``.

    Vectorised fixed point (the same ``k`` as :func:`exact_sum`), so the sums are
    Python ints that merge exactly in any order; ``Σ k²`` is in units of
    ``2**(-2 FIXED_BITS)``. Values must be finite and >= 0 (norms).
    """
    v = np.asarray(values, dtype=np.float64)
    K = v.shape[1]
    if v.size and not (np.all(np.isfinite(v)) and v.min() >= 0 and v.max() < 2.0 ** (1023 - FIXED_BITS)):
        raise ValueError("exact_moments: values must be finite, >= 0 and below 2**963")
    s1, s2 = [0] * K, [0] * K
    for r0 in range(0, v.shape[0], _LIMB_ROWS):
        d = _limbs(np.round(v[r0:r0 + _LIMB_ROWS] * 2.0**FIXED_BITS))
        for a in range(len(d)):
            for c, x in enumerate(d[a].sum(axis=0).tolist()):
                s1[c] += x << (_LIMB * a)
            for b in range(a, len(d)):
                f = 1 if a == b else 2
                for c, x in enumerate((d[a] * d[b]).sum(axis=0).tolist()):
                    s2[c] += (x * f) << (_LIMB * (a + b))
    return tuple(s1), tuple(s2)
