"""The SD-EBB check of docs/semantics.md#theory on a grid of states (docs/decisions.md#sdebb-does-not-bound).

Does the paper's ``h, γ`` bound its own Gilbert–Elliott channel? Lemma 1 needs
``E[2^{−R}] <= G_sdebb = e^{−hγ}(1 + hγ)``. We compare ``G_sdebb`` with the
exact ``E[2^{−R}]`` of the chain at stationarity (``received = "prefix"`` and
``"count"``) on a grid of ``(L, α)``, and with a Monte Carlo estimate obtained
by running the channel block itself (numpy draws) at a few states.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from vnsim.channel.base import received_packets
from vnsim.stats import sample_ci
from vnsim.theory import check_sdebb, exact_G


def check_grid(sdebb, channel, L_grid, alpha_grid_deg) -> dict:
    """``G_sdebb``, exact ``G`` (prefix and count) and the EBB-inequality check on a grid.

    Arrays have shape ``(len(alpha_grid_deg), len(L_grid))`` (rows = α) so they plot as an image.
    """
    L = np.asarray(L_grid, float)
    A = np.radians(np.asarray(alpha_grid_deg, float))
    LL, AA = np.meshgrid(L, A)
    chk = check_sdebb(sdebb, replace(channel, received="prefix"), LL.ravel(), AA.ravel())
    G_count = exact_G(replace(channel, received="count"), LL, AA)
    shape = LL.shape
    return {
        "L": L, "alpha_deg": np.asarray(alpha_grid_deg, float),
        "G_sdebb": chk.G_sdebb.reshape(shape), "G_prefix": chk.G_exact.reshape(shape), "G_count": G_count,
        "bound_holds": chk.bound_holds.reshape(shape), "ebb_holds": chk.ebb_holds.reshape(shape),
    }


def sampled_G(channel, L, alpha, n: int, seed: int = 0):
    """Monte Carlo ``E[2^{−R}]`` at one state: ``n`` transmissions of the channel block from stationarity.

    Returns ``(mean, (lo, hi))`` with a normal 95% CI.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, int(L * 1000), int(np.degrees(alpha) * 1000) & 0xFFFF]))
    Ls, As = np.full(n, float(L)), np.full(n, float(alpha))
    g = channel.init_state(Ls, As, rng.random(n))
    u = rng.random((n, channel.packets + 1))
    X, _ = channel.packets_received(Ls, As, Ls, As, np.zeros(n), g, u)
    R = received_packets(X, channel.received)
    v = np.exp2(-R.astype(float))
    m, h = sample_ci(v)
    return m, (m - h, m + h)


def check_line(sdebb, channel, alpha_deg: float, L_line, L_sampled, n_samples: int, seed: int = 0) -> dict:
    """``G`` along ``L`` at fixed ``α``: SD-EBB, exact (prefix, count) and sampled (prefix, count) with CIs."""
    a = np.radians(alpha_deg)
    L = np.asarray(L_line, float)
    pre, cnt = replace(channel, received="prefix"), replace(channel, received="count")
    out = {"alpha_deg": float(alpha_deg), "L": L,
           "G_sdebb": sdebb.G(L, np.full_like(L, a)),
           "G_prefix": exact_G(pre, L, np.full_like(L, a)),
           "G_count": exact_G(cnt, L, np.full_like(L, a)),
           "sampled": []}
    for Ls in L_sampled:
        for rule, ch in (("prefix", pre), ("count", cnt)):
            m, ci = sampled_G(ch, Ls, a, n_samples, seed)
            out["sampled"].append({"L": float(Ls), "rule": rule, "mean": m, "ci": ci,
                                   "exact": float(exact_G(ch, Ls, a)), "n": n_samples})
    return out


def check_point(sdebb, channel, L: float, alpha_deg: float) -> dict:
    """The headline numbers at one state (e.g. the set-point (4 m, 20°))."""
    a = np.radians(alpha_deg)
    return {"L": L, "alpha_deg": alpha_deg,
            "G_sdebb": float(sdebb.G(np.array([L]), np.array([a]))[0]),
            "h": float(sdebb.h(np.array([L]), np.array([a]))[0]),
            "gamma": float(sdebb.gamma(np.array([L]), np.array([a]))[0]),
            "G_prefix": float(exact_G(replace(channel, received="prefix"), L, a)),
            "G_count": float(exact_G(replace(channel, received="count"), L, a))}
