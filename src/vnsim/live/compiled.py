"""The live nodes' per-step work compiled with numba, cached on disk, loaded before the clock starts.

A real-time run has ``dt × F`` of wall time per grid step (1 ms at ``--speed 1``) for the
vehicle's step, the network round trip of a transmission and the controller's predictor;
the reference engine's NumPy loop alone takes about 0.15 ms per step for one path, so the
nodes run the compiled functions the fast engine runs instead. :func:`compiled` binds a
plain function (of :mod:`vnsim.engine.semantics`, :mod:`vnsim.engine.fast`,
:mod:`vnsim.live.protocol`) to the scenario's blocks with
:data:`~vnsim.kernel.binding.SCALAR` and compiles it with :func:`numba.njit`: the same
functions the fast engine compiles, so the same bits as the reference engine.

Every copy gets the tag ``live_<variant>_<block classes>`` in its qualified name: two
bindings with different roles (the vehicle binds the channel step to the network) never
share a cache entry, and none is shared with the fast engine's. numba checks a cached
function against its own file only; the locators installed here
(:func:`vnsim.kernel.cache.install_stamped_locators`) stamp every ``live`` copy with
the hash of the sources it may compile code from (the blocks, the engine, the metrics
and this package), so editing any of them recompiles.
"""

from __future__ import annotations

#: the sources compiled code may come from (the live modules that hold functions written for numba)
from vnsim.kernel.cache import KERNEL_SOURCES  # noqa: E402

_SOURCES = KERNEL_SOURCES + ("live/compiled.py", "live/protocol.py", "live/vehicle.py")
#: first part of the tag of every copy compiled here (the locator recognises them by it)
TAG = "live"


_LOCATORS = False


def _install_locators():
    """Put the ``live`` cache locators first (after the fast engine's are installed, which go first too)."""
    global _LOCATORS
    if _LOCATORS:
        return
    from vnsim.kernel import cache

    cache.install()  # the package's locators first; ours go in front of those
    cache.install_stamped_locators(cache.source_stamp(_SOURCES), "VnsimLive",
                                   accept=lambda py_func: f"__{TAG}_" in py_func.__qualname__)
    _LOCATORS = True


_BOUND: dict = {}


def compiled(fn, scn, trigger, variant: str, extra=None, top=None, classes=None):
    """``fn`` bound to the blocks of ``scn`` and ``trigger`` (roles of
    :func:`vnsim.engine.semantics.roles`, then ``extra``) and compiled.

    ``variant`` names the role set (one name per ``extra``: it goes into the cache tag).
    ``classes`` are the block classes the copy depends on (default: the model's, the channel's
    and the trigger's; the vehicle's kernel dispatches on the trigger's kind, so it names every
    class it dispatches over and serves them all). Only the package's own blocks are cached on
    disk (the stamp knows their sources). ``top`` (``njit`` options) compiles ``fn`` itself with
    other options than its callees.
    """
    from numba import njit

    from vnsim.engine import semantics
    from vnsim.kernel import binding

    classes = (type(scn.model), type(scn.channel), type(trigger)) if classes is None else tuple(classes)
    key = (variant, classes)
    if key not in _BOUND:
        _install_locators()
        binding.install_numba_overloads()
        _BOUND[key] = ({}, all(c.__module__.startswith("vnsim.") for c in classes))
    memo, cache = _BOUND[key]
    if id(fn) in memo:
        return memo[id(fn)]
    roles = {**semantics.roles(scn.model, scn.channel, trigger), **(extra or {})}
    tag = "_".join((TAG, variant, *(c.__name__ for c in classes)))
    return binding.bind(fn, binding.SCALAR, roles, jit=njit(cache=cache, error_model="numpy"), tag=tag,
                      top=None if top is None else njit(cache=cache, error_model="numpy", **top), _memo=memo)
