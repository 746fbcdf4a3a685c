"""What is measured, once (docs/semantics.md#metrics): mergeable per-scheme statistics.

One module per concern: :mod:`.booking` (what the kernels compile: the per-path bookings),
:mod:`.accumulators` (:class:`PathAccumulators`), :mod:`.scheme_stats` (:class:`SchemeStats`: how
chunks reduce and merge, and which paths each statistic counts), :mod:`.stability` (the stability
settings and counts) and :mod:`.exact` (the exact fixed-point sums); every name is importable from
this package.
"""

from vnsim.metrics.accumulators import INTERVAL_EDGES, PathAccumulators
from vnsim.metrics.booking import (
    BIN_EPS,
    RATE_BIN,
    book_link,
    book_norm,
    book_norm_at,
    book_transmission,
    interval_bin,
    weighted_norm,
)
from vnsim.metrics.exact import (
    FIXED_BITS,
    exact_moments,
    exact_sum,
    from_fixed,
)
from vnsim.metrics.scheme_stats import SchemeStats
from vnsim.metrics.stability import (
    STABILITY_STEP,
    STABILITY_TAU_FRACTIONS,
    StabilitySetup,
    StabilitySpec,
    stability_counts,
    stability_setup,
)
from vnsim.stats import wilson_interval

__all__ = [
    "BIN_EPS",
    "FIXED_BITS",
    "INTERVAL_EDGES",
    "RATE_BIN",
    "STABILITY_STEP",
    "STABILITY_TAU_FRACTIONS",
    "PathAccumulators",
    "SchemeStats",
    "StabilitySetup",
    "StabilitySpec",
    "book_link",
    "book_norm",
    "book_norm_at",
    "book_transmission",
    "exact_moments",
    "exact_sum",
    "from_fixed",
    "interval_bin",
    "stability_counts",
    "stability_setup",
    "weighted_norm",
    "wilson_interval",
]
