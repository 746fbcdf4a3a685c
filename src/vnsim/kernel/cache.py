"""numba's on-disk cache, made to know what a kernel is compiled from.

numba invalidates a cached function when *its own* file changes, not when a function it
calls (a block's math in another file) changes. So for the package's files the cache
stamp is the hash of every file the kernels compile code from (:data:`KERNEL_SOURCES`),
and editing any of them recompiles the kernels. A block from outside the package is
cached too: the kernels bound to it carry the hash of its source files in their names
(:func:`source_tag`), so editing those files gives new cache entries.

This patches numba's private ``CacheImpl._locator_classes`` (a list of locator classes
numba tries in turn); the supported numba range is pinned in ``pyproject.toml`` and
``tests/test_lanes.py`` checks the patch against a real compile.
"""

from __future__ import annotations

import hashlib
import inspect
import os
import types
from pathlib import Path

#: the package's folder
PACKAGE_DIR = Path(__file__).resolve().parent.parent
#: the package's files (folders: every ``.py`` below them) whose code the kernels compile (the engine's
#: compiled modules only: editing the reference engine or the memory estimate recompiles nothing)
KERNEL_SOURCES = ("kernel", "engine/__init__.py", "engine/loops.py", "engine/variants.py", "engine/rng.py", "engine/semantics.py",
                  "dynamics", "channel", "codec", "triggers", "metrics/booking.py")


def source_stamp(names) -> bytes:
    """The hash of the package's files ``names`` (folders: every ``.py`` below them), in order."""
    h = hashlib.sha256()
    for name in names:
        p = PACKAGE_DIR / name
        for path in sorted(p.rglob("*.py")) if p.is_dir() else [p]:
            h.update(path.read_bytes())
    return h.digest()


def install_stamped_locators(stamp: bytes, name: str, accept=None) -> None:
    """Put numba cache locators in front that stamp the package's functions with ``stamp``.

    A function of a file of this package (and, with ``accept``, for which ``accept(py_func)``
    is true) is cached under ``stamp`` instead of its own file's time; others go on to the
    next locators (numba's own, which stamp a file outside the package by its time and size).
    ``name`` names the locator classes (each install goes in front of the ones before, so a
    narrower ``accept`` installed later wins for its functions).
    """
    from numba.core import caching

    def locator(base):
        class Locator(base):
            def get_source_stamp(self):
                return stamp

            @classmethod
            def from_function(cls, py_func, py_file):
                if not os.path.abspath(py_file).startswith(str(PACKAGE_DIR)):
                    return None
                if accept is not None and not accept(py_func):
                    return None
                return super().from_function(py_func, py_file)

        Locator.__name__ = Locator.__qualname__ = name + base.__name__
        return Locator

    caching.CacheImpl._locator_classes = [
        locator(b) for b in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
                             caching.UserWideCacheLocator)] + list(caching.CacheImpl._locator_classes)


#: the stamp of the package's kernel sources (computed at import)
STAMP = source_stamp(KERNEL_SOURCES)


def install() -> None:
    """Install the package's stamped locators once per process (idempotent)."""
    from numba.core import caching

    if not getattr(caching.CacheImpl, "_vnsim_locators", False):
        install_stamped_locators(STAMP, "Vnsim")
        caching.CacheImpl._vnsim_locators = True


def in_package(cls) -> bool:
    """Whether ``cls`` is one of the package's own blocks."""
    return cls.__module__.startswith("vnsim.")


def source_files(functions) -> list[str] | None:
    """The source files outside the package of ``functions`` and of every plain function they call
    (through their globals, recursively), sorted; ``None`` if one of them has no file (defined in
    ``__main__`` of an interactive session, or from generated source): it cannot be cached."""
    files, seen, todo = set(), set(), list(functions)
    while todo:
        fn = todo.pop()
        if not isinstance(fn, types.FunctionType) or id(fn) in seen:
            continue
        seen.add(id(fn))
        path = fn.__code__.co_filename
        if not os.path.abspath(path).startswith(str(PACKAGE_DIR)):
            if not os.path.isfile(path):
                return None
            files.add(os.path.abspath(path))
        for name in fn.__code__.co_names:
            v = fn.__globals__.get(name)
            if isinstance(v, types.FunctionType) and not v.__module__.startswith(("numpy", "numba")):
                todo.append(v)
    return sorted(files)


def source_tag(classes) -> str | None:
    """What the kernels bound to ``classes`` carry in their cache names: ``""`` for the package's own
    blocks (the stamp knows them), the first 12 hex digits of the hash of the source files of the
    others' block math, or ``None`` where a block's math has no source file (never cached)."""
    outside = [c for c in classes if not in_package(c)]
    if not outside:
        return ""
    fns = [v for c in outside for v in (getattr(c, "math", None) or ())]
    files = source_files(fns)
    if files is None:
        return None
    try:
        files = sorted(set(files) | {os.path.abspath(inspect.getfile(c)) for c in outside})
        if not all(os.path.isfile(f) for f in files):
            return None
    except (TypeError, OSError):
        return None
    h = hashlib.sha256()
    for f in files:
        h.update(f.encode())
        h.update(Path(f).read_bytes())
    return h.hexdigest()[:12]


def cached_on_disk(dispatcher) -> bool:
    """Whether numba holds a compiled copy of ``dispatcher`` on disk for its current sources.

    Reads numba's cache index (``Dispatcher._cache``, numba's own cache class). Anything
    unexpected counts as "not cached", so at worst a compile notice is shown once too often.
    """
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 (a private API: never let it break a run)
        return False
