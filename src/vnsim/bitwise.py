"""The one bitwise comparer: where two values (statistics, records, arrays) are not the same bytes.

``check_model`` and friends compare the two engines with it (:func:`vnsim.checks.compare_engines`)
and the test suite imports it (``tests/helpers.py``): "the same" means the same bits (``-0.0``
differs from ``0.0``, NaN payloads count), never a tolerance.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def bits(v) -> bytes:
    """The bytes of a number or an array of numbers: so that ``-0.0 != 0.0`` and NaN payloads count."""
    return np.ascontiguousarray(np.asarray(v)).tobytes()


def _show(x) -> str:
    """A float with its bit pattern (``-0.0`` and NaN payloads are visible), anything else by repr."""
    if isinstance(x, (float, np.floating)):
        return f"{float(x)!r} (0x{np.float64(x).view(np.uint64):016x})"
    return repr(x)


def _number_kind(x):
    """``"bool"``, ``"int"``, ``"float"`` for a Python or NumPy scalar of that kind, else None."""
    if isinstance(x, (bool, np.bool_)):
        return "bool"
    if isinstance(x, (int, np.integer)):
        return "int"
    if isinstance(x, (float, np.floating)):
        return "float"
    return None


def differences(a, b, skip=(), where="") -> list[str]:
    """Where ``a`` and ``b`` are not bitwise identical, one line each (empty: identical).

    Recurses through dataclasses (``skip``: top-level field names left out), dicts, lists and
    tuples. Arrays are equal when dtype, shape and bytes are; numbers when their kind (bool,
    int, float) and their value are, floats by their 64 bits (exact integers of any size, such
    as the ``*_fx`` sums, by value). Anything else by ``==``.
    """
    here = where or "value"
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        if type(a) is not type(b):
            return [f"{here}: {type(a).__name__} vs {type(b).__name__}"]
        out = []
        for f in dataclasses.fields(a):
            if f.name not in skip:
                name = f"{where}.{f.name}" if where else f.name
                out += differences(getattr(a, f.name), getattr(b, f.name), where=name)
        return out
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
            return [f"{here}: {type(a).__name__} vs {type(b).__name__}"]
        if a.dtype != b.dtype or a.shape != b.shape:
            return [f"{here}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}"]
        if a.dtype.kind == "O":
            return [d for i in np.ndindex(a.shape) for d in differences(a[i], b[i], where=f"{here}[{i}]")]
        if bits(a) == bits(b):
            return []
        width = a.dtype.itemsize
        ua, ub = (np.ascontiguousarray(x).view(f"V{width}").reshape(x.shape) for x in (a, b))
        first = tuple(int(i) for i in np.argwhere(ua != ub)[0])
        n = int(np.count_nonzero(ua != ub))
        return [f"{here}{list(first)}: {_show(a[first])} vs {_show(b[first])} ({n} element(s) differ)"]
    ka, kb = _number_kind(a), _number_kind(b)
    if ka or kb:
        if ka != kb:
            return [f"{here}: {ka or type(a).__name__} {a!r} vs {kb or type(b).__name__} {b!r}"]
        equal = bits(np.float64(a)) == bits(np.float64(b)) if ka == "float" else int(a) == int(b)
        return [] if equal else [f"{here}: {_show(a)} vs {_show(b)}"]
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{here}: keys {sorted(a, key=str)} vs {sorted(b, key=str)}"]
        return [d for k in a for d in differences(a[k], b[k], where=f"{here}[{k!r}]")]
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if type(a) is not type(b) or len(a) != len(b):
            return [f"{here}: {type(a).__name__} of {len(a)} vs {type(b).__name__} of {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, where=f"{here}[{i}]")]
    return [] if a == b else [f"{here}: {a!r} vs {b!r}"]


def same(a, b) -> bool:
    """Whether ``a`` and ``b`` are bitwise identical (:func:`differences`)."""
    return not differences(a, b)
