"""Gymnasium environments of the encoder's decision (docs/learned.md), registered on import:

* ``vnsim/Trigger-v0``: :class:`TriggerEnv`, ``Discrete(2)`` (transmit at this grid point or not);
  ``gymnasium.make_vec("vnsim/Trigger-v0", num_envs=N)`` gives :class:`TriggerVectorEnv`;
* ``vnsim/TriggerInterval-v0``: :class:`TriggerIntervalEnv`, a ``Box`` action (the next interval).

Both take ``scenario=`` (default ``"paper/states"``) and ``reward=`` (:class:`Reward`). Needs the
``learn`` extra: ``pip install 'vnsim[learn]'``. From a fresh interpreter,
``gymnasium.make("vnsim.gym:vnsim/Trigger-v0")`` imports this module first (Gymnasium >= 1.0 has no
entry-point plugins: docs/learned.md#making-the-environment).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover (the extra is in the test extra)
    raise ImportError("vnsim.gym needs gymnasium: pip install 'vnsim[learn]'") from exc

from vnsim.gym.env import Agent, Reward, TriggerEnv, TriggerIntervalEnv, TriggerVectorEnv

ENV_ID = "vnsim/Trigger-v0"
INTERVAL_ENV_ID = "vnsim/TriggerInterval-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="vnsim.gym.env:TriggerEnv",
                       vector_entry_point="vnsim.gym.env:TriggerVectorEnv")
if INTERVAL_ENV_ID not in gymnasium.registry:
    gymnasium.register(id=INTERVAL_ENV_ID, entry_point="vnsim.gym.env:TriggerIntervalEnv")

__all__ = ["Agent", "ENV_ID", "INTERVAL_ENV_ID", "Reward", "TriggerEnv", "TriggerIntervalEnv", "TriggerVectorEnv"]
