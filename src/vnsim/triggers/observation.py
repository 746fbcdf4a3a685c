"""The encoder's observation: the features a grid-test trigger may read, by name and position.

The engine fills them (:func:`vnsim.engine.semantics.observe`, the role ``encoder_observe``);
this module says what they are, so that a trigger (the learned policy), a policy file and the
Gymnasium environment name them the same way without importing the engine.
"""

from __future__ import annotations

import numpy as np

#: the ACK history in the observation: the ``R`` of the last ``R_HIST`` transmissions
R_HIST = 4
#: features besides the link's ``e`` and ``x̄`` components: ``τ``, ``U``, the ACK history, ``(L, α)``
N_OBS_BASE = 4 + R_HIST


def observation_names(model, l: int = 0) -> list[str]:
    """The names of :func:`vnsim.engine.semantics.observe`'s features on link ``l`` of ``model`` (what a policy file lists)."""
    off = np.asarray(model.link_tx())
    tx = list(model.tx_names)[int(off[l]):int(off[l + 1])]
    xbar = [model.output_names[int(i)] for i in np.asarray(model.link_xbar()).reshape(int(model.n_links), -1)[l]]
    return (["tau", "U"] + [f"R{r + 1}" for r in range(R_HIST)] + [f"e_{n}" for n in tx] + ["chan_L", "chan_alpha"]
            + [f"xbar_{n}" for n in xbar])
