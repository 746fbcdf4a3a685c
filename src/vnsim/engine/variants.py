"""The compiled engine's variants: which kernel a scenario runs, its roles, and its compilation.

One kernel serves every channel and trigger kind of the package (:func:`channel_classes`,
:func:`trigger_classes`: the trigger's ``schedule``, ``fires`` and ``decide`` are dispatched on its kind,
the first constant of its ``tp``, the channel's ``init``, ``packets`` and ``law`` on its kind, the last
constant of its ``cp``), so a scenario compiles one kernel per model × model sizes (cached on disk by
numba for the package's own blocks; a plugin's channel or trigger joins the shipped ones in a kernel
of its own). Blocks of paths run on ``numba.get_num_threads()`` Python
threads (the compiled loop releases the GIL). Memory grows with the paths of one chunk, grid
length × blocks (envelopes) and sample paths, never with paths × steps.

A variant is :data:`vnsim.engine.loops.KERNEL_LOOP` bound (:func:`vnsim.kernel.binding.bind`) to the
roles of :func:`kernel_roles` and compiled with the decorators of :func:`jits`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vnsim import channel as channel_pkg, triggers
from vnsim.engine import loops, semantics
from vnsim.kernel import binding, cache, lanes
from vnsim.scenario import Scenario
from vnsim.triggers.base import decide_of

binding.install_numba_overloads()

# numba's cache of the kernels is stamped with the hash of every file they compile code from
# (vnsim.kernel.cache); installed when vnsim.kernel.binding is imported
cache.install()

_VARIANTS: dict = {}


def lane_roles(scn: Scenario, trigger) -> dict:
    """The compile-time sizes the lane loops read (component counts of the scenario's model)."""
    m = scn.model
    n_xbar = int(np.shape(m.link_xbar())[1])
    return dict(N_STATE=int(m.n_state), N_TX=int(m.n_tx), N_DIST=int(m.n_dist), N_OUT=len(m.output_names),
                N_XBAR=n_xbar, N_OBS=semantics.N_OBS_BASE + int(m.n_tx) + n_xbar)


def trigger_classes(trigger) -> tuple:
    """The trigger classes one kernel runs: :data:`vnsim.triggers.SHIPPED` (the package's but the learned
    policy), and ``trigger``'s own if it is not one of them."""
    shipped = triggers.SHIPPED
    return shipped if type(trigger) in shipped else shipped + (type(trigger),)


def channel_classes(channel) -> tuple:
    """The channel classes one kernel runs: the package's, and ``channel``'s own if it is not one of them
    (:data:`vnsim.channel.SHIPPED`; one kernel per model and sizes: a study of the paper's model over
    several channels compiles once)."""
    shipped = channel_pkg.SHIPPED
    return shipped if type(channel) in shipped else shipped + (type(channel),)


def kernel_inputs(inp, trigger, channel):
    """``inp`` with the trigger's kind (its index in :func:`trigger_classes`) in front of its constants ``tp``,
    and the channel's kind (its index in :func:`channel_classes`) after its constants ``cp`` (after, since
    the rules every channel shares read ``cp`` by its first indices: :func:`vnsim.channel.base.deliver`)."""
    k = trigger_classes(trigger).index(type(trigger))
    c = channel_classes(channel).index(type(channel))
    return inp._replace(tp=np.concatenate([[float(k)], inp.tp]), cp=np.concatenate([inp.cp, [float(c)]]))


_DISPATCH: dict = {}


def _trigger_roles(classes) -> dict:
    if classes not in _DISPATCH:
        _DISPATCH[classes] = dict(
            trigger_schedule=binding.dispatch("trigger_schedule", [c.math.schedule for c in classes],
                                            ("t", "L", "alpha", "tp", "cp", "law")),
            trigger_fires=binding.dispatch("trigger_fires", [c.math.fires for c in classes], ("e", "xbar", "tp")),
            trigger_decide=binding.dispatch("trigger_decide", [decide_of(c) for c in classes],
                                          ("e", "xbar", "tp", "cfg", "t", "x", "mp", "l", "lk", "ob")))
    return _DISPATCH[classes]


def _channel_roles(classes) -> dict:
    if classes not in _DISPATCH:
        _DISPATCH[classes] = dict(
            channel_init=binding.dispatch("channel_init", [c.math.init for c in classes], ("L", "alpha", "u", "cp"),
                                          selector="cp", last=True),
            channel_packets=binding.dispatch("channel_packets", [c.math.packets for c in classes],
                                             ("L", "alpha", "L_prev", "alpha_prev", "gap", "g", "u", "cp", "X"),
                                             selector="cp", last=True),
            channel_law=binding.dispatch("channel_law", [c.math.law for c in classes], ("L", "alpha", "cp", "out"),
                                         selector="cp", last=True))
    return _DISPATCH[classes]


def kernel_roles(scn: Scenario, trigger) -> dict:
    """Every role the kernel binds: the blocks' (:func:`~vnsim.engine.semantics.roles`), the triggers of
    :func:`trigger_classes` and the channels of :func:`channel_classes` dispatched on their kind at run
    time, and the lane sizes."""
    return {**semantics.roles(scn.model, scn.channel, trigger), **_trigger_roles(trigger_classes(trigger)),
            **_channel_roles(channel_classes(scn.channel)), **lane_roles(scn, trigger),
            "stack_empty": lanes.compiled_stack_empty()}


def _variant_key(scn, trigger):
    return ((type(scn.model),) + channel_classes(scn.channel) + trigger_classes(trigger)
            + tuple(lane_roles(scn, trigger).values()))


def kernel(scn: Scenario, trigger):
    """The compiled kernel for the model class of ``scn``, the channel classes of its channel
    (:func:`channel_classes`), the trigger classes of ``trigger`` (:func:`trigger_classes`) and the model's
    sizes (built on first use; one kernel serves every shipped channel and trigger kind)."""
    key = _variant_key(scn, trigger)
    if key not in _VARIANTS:
        channels, kinds = channel_classes(scn.channel), trigger_classes(trigger)
        classes = (type(scn.model),) + channels + kinds
        # a block from outside the package is cached too: the hash of its sources goes into the names
        src = cache.source_tag(classes)
        # the classes beside the shipped ones
        extra = [c.__name__ for c in channels[len(channel_pkg.SHIPPED):] + kinds[len(triggers.SHIPPED):]]
        tag = "_".join([type(scn.model).__name__] + [str(s) for s in key[len(classes):]] + extra
                       + ([src] if src else []))
        on_disk = src is not None
        _VARIANTS[key] = binding.bind(loops.KERNEL_LOOP, binding.SCALAR, kernel_roles(scn, trigger), tag=tag,
                                      share=("fast", on_disk), **jits(on_disk))
    return _VARIANTS[key]


def jits(cache: bool) -> dict:
    """The numba decorators :func:`kernel` binds with (:func:`vnsim.kernel.binding.bind`'s ``jit``, ``top``,
    ``lane_jit``, ``inline_jit`` and ``runtime_free_jit``): lane loops without numba's runtime and with
    ``noalias`` arrays (:mod:`vnsim.kernel.lanes`), everything they call inlined, every other function of
    the package without the runtime too (no reference counting at a call; ``jit``, with the runtime, for
    the functions marked :func:`~vnsim.kernel.lanes.needs_runtime` and for blocks from outside the
    package: :func:`vnsim.kernel.binding.bind`), the top loop without the GIL."""
    opts = dict(cache=cache, error_model="numpy")
    inner = dict(no_cpython_wrapper=True, no_cfunc_wrapper=True, **opts)
    # _nrt explicit everywhere: numba lets a callee inherit the caller's runtime setting otherwise
    return dict(jit=njit(_nrt=True, **inner), top=njit(nogil=True, **opts),
                lane_jit=njit(_nrt=False, _noalias=True, **inner), inline_jit=njit(inline="always", **inner),
                runtime_free_jit=njit(_nrt=False, **inner))


cached_on_disk = cache.cached_on_disk


def variant_name(scn: Scenario, trigger) -> str:
    """The kernel variant of ``scn`` and ``trigger`` in words, e.g. ``alpha-L × gilbert-elliott × (self, event, periodic)``."""
    from vnsim import registry  # it registers the shipped kinds on its first read

    def tag(family, cls):
        return next((k.tag for k in registry.kinds(family) if k.block is cls), cls.__name__)

    kinds = ", ".join(getattr(c, "kind", None) or tag("trigger", c) for c in trigger_classes(trigger))
    chans = ", ".join(tag("channel", c) for c in channel_classes(scn.channel))
    return f"{tag('model', type(scn.model))} × ({chans}) × ({kinds})"
