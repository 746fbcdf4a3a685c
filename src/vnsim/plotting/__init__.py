"""Figures; they only read results (:class:`vnsim.metrics.SchemeStats` or dicts built from them)."""

from vnsim.plotting.paper import (
    fig_comp_alpha_L,
    fig_distribution_TI_changing_formation,
    fig_distribution_TT,
    fig_min_ave_tracking_error,
    fig_sdebb_check,
    fig_states,
    fig_tradeoff,
)
from vnsim.plotting.style import COLUMN_W, FULL_W, save, scheme_style
from vnsim.plotting.summary import fig_summary

__all__ = ["COLUMN_W", "FULL_W", "fig_comp_alpha_L", "fig_distribution_TI_changing_formation",
           "fig_distribution_TT", "fig_min_ave_tracking_error", "fig_summary", "fig_sdebb_check", "fig_states",
           "fig_tradeoff", "save", "scheme_style"]
