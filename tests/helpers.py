"""The test suite's one harness: every registered block, one bitwise comparator, one scenario factory.

- **Blocks.** :data:`MODELS`, :data:`CHANNELS` and :data:`TRIGGER_KINDS` are read from
  :mod:`vnsim.registry`, so a newly registered kind is in every test that parametrizes over
  them, with no test edit (STYLE, Tests). :func:`model` and :func:`make_trigger` build one
  of each with the parameters the tests use; a block registered without an entry in
  :data:`BLOCK_ARGS` is built with its own defaults (and a test says so if it has none).
- **Bits.** :func:`differences` / :func:`same` / :func:`assert_same` compare any value found in
  :class:`~vnsim.metrics.SchemeStats` (and its records) byte for byte: ``-0.0 != 0.0``, NaN
  payloads count, a float is not an int. Every test that says "to the bit" uses them.
- **Scenarios.** :func:`make_scenario` is the one builder of a small :class:`~vnsim.scenario.Scenario`.
- **Files.** :func:`write` and :func:`edit` for the tests that write scenario files.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import vnsim.config  # noqa: F401  (registers the shipped kinds)
from vnsim import registry
from vnsim.bitwise import bits, differences, same  # noqa: F401 (the comparer the tests import from here)
from vnsim.channel import SDEBB, GilbertElliott, Ideal
from vnsim.codec import BoxQuantizer
from vnsim.dynamics import AlphaL
from vnsim.dynamics.platoon import Platoon
from vnsim.engine.reference import run_chunk, run_scheme
from vnsim.records import SamplePaths, Transmissions
from vnsim.scenario import Scenario
from vnsim.triggers import EventTriggered, Periodic, SelfTriggered

DT = 0.001
#: the repository (bundled scenario files, the shipped policy)
REPO = Path(__file__).resolve().parents[1]

# --- every registered block ------------------------------------------------------------------------

#: every registered vehicle model, by tag (the block class: ``MODELS[tag](**kw)``, or :func:`model`)
MODELS = {k.tag: k.block for k in registry.kinds("model")}
#: every registered channel, by tag (classes, so each test passes its own parameters)
CHANNELS = {k.tag: k.block for k in registry.kinds("channel")}
#: channels that honour the leader's directional antenna (Ideal ignores it, documented)
ANTENNA_CHANNELS = tuple(t for t, c in CHANNELS.items() if c is not Ideal)
RULES = ("prefix", "count")

#: Keyword arguments a block is built with in tests where its defaults would not do, by block class
#: (not by tag, so a renamed tag keeps them). The platoon: 4 vehicles (its default 8 doubles the links
#: and states of every step for no more coverage), a sinusoidal leader so its links carry something, and
#: the ACC fallback on (its states too are compared); the very platoon of
#: ``test_platoon.test_fast_equals_reference_on_a_platoon``, so both share one compiled kernel variant
#: (the variant key holds the model's sizes).
BLOCK_ARGS = {
    Platoon: dict(vehicles=4, profile="sinusoid", amplitude=1.5, frequency=0.3, u_max=3.0, fallback=0.8),
}


#: The time step tests run a model at where the default :data:`DT` would not do, by block class: the
#: platoon at its bundled scenarios' 5 ms (its lags are 0.5 s; at 1 ms a 10 s reference run costs ~50 s
#: of CPU, five times the steps for nothing a test checks).
STEPS = {Platoon: 0.005}

#: Models whose every test case costs several times a one-link model's in the reference engine (the
#: platoon: a Python loop over its links per step; ~20-50 s a case on a busy 2-core machine): tests
#: parametrized over :func:`model_params` run them in the slow tier (tests/test_platoon.py covers the
#: platoon in the quick one).
SLOW_MODELS = (Platoon,)


def model_params(*values) -> list:
    """``pytest.param(tag, *values)`` for every tag of :data:`MODELS`, those of :data:`SLOW_MODELS` marked slow."""
    return [pytest.param(t, *values, marks=[pytest.mark.slow] if MODELS[t] in SLOW_MODELS else [], id="-".join(
        [t] + [getattr(v, "__name__", str(v)) for v in values])) for t in MODELS]


def model(tag: str, disturbance: float = 0.0, **kw):
    """The registered model ``tag`` with the tests' parameters (:data:`BLOCK_ARGS`), ``kw`` on top.

    ``disturbance`` sets the bound ``M`` of the disturbance where the model has one (the platoon
    has none: its inputs are the leader's profile).
    """
    cls = MODELS[tag]
    args = {**BLOCK_ARGS.get(cls, {}), **kw}
    if disturbance and "M" in {f.name for f in dataclasses.fields(cls)}:
        args["M"] = disturbance
    return cls(**args)


def self_triggered(G="markov", L_e=3.0, rho=1.0, c=3.33, T_floor=DT, name=None, sdebb=None):
    return SelfTriggered(name or f"ST-{G}", G, L_e, rho, c, T_floor, sdebb or SDEBB())


#: the shipped trigger classes and the names :func:`make_trigger` knows them by (self-triggered once per G)
_SHIPPED_TRIGGERS = {SelfTriggered: ("self-markov", "self-sdebb"), EventTriggered: ("event",), Periodic: ("periodic",)}
#: every registered trigger kind: the shipped ones by the names above, any other by its registry tag
TRIGGER_KINDS = tuple(n for k in registry.kinds("trigger") for n in _SHIPPED_TRIGGERS.get(k.block, (k.tag,)))


def make_trigger(kind: str, **kw):
    """One trigger of each kind (:data:`TRIGGER_KINDS`) with the paper's parameters unless overridden.

    A registered trigger that is not one of the shipped classes is built as ``block(name=tag, **kw)``
    with its own defaults; one that has no defaults fails here with what to add.
    """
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
    if kind == "policy":
        return policy_trigger(kw.pop("model", None), kw.pop("name", "learned"))
    cls = registry.get("trigger", kind).block
    try:
        return cls(**{"name": kind, **kw})
    except TypeError as exc:
        raise TypeError(f"registered trigger {kind!r} ({cls.__name__}) has no defaults to build a test instance "
                        f"from ({exc}): give it a case in tests/helpers.py make_trigger") from None


def policy_trigger(model=None, name="learned"):
    """A ``policy`` trigger for ``model`` (default α–L): the shipped learned rule where its features are
    the model's (α–L), else a linear rule on the same features that transmits once ``τ`` exceeds 50 ms
    (a policy's features are its model's: :func:`vnsim.triggers.observation.observation_names`)."""
    from vnsim.triggers.observation import observation_names
    from vnsim.triggers.policy import Policy

    model = AlphaL() if model is None else model
    shipped = Policy.from_file(name, REPO / "scenarios" / "learned" / "policy.npz")
    names = observation_names(model)
    if list(shipped.features) == names:
        return shipped
    w = np.zeros(len(names))
    w[names.index("tau")] = 1.0
    return Policy.from_weights(name, "linear", names, np.zeros(len(names)), np.ones(len(names)), w=w, b=[-0.05])


def fit_trigger(trigger, model):
    """``trigger``, or for a ``policy`` trigger whose features are another model's, :func:`policy_trigger` of ``model``."""
    from vnsim.triggers.observation import observation_names
    from vnsim.triggers.policy import Policy

    if isinstance(trigger, Policy) and list(trigger.features) != observation_names(model):
        return policy_trigger(model, trigger.name)
    return trigger


def _buildable(kind):
    try:
        return make_trigger(kind), None
    except TypeError as exc:
        return None, str(exc)


def all_triggers() -> tuple:
    """One trigger of every kind of :data:`TRIGGER_KINDS` that :func:`make_trigger` can build, in that
    order (one that it cannot is left out here, so a module's collection does not break, and named by
    :func:`unbuildable_triggers`, which a test asserts empty)."""
    return tuple(t for t, _ in map(_buildable, TRIGGER_KINDS) if t is not None)


def unbuildable_triggers() -> list[str]:
    """What :func:`make_trigger` says for each registered trigger kind it cannot build (empty: none)."""
    return [why for _, why in map(_buildable, TRIGGER_KINDS) if why is not None]


# --- compiled kernel variants and pytest-xdist groups ------------------------------------------------

def kernel_group(scn: Scenario, trigger=None) -> list:
    """``[pytest.mark.xdist_group(kernel_group_name(scn, trigger))]``, or ``[]`` where that name is None."""
    name = kernel_group_name(scn, trigger)
    return [] if name is None else [pytest.mark.xdist_group(name)]


def kernel_group_name(scn: Scenario, trigger=None) -> str | None:
    """The ``xdist_group`` of the fast engine's kernel variant of ``scn`` and ``trigger`` (default: its
    first; model × sizes, :func:`vnsim.engine.fast.lane_roles`, and a channel or trigger class outside
    the shipped ones, :func:`vnsim.engine.fast.channel_classes`, :func:`vnsim.engine.fast.trigger_classes`);
    None for the paper's α–L variant of the shipped channels and triggers, which nearly every engine
    test needs (every worker builds or loads it once anyway).

    Under ``pytest -n auto --dist loadgroup`` the tests of one group run on one worker, so a variant
    that few tests need is compiled once (~50 s cold) and then loaded, instead of by two workers at once.
    """
    from vnsim.engine import fast

    trigger = scn.triggers[0] if trigger is None else trigger
    shipped = fast.trigger_classes(Periodic("P", 0.05))  # the kernel's own trigger kinds
    extra = "".join(f"-{c.__name__}" for c in fast.trigger_classes(trigger) if c not in shipped)
    channels = fast.channel_classes(GilbertElliott())  # the kernel's own channel kinds
    extra += "".join(f"-{c.__name__}" for c in fast.channel_classes(scn.channel) if c not in channels)
    if type(scn.model) is AlphaL and not extra:
        return None
    sizes = "-".join(str(v) for v in fast.lane_roles(scn, trigger).values())
    return f"kernel-{type(scn.model).__name__}-{sizes}{extra}"


# --- the one scenario factory ------------------------------------------------------------------------

def make_scenario(model=None, channel=None, trigger=None, quantizer=None, *, runs=2, horizon=1.0,
                  dt=DT, seed=0, sample_paths=None, lost_link_s=1.0, packets=None, name="test"):
    """A small scenario (few paths, short horizon) with the paper's blocks as defaults.

    ``trigger`` is one trigger or a sequence of them (default: ST-markov; a ``policy`` trigger of
    another model's features becomes :func:`policy_trigger` of ``model``). The quantizer defaults
    to the box of the model's ``default_U0`` with the channel's (or ``packets``) packets;
    ``sample_paths`` defaults to every path.
    """
    model = AlphaL() if model is None else model
    channel = GilbertElliott() if channel is None else channel
    trigger = make_trigger("self-markov") if trigger is None else trigger
    triggers = tuple(fit_trigger(t, model) for t in (trigger if isinstance(trigger, (list, tuple)) else (trigger,)))
    if quantizer is None:
        quantizer = BoxQuantizer(packets=packets or channel.packets, U0=model.default_U0())
    return Scenario(name, model, channel, quantizer, triggers, horizon=horizon, dt=dt, runs=runs,
                    seed=seed, lost_link_s=lost_link_s,
                    sample_paths=runs if sample_paths is None else sample_paths)


def run(scn: Scenario, chunk: int = 100):
    """Run the scenario's first trigger through the reference engine."""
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


# --- the one bitwise comparator (vnsim.bitwise: the package's, which check_model uses too) --------------

def assert_same(a, b, skip=()):
    """``a`` and ``b`` (stats, records, arrays, ...) are bitwise identical; the message lists where not."""
    diff = differences(a, b, skip=skip)
    assert not diff, "not bitwise identical:\n  " + "\n  ".join(diff[:20]) + (
        f"\n  ... and {len(diff) - 20} more" if len(diff) > 20 else "")


# --- scenario files ------------------------------------------------------------------------------

def write(tmp_path, text, name="s.toml"):
    """Write ``text`` to ``tmp_path / name`` (UTF-8) and return the path."""
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def edit(text, old, new):
    """``text`` with the first ``old`` replaced by ``new`` (``old`` must occur: an edit that misses fails)."""
    assert old in text, old
    return text.replace(old, new, 1)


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
