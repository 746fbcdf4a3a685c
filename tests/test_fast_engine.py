"""The fast (numba) engine gives the reference engine's results on the same draws, to the bit.

Both engines run the same functions (:mod:`vnsim.engine.semantics` and the block math),
the reference in Python with the C library's ``exp``/``log``/… (``binding.LIBM``), the fast
one compiled; so every count, time, ``R_k``, state and sum must be *equal*, over the full
horizon, not only close (module docstring of :mod:`vnsim.engine.fast`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from helpers import (
    CHANNELS, DT, MODELS, RULES, STEPS, all_triggers, assert_same, kernel_group, make_scenario, model,
    unbuildable_triggers,
)
from numba import njit

from vnsim.channel import GilbertElliott
from vnsim.codec import BoxQuantizer
from vnsim.dynamics import AlphaL
from vnsim.engine import fast, reference, rng
from vnsim.records import Transmissions
from vnsim.triggers import SelfTriggered

#: one trigger of every registered kind (:data:`helpers.TRIGGER_KINDS`)
TRIGGERS = all_triggers()
ST_MARKOV = next(t for t in TRIGGERS if t.name == "ST-markov")
ET = next(t for t in TRIGGERS if t.name == "ET")
#: every registered channel with each reception rule, and the Gilbert–Elliott chain without a slot
CHANNEL_CASES = {f"{tag}-{rule}": (tag, dict(received=rule)) for tag in CHANNELS for rule in RULES}
CHANNEL_CASES["gilbert-elliott-frozen"] = ("gilbert-elliott", dict(slot=None))
#: the engines' test scenario: 8 paths, 3 of them sampled
PATHS = dict(runs=8, seed=3, sample_paths=3)


def compare(scn, trigger, paths=None):
    """Both engines on the same paths: every field of the stats, sample paths included, byte for byte."""
    paths = np.arange(scn.runs) if paths is None else np.asarray(paths)
    a = reference.run_chunk(scn, trigger, paths)
    b = fast.run_chunk(scn, trigger, paths)
    assert_same(a, b)
    return a, b


# --- whole paths: directly built scenarios (always run) -------------------------------------------
def _channel(case):
    tag, kw = CHANNEL_CASES[case]
    return CHANNELS[tag](**kw)


# the default tier keeps the Gilbert–Elliott variants (compiled once for the CLI tests too); every other
# channel class is one more compiled variant (~50 s cold), so those run in CI only, one worker per variant
_CHANNEL_PARAMS = [c if CHANNEL_CASES[c][0] == "gilbert-elliott" else pytest.param(
    c, marks=[pytest.mark.slow] + kernel_group(make_scenario(AlphaL(), _channel(c)))) for c in CHANNEL_CASES]


def _trigger_channel_pairs() -> list:
    """Every trigger with every channel case, except that a trigger outside the kernel's shipped kinds
    (the learned one, a plugin's) pairs with the Gilbert–Elliott cases only: it compiles a variant of
    its own per channel class (~50 s cold each), and its math meets the channel only through the
    ACKs, which every shipped trigger checks with every channel here."""
    shipped = fast.trigger_classes(ST_MARKOV)
    out = []
    for trig in TRIGGERS:
        own_variant = fast.trigger_classes(trig) != shipped
        for c in _CHANNEL_PARAMS:
            case, marks = (c, ()) if isinstance(c, str) else (c.values[0], c.marks)
            if own_variant and CHANNEL_CASES[case][0] != "gilbert-elliott":
                continue
            if own_variant:  # one worker compiles it
                marks = tuple(marks) + tuple(kernel_group(make_scenario(AlphaL(), _channel(case), trig), trig))
            out.append(pytest.param(trig, case, marks=marks, id=f"{trig.name}-{case}"))
    return out


@pytest.mark.parametrize("trigger, channel", _trigger_channel_pairs())
def test_fast_matches_reference(channel, trigger):
    compare(make_scenario(AlphaL(), _channel(channel), TRIGGERS, **PATHS), trigger)


@pytest.mark.parametrize("trigger", TRIGGERS, ids=lambda t: t.name)
def test_deep_fade_and_disturbance(trigger):
    """4 s with a deep fade from 1.5 s and a disturbance M > 0 (draws on the noise stream)."""
    scn = make_scenario(AlphaL(M=0.05, L_min=1.0), GilbertElliott(fades=((1.5, 0.6),)), TRIGGERS,
                        **{**PATHS, "horizon": 4.0, "runs": 6, "seed": 11})
    a, b = compare(scn, trigger)
    # the fade is visible: no packet arrives during it
    tx = Transmissions.from_stats(b)
    assert len(set(tx.path)) == len(b.samples) > 0
    assert np.all(tx.R[(tx.t >= 1.5) & (tx.t < 2.1)] == 0)


@pytest.mark.slow
def test_failures_match():
    """Paths that fail (lost link with a bad initial bearing, L <= 0) stop at the same time, same reason."""
    m = AlphaL(alpha0=np.deg2rad(85.0), alphad=np.deg2rad(80.0), L0=3.0, Ld=0.5, K_L=2.0)
    scn = make_scenario(m, GilbertElliott(), TRIGGERS, **{**PATHS, "horizon": 3.0, "seed": 5})
    failed = sum(compare(scn, trigger)[0].failed_runs for trigger in TRIGGERS)
    assert failed > 0, "the case is meant to fail paths"


def test_many_transmissions_per_step():
    """Outside Ω_x (ρ G >= 1) every interval is T_floor = 0.2 ms: five transmissions per RK4 step,
    more than the kernel's first guess of log rows, so the sample paths are re-run with room."""
    trigger = SelfTriggered("ST-floor", "markov", 3.0, 4.0, 3.33, 0.0002, ST_MARKOV.sdebb)
    scn = make_scenario(AlphaL(), GilbertElliott(), trigger, horizon=0.3, runs=3, seed=3, sample_paths=2)
    a, b = compare(scn, trigger)
    assert b.samples[0]["tx"].shape[0] > 2 * (scn.n_steps + 1) + 16


def test_paths_not_starting_at_zero():
    scn = make_scenario(AlphaL(), GilbertElliott(), TRIGGERS, **{**PATHS, "runs": 20, "sample_paths": 12})
    compare(scn, ST_MARKOV, paths=np.arange(9, 17))


def test_splitting_over_threads_is_bitwise_neutral():
    """How a chunk is split into blocks (threads) does not change a single bit."""
    scn = make_scenario(AlphaL(), GilbertElliott(), TRIGGERS, **{**PATHS, "runs": 12})
    for trigger in TRIGGERS:
        assert_same(fast.run_chunk(scn, trigger, np.arange(12), n_blocks=1),
                    fast.run_chunk(scn, trigger, np.arange(12), n_blocks=5))


def test_chunking_does_not_change_results():
    """Chunks merge to the one-chunk result, bit for bit (exact sums), in both engines.

    The reference's chunks for a self- and an event-triggered scheme (every kind's chunking in the
    reference: test_engine.test_chunk_size_does_not_change_stats; 13 s of reference CPU for all)."""
    scn = make_scenario(AlphaL(), GilbertElliott(), TRIGGERS, **{**PATHS, "runs": 10})
    for trigger in TRIGGERS:
        whole = fast.run_scheme(scn, trigger, chunk=10)
        parts = fast.run_scheme(scn, trigger, chunk=3)
        assert_same(whole, parts)
        if trigger in (ST_MARKOV, ET):
            assert_same(reference.run_scheme(scn, trigger, chunk=4), parts)


def test_every_registered_trigger_is_in_triggers():
    """A registered trigger that the tests cannot build would be missing from every case above."""
    assert unbuildable_triggers() == []


def test_supports():
    """Every registered block runs compiled; a block without ``math`` is refused, never run another way."""
    scn = make_scenario(AlphaL(), GilbertElliott(), TRIGGERS, **PATHS)
    assert all(fast.supports(scn, t) for t in TRIGGERS)
    assert all(fast.supports(dataclasses.replace(scn, model=model(tag)), TRIGGERS[0]) for tag in MODELS)
    assert all(fast.supports(dataclasses.replace(scn, channel=_channel(c)), TRIGGERS[0]) for c in CHANNEL_CASES)

    @dataclasses.dataclass(frozen=True)
    class NoMath:
        name: str = "x"
        kind: str = "custom"

    assert not fast.supports(scn, NoMath())
    with pytest.raises(ValueError, match="math"):
        fast.run_chunk(scn, NoMath(), [0])


def test_deterministic():
    scn = make_scenario(AlphaL(), GilbertElliott(), TRIGGERS, **{**PATHS, "runs": 4})
    assert_same(fast.run_chunk(scn, ST_MARKOV, np.arange(4)), fast.run_chunk(scn, ST_MARKOV, np.arange(4)))


# --- every bundled scenario and every trigger in it ------------------------------------------------
def _bundled():
    try:
        from vnsim.config import bundled_scenarios
        files = bundled_scenarios()
    except ImportError:
        files = sorted((Path(__file__).resolve().parents[1] / "scenarios").rglob("*.toml"))
    return [f for f in files]


def _load(path):
    from vnsim.api import load_scenario

    return load_scenario(path)


BUNDLED = _bundled()
CASES = [(f, i) for f in BUNDLED for i in range(4)]  # every file lists at most 4 triggers (checked below)
# one worker per kernel variant other than the paper's (the variant of the case's trigger: the learned one has its own)
_SCNS = {f: _load(f) for f in BUNDLED}
_GROUPS = {(f, i): kernel_group(_SCNS[f], _SCNS[f].triggers[min(i, len(_SCNS[f].triggers) - 1)]) for f, i in CASES}
# the default tier keeps the paper's scenarios that differ in more than α_d (states, deep-fade, and α_d = 0°
# and 50°, the ends of the α_d axis; their kernel is compiled for the CLI tests anyway); α_d = 10°..40° (the
# same blocks between those ends, ~2 s of reference CPU a case) and each other model (the platoon: one more
# compiled variant, ~50 s cold) run in CI only
QUICK_FILES = ("paper/states", "paper/deep-fade", "paper/alphad-00", "paper/alphad-50")
SHORT_CASES = [c if f"{c[0].parent.name}/{c[0].stem}" in QUICK_FILES
               else pytest.param(*c, marks=[pytest.mark.slow] + _GROUPS[c]) for c in CASES]
# over the whole horizon: one file of each kind of study (the paper's states, a platoon, the learned rule);
# the other bundled files (the α_d sweep's among them) hold the same block classes with other constants,
# and run (every trigger) as the 1.5 s cases above. paper/deep-fade is paper/states with every packet lost
# in [3.0, 3.6) s: test_every_model_full_horizon runs α–L with that fade (and a disturbance) over the same
# 10 s with every trigger kind. (The full-horizon reference runs were most of the suite's time: ~7 s of
# reference CPU per α–L case.)
FULL_FILES = ("paper/states", "platoon/brake", "learned/states")
#: the step of test_every_model_full_horizon (or the model's own, where coarser)
FULL_HORIZON_DT = 0.002
#: platoon/brake over 10 s of its 20: the braking manoeuvre (5.0 to 7.96 s) and 2 s of settling after it
#: (the rest is the platoon at constant speed, half the reference CPU of the file's cases)
FULL_HORIZON_S = {"platoon/brake": 10.0}
FULL_CASES = [pytest.param(*c, marks=_GROUPS[c]) for c in CASES
              if f"{c[0].parent.name}/{c[0].stem}" in FULL_FILES]


@pytest.mark.parametrize("path,index", SHORT_CASES, ids=[f"{f.parent.name}/{f.stem}-{i}" for f, i in CASES])
def test_bundled_scenario(path, index):
    scn = _load(path)
    assert len(scn.triggers) <= 4
    if index >= len(scn.triggers):
        pytest.skip("scenario has fewer triggers")
    trigger = scn.triggers[index]
    assert fast.supports(scn, trigger)
    # few paths and a short horizon; deep fades moved into the horizon so they are exercised
    fades = tuple((min(start, 0.8), duration) for start, duration in scn.channel.fades)
    short = dataclasses.replace(scn, runs=8, horizon=1.5, sample_paths=3,
                                channel=dataclasses.replace(scn.channel, fades=fades))
    compare(short, trigger)


@pytest.mark.slow
@pytest.mark.parametrize("path,index", FULL_CASES, ids=[f"{p.values[0].parent.name}/{p.values[0].stem}-{p.values[1]}"
                                                         for p in FULL_CASES])
def test_bundled_scenario_full_horizon(path, index):
    """The bundled files of :data:`FULL_FILES`, every trigger, over the whole horizon (the paper's 10 s;
    :data:`FULL_HORIZON_S` where shorter), 2 paths: bitwise equal."""
    scn = _load(path)
    if index >= len(scn.triggers):
        pytest.skip("scenario has fewer triggers")
    horizon = FULL_HORIZON_S.get(f"{path.parent.name}/{path.stem}", scn.horizon)
    compare(dataclasses.replace(scn, runs=2, sample_paths=1, horizon=horizon), scn.triggers[index])


def test_uniform_keyed_compiled_is_uniform():
    """The compiled draws are the reference's: the same SplitMix64 hash of (seed, path, stream, counter)."""
    from vnsim.kernel import binding

    keyed = binding.bind(rng.uniform_keyed, binding.SCALAR, {}, jit=njit)
    key = binding.bind(rng.key_scalar, binding.SCALAR, {}, jit=njit)
    args = [(0, 0, 0, 0), (1, 7, rng.STREAM_CHANNEL, 123), (2**40, 10**6, rng.STREAM_NOISE, 2**33)]
    with np.errstate(over="ignore"):
        for a in args:
            assert keyed(key(*a[:3]), a[3]) == rng.uniform(*a) == rng.uniform_scalar(*a)


@pytest.mark.slow
@pytest.mark.parametrize("tag, trigger", [
    pytest.param(t, trig, marks=kernel_group(make_scenario(model(t)), trig), id=f"{trig.name}-{t}")
    for trig in TRIGGERS for t in MODELS])
def test_every_model_full_horizon(tag, trigger):
    """Every registered model (:data:`helpers.MODELS`: a new one is in here with no edit), every trigger
    kind, 10 s (the paper's horizon) at a 2 ms step or the model's coarser one (:data:`helpers.STEPS`: the
    platoon's 5 ms), disturbance on where the model has one: bitwise equal. (2 ms: half the reference
    engine's steps; the models' paths stay healthy there, with no failure and transmission counts like
    those at 1 ms; the paper's 1 ms is test_bundled_scenario_full_horizon's paper/states, for α–L.) The
    policy trigger (a kernel variant of its own for each model, 20-90 s cold for the unicycles and
    platoons on 2 cores) runs on α–L and the linear model here."""
    if getattr(trigger, "kind", "") == "policy" and tag not in ("alpha-L", "linear"):
        pytest.skip("policy: its kernel variant is compiled per model; α–L and linear cover it here")
    scn = make_scenario(model(tag, disturbance=0.05), GilbertElliott(fades=((3.0, 0.6),)), TRIGGERS,
                        horizon=10.0, dt=max(STEPS.get(MODELS[tag], DT), FULL_HORIZON_DT), runs=3, sample_paths=2,
                        seed=21)
    compare(scn, trigger)


@pytest.mark.parametrize("bound", ["none", "antenna"])
@pytest.mark.parametrize("on_saturation", ["count", "zoom-out"])
def test_quantizer_policies_match(bound, on_saturation):
    """The antenna bound and the zoom-out policy are block math: both engines give the same bits."""
    q = BoxQuantizer(bound=bound, on_saturation=on_saturation, U0=0.2)  # U0 too small: saturates at t = 0
    scn = make_scenario(AlphaL(), GilbertElliott(), TRIGGERS, q, **{**PATHS, "runs": 6})
    a, b = compare(scn, ET)
    if on_saturation == "count":
        assert a.saturations > 0
