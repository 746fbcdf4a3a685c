"""Reading a ``vnsim run`` result set safely: recover, check every file against its schema, name the file.

:func:`load_checked` is what :func:`vnsim.load_result` does before it builds anything: it
reads the set through :func:`vnsim.resultdir.read_set` (which finishes an interrupted commit
first and returns the files' bytes checked against the completion record), then checks
``manifest.json`` and the header of ``stats.npz`` against the schemas below. Every problem is
one :class:`~vnsim.resultdir.ResultSetError` (a ``ValueError``) that names the file: a
damaged or hand-edited file is refused, never read with a default (a ``stats.npz`` without
``runs`` is not a result with 0 runs).
"""

from __future__ import annotations

import io
import json
import zipfile
from contextlib import contextmanager
from dataclasses import fields
from pathlib import Path

from vnsim.resultdir import ResultSetError, read_set

#: The files :func:`load_checked` returns the bytes of.
LOADED = ("manifest.json", "stats.npz")
#: The largest ``stats.npz`` header (JSON) read: its size is the number of fields times schemes.
MAX_HEADER_BYTES = 64 << 20


def _bad(path, what) -> ResultSetError:
    return ResultSetError(f"{path}: {what}; not a result file this vnsim wrote (damaged or edited)")


def check_manifest(raw: bytes, path, run_id: str) -> dict:
    """``manifest.json`` as a dict, after checking the keys :func:`vnsim.load_result` uses.

    Raises :class:`ResultSetError` naming ``path`` and the key: an object with ``run_id``
    equal to the record's, ``config`` an object, ``engine`` a string, ``runs_requested`` an
    integer >= 1 and ``partial`` a boolean.
    """
    try:
        man = json.loads(raw)
    except (ValueError, RecursionError) as exc:
        raise _bad(path, f"not valid JSON ({str(exc)[:80]})") from None
    if not isinstance(man, dict):
        raise _bad(path, f"a JSON {type(man).__name__}, not an object")
    if man.get("run_id") != run_id:
        raise _bad(path, f"run_id {man.get('run_id')!r}, the set's record says {run_id!r}")
    if not isinstance(man.get("config"), dict):
        raise _bad(path, "'config' missing or not an object")
    if not isinstance(man.get("engine"), str):
        raise _bad(path, "'engine' missing or not a string")
    rr = man.get("runs_requested")
    if type(rr) is not int or rr < 1:
        raise _bad(path, f"'runs_requested' is {rr!r}, not an integer >= 1")
    if type(man.get("partial")) is not bool:
        raise _bad(path, f"'partial' is {man.get('partial')!r}, not true or false")
    return man


def _kind_ok(v, annotation: str) -> bool:
    """Whether the *encoded* value ``v`` of a field annotated ``annotation`` has the right JSON type."""
    if annotation == "int":
        return type(v) is int and v >= 0
    if annotation == "float":
        return type(v) in (int, float)
    if annotation == "str":
        return isinstance(v, str)
    if annotation == "tuple":
        return isinstance(v, dict) and isinstance(v.get("__tuple__"), list)
    if annotation == "list":
        return isinstance(v, list)
    if annotation == "dict":
        return isinstance(v, dict) and isinstance(v.get("__dict__"), list)
    return True  # arrays, optional and composite fields: their decoding checks them


def check_stats(raw: bytes, path, run_id: str, stats_format: int) -> None:
    """Check the header of ``stats.npz`` (bytes ``raw``) against the schema of :class:`~vnsim.metrics.SchemeStats`.

    Every scheme must have exactly the fields of ``SchemeStats`` (a missing one is refused,
    not filled with its default), each of the JSON type its annotation gives (counts are
    integers >= 0), every array reference must name a member of the archive, and the run id
    must be the record's. Raises :class:`ResultSetError` naming ``path``.
    """
    import numpy as np

    from vnsim.metrics import SchemeStats

    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            members = set(z.files)
            if "header" not in members:
                raise _bad(path, "no 'header' member")
            header = z["header"]
            if header.dtype != np.uint8 or header.ndim != 1 or header.size > MAX_HEADER_BYTES:
                raise _bad(path, "its header is not a JSON text")
            doc = json.loads(header.tobytes().decode())
    except ResultSetError:
        raise
    except (OSError, ValueError, EOFError, KeyError, RecursionError, zipfile.BadZipFile) as exc:
        raise _bad(path, f"not a readable archive ({type(exc).__name__}: {str(exc)[:80]})") from None
    if not isinstance(doc, dict):
        raise _bad(path, "its header is not a JSON object")
    if doc.get("format") != stats_format:
        raise _bad(path, f"stats format {doc.get('format')!r}, this vnsim reads {stats_format}")
    if doc.get("run_id") != run_id:
        raise _bad(path, f"run_id {doc.get('run_id')!r}, the set's record says {run_id!r}")
    schemes = doc.get("schemes")
    if not isinstance(schemes, dict) or not schemes:
        raise _bad(path, "'schemes' missing, empty or not an object")
    want = {f.name: str(f.type) for f in fields(SchemeStats)}
    n_arrays = len(members) - 1
    if members != {"header", *(f"a{i}" for i in range(n_arrays))}:
        raise _bad(path, "its members are not header, a0, a1, …")
    for name, d in schemes.items():
        if not isinstance(d, dict):
            raise _bad(path, f"scheme {name!r} is not an object")
        missing, extra = sorted(set(want) - set(d)), sorted(set(d) - set(want))
        if missing:
            raise _bad(path, f"scheme {name!r} lacks the fields {missing}")
        if extra:
            raise ResultSetError(f"{path}: scheme {name!r} has fields {extra} that this vnsim does not know "
                                 "(written by another version); rerun the scenario to load it")
        for k, ann in want.items():
            if not _kind_ok(d[k], ann):
                raise _bad(path, f"scheme {name!r}: field {k!r} is {str(d[k])[:40]!r}, not a valid {ann}")
        stack = list(d.values())
        while stack:  # every array reference names a member (iteratively: no recursion limit)
            v = stack.pop()
            if isinstance(v, dict):
                if "__array__" in v and (type(v["__array__"]) is not int or not 0 <= v["__array__"] < n_arrays):
                    raise _bad(path, f"scheme {name!r} refers to array {v['__array__']!r}, not in the archive")
                stack.extend(v.values())
            elif isinstance(v, list):
                stack.extend(v)


def load_checked(out, names=(), stats_format: int = 1) -> tuple[Path, dict, dict, io.BytesIO]:
    """Read the result set in ``out`` for :func:`vnsim.load_result`: recover, check, return its parts.

    Returns
    -------
    (Path, dict, dict, io.BytesIO)
        the directory, the completion record, ``manifest.json`` (checked) and ``stats.npz``
        (its header checked) as an in-memory file: the bytes that were checked, so they are
        one set even if a commit starts meanwhile.

    Raises
    ------
    vnsim.resultdir.ResultSetError
        anything wrong, naming the file (:func:`vnsim.resultdir.read_set` for the set itself).
    """
    rec, data = read_set(out, names, load=LOADED)
    p = Path(out)
    if "stats.npz" not in rec["files"]:
        raise ResultSetError(f"{p}: no stats.npz in the result set (written by an older vnsim); rerun it to load it")
    if "manifest.json" not in rec["files"]:
        raise ResultSetError(f"{p}: no manifest.json in the result set; not a set written by vnsim run")
    man = check_manifest(data["manifest.json"], p / "manifest.json", rec["run_id"])
    check_stats(data["stats.npz"], p / "stats.npz", rec["run_id"], stats_format)
    return p, rec, man, io.BytesIO(data["stats.npz"])


@contextmanager
def naming(path):
    """Turn an error while decoding ``path`` (checked, yet not decodable) into one :class:`ResultSetError`."""
    try:
        yield
    except ResultSetError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, OSError, RecursionError,
            zipfile.BadZipFile) as exc:
        raise _bad(path, f"cannot be decoded ({type(exc).__name__}: {str(exc)[:100]})") from None
