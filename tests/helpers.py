"""Shared test helpers: every registered block, and a small scenario builder.

Tests parametrize over the lists below (STYLE, Tests), so a new block added here
is tested for free.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vnsim.channel import SDEBB, GilbertElliott, Ideal, IIDOutage
from vnsim.codec import BoxQuantizer
from vnsim.dynamics import AlphaL, Linear, TwoUnicycles
from vnsim.engine.reference import run_chunk, run_scheme
from vnsim.records import SamplePaths, Transmissions
from vnsim.scenario import Scenario
from vnsim.triggers import EventTriggered, Periodic, SelfTriggered

DT = 0.001

#: every channel, by name (factories so each test can pass its own parameters)
CHANNELS = {
    "gilbert-elliott": GilbertElliott,
    "iid-outage": IIDOutage,
    "ideal": Ideal,
}
#: channels that honour the leader's directional antenna (Ideal ignores it, documented)
ANTENNA_CHANNELS = ("gilbert-elliott", "iid-outage")
RULES = ("prefix", "count")

#: every model, by name
MODELS = {
    "alpha-L": AlphaL,
    "two-unicycles": TwoUnicycles,
    "linear": Linear,
}


def self_triggered(G="markov", L_e=3.0, rho=1.0, c=3.33, T_floor=DT, name=None, sdebb=None):
    return SelfTriggered(name or f"ST-{G}", G, L_e, rho, c, T_floor, sdebb or SDEBB())


def make_trigger(kind: str, **kw):
    """One trigger of each kind with the parameters of /tmp/t1.py unless overridden."""
    if kind == "self-markov":
        return self_triggered("markov", **kw)
    if kind == "self-sdebb":
        kw.setdefault("c", 7.77)
        return self_triggered("sdebb", **kw)
    if kind == "event":
        return EventTriggered(kw.pop("name", "ET"), **kw)
    if kind == "periodic":
        kw.setdefault("period", 0.04)
        return Periodic(kw.pop("name", "P"), **kw)
    raise ValueError(kind)


#: every trigger kind (self-triggered with each G)
TRIGGER_KINDS = ("self-markov", "self-sdebb", "event", "periodic")


def make_scenario(model=None, channel=None, trigger=None, quantizer=None, *, runs=2, horizon=1.0,
                  dt=DT, seed=0, sample_paths=None, lost_link_s=1.0, name="test"):
    """A small scenario (few paths, short horizon) with the paper's blocks as defaults."""
    model = AlphaL() if model is None else model
    channel = GilbertElliott() if channel is None else channel
    trigger = make_trigger("self-markov") if trigger is None else trigger
    quantizer = BoxQuantizer(packets=channel.packets) if quantizer is None else quantizer
    return Scenario(name, model, channel, quantizer, (trigger,), horizon=horizon, dt=dt, runs=runs,
                    seed=seed, lost_link_s=lost_link_s,
                    sample_paths=runs if sample_paths is None else sample_paths)


def run(scn: Scenario, chunk: int = 100):
    """Run the scenario's (only) trigger through the reference engine."""
    return run_scheme(scn, scn.triggers[0], chunk=chunk)


def chunk(scn: Scenario, paths):
    return run_chunk(scn, scn.triggers[0], np.asarray(paths))


def tx_log(stats, path=0) -> Transmissions:
    """Transmission log of a sample path, by name: ``.t``, ``.R``, ``.U_before`` (U_k), ``.saturated``."""
    if path not in {int(s["path"]) for s in stats.samples}:
        raise KeyError(path)
    return Transmissions.from_stats(stats).of(path)


class Trajectory(dict):
    """Grid trajectory of one sample path by name (states, estimates ``<name>_hat``, ``U``); ``.t`` the grid."""

    def __init__(self, rec: SamplePaths, row: int):
        super().__init__({n: v[row] for n, v in rec.data.items()})
        self.t = rec.t

    def stack(self, names) -> np.ndarray:
        """The variables ``names`` as the columns of an ``(n_grid, len(names))`` array."""
        return np.stack([self[n] for n in names], axis=-1)


def trajectory(stats, path=0) -> Trajectory:
    """Grid trajectory of a sample path, read by name (:class:`vnsim.records.SamplePaths`)."""
    rec = SamplePaths.from_stats(stats)
    return Trajectory(rec, rec.row(path))


def same(a, b) -> bool:
    """Bitwise equality of two values of any type found in SchemeStats (and its records)."""
    if dataclasses.is_dataclass(a) and type(a) is type(b):
        return all(same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)  # records hold column views
        if a.dtype.kind == "f" or b.dtype.kind == "f":
            return a.shape == b.shape and np.array_equal(a.view(np.uint8) if a.dtype == b.dtype else a,
                                                         b.view(np.uint8) if a.dtype == b.dtype else b)
        return a.shape == b.shape and bool(np.all(a == b))
    if isinstance(a, float) and isinstance(b, float):
        return np.float64(a).tobytes() == np.float64(b).tobytes()
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    return a == b


def stats_differences(a, b, skip=()):
    """Names of the SchemeStats fields that are not bitwise identical."""
    return [f.name for f in dataclasses.fields(a) if f.name not in skip
            and not same(getattr(a, f.name), getattr(b, f.name))]


def small_scenario_toml(name="small", horizon=0.5, runs=3, sample_paths=2) -> str:
    """A small α–L scenario file with ST-markov ("ST", c of the paper's calibration) and ET ("ET"),
    for tests of the command line and the result files (tests edit its text further)."""
    return f"""
[scenario]
name = "{name}"
horizon = {horizon}
runs = {runs}
sample_paths = {sample_paths}
[vehicle]
model = "alpha-L"
[channel]
model = "gilbert-elliott"
[[trigger]]
name = "ST"
kind = "self"
G = "markov"
c = 3.33717
[[trigger]]
name = "ET"
kind = "event"
"""
