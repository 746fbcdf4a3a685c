"""Vehicle models (docs/semantics.md#vehicle-dynamics)."""

from vnsim.dynamics.alpha_l import AlphaL, AlphaLFormation
from vnsim.dynamics.base import ErrorBound, VehicleModel
from vnsim.dynamics.linear import Linear
from vnsim.dynamics.unicycles import TwoUnicycles

__all__ = ["AlphaL", "AlphaLFormation", "ErrorBound", "Linear", "TwoUnicycles", "VehicleModel"]
