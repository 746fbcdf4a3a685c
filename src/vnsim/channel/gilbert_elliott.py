"""State-dependent Gilbert–Elliott channel (paper sec. "Simulation and Experimental Results").

Two states, good (packet received) and bad (lost). With ``r = L / (p cos α)``:
``p12 = 0.08 sqrt(π r / 2)`` (good→bad) and
``p21 = 0.08 sqrt(π/2) sqrt(r) / (e^{0.25 r} − 1)`` (bad→good), clipped to [0, 1].
The chain starts from its stationary law at ``x(0)``, takes one step before
each packet, and between transmissions evolves ``⌊gap / slot⌋`` slots with
the probabilities of the state at the start of the gap, by the closed-form
n-step transition (docs/semantics.md#channel, decision 8.4). Outside the antenna range the
probabilities are undefined; the chain is then frozen (no step), which is our
decision where the paper is silent (docs/decisions.md#channel-slots).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vnsim.kernel.lanes import stack_empty
from vnsim.channel.base import (MAX_PACKETS, C_COUNT, C_POWER, C_SLOT, Channel, ChannelMath, in_antenna_range, nothing_law,
                                prefix_law)


def channel_ratio(L, alpha, power):
    """``r = L / (p cos α)``; returns ``inf`` outside the antenna range instead of NaN."""
    ok = in_antenna_range(alpha)
    cos = np.where(ok, np.cos(alpha), 1.0)
    return np.where(ok, L / (power * cos), np.inf)


def transition_probs(L, alpha, power):
    """``(p12, p21)`` of the chain at state ``(L, α)``, each clipped to [0, 1].

    Outside the antenna range returns ``(1, 0)`` (a bad, absorbing chain);
    callers freeze the chain there instead of using these values.
    """
    r = channel_ratio(L, alpha, power)
    finite = np.isfinite(r) & (r > 0)
    rs = np.where(finite, r, 1.0)
    p12 = 0.08 * np.sqrt(np.pi * rs / 2.0)
    # sqrt(r) / (e^{r/4} − 1) written as sqrt(r) e^{−r/4} / (1 − e^{−r/4}): no overflow for large r
    p21 = 0.08 * np.sqrt(np.pi / 2.0) * np.sqrt(rs) * np.exp(-0.25 * rs) / -np.expm1(-0.25 * rs)
    p12 = np.where(finite, np.clip(p12, 0.0, 1.0), np.where(r <= 0, 0.0, 1.0))
    p21 = np.where(finite, np.clip(p21, 0.0, 1.0), np.where(r <= 0, 1.0, 0.0))
    return p12, p21


def stationary_good(p12, p21):
    """Stationary probability of the good state, ``π_G = p21 / (p12 + p21)`` (1 if both are 0)."""
    s = p12 + p21
    return np.where(s > 0, p21 / np.where(s > 0, s, 1.0), 1.0)


def n_step_good(good, p12, p21, n):
    """Probability of being good after ``n`` steps, closed form of the 2-state chain.

    ``P^n`` has eigenvalues 1 and ``λ = 1 − p12 − p21``:
    ``P(G | G) = π_G + (1 − π_G) λ^n`` and ``P(G | B) = π_G (1 − λ^n)``.
    """
    pi = stationary_good(p12, p21)
    lam_n = np.power(1.0 - p12 - p21, n)
    return np.where(good, pi + (1.0 - pi) * lam_n, pi * (1.0 - lam_n))


#: counts 0..R̄ of :func:`count_law`'s work array, at most (a compile-time length)
_COUNTS = MAX_PACKETS + 1


def count_law(pi_g, p12, p21, packets, out):
    """Law of ``Σ X_j`` over ``R̄`` chain steps from the stationary law (forward recursion).

    ``good[c]`` (``bad[c]``) is the probability of being good (bad) having received
    ``c`` packets so far; the first step from stationarity stays stationary. ``good`` lives in
    ``out``; each step updates both in place from the top count down (count ``c`` reads only
    ``c`` and ``c − 1``), so no array is allocated (``bad`` is a stack array in compiled code).
    """
    bad = stack_empty(_COUNTS)
    for c in range(packets + 1):
        out[c] = 0.0
        bad[c] = 0.0
    out[1] = pi_g * (1.0 - p12) + (1.0 - pi_g) * p21
    bad[0] = pi_g * p12 + (1.0 - pi_g) * (1.0 - p21)
    for _ in range(packets - 1):
        for c in range(packets, 0, -1):
            b = out[c] * p12 + bad[c] * (1.0 - p21)
            out[c] = out[c - 1] * (1.0 - p12) + bad[c - 1] * p21
            bad[c] = b
        bad[0] = out[0] * p12 + bad[0] * (1.0 - p21)
        out[0] = 0.0
    for c in range(packets + 1):
        out[c] = out[c] + bad[c]


def ge_init(L, alpha, u, cp):
    """``ChannelMath.init``: the stationary law at ``x(0)``; bad outside the antenna range."""
    p12, p21 = transition_probs(L, alpha, cp[C_POWER])
    return (u < stationary_good(p12, p21)) and in_antenna_range(alpha)


def ge_packets(L, alpha, L_prev, alpha_prev, gap, g, u, cp, X):
    """``ChannelMath.packets``: ``⌊gap/slot⌋`` slots with the chain of the gap's start, then one step per packet.

    The chain is frozen outside the antenna range (module docstring); ``slot < 0`` is
    ``slot = "none"`` (frozen between transmissions).
    """
    slot = cp[C_SLOT]
    n = 0
    if slot > 0.0 and in_antenna_range(alpha_prev):
        n = int(np.floor(gap / slot + 1e-9))
    if n > 0:
        q12, q21 = transition_probs(L_prev, alpha_prev, cp[C_POWER])
        g = u[0] < n_step_good(g, q12, q21, float(n))
    ok = in_antenna_range(alpha)
    p12, p21 = transition_probs(L, alpha, cp[C_POWER])
    for j in range(X.shape[0]):
        p_good = (1.0 - p12) if g else p21
        if ok:
            g = u[j + 1] < p_good
        X[j] = g
    return g


def ge_law(L, alpha, cp, out):
    """``ChannelMath.law``: the chain at stationarity; for ``"prefix"`` ``P(R ≥ j) = π_G (1 − p12)^{j−1}``."""
    packets = out.shape[0] - 1
    if not in_antenna_range(alpha):
        nothing_law(out)
        return
    p12, p21 = transition_probs(L, alpha, cp[C_POWER])
    pi = stationary_good(p12, p21)
    if cp[C_COUNT] != 0.0:
        count_law(pi, p12, p21, packets, out)
    else:
        prefix_law(pi, 1.0 - p12, packets, out)


@dataclass(frozen=True)
class GilbertElliott(Channel):
    """The paper's state-dependent Gilbert–Elliott channel; see the module docstring."""

    math = ChannelMath(init=ge_init, packets=ge_packets, law=ge_law)
