"""Event generators (docs/semantics.md#triggers): self-triggered (TI), event-triggered, periodic, learned policy."""

from vnsim.triggers.base import TriggerMath
from vnsim.triggers.event_triggered import EventTriggered, event_condition
from vnsim.triggers.periodic import Periodic
from vnsim.triggers.policy import Policy
from vnsim.triggers.self_triggered import SelfTriggered, transmission_interval

Trigger = SelfTriggered | EventTriggered | Periodic | Policy

__all__ = ["EventTriggered", "Periodic", "Policy", "SelfTriggered", "Trigger", "TriggerMath", "event_condition",
           "transmission_interval"]
