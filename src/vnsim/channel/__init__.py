"""Fading channels (docs/semantics.md#channel)."""

from vnsim.channel.base import Channel, expected_resolution, in_antenna_range, in_fade, received_packets
from vnsim.channel.gilbert_elliott import GilbertElliott, channel_ratio, n_step_good, stationary_good, transition_probs
from vnsim.channel.ideal import Ideal
from vnsim.channel.outage import IIDOutage, reception_probability
from vnsim.channel.sdebb import SDEBB, G_from_h_gamma

#: the package's channel classes, in the order of their kinds in the compiled engine's one kernel
SHIPPED = (GilbertElliott, IIDOutage, Ideal)

__all__ = [
    "SHIPPED", "Channel", "GilbertElliott", "IIDOutage", "Ideal", "SDEBB", "G_from_h_gamma", "channel_ratio",
    "expected_resolution", "in_antenna_range", "in_fade", "n_step_good", "received_packets",
    "reception_probability", "stationary_good", "transition_probs",
]
