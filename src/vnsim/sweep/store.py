"""The fragment store: one task's statistics as a typed, checksummed ``.npz`` that loads without executing code."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from vnsim.sweep.spec import FRAGMENT_FORMAT, Task, TaskResult, package_version


# A fragment is an uncompressed ``.npz`` (numpy's zip of ``.npy`` arrays) read with
# ``allow_pickle=False``, so reading one executes no code: member ``schema`` is the UTF-8 JSON
# of the header and of the SchemeStats as a tree of plain values (below), member ``a<i>`` the
# i-th array of the tree, member ``sha256`` the SHA-256 of the schema and of every array (name,
# dtype, shape, bytes); a fragment whose digest does not match is damaged and recomputed.
#
# The tree: JSON null/bool/int (exact at any size)/float/str/list; ``{"$a": i}`` array ``a<i>``;
# ``{"$s": i}`` the numpy scalar in 0-d array ``a<i>``; ``{"$t": [...]}`` a tuple;
# ``{"$d": [[k, v], ...]}`` a dict; ``{"$c": NAME, "f": {field: value}}`` a dataclass of
# :data:`_FRAGMENT_CLASSES`. Nothing else is written or accepted.
def _fragment_classes():
    from vnsim.metrics import SchemeStats, StabilitySetup

    return {"SchemeStats": SchemeStats, "StabilitySetup": StabilitySetup}


def _encode(v, arrays: list):
    import dataclasses

    import numpy as np

    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, np.ndarray) or isinstance(v, np.generic):
        a = np.asarray(v)
        if a.dtype.hasobject:
            raise TypeError(f"fragment: object array of shape {a.shape} cannot be stored")
        arrays.append(a)
        return {"$a" if isinstance(v, np.ndarray) else "$s": len(arrays) - 1}
    if isinstance(v, tuple):
        return {"$t": [_encode(x, arrays) for x in v]}
    if isinstance(v, list):
        return [_encode(x, arrays) for x in v]
    if isinstance(v, dict):
        return {"$d": [[_encode(k, arrays), _encode(x, arrays)] for k, x in v.items()]}
    name = type(v).__name__
    if dataclasses.is_dataclass(v) and _fragment_classes().get(name) is type(v):
        return {"$c": name, "f": {f.name: _encode(getattr(v, f.name), arrays) for f in dataclasses.fields(v)
                                  if f.init}}
    raise TypeError(f"fragment: a value of type {name} cannot be stored")


def _decode(v, arrays):
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, list):
        return [_decode(x, arrays) for x in v]
    if isinstance(v, dict) and len(v) == 1:
        (tag, x), = v.items()
        if tag == "$a":
            return arrays[x]
        if tag == "$s":
            return arrays[x][()]
        if tag == "$t":
            return tuple(_decode(y, arrays) for y in x)
        if tag == "$d":
            return {_decode(k, arrays): _decode(y, arrays) for k, y in x}
    if isinstance(v, dict) and set(v) == {"$c", "f"}:
        cls = _fragment_classes()[v["$c"]]  # KeyError: not a class a fragment may hold
        return cls(**{k: _decode(y, arrays) for k, y in v["f"].items()})
    raise ValueError(f"fragment: unknown node {str(v)[:60]!r}")


def _digest(schema: bytes, arrays) -> str:
    h = hashlib.sha256(schema)
    for i, a in enumerate(arrays):
        h.update(f"a{i}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def fragment_path(out: Path, key: str) -> Path:
    """Where the fragment named ``key`` lives in the sweep (or cache) directory ``out``."""
    return out / "fragments" / f"{key}.npz"


def write_fragment(out: Path, task: Task, res: TaskResult) -> None:
    """Atomically (temporary name, fsync, rename) write one task's statistics (typed, checksummed)."""
    import numpy as np

    path = fragment_path(out, task.key)
    arrays: list = []
    doc = {"format": FRAGMENT_FORMAT, "key": task.key, "trigger": task.trigger, "paths": [task.start, task.stop],
           "engine": task.engine, "vnsim": package_version("vnsim"), "seconds": res.seconds, "worker": res.worker,
           "stats": _encode(res.stats, arrays)}
    schema = json.dumps(doc, separators=(",", ":")).encode()
    members = {"schema": np.frombuffer(schema, np.uint8),
               "sha256": np.frombuffer(_digest(schema, arrays).encode(), np.uint8),
               **{f"a{i}": a for i, a in enumerate(arrays)}}
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **members)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def load_fragment(path) -> dict:
    """The header and ``"stats"`` of a fragment file, after checking its SHA-256 (``ValueError`` if damaged).

    Reads arrays and JSON only (``allow_pickle=False``): a fragment from anywhere executes no code.
    """
    import numpy as np

    with np.load(path, allow_pickle=False) as z:
        names = set(z.files)
        schema = z["schema"].tobytes()
        want = z["sha256"].tobytes().decode("ascii")
        n = len(names - {"schema", "sha256"})
        if names != {"schema", "sha256", *(f"a{i}" for i in range(n))}:
            raise ValueError("fragment: unexpected members")
        arrays = [z[f"a{i}"] for i in range(n)]
    if _digest(schema, arrays) != want:
        raise ValueError("fragment: SHA-256 does not match its content (damaged)")
    doc = json.loads(schema)
    doc["stats"] = _decode(doc["stats"], arrays)
    return doc


def read_fragment(out: Path, task: Task):
    """The fragment of ``task`` if present and valid (its digest, key, paths and runs match), else None."""
    try:
        doc = load_fragment(fragment_path(out, task.key))
        ok = (doc.get("format") == FRAGMENT_FORMAT and doc.get("key") == task.key
              and doc.get("paths") == [task.start, task.stop] and doc["stats"].runs == task.stop - task.start
              and doc["stats"].name == task.trigger)
    except Exception:  # missing, damaged (digest), truncated, or from another layout: recompute
        return None
    return doc if ok else None
