"""The one statistics codec: :class:`~vnsim.metrics.SchemeStats` as a tagged tree of plain values plus arrays.

Used by a result set's ``stats.npz`` (:func:`vnsim.results.write_stats`) and by the sweep's
fragments (:mod:`vnsim.sweep.store`). Both are ``.npz`` files read with ``allow_pickle=False``
(reading one executes no code): a JSON text member holds the tree, members ``a<i>`` the arrays
it refers to. A fragment also carries the SHA-256 of the tree and the arrays (:func:`digest`);
a result set's files are hashed by its completion record (:mod:`vnsim.resultdir`).

The tree (what :func:`encode_tree` writes): JSON null, bool, int (exact at any size: the fixed-point
sums), float (every bit: JSON writes ``repr``, NaN and infinities as ``NaN``/``Infinity``), str
and list; ``{"__array__": i}`` array ``a<i>``, bit for bit; ``{"__list_array__": [...], "shape":
[...]}`` an object array, element by element; ``{"__scalar__": dtype, "value": v}`` a NumPy
scalar; ``{"__tuple__": [...]}``; ``{"__dict__": [[k, v], ...]}``; ``{"__stability__": {...}}`` a
:class:`~vnsim.metrics.StabilitySetup`. A :class:`SchemeStats` is the mapping of its fields
(:func:`encode_stats`). This is the encoding of every ``stats.npz`` written so far (format 1).

:func:`decode_tree` also reads the tags the sweep's fragments had before they shared this codec
(``{"$a": i}``, ``{"$s": i}`` a 0-d array's scalar, ``{"$t": [...]}``, ``{"$d": [...]}``, ``{"$c":
NAME, "f": {...}}`` a ``SchemeStats`` or ``StabilitySetup``), so those fragments are reused, not
recomputed.
Nothing else is accepted.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np


class UnknownFields(ValueError):
    """Encoded statistics with fields this vnsim does not know (another version wrote them)."""


def _classes() -> dict:
    from vnsim.metrics import SchemeStats, StabilitySetup

    return {"SchemeStats": SchemeStats, "StabilitySetup": StabilitySetup}


def encode_tree(v, arrays: list):
    """``v`` as a tree of JSON values; its NumPy arrays are appended to ``arrays`` (referenced by index)."""
    from vnsim.metrics import StabilitySetup

    if isinstance(v, np.ndarray):
        if v.dtype == object:
            return {"__list_array__": [encode_tree(x, arrays) for x in v.tolist()], "shape": list(v.shape)}
        arrays.append(v)
        return {"__array__": len(arrays) - 1}
    if isinstance(v, StabilitySetup):
        return {"__stability__": {k: encode_tree(x, arrays) for k, x in vars(v).items()}}
    if isinstance(v, np.generic):
        return {"__scalar__": str(v.dtype), "value": v.item()}
    if isinstance(v, tuple):
        return {"__tuple__": [encode_tree(x, arrays) for x in v]}
    if isinstance(v, list):
        return [encode_tree(x, arrays) for x in v]
    if isinstance(v, dict):
        return {"__dict__": [[encode_tree(k, arrays), encode_tree(x, arrays)] for k, x in v.items()]}
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    raise TypeError(f"statistics codec: cannot store a {type(v).__name__}")


def decode_tree(v, arrays):
    """The value of the tree ``v`` (:func:`encode_tree`'s tags, or a fragment's older ``$`` tags)."""
    if isinstance(v, list):
        return [decode_tree(x, arrays) for x in v]
    if not isinstance(v, dict):
        return v
    if "__array__" in v:
        return arrays[v["__array__"]]
    if "__list_array__" in v:
        out = np.empty(len(v["__list_array__"]), dtype=object)
        out[:] = [decode_tree(x, arrays) for x in v["__list_array__"]]
        return out.reshape(v["shape"])
    if "__stability__" in v:
        setup = _classes()["StabilitySetup"]
        return setup(**{k: decode_tree(x, arrays) for k, x in v["__stability__"].items()})
    if "__scalar__" in v:
        return np.dtype(v["__scalar__"]).type(v["value"])
    if "__tuple__" in v:
        return tuple(decode_tree(x, arrays) for x in v["__tuple__"])
    if "__dict__" in v:
        return {decode_tree(k, arrays): decode_tree(x, arrays) for k, x in v["__dict__"]}
    if len(v) == 1:  # the fragments' former tags
        (tag, x), = v.items()
        if tag == "$a":
            return arrays[x]
        if tag == "$s":
            return arrays[x][()]
        if tag == "$t":
            return tuple(decode_tree(y, arrays) for y in x)
        if tag == "$d":
            return {decode_tree(k, arrays): decode_tree(y, arrays) for k, y in x}
    if set(v) == {"$c", "f"}:
        cls = _classes()[v["$c"]]  # KeyError: not a class the codec may build
        if cls.__name__ == "SchemeStats":
            return decode_stats(v["f"], arrays)
        return cls(**{k: decode_tree(y, arrays) for k, y in v["f"].items()})
    raise ValueError(f"statistics codec: unknown node {str(v)[:60]!r}")


def encode_stats(s, arrays: list) -> dict:
    """A :class:`~vnsim.metrics.SchemeStats` as the mapping of its fields to trees."""
    return {f.name: encode_tree(getattr(s, f.name), arrays) for f in dataclasses.fields(s)}


def decode_stats(d: dict, arrays):
    """The :class:`~vnsim.metrics.SchemeStats` of :func:`encode_stats`'s mapping ``d``.

    Raises ``ValueError`` naming the fields this vnsim does not know (another version wrote them).
    """
    cls = _classes()["SchemeStats"]
    extra = sorted(set(d) - {f.name for f in dataclasses.fields(cls)})
    if extra:
        raise UnknownFields(f"has fields {extra} that this vnsim does not know (written by another version)")
    return cls(**{k: decode_tree(v, arrays) for k, v in d.items()})


def digest(schema: bytes, arrays) -> str:
    """SHA-256 of the JSON text ``schema`` and of every array (name, dtype, shape and bytes)."""
    h = hashlib.sha256(schema)
    for i, a in enumerate(arrays):
        h.update(f"a{i}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def npz_writer(members: dict):
    """``write(path)`` for :func:`vnsim.atomic.atomic_write`: an uncompressed ``.npz`` of ``members``
    (name -> array) at ``path``."""

    def write(p):
        with open(p, "wb") as fh:  # a file object: np.savez would add ".npz" to a bare name
            np.savez(fh, **members)

    return write


def read_npz(source, text_member: str) -> tuple[bytes, list, str | None]:
    """The JSON text member, the arrays ``a0, a1, …`` and the ``sha256`` member (None: absent) of a ``.npz``.

    Reads arrays only (``allow_pickle=False``). Raises ``ValueError`` if the members are not
    ``text_member``, optionally ``sha256``, and ``a0 … a<n−1>``.
    """
    with np.load(source, allow_pickle=False) as z:
        names = set(z.files)
        n = len(names - {text_member, "sha256"})
        if text_member not in names or names - {text_member, "sha256"} != {f"a{i}" for i in range(n)}:
            raise ValueError(f"unexpected members {sorted(names)[:8]}")
        text = z[text_member].tobytes()
        sha = z["sha256"].tobytes().decode("ascii") if "sha256" in names else None
        arrays = [z[f"a{i}"] for i in range(n)]
    return text, arrays, sha
