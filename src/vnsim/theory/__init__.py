"""Design-side quantities (docs/semantics.md#theory): G, Ω_x, T(x), the Zeno bound, the SD-EBB check.

Every function takes the same blocks the engine runs, so a design computed
here is the design simulated there.
"""

from vnsim.theory.design import (
    SDEBBCheck,
    calibrate_c,
    check_sdebb,
    exact_G,
    in_omega,
    interval_at,
    zeno_bound,
)

__all__ = ["SDEBBCheck", "calibrate_c", "check_sdebb", "exact_G", "in_omega", "interval_at", "zeno_bound"]
