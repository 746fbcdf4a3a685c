"""What a trigger may read besides ``e`` and ``x̄``: the link state's layout and the encoder's observation.

The engine keeps one float array per link of a path, the *link state* ``lk`` (box, last and next
transmission, chain, ACK history), whose slots are the ``LK_*`` indices below, and fills the
observation ``ob`` (:func:`vnsim.engine.semantics.observe`, the role ``encoder_observe``). This
module says what they are, so that a trigger (the learned policy, a plugin's ``decide``), a policy
file and the Gymnasium environment name them the same way without importing the engine.
"""

from __future__ import annotations

import numpy as np

#: the ACK history in the observation: the ``R`` of the last ``R_HIST`` transmissions
R_HIST = 4
#: slots of a link's state ``lk``: the box half-width ``U(t_k^+)``, the last and the next transmission
#: times, the transmission count, the channel state ``(L, α)`` at the last transmission, the chain's state
#: (1 good), the time spent outside the antenna range
LK_U, LK_TLAST, LK_TNEXT, LK_K, LK_LP, LK_AP, LK_G, LK_LOST = range(8)
#: the ACK history: ``lk[LK_R + r]`` is the ``R`` of the ``(r+1)``-th latest transmission (``r < R_HIST``;
#: 0 before there was one)
LK_R = 8
#: slots of a link's state
LK_N = LK_R + R_HIST
#: features besides the link's ``e`` and ``x̄`` components: ``τ``, ``U``, the ACK history, ``(L, α)``
N_OBS_BASE = 4 + R_HIST


def observation_names(model, l: int = 0) -> list[str]:
    """The names of :func:`vnsim.engine.semantics.observe`'s features on link ``l`` of ``model`` (what a policy file lists)."""
    off = np.asarray(model.link_tx())
    tx = list(model.tx_names)[int(off[l]):int(off[l + 1])]
    xbar = [model.output_names[int(i)] for i in np.asarray(model.link_xbar()).reshape(int(model.n_links), -1)[l]]
    return (["tau", "U"] + [f"R{r + 1}" for r in range(R_HIST)] + [f"e_{n}" for n in tx] + ["chan_L", "chan_alpha"]
            + [f"xbar_{n}" for n in xbar])
