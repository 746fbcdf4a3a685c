"""One scheme's sampled run of the robot experiment (:class:`RobotRun`), what the summary and plots read."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class RobotRun:
    """Sampled trajectories of one scheme (row ``k`` is ``t = k·sample``; SI units).

    ``leader``/``follower``: ``(x, y, θ)`` of each axle midpoint; ``L, alpha, phi`` from
    :func:`relative_pose` (true); ``alpha_meas``, ``L_meas``: what the sensors report; ``alpha_hat`` and ``U`` after the decoder's jump at that
    sample; ``cmd_leader``/``cmd_follower``: limited ``(v, ω)`` commands sent at the
    sample; ``v1w1``: the leader's measured ``(v1, ω1)``; ``tx``: transmitted at the
    sample; ``R``: packets usable (``-1`` if no transmission).
    """

    scheme: str
    t: np.ndarray
    leader: np.ndarray
    follower: np.ndarray
    L: np.ndarray
    alpha: np.ndarray
    alpha_meas: np.ndarray
    L_meas: np.ndarray
    phi: np.ndarray
    alpha_hat: np.ndarray
    U: np.ndarray
    cmd_leader: np.ndarray
    cmd_follower: np.ndarray
    v1w1: np.ndarray
    tx: np.ndarray
    R: np.ndarray
    saturations: int = 0
    outside_omega: int = 0
    M_needed: np.ndarray | None = None

    @property
    def tx_times(self) -> np.ndarray:
        return self.t[self.tx]

    def arrays(self) -> dict[str, np.ndarray]:
        """All arrays by name (for determinism checks and export)."""
        return {k: v for k, v in asdict(self).items() if isinstance(v, np.ndarray)}
