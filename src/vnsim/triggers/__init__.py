"""Event generators (docs/semantics.md#triggers): self-triggered (TI), event-triggered, periodic, learned policy."""

from vnsim.triggers.base import Trigger, TriggerMath
from vnsim.triggers.event_triggered import EventTriggered, event_condition
from vnsim.triggers.periodic import Periodic
from vnsim.triggers.policy import Policy
from vnsim.triggers.self_triggered import SelfTriggered, transmission_interval

#: the trigger classes the compiled engine's one kernel runs, in the order of their kinds: the package's
#: but the learned policy, whose grid test inlined into every kernel cost 3.5-4 s of a 17 s cold compile
#: (a policy study compiles a kernel of its own, as a plugin's trigger does)
SHIPPED = (SelfTriggered, EventTriggered, Periodic)

__all__ = ["SHIPPED", "EventTriggered", "Periodic", "Policy", "SelfTriggered", "Trigger", "TriggerMath", "event_condition",
           "transmission_interval"]
