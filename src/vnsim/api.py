"""The library entry points: load a scenario, simulate it, read the results.

::

    import vnsim
    scn = vnsim.load_scenario("paper/states", runs=200,
                              overrides={"vehicle.alphad_deg": 30, "trigger.ET.sigma": 0.2})
    res = vnsim.simulate(scn)            # engine="auto": fast where it runs the scenario
    res.summary()                        # the dict written as summary.json
    res.save("out/")                     # exactly the files `vnsim run` writes

The command line (:mod:`vnsim.cli`) and ``vnsim reproduce`` go through these
functions; the Python API keeps SI units and radians, the files and the
summary show angles in degrees (keys ending ``_deg``) as ``vnsim run`` does.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping
from pathlib import Path

from vnsim.config import (MAX_RUNS, ConfigError, ScenarioConfig, check_limits, did_you_mean, parse_config,
                          read_toml, resolve_scenario)
from vnsim.metrics import SchemeStats
from vnsim.scenario import Scenario

#: Values of ``engine``: ``auto`` picks ``fast`` when it runs every trigger of the scenario.
ENGINES = ("auto", "fast", "reference")


class EngineError(ValueError):
    """The requested engine cannot run this scenario (never a silent fallback)."""


# --- argument checks ------------------------------------------------------------------------------
def _count(name: str, value, low: int = 1, high: int = MAX_RUNS, what: str = "") -> int | None:
    """``value`` if None or a whole number in ``low..high``, else :class:`ConfigError` naming ``name``."""
    if value is None:
        return None
    if isinstance(value, bool) or not hasattr(value, "__index__"):
        raise ConfigError(f"{name}: must be a whole number in {low}..{high:.0e}{what}, got "
                          f"{type(value).__name__} {value!r}")
    v = int(value.__index__())
    if not low <= v <= high:
        raise ConfigError(f"{name}: must be in {low}..{high:.0e}{what}, got {v}")
    return v


def _mapping(name: str, value, example: str) -> dict:
    """``value`` as a dict with string keys (None: empty), else :class:`ConfigError` naming ``name``."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{name}: must be a mapping, e.g. {example}; "
                          f"got {type(value).__name__} {value!r:.60}")
    bad = [k for k in value if not isinstance(k, str)]
    if bad:
        raise ConfigError(f"{name}: keys must be strings, e.g. {example}; got {bad[0]!r}")
    return dict(value)


# --- scenarios ------------------------------------------------------------------------------------
def _plain(value):
    """numpy scalars and arrays as the Python values a TOML file would give (strict validation)."""
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return value.tolist()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def apply_overrides(data: dict, overrides: Mapping[str, object] | None) -> dict:
    """A copy of the parsed TOML document ``data`` with dotted keys set, before validation.

    ``"vehicle.alphad_deg"`` sets ``alphad_deg`` in ``[vehicle]``; ``"trigger.NAME.key"``
    sets ``key`` in the ``[[trigger]]`` whose ``name`` is ``NAME`` (a name may contain dots:
    the key is the last part); a key of one part (``"channel"``) replaces the whole table.
    An unknown table or trigger name is a :class:`ConfigError` naming the key; a wrong key or
    value inside a known table is left to the validation, which reports it as it would in a file.
    """
    overrides = _mapping("overrides", overrides, '{"vehicle.alphad_deg": 30}')
    check_limits(overrides, "overrides")  # before any recursive copy of a value
    data = copy.deepcopy(dict(data))
    tables = tuple(ScenarioConfig.model_fields)
    for key, value in overrides.items():
        parts = key.split(".")
        table, value = parts[0], _plain(value)
        if len(parts) > 1 and any(p == "" for p in parts):
            raise ConfigError(f"override {key!r}: an empty part in the dotted key (two dots in a row, "
                              "or a dot at an end); write TABLE.KEY, e.g. 'vehicle.alphad_deg'")
        if table not in tables:
            raise ConfigError(f"override {key!r}: unknown table {table!r}; allowed: {', '.join(tables)}"
                              + did_you_mean(table, tables))
        if len(parts) == 1:
            data[table] = value
            continue
        if table == "trigger":
            if len(parts) < 3:
                raise ConfigError(f"override {key!r}: address a trigger as 'trigger.NAME.key'")
            name, leaf = ".".join(parts[1:-1]), parts[-1]
            triggers = data.get("trigger")
            hits = [t for t in triggers if isinstance(t, dict) and t.get("name") == name] \
                if isinstance(triggers, list) else []
            if not hits:
                known = [t.get("name") for t in triggers if isinstance(t, dict)] if isinstance(triggers, list) else []
                raise ConfigError(f"override {key!r}: no trigger named {name!r}; triggers: {known}"
                                  + did_you_mean(name, [k for k in known if k]))
            for t in hits:
                t[leaf] = value
            continue
        node = data.setdefault(table, {})
        for p in parts[1:-1]:
            if not isinstance(node, dict):
                break
            node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ConfigError(f"override {key!r}: {'.'.join(parts[:-1])} is not a table")
        node[parts[-1]] = value
    return data


def load_scenario(source, runs: int | None = None, overrides: Mapping[str, object] | None = None) -> Scenario:
    """A scenario from a TOML file, a bundled name (``"paper/states"``) or a parsed TOML dict.

    Parameters
    ----------
    source : path, bundled name, or a dict shaped like the TOML file
    runs : sample paths per trigger (sets ``scenario.runs``)
    overrides : dotted keys into the scenario tables, applied before validation (see
        :func:`apply_overrides`), e.g. ``{"vehicle.alphad_deg": 30, "trigger.ET.sigma": 0.2}``

    Returns
    -------
    Scenario
        with ``.config`` the validated :class:`~vnsim.config.ScenarioConfig` (recorded in the manifest).

    Raises
    ------
    ConfigError
        (a ``ValueError``) one line naming the key, as for a scenario file; or naming the
        argument (``source``, ``runs``, ``overrides``) given a value of the wrong kind or range,
        a document or override nested deeper than :data:`vnsim.config.MAX_DEPTH` or larger than
        the limits of README "Limits".
    """
    import os

    text = None
    if isinstance(source, Mapping):
        data, label = dict(source), "<scenario>"
        check_limits(data, label)  # before any recursive copy
    elif isinstance(source, (str, os.PathLike)) and not isinstance(source, bytes):
        path = resolve_scenario(source)
        (data, text), label = read_toml(path, with_text=True), str(path)
    else:
        raise ConfigError("source: must be a scenario file path, a bundled name (e.g. 'paper/states') or a "
                          f"dict shaped like the TOML file; got {type(source).__name__} {source!r:.60}")
    runs = _count("runs", runs)
    overrides = _mapping("overrides", overrides, '{"vehicle.alphad_deg": 30}')
    if runs is not None:
        overrides["scenario.runs"] = runs
    if overrides:
        data = apply_overrides(data, overrides)
    return parse_config(data, label, text).build()


# --- engines --------------------------------------------------------------------------------------
def choose_engine(scn: Scenario, engine: str = "auto"):
    """The engine module and its name for ``scn``: ``(module, "fast" | "reference")``.

    ``auto`` picks ``fast`` when ``vnsim.engine.fast.supports(scn, trigger)`` holds for every
    trigger (a fast engine without ``supports`` runs everything), else ``reference``;
    ``fast`` on a scenario it cannot run raises :class:`EngineError`.
    """
    from vnsim.engine import reference

    if engine not in ENGINES:
        raise EngineError(f"engine: unknown value {engine!r}; allowed: {', '.join(map(repr, ENGINES))}")
    if engine == "reference":
        return reference, "reference"
    try:
        from vnsim.engine import fast
    except ImportError as exc:
        if engine == "fast":
            raise EngineError(f"the fast engine is not available: {exc}") from None
        return reference, "reference"
    supports = getattr(fast, "supports", None)
    missing = [] if supports is None else [t.name for t in scn.triggers if not supports(scn, t)]
    if not missing:
        return fast, "fast"
    if engine == "fast":
        raise EngineError(f"the fast engine cannot run scheme(s) {', '.join(map(repr, missing))} of scenario "
                          f"{scn.name!r} (model {type(scn.model).__name__}, channel {type(scn.channel).__name__}); "
                          "use engine='auto' or 'reference'")
    return reference, "reference"


def simulate(scn: Scenario, engine: str = "auto", chunk: int | None = None, progress: bool = False,
             on_chunk=None, ci_target: Mapping[str, float] | None = None, max_runs: int | None = None,
             block: int | None = None) -> "SimulationResult":
    """Run every trigger of ``scn``; Ctrl-C stops cleanly with the chunks that finished, marked partial.

    Parameters
    ----------
    scn : from :func:`load_scenario` (or built directly)
    engine : ``"auto"`` (fast where it runs the scenario), ``"fast"`` or ``"reference"``
    chunk : paths per chunk; by default chunks are sized to take about a second of wall time
        (:func:`vnsim.engine.run_in_chunks`), so Ctrl-C is answered within about a second and
        keeps every finished path; results do not depend on it
    progress : show progress on stderr: a bar on a terminal or in Jupyter, elsewhere (a log, CI)
        a plain line every ~5 s with runs done, rate and ETA (:mod:`vnsim.progress`)
    on_chunk : ``on_chunk(name, stats_so_far, chunk_stats)`` after every chunk of scheme
        ``name``, once the chunk is kept; raising ``KeyboardInterrupt`` there stops like Ctrl-C
    ci_target : ``{metric: 95% CI half-width}``, e.g. ``{"tracking_error.alpha_deg": 0.05}``: run each
        scheme by Stein's two-stage rule: a pilot of ``block`` paths (default ``scn.runs``) sizes a second
        stage (at most ``max_runs`` paths in all, default :data:`vnsim.ci_target.DEFAULT_MAX_RUNS`) whose
        interval alone is reported (:mod:`vnsim.ci_target`). Each scheme's summary gets ``"ci_target"``
        (runs used, the second stage's estimates, CIs and half-widths, which targets were met); the
        statistics equal a fixed-runs run with the same runs. A bad metric name raises ``ValueError``
        before anything runs.

    Returns
    -------
    SimulationResult
        ``.engine`` is exactly one engine name; ``.partial`` is true after an interrupt
        (schemes not started are absent).

    Raises
    ------
    ConfigError
        (a ``ValueError``) naming the argument: ``scn`` not a :class:`~vnsim.scenario.Scenario`,
        ``chunk``, ``max_runs`` or ``block`` not a whole number >= 1, ``ci_target`` not a mapping.
    EngineError
        (a ``ValueError``) an unknown ``engine``, or ``"fast"`` for a scenario it cannot run.
    ValueError
        a bad ``ci_target`` metric or half-width (:mod:`vnsim.ci_target`); ``max_runs`` or
        ``block`` without ``ci_target``.
    vnsim.engine.memory.MemoryBudgetError
        (a ``ValueError``) the run would not fit in the memory available.
    """
    if not isinstance(scn, Scenario):
        hint = f"; use vnsim.simulate(vnsim.load_scenario({scn!r}))" if isinstance(scn, (str, Path)) else ""
        raise ConfigError(f"scn: must be a Scenario (from vnsim.load_scenario), got {type(scn).__name__}"
                          f"{' ' + repr(scn) if isinstance(scn, (str, Path)) else ''}{hint}")
    chunk = _count("chunk", chunk, what=" paths (or None: about a second of work per chunk)")
    max_runs, block = _count("max_runs", max_runs), _count("block", block)
    if ci_target is not None:
        ci_target = _mapping("ci_target", ci_target, '{"tracking_error.alpha_deg": 0.05}')
    if on_chunk is not None and not callable(on_chunk):
        raise ConfigError(f"on_chunk: must be callable or None, got {type(on_chunk).__name__}")
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    from vnsim.engine import run_in_chunks

    from vnsim.ci_target import DEFAULT_MAX_RUNS, check_targets, run_to_target

    from vnsim.engine import memory

    mod, used = choose_engine(scn, engine)
    memory.check_memory(scn, used)  # refuse, before running, what cannot fit in memory (MemoryBudgetError)
    cap = memory.max_chunk(scn, used)
    targets = check_targets(scn, ci_target) if ci_target is not None else None
    if targets is None and (max_runs is not None or block is not None):
        raise ValueError("max_runs, block: only with ci_target (without it every scheme runs scn.runs paths)")
    stats: dict[str, SchemeStats] = {}
    partial = False
    from vnsim import progress as prog

    how = prog.mode(progress)
    show = how == "bar"
    n_total = scn.runs * len(scn.triggers) if targets is None else None
    lines = prog.PlainProgress("runs", n_total) if how == "lines" else None
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TimeRemainingColumn(), console=Console(stderr=True), transient=True, disable=not show) as bar:
        total = scn.runs if targets is None else (max_runs or DEFAULT_MAX_RUNS)
        tasks = {t.name: bar.add_task(t.name, total=total) for t in scn.triggers}
        try:
            for trig in scn.triggers:
                def keep(so_far, part, name=trig.name):
                    stats[name] = so_far
                    bar.advance(tasks[name], part.runs)
                    if lines is not None:
                        lines.note = f"scheme {name}"
                        lines.advance(part.runs)
                    if on_chunk is not None:
                        on_chunk(name, so_far, part)

                if targets is None:
                    run_in_chunks(mod.run_chunk, scn, trig, chunk=chunk, on_chunk=keep, max_chunk=cap)
                else:
                    stats[trig.name] = run_to_target(mod.run_chunk, scn, trig, targets, max_runs, block, chunk,
                                                     keep)
        except KeyboardInterrupt:
            partial = True
            for s in stats.values():
                s.partial = True
    if lines is not None:
        lines.close()
    return SimulationResult(scn, stats, used, partial)


# --- results --------------------------------------------------------------------------------------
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


class SchemeResult:
    """The results of one scheme (trigger) of a simulation.

    Attributes
    ----------
    name : the trigger's name
    stats : :class:`~vnsim.metrics.SchemeStats`, pooled over runs (SI units, radians)
    """

    def __init__(self, name: str, stats: SchemeStats, scenario: Scenario):
        self.name, self.stats, self._scn = name, stats, scenario

    def summary(self) -> dict:
        """``summary.json["schemes"][name]`` (with the model's own block: a platoon's ``"platoon"``)."""
        from vnsim.results import with_model_block, scheme_summary

        return with_model_block(self._scn, scheme_summary(self.stats), self.stats)

    @property
    def samples(self):
        """The sample paths' trajectories, a :class:`~vnsim.records.SamplePaths` (``.to_xarray()``)."""
        from vnsim.records import SamplePaths

        return SamplePaths.from_stats(self.stats, model=self._scn.model)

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


class SimulationResult(Mapping):
    """Every scheme's results, by trigger name (a read-only mapping of :class:`SchemeResult`).

    Attributes
    ----------
    scenario : the :class:`~vnsim.scenario.Scenario` simulated
    engine : ``"fast"`` or ``"reference"``
    partial : true when interrupted (only whole chunks are kept)
    """

    def __init__(self, scenario: Scenario, stats: Mapping[str, SchemeStats], engine: str, partial: bool):
        self.scenario, self.engine, self.partial = scenario, engine, bool(partial)
        self._schemes = {n: SchemeResult(n, s, scenario) for n, s in stats.items()}

    def __getitem__(self, name: str) -> SchemeResult:
        return self._schemes[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._schemes)

    def __len__(self) -> int:
        return len(self._schemes)

    def __repr__(self) -> str:
        return (f"SimulationResult({self.scenario.name!r}, engine={self.engine!r}, partial={self.partial}, "
                f"schemes={list(self._schemes)})")

    @property
    def stats(self) -> dict[str, SchemeStats]:
        """:class:`~vnsim.metrics.SchemeStats` by scheme name."""
        return {n: r.stats for n, r in self._schemes.items()}

    def summary(self) -> dict:
        """The document written as ``summary.json``."""
        from vnsim.results import summary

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

        return fig_summary(self.stats, self.scenario.model, schemes)

    def save(self, out, force: bool = False) -> dict:
        """Write exactly the files ``vnsim run`` writes into ``out`` (created); return the summary.

        The set is written as one transaction (:mod:`vnsim.resultdir`): a directory that already
        holds results is refused (:class:`~vnsim.resultdir.OutDirError`) unless ``force``; a
        write error (:class:`~vnsim.resultdir.ResultWriteError`) leaves ``out`` as it was.
        """
        from vnsim.resultdir import OutDirError
        from vnsim.results import write_results

        cfg = self.scenario.config
        dump = cfg.model_dump() if cfg is not None else None
        try:
            return write_results(out, self.scenario, self.stats, dump, self.engine, self.partial, force=force)
        except OutDirError as exc:  # the message names the command line's options: say it in Python
            raise type(exc)(api_wording(str(exc))) from None


def api_wording(msg: str) -> str:
    """A result-directory message in the API's words (``force=True``, ``save(out)``), not the CLI's."""
    return msg.replace("--force", "force=True")
