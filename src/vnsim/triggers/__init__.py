"""Event generators (docs/semantics.md#triggers): self-triggered (TI), event-triggered, periodic."""

from vnsim.triggers.base import TriggerMath
from vnsim.triggers.event_triggered import EventTriggered, event_condition
from vnsim.triggers.periodic import Periodic
from vnsim.triggers.self_triggered import SelfTriggered, transmission_interval

Trigger = SelfTriggered | EventTriggered | Periodic

__all__ = ["EventTriggered", "Periodic", "SelfTriggered", "Trigger", "TriggerMath", "event_condition", "transmission_interval"]
