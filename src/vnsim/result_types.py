"""What a simulation returns: :class:`SimulationResult` and :class:`SchemeResult`, and their summaries.

Both are immutable (frozen dataclasses, statistics held in a read-only mapping): a result is
built complete by :func:`vnsim.simulate` or :func:`vnsim.load_result` and never changed after
(an interrupted run's statistics are marked ``partial`` before the result is built).

This module holds the results and what is computed from them (``summary()``, ``to_pandas()``,
the sample records, ``plot()``); :mod:`vnsim.results` is the file I/O on top of it (it writes
and reads the result directory). ``summary()`` here is the document written as ``summary.json``
(docs/semantics.md#user-contract).
"""

from __future__ import annotations

import math
import types
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from vnsim.metrics import INTERVAL_EDGES, SchemeStats
from vnsim.scenario import Scenario


# --- the summary documents ------------------------------------------------------------------------
def clean(v):
    """A JSON-safe copy of ``v``: NaN/inf → None, numpy scalars and arrays → Python values."""
    if isinstance(v, dict):
        return {str(k): clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [clean(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
    if isinstance(v, (np.floating, float)):
        return None if not math.isfinite(float(v)) else float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _display(names, units, values):
    """Map outputs to user-facing keys: radians become degrees with a ``_deg`` suffix."""
    out = {}
    for n, u, v in zip(names, units, values):
        out[f"{n}_deg" if u == "rad" else n] = float(np.degrees(v)) if u == "rad" else float(v)
    return out


def scheme_summary(s: SchemeStats) -> dict:
    """The docs/semantics.md#user-contract summary of one scheme."""
    err, ci = s.tracking_error()
    n = max(s.survivors, 1)
    fmin = s.final_min if s.final_min is not None else [np.nan] * len(s.output_names)
    fmax = s.final_max if s.final_max is not None else [np.nan] * len(s.output_names)
    lo = _display(s.output_names, s.output_units, fmin)
    hi = _display(s.output_names, s.output_units, fmax)
    return clean({
        "kind": s.kind,
        "runs": s.runs,
        "failed_runs": s.failed_runs,
        "survivors": s.survivors,
        "saturations": s.saturations,
        "transmissions_per_run": s.transmissions / n if s.survivors else float("nan"),
        "interval": {
            "min": s.interval_min,
            "mean": s.interval_mean,
            "frac_below_10ms": s.frac_below_10ms,
            "count": s.n_intervals,
            "histogram": {"edges": INTERVAL_EDGES, "counts": s.interval_hist},
        },
        "received_mean": s.received_mean,
        "R_distribution": s.R_counts if s.R_counts is not None else [],
        "tracking_error": _display(s.output_names, s.output_units, err),
        "tracking_error_ci95": _display(s.output_names, s.output_units, ci),
        "final": {k: [lo[k], hi[k]] for k in lo},
        "time_outside_omega": s.time_outside_omega / n,
        "failure_reasons": s.failure_reasons,
        "failure_times": sorted(s.failure_times),
        "stability": _stability_block(s),
        "ci_target": s.ci_target,
        "partial": s.partial,
    })


def _stability_block(s: SchemeStats):
    from vnsim.theory.stability import stability_estimate

    est = stability_estimate(s)
    return None if est is None else est.to_dict()


def with_model_block(scn: Scenario, d: dict, s: SchemeStats) -> dict:
    """A model's own block of a scheme's summary (a platoon's ``"platoon"``:
    :func:`vnsim.dynamics.platoon.platoon_summary`)."""
    from vnsim.dynamics.platoon import Platoon, platoon_summary

    if isinstance(scn.model, Platoon):
        d["platoon"] = clean(platoon_summary(scn.model, s))
    return d


def summary(scn: Scenario, stats: Mapping[str, SchemeStats], engine: str, partial: bool) -> dict:
    """The whole ``summary.json`` document."""
    return {
        "scenario": scn.name,
        "engine": engine,
        "partial": partial,
        "seed": scn.seed,
        "horizon": scn.horizon,
        "dt": scn.dt,
        "schemes": {name: with_model_block(scn, scheme_summary(s), s) for name, s in stats.items()},
    }


def flat_row(doc: dict) -> dict:
    """One scheme's summary as flat scalar columns (see :meth:`SimulationResult.to_pandas`)."""
    row: dict = {}

    def walk(prefix, v):
        if isinstance(v, Mapping):
            for k, x in v.items():
                walk(f"{prefix}_{k}" if prefix else str(k), x)
        elif not isinstance(v, (list, tuple)):
            row[prefix] = float("nan") if v is None else v

    for key, v in doc.items():
        if key == "final":
            for out, (lo, hi) in v.items():
                row[f"final_{out}_min"] = float("nan") if lo is None else lo
                row[f"final_{out}_max"] = float("nan") if hi is None else hi
        elif key == "R_distribution":
            row.update({f"R_{r}": int(c) for r, c in enumerate(v)})
        elif key == "interval":
            walk(key, {k: x for k, x in v.items() if k != "histogram"})
        elif key not in ("failure_times",):
            walk(key, v)
    return row


def _frame_units(columns, model) -> dict:
    """Unit of each column of :meth:`SimulationResult.to_pandas` (``""``: a count, a fraction, none)."""
    outs = {(f"{n}_deg" if u == "rad" else n): ("deg" if u == "rad" else u)
            for n, u in zip(model.output_names, model.output_units)}
    units = {}
    for c in columns:
        unit = ""
        if c in ("interval_min", "interval_mean", "time_outside_omega", "stability_step") or \
                (c.startswith("stability_") and c.endswith("_t")):
            unit = "s"
        else:
            for prefix in ("tracking_error_ci95_", "tracking_error_", "final_"):
                if c.startswith(prefix):
                    key = c[len(prefix):].removesuffix("_min").removesuffix("_max") if prefix == "final_" \
                        else c[len(prefix):]
                    unit = outs.get(key, "")
                    break
        units[c] = unit
    return units


# --- the result types -----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SchemeResult:
    """The results of one scheme (trigger) of a simulation.

    Parameters
    ----------
    name : the trigger's name
    stats : :class:`~vnsim.metrics.SchemeStats`, pooled over runs (SI units, radians)
    scenario : the :class:`~vnsim.scenario.Scenario` it was simulated in
    """

    name: str
    stats: SchemeStats
    scenario: Scenario = field(repr=False)

    def summary(self) -> dict:
        """``summary.json["schemes"][name]`` (with the model's own block: a platoon's ``"platoon"``)."""
        return with_model_block(self.scenario, scheme_summary(self.stats), self.stats)

    @property
    def samples(self):
        """The sample paths' trajectories, a :class:`~vnsim.records.SamplePaths` (``.to_xarray()``)."""
        from vnsim.records import SamplePaths

        return SamplePaths.from_stats(self.stats, model=self.scenario.model)

    @property
    def transmissions(self):
        """The sample paths' transmissions, a :class:`~vnsim.records.Transmissions` (``.to_pandas()``)."""
        from vnsim.records import Transmissions

        return Transmissions.from_stats(self.stats)

    @property
    def stability(self):
        """E1/E2/P1/P2 (paper Definition 1), a :class:`~vnsim.theory.stability.StabilityEstimate`
        (``.to_dict()`` is summary.json's ``"stability"``, ``.to_pandas()`` the curve); ``None``
        where the engine did not measure them."""
        from vnsim.theory.stability import stability_estimate

        return stability_estimate(self.stats)

    def __repr__(self) -> str:
        s = self.stats
        return f"SchemeResult({self.name!r}, runs={s.runs}, failed={s.failed_runs}, partial={s.partial})"


@dataclass(frozen=True, eq=False)
class SimulationResult(Mapping):
    """Every scheme's results, by trigger name (a read-only mapping of :class:`SchemeResult`).

    Parameters
    ----------
    scenario : the :class:`~vnsim.scenario.Scenario` simulated
    stats : :class:`~vnsim.metrics.SchemeStats` by scheme name (kept as a read-only mapping)
    engine : ``"fast"`` or ``"reference"``
    partial : true when interrupted (only whole chunks are kept)
    """

    scenario: Scenario
    stats: Mapping[str, SchemeStats]
    engine: str
    partial: bool = False

    def __post_init__(self):
        # frozen: the fields are set once, here, through object.__setattr__ (the dataclass's own way)
        stats = types.MappingProxyType(dict(self.stats))
        object.__setattr__(self, "stats", stats)
        object.__setattr__(self, "partial", bool(self.partial))
        object.__setattr__(self, "_schemes", types.MappingProxyType(
            {n: SchemeResult(n, s, self.scenario) for n, s in stats.items()}))

    def __reduce__(self):
        # a read-only mapping does not pickle: rebuild from the fields (workers, caches)
        return (type(self), (self.scenario, dict(self.stats), self.engine, self.partial))

    def __getitem__(self, name: str) -> SchemeResult:
        return self._schemes[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._schemes)

    def __len__(self) -> int:
        return len(self._schemes)

    def __repr__(self) -> str:
        return (f"SimulationResult({self.scenario.name!r}, engine={self.engine!r}, partial={self.partial}, "
                f"schemes={list(self._schemes)})")

    def summary(self) -> dict:
        """The document written as ``summary.json``."""
        return summary(self.scenario, self.stats, self.engine, self.partial)

    def to_pandas(self):
        """A :class:`pandas.DataFrame`, one row per scheme (index ``scheme``), flat metric columns.

        The numbers of :meth:`summary` (so angles in degrees, keys ending ``_deg``): nested keys
        joined by ``_`` (``interval_mean``, ``tracking_error_alpha_deg``), final ranges as
        ``final_<output>_min`` / ``_max``, the R distribution as ``R_<r>`` counts; the interval
        histogram and the list of failure times are left to :meth:`summary`.
        """
        import pandas as pd

        rows = {name: flat_row(doc) for name, doc in self.summary()["schemes"].items()}
        df = pd.DataFrame.from_dict(rows, orient="index")
        df.index.name = "scheme"
        df.attrs["units"] = _frame_units(df.columns, self.scenario.model)
        return df

    def plot(self, schemes=None):
        """A :class:`matplotlib.figure.Figure` drawn as the model needs: the ``summary.png`` of
        ``vnsim run --plot`` (:mod:`vnsim.plotting.summary`). α–L, unicycles, linear: per output
        the max/min envelopes over runs with the set-point, the distribution of the intervals T_k
        and transmissions per second over time; a platoon: spacing errors per vehicle, max |e_i|
        against i with CIs and the rate per link. Failed runs are shown up to their failure,
        marked, and do not set the axes.
        """
        from vnsim.plotting.summary import fig_summary

        return fig_summary(dict(self.stats), self.scenario.model, schemes)

    def save(self, out, force: bool = False) -> dict:
        """Write exactly the files ``vnsim run`` writes into ``out`` (created); return the summary.

        The set is written as one transaction (:mod:`vnsim.resultdir`): a directory that already
        holds results is refused (:class:`~vnsim.resultdir.OutDirError`) unless ``force``; a
        write error (:class:`~vnsim.resultdir.ResultWriteError`) leaves ``out`` as it was. The
        manifest records the scenario that ran (:func:`vnsim.config.recorded_config`): a scenario
        whose blocks were replaced after it was built from its config raises
        :class:`~vnsim.config.ConfigError` before anything is written.
        """
        from vnsim.results import save_result

        return save_result(self, out, force=force)
