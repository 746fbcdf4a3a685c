"""The fragment store: one task's statistics as a typed, checksummed ``.npz`` that loads without executing code."""

from __future__ import annotations

import json
from pathlib import Path

from vnsim.atomic import atomic_write
from vnsim.stats_codec import decode_stats, decode_tree, digest, encode_stats, npz_writer, read_npz
from vnsim.sweep.spec import FRAGMENT_FORMAT, Task, TaskResult, package_version


# A fragment is an uncompressed ``.npz`` (numpy's zip of ``.npy`` arrays) read with
# ``allow_pickle=False``, so reading one executes no code: member ``schema`` is the UTF-8 JSON
# of the header and of the SchemeStats as a tree of plain values, member ``a<i>`` the i-th array
# of the tree, member ``sha256`` the SHA-256 of the schema and of every array; a fragment whose
# digest does not match is damaged and recomputed. The tree is the statistics codec's, the same
# as a result set's stats.npz (vnsim.stats_codec); fragments written before the codec was shared
# used other tags, which the codec reads too.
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
           "stats": encode_stats(res.stats, arrays)}
    schema = json.dumps(doc, separators=(",", ":")).encode()
    members = {"schema": np.frombuffer(schema, np.uint8),
               "sha256": np.frombuffer(digest(schema, arrays).encode(), np.uint8),
               **{f"a{i}": a for i, a in enumerate(arrays)}}
    atomic_write(path, npz_writer(members), fsync=True)


def load_fragment(path) -> dict:
    """The header and ``"stats"`` of a fragment file, after checking its SHA-256 (``ValueError`` if damaged).

    Reads arrays and JSON only (``allow_pickle=False``): a fragment from anywhere executes no code.
    """
    schema, arrays, want = read_npz(path, "schema")
    if want is None:
        raise ValueError("fragment: no sha256 member")
    if digest(schema, arrays) != want:
        raise ValueError("fragment: SHA-256 does not match its content (damaged)")
    doc = json.loads(schema)
    stats = doc["stats"]
    # the codec's mapping of fields; an older fragment holds a tagged SchemeStats node
    doc["stats"] = decode_tree(stats, arrays) if "$c" in stats else decode_stats(stats, arrays)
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
