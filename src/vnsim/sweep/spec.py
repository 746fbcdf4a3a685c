"""The sweep file and the plan it gives: schema, points, tasks and the hash that names each task's fragment.

:func:`read_sweep` validates a sweep file, resolves every point (the refusals of ``vnsim run``
for each) and plans its tasks; :func:`fragment_key` is the SHA-256 that names a task's result
(see :mod:`vnsim.sweep`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from vnsim.config import MAX_RUNS, ConfigError, _Strict, format_validation_error

#: Bump when the fragment layout or the meaning of its hash changes.
FRAGMENT_FORMAT = 2
#: Bounds on a sweep's size (README "Limits"): points, and tasks (points x triggers x blocks).
MAX_POINTS = 10_000
MAX_TASKS = 100_000


def package_version(pkg: str):
    """The installed version of distribution ``pkg``, or None (recorded in hashes and ``sweep.json``)."""
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return None


# --- the sweep file ------------------------------------------------------------------------------
class SweepSection(_Strict):
    base: Annotated[str, Field(min_length=1)]
    runs: Annotated[int, Field(ge=1, le=MAX_RUNS)] | None = None
    block: Annotated[int, Field(ge=1, le=MAX_RUNS)] = 500
    mode: Literal["product", "zip"] = "product"
    name: str = "sweep"
    description: str = ""


class Axis(_Strict):
    key: Annotated[str, Field(min_length=1)]
    values: Annotated[list[Any], Field(min_length=1)]


class SweepFile(_Strict):
    """The whole sweep file (unknown keys are errors, as in scenario files)."""

    sweep: SweepSection
    axis: Annotated[list[Axis], Field(min_length=1)]

    @model_validator(mode="after")
    def _axes(self):
        keys = [a.key for a in self.axis]
        dup = sorted({k for k in keys if keys.count(k) > 1})
        if dup:
            raise ValueError(f"axis.key: each key once; repeated: {dup}")
        if self.sweep.mode == "zip":
            n = {len(a.values) for a in self.axis}
            if len(n) > 1:
                raise ValueError(f"axis.values: mode = \"zip\" needs axes of one length; got "
                                 f"{ {a.key: len(a.values) for a in self.axis} }")
        else:
            for i, a in enumerate(self.axis):
                seen = [json.dumps(v, sort_keys=True) for v in a.values]
                if len(set(seen)) < len(seen):
                    raise ValueError(f"axis[{i}].values: repeated value in a product axis ({a.key})")
        return self


@dataclass(frozen=True)
class Point:
    """One point of a sweep: the axis values and the scenario they give."""

    index: int
    values: dict
    data: dict  # the TOML-like scenario document with the overrides applied
    config: Any  # its validated ScenarioConfig
    engine: str  # "fast" or "reference"

    def scenario(self):
        return self.config.build()

    def label(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.values.items())


@dataclass(frozen=True)
class Task:
    """One point × trigger × block of paths: what a worker runs."""

    key: str
    trigger: str
    start: int
    stop: int
    data: dict
    engine: str
    threads: int | None = None

    @property
    def paths(self) -> range:
        return range(self.start, self.stop)


@dataclass
class Sweep:
    """A validated sweep: its file, definition (what makes two sweeps the same), points and tasks."""

    path: Path
    file: SweepFile
    base_path: Path
    definition: dict
    points: list[Point]
    #: per point, per trigger name, the task keys in path order
    plan: list[dict[str, list[str]]]
    tasks: dict[str, Task]

    @property
    def axes(self) -> list[str]:
        return [a.key for a in self.file.axis]


def _read_sweep_toml(path: Path) -> dict:
    from vnsim.config import parse_toml_text

    from vnsim.config import MAX_FILE_BYTES
    from vnsim.safeio import NotRegular, TooLarge, read_capped

    def read():
        try:
            # at most MAX_FILE_BYTES, whatever stat said (a device or FIFO is refused before any read)
            return read_capped(path, MAX_FILE_BYTES).decode("utf-8-sig")
        except (NotRegular, TooLarge) as exc:
            raise ConfigError(f"{path}: {exc}; a scenario or sweep file must be a regular file of at most "
                              f"{MAX_FILE_BYTES} bytes") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"cannot read sweep file {str(path)!r}: "
                              f"{exc.strerror if isinstance(exc, OSError) else exc}") from None

    return parse_toml_text(path, read)


def _resolve_base(base: str, sweep_path: Path) -> Path:
    from vnsim.config import resolve_scenario

    rel = sweep_path.parent / base
    return rel if rel.is_file() else resolve_scenario(base)


def canonical_json(doc) -> str:
    """The JSON text hashed and compared for ``doc``: sorted keys, no spaces."""
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str)


def fragment_key(config, trigger_name: str, start: int, stop: int, engine: str) -> str:
    """SHA-256 of everything that determines one task's result (see the module docstring)."""
    return _keys_of(config, trigger_name, engine)(start, stop)


def _keys_of(config, trigger_name: str, engine: str):
    """``key(start, stop)`` of :func:`fragment_key` for one point and trigger (the dump made once)."""
    dump = config.model_dump(mode="json")
    for k in ("name", "description", "runs"):
        dump["scenario"].pop(k, None)
    dump["trigger"] = [t for t in dump["trigger"] if t["name"] == trigger_name]
    head = {"format": FRAGMENT_FORMAT, "vnsim": package_version("vnsim"), "engine": engine, "config": dump}

    def key(start: int, stop: int) -> str:
        return hashlib.sha256(canonical_json({**head, "paths": [start, stop]}).encode()).hexdigest()

    return key


def read_sweep(path, engine: str = "auto", overrides=None) -> Sweep:
    """Read and validate a sweep file and resolve every point (all problems raise :class:`ConfigError`).

    Parameters
    ----------
    path : the sweep TOML file
    engine : ``"auto"``, ``"fast"`` or ``"reference"``, resolved per point as :func:`vnsim.simulate` does
    overrides : dotted keys set in the base scenario before the axes (``vnsim sweep --set``); part
        of the sweep's definition, so a rerun with other overrides is another sweep
    """
    from vnsim.api import EngineError, apply_overrides, choose_engine
    from vnsim.config import parse_config, read_toml

    path = Path(path)
    raw = _read_sweep_toml(path)
    try:
        sf = SweepFile.model_validate(raw)
    except ValidationError as exc:
        from vnsim.config.hints import bounded

        raise ConfigError(f"{path}: {format_validation_error(bounded(exc), SweepFile)}") from None
    base_path = _resolve_base(sf.sweep.base, path)
    try:
        base = read_toml(base_path)
    except ConfigError as exc:
        raise ConfigError(f"{path}: sweep.base {sf.sweep.base!r}: {exc}") from None
    if overrides:
        clash = sorted(set(overrides) & {a.key for a in sf.axis})
        if clash:
            raise ConfigError(f"--set {clash[0]}: is an axis of the sweep {str(path)!r}; set it there")
        try:
            base = apply_overrides(base, overrides)
        except ConfigError as exc:
            raise ConfigError(f"--set: {exc}") from None
    n_points = len(sf.axis[0].values) if sf.sweep.mode == "zip" else math.prod(len(a.values) for a in sf.axis)
    if n_points > MAX_POINTS:  # counted before any point is made: a huge product is refused at once
        sizes = " x ".join(str(len(a.values)) for a in sf.axis)
        raise ConfigError(f"{path}: axis: {n_points} points ({sizes}); a sweep may have at most "
                          f"{MAX_POINTS} points")
    if sf.sweep.mode == "zip":
        combos = list(zip(*(a.values for a in sf.axis)))
    else:
        combos = list(itertools.product(*(a.values for a in sf.axis)))
    from vnsim.engine import memory
    points, plan, tasks = [], [], {}
    n_tasks = 0
    block = sf.sweep.block
    for i, combo in enumerate(combos):
        values = {a.key: v for a, v in zip(sf.axis, combo)}
        over = dict(values)
        if sf.sweep.runs is not None:
            over = {"scenario.runs": sf.sweep.runs, **over}
        where = f"{path}: point {i} ({', '.join(f'{k}={v!r}' for k, v in values.items())})"
        try:
            data = apply_overrides(base, over)
            cfg = parse_config(data, str(base_path))
            scn = cfg.build()
            _, used = choose_engine(scn, engine)
            memory.check_memory(scn, used)  # the refusal of vnsim run, for every point
        except (ConfigError, EngineError, memory.MemoryBudgetError) as exc:
            for j, a in enumerate(sf.axis):  # a key the base does not accept is the axis's fault
                if f"{a.key}: unknown key" in str(exc) or f"override {a.key!r}" in str(exc):
                    why = str(exc).split(f"{a.key}: ", 1)[-1] if f"{a.key}: " in str(exc) else str(exc)
                    raise ConfigError(f"{path}: axis[{j}].key {a.key!r}: {why} (in the base scenario "
                                      f"{str(base_path)!r})") from None
            raise ConfigError(f"{where}: {exc}") from None
        points.append(Point(i, values, data, cfg, used))
        n_tasks += len(scn.triggers) * -(-scn.runs // block)
        if n_tasks > MAX_TASKS:  # counted before the tasks are made (identical ones not yet merged)
            raise ConfigError(f"{path}: more than {MAX_TASKS} tasks (points x triggers x blocks of "
                              f"sweep.block = {block} paths; {n_tasks} by point {i}); make sweep.block "
                              "larger or the sweep smaller")
        per = {}
        for trig in scn.triggers:
            keys = []
            key = _keys_of(cfg, trig.name, used)
            for start in range(0, scn.runs, block):
                stop = min(start + block, scn.runs)
                k = key(start, stop)
                tasks.setdefault(k, Task(k, trig.name, start, stop, data, used))
                keys.append(k)
            per[trig.name] = keys
        plan.append(per)
    definition = {"sweep": raw, "base": base}
    return Sweep(path, sf, base_path, definition, points, plan, tasks)



@dataclass
class TaskResult:
    """What a worker sends back for one :class:`Task`: its statistics, how long it took, where it ran."""

    key: str
    stats: Any  # SchemeStats
    seconds: float
    worker: str
