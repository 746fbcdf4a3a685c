"""Counter-based random draws: every draw is a pure function of (seed, path, stream, counter).

The semantics (docs/semantics.md#randomness) require that a path's result does not depend on how paths are
chunked, ordered or spread over workers. A stateful generator per path
(``numpy.random.Generator``) would satisfy that but costs a Python object per
path and cannot be called from a numba kernel. We therefore hash the tuple
``(seed, path, stream, counter)`` with the SplitMix64 finaliser (Steele, Lea &
Flood 2014, the output function of ``SplitMix64``), which passes BigCrush when
applied to a counter. The same few lines compile under numba (the fast engine
calls exactly these functions), so both engines see the same draws.

Streams
-------
``STREAM_INIT``     initial Gilbert-Elliott state (counter 0).
``STREAM_CHANNEL``  per transmission k: counter ``k * (Rbar + 1) + j``,
                    j = 0 for the evolution over the gap, j = 1..Rbar per packet.
``STREAM_NOISE``    disturbance: counter ``i * n_w + c`` for grid step i, component c.

A path with several links (a platoon) draws link ``ℓ``'s channel from stream
:func:`link_stream` ``(ℓ) = STREAM_CHANNEL + 16 ℓ`` (link 0 keeps ``STREAM_CHANNEL``, so
one link draws what it always drew; the stride leaves room for new streams below 16)
and its initial chain state from ``STREAM_INIT`` with counter ``ℓ``.
"""

from __future__ import annotations

import numpy as np

STREAM_INIT = 0
STREAM_CHANNEL = 1
STREAM_NOISE = 2
#: streams between two links' channel streams (module docstring)
LINK_STRIDE = 16


def link_stream(l):
    """The channel stream of link ``l`` (``STREAM_CHANNEL`` for link 0)."""
    return STREAM_CHANNEL + LINK_STRIDE * l

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53


def mix64(z):
    """SplitMix64 finaliser: a bijective avalanche of a 64-bit word (wraps mod 2**64)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def key(seed, path, stream):
    """Hash ``(seed, path, stream)`` into one 64-bit key (arrays broadcast)."""
    h = mix64(np.asarray(seed, dtype=np.uint64) + _GOLDEN)
    h = mix64(h ^ np.asarray(path, dtype=np.uint64))
    return mix64(h ^ (np.asarray(stream, dtype=np.uint64) + _GOLDEN))


def uniform(seed, path, stream, counter):
    """Uniform draw in [0, 1) as a pure function of its four integer arguments.

    Parameters
    ----------
    seed, path, stream, counter : int or integer arrays (broadcast together)

    Returns
    -------
    float or ndarray of float64, 53 random bits each.
    """
    with np.errstate(over="ignore"):  # uint64 arithmetic wraps mod 2**64 by design
        k = key(seed, path, stream)
        z = mix64(k + (np.asarray(counter, dtype=np.uint64) + np.uint64(1)) * _GOLDEN)
    return (z >> _S11).astype(np.float64) * _INV53


def key_scalar(seed, path, stream):
    """Scalar core of :func:`key` for compiled code (numba): the same operations, same values."""
    h = mix64(np.uint64(seed) + _GOLDEN)
    h = mix64(h ^ np.uint64(path))
    return mix64(h ^ (np.uint64(stream) + _GOLDEN))


def uniform_keyed(k, counter):
    """Scalar core of :func:`uniform` given the path's stream key ``k = key_scalar(seed, path, stream)``.

    ``np.errstate`` does not compile under numba; numba's ``uint64`` arithmetic
    wraps mod 2**64 without it. Called from Python, wrap it in
    ``np.errstate(over="ignore")`` (NumPy warns on scalar overflow).
    """
    # np.uint64(k): numba types a key passed from Python as int64, and int64 + uint64 is float64
    z = mix64(np.uint64(k) + (np.uint64(counter) + np.uint64(1)) * _GOLDEN)
    return np.float64(z >> _S11) * _INV53


def uniform_scalar(seed, path, stream, counter):
    """Scalar :func:`uniform` for compiled code: ``uniform_keyed(key_scalar(seed, path, stream), counter)``."""
    return uniform_keyed(key_scalar(seed, path, stream), counter)
