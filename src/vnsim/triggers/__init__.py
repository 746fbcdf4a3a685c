"""Event generators (docs/semantics.md#triggers): self-triggered (TI), event-triggered, periodic, learned policy."""

from vnsim.triggers.base import Trigger, TriggerMath
from vnsim.triggers.event_triggered import EventTriggered, event_condition
from vnsim.triggers.periodic import Periodic
from vnsim.triggers.policy import Policy
from vnsim.triggers.self_triggered import SelfTriggered, transmission_interval

#: the package's trigger classes, in the order of their kinds in the compiled engine's one kernel
SHIPPED = (SelfTriggered, EventTriggered, Periodic, Policy)

__all__ = ["SHIPPED", "EventTriggered", "Periodic", "Policy", "SelfTriggered", "Trigger", "TriggerMath", "event_condition",
           "transmission_interval"]
