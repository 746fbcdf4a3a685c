"""The paper's MobileSim robot experiment, in MuJoCo (optional extra ``vnsim[robots]``).

MuJoCo is imported lazily, so ``import vnsim.experiments.robots`` works without it;
:func:`run_robots` raises :class:`MissingMuJoCo` when it is absent.
"""

__all__ = ["MissingMuJoCo", "run_robots"]

#: where each public name lives, imported on first use (PEP 562): the command line imports
#: ``vnsim.experiments.robots.cli``, which runs this file, for ``vnsim --help`` too
_LAZY = {"MissingMuJoCo": "vnsim.experiments.robots.model", "run_robots": "vnsim.experiments.robots.experiment"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = globals()[name] = getattr(importlib.import_module(_LAZY[name]), name)
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
