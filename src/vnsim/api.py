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
import dataclasses
from collections.abc import Mapping
from pathlib import Path

from vnsim.config import (MAX_RUNS, ConfigError, ScenarioConfig, check_limits, did_you_mean, parse_config,
                          read_toml, resolve_scenario)
from vnsim.metrics import SchemeStats
from vnsim.result_types import SimulationResult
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
             block: int | None = None) -> SimulationResult:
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
        statistics equal a fixed-runs run with the same runs. A bad metric name raises ``ConfigError``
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
        ``chunk``, ``max_runs`` or ``block`` not a whole number >= 1, ``ci_target`` not a mapping, a bad
        ``ci_target`` metric or half-width (:mod:`vnsim.ci_target`), ``max_runs`` or ``block`` without
        ``ci_target``.
    EngineError
        (a ``ValueError``) an unknown ``engine``, or ``"fast"`` for a scenario it cannot run.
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
        raise ConfigError("max_runs, block: only with ci_target (without it every scheme runs scn.runs paths)")
    stats: dict[str, SchemeStats] = {}
    partial = False
    from vnsim import progress as prog

    how = prog.mode(progress)
    show = how == "bar"
    if how is not None and used == "fast":
        # compile (or load) the kernels before the progress starts, so that its rate and ETA count runs only
        mod.warmup(scn)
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
            # the result is built complete: what finished is marked partial here, never after
            stats = {n: dataclasses.replace(s, partial=True) for n, s in stats.items()}
    if lines is not None:
        lines.close()
    return SimulationResult(scn, stats, used, partial)
