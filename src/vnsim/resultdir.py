"""Result directories as transactions (docs/semantics.md#user-contract): complete or marked partial, never a mix.

A :class:`ResultDir` is opened *before* any simulation, so that a bad ``--out`` or a
directory that is busy or already holds results is refused (exit 2) before any work:

1. :func:`check_out` validates the path: not empty; no component is a file; not inside
   ``/proc``, ``/sys`` or ``/dev``; the directory (or the nearest one to be created) is
   writable; no directory has the name of a result file; a directory that already holds
   results is refused unless ``force``.
2. Opening takes an exclusive ``fcntl`` lock on ``.NAME.vnsim-lock`` next to the directory
   (inside it when its parent is not writable), so a second run into the same directory is
   refused, naming the process that holds it. Staging directories left by a killed run are
   removed then (the lock proves their writer is gone).
3. Files are written into a staging directory: ``.NAME.staging-RUNID`` next to the
   directory when it does not exist yet, ``DIR/.vnsim-staging-RUNID`` when it does.
4. :meth:`ResultDir.commit` writes the completion record ``_complete.json`` (run id,
   ``"complete"`` or ``"partial"``, runs done, every file with its size and SHA-256) and
   moves the set into place. When ``DIR`` does not exist: one ``rename`` of the staging
   directory. When it does (``--force``), a rename journal inside ``DIR`` so that at no
   instant ``DIR`` holds files of two runs (README, "What survives kill -9"):

   a. ``DIR/.vnsim-old-RUNID/`` is made; the old record, then every old result file, is
      renamed into it (``DIR`` now holds a shrinking subset of the old set, no record);
   b. every new file is renamed from the staging directory into ``DIR`` (``DIR`` holds a
      growing subset of the new set, no record);
   c. the new record is renamed in last: the commit point;
   d. ``DIR/.vnsim-old-RUNID/`` and the staging directory are removed.

   A writer killed anywhere in a–d leaves the journal; the next run into ``DIR`` (holding
   the lock) finishes it (:func:`recover`): after c, the old set is deleted; before c, the
   new files are deleted and the old set is renamed back, so ``DIR`` holds the old result
   again. Every file carries the run id (JSON key ``run_id``, parquet schema metadata
   ``vnsim_run_id``), so a set is valid exactly when ``_complete.json`` exists and every
   file's run id and hash match it (:func:`read_record`).
5. Any error while writing (disk full included) removes the staging directory and leaves
   ``DIR`` as it was; leaving the ``with`` block without a commit does the same.
6. Lock, then check: whether ``DIR`` already holds results is decided in :meth:`ResultDir.open`,
   after the lock is taken and the journal of a killed writer is finished, so two runs
   that both found ``DIR`` empty cannot both write (the second is refused).

Every step of a commit is a ``rename(2)`` inside one directory (``DIR``, or its parent for
the first write), which is atomic on local file systems and on NFS (the server performs
it); a reader that does not take the lock may see ``DIR`` without a record for the
instants of a–c, which :func:`read_record` reports as "not a complete result set".
"""

from __future__ import annotations

import errno
import fcntl
import glob
import hashlib
import json
import os
import shutil
import uuid
from datetime import datetime, timezone
from pathlib import Path

#: The completion record of a result set; written last.
RECORD = "_complete.json"
LOCK_SUFFIX = ".vnsim-lock"
#: the journal of a commit into an existing directory (the old set while it is replaced)
OLD_PREFIX = ".vnsim-old-"
STAGING_PREFIX = ".vnsim-staging-"
#: test hook, never set in normal use: ``N`` makes this process ``os._exit(137)`` (as kill -9
#: would end it) right after the N-th step of a commit, so that a test can stop a commit at
#: every step without depending on timing (tests/test_faults.py, benchmarks/crash_consistency.py)
KILL_ENV = "VNSIM_TEST_KILL_AT_COMMIT_STEP"
_steps = 0
_VIRTUAL = ("/proc", "/sys", "/dev")


class OutDirError(ValueError):
    """The output directory cannot take results; found before any work (bad input, exit 2)."""


class OutDirBusy(OutDirError):
    """Another process holds the lock of the output directory (exit 2)."""


class ResultWriteError(RuntimeError):
    """Writing the result set failed (disk full, I/O error); nothing was changed (exit 1)."""


def new_run_id() -> str:
    """A unique, sortable id of one run: UTC time and 8 random hex digits."""
    return datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ") + "-" + uuid.uuid4().hex[:8]


def check_out(out, names, force: bool = False, option: str = "--out", extra_dirs=()) -> Path:
    """Validate an output directory before any work; return it as an absolute path.

    Parameters
    ----------
    out : the path as given
    names : the file names a result set of this kind writes (their presence means results)
    force : accept a directory that already holds results (they are replaced)
    option : how the path is named in messages (``--out``, ``save(out)``)
    extra_dirs : directory names that also mark results (a sweep's ``fragments``)

    Raises
    ------
    OutDirError
        one line naming the path and what is wrong.
    """
    s = os.fspath(out) if out is not None else ""
    if not str(s).strip():
        raise OutDirError(f"{option}: empty path; give a directory, e.g. {option} out/")
    s = str(s)
    label = f"{option} {s!r}"
    p = Path(os.path.abspath(os.path.expanduser(s)))
    if p.parent == p:
        raise OutDirError(f"{label}: the root directory cannot hold results; give a directory below it")
    real = os.path.realpath(p)
    for v in _VIRTUAL:
        if real == v or real.startswith(v + "/"):
            raise OutDirError(f"{label}: {v} is a virtual file system, not a place for results")
    cur = Path(p.anchor)
    for part in p.parts[1:]:
        cur = cur / part
        if os.path.lexists(cur) and not os.path.exists(cur):
            raise OutDirError(f"{label}: {cur} is a broken symbolic link")
        if not os.path.exists(cur):
            if not os.access(cur.parent, os.W_OK | os.X_OK):
                raise OutDirError(f"{label}: cannot create {cur}: {cur.parent} is not writable")
            return p
        if not os.path.isdir(cur):
            what = "is a file" if os.path.isfile(cur) else "is not a directory"
            raise OutDirError(f"{label}: {cur} {what}" + (", not a directory" if what == "is a file" else ""))
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutDirError(f"{label}: directory {p} is not writable")
    for name in names:
        q = p / name
        if os.path.lexists(q) and not os.path.isfile(q):
            raise OutDirError(f"{label}: {q} is a directory (or not a regular file); results write a file "
                              "of that name there: move it away or choose another directory")
    if not force:
        refuse_held(p, names, label, extra_dirs)
    return p


def refuse_held(p: Path, names, label: str, extra_dirs=()) -> None:
    """Raise :class:`OutDirError` if ``p`` holds results (any of ``names``, the record, ``extra_dirs``)."""
    held = [n for n in (*names, RECORD) if os.path.isfile(p / n)] + [d + "/" for d in extra_dirs if (p / d).is_dir()]
    if held:
        raise OutDirError(f"{label} already holds results ({', '.join(held)}); pass --force to replace them, "
                          "or choose another directory")


class DirLock:
    """An exclusive lock on a directory that may not exist yet, held by one process at a time.

    The lock is ``fcntl.flock`` on ``.NAME.vnsim-lock`` next to the directory (inside it when
    its parent is not writable); the kernel releases it when the holder dies, even by SIGKILL.
    Opening creates missing parent directories (removed again by :meth:`close` with
    ``keep_created=False`` if still empty) and raises :class:`OutDirBusy` naming the pid of the
    holder. The lock file is removed on release (a waiter re-checks the inode it locked).
    """

    def __init__(self, path: Path, label: str):
        self.path, self.label = Path(path), label
        self._fd = None
        self._lock_path: Path | None = None
        self._created: list[Path] = []

    def open(self) -> None:
        p = self.path
        missing = []
        for a in [p.parent, *p.parent.parents]:
            if a.exists():
                break
            missing.append(a)
        try:
            for a in reversed(missing):
                a.mkdir()
                self._created.append(a)
            if os.access(p.parent, os.W_OK | os.X_OK):
                self._lock_path = p.parent / f".{p.name}{LOCK_SUFFIX}"
            else:
                self._lock_path = p / LOCK_SUFFIX
            self._fd = self._acquire(self._lock_path)
        except OSError as exc:
            self.remove_created()
            raise OutDirError(f"{self.label}: cannot write there: {exc.strerror or exc}") from None

    def _acquire(self, path: Path) -> int:
        for _ in range(10):
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
                os.close(fd)
                self.remove_created()
                raise OutDirBusy(f"{self.label}: another vnsim process (pid {holder}) is writing there "
                                 f"(lock {path}); wait for it to finish or choose another directory") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:  # not a lock file its previous holder unlinked while we opened it
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                return fd
            os.close(fd)
        raise OSError(errno.EAGAIN, "could not take the lock")

    def close(self, keep_created: bool = True) -> None:
        """Release the lock (and remove its file); without ``keep_created``, the parents it made."""
        if self._fd is not None:
            try:
                self._lock_path.unlink(missing_ok=True)
            except OSError:
                pass
            os.close(self._fd)
            self._fd = None
        if not keep_created:
            self.remove_created()

    def remove_created(self) -> None:
        for a in reversed(self._created):
            try:
                a.rmdir()
            except OSError:
                break
        self._created = []


class ResultDir:
    """One write of a result set into a directory, as a transaction (see the module docstring).

    Parameters
    ----------
    out : the directory as given (validated here with :func:`check_out`)
    names : the file names of this kind of result set
    force : replace results already there
    option : how the path is named in messages

    Use as a context manager: ``with ResultDir(out, names) as tx:`` locks;
    ``tx.stage()`` gives the staging directory to write into; ``tx.commit(record)`` moves the
    set into place; leaving the block without a commit removes what was staged.
    """

    def __init__(self, out, names, force: bool = False, option: str = "--out", extra_dirs=()):
        self.given = str(os.fspath(out)) if out is not None else ""
        self.option = option
        self.names = tuple(names)
        # the path is checked now; whether it holds results only under the lock (open)
        self.path = check_out(out, self.names, True, option, extra_dirs)
        self.force, self.extra_dirs = force, tuple(extra_dirs)
        self.run_id = new_run_id()
        self.committed = False
        self._lock = DirLock(self.path, f"{option} {self.given!r}")
        self._staging: Path | None = None

    def __enter__(self) -> "ResultDir":
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def open(self) -> None:
        """Create missing parent directories, take the lock (:class:`OutDirBusy` if held), finish the
        commit of a killed writer, then refuse results already there unless ``force``."""
        self._lock.open()
        try:
            recover(self.path)
            clean_stale(self.path, self.names)
            if not self.force:
                refuse_held(self.path, self.names, f"{self.option} {self.given!r}", self.extra_dirs)
        except BaseException:
            self._lock.close(keep_created=False)
            raise

    def close(self) -> None:
        """Remove what was staged if not committed, and release the lock."""
        if not self.committed:
            self.abort()
        self._lock.close(keep_created=self.committed)

    # --- staging and commit -------------------------------------------------------------------
    def stage(self) -> Path:
        """The staging directory to write the set into (created on first call)."""
        if self._staging is None:
            p = self.path
            self._staging = (p / f"{STAGING_PREFIX}{self.run_id}" if p.exists()
                             else p.parent / f".{p.name}.staging-{self.run_id}")
            self._staging.mkdir()
        return self._staging

    def abort(self) -> None:
        """Remove the staging directory; the result directory is left as it was."""
        if self._staging is not None and self._staging.exists():
            shutil.rmtree(self._staging, ignore_errors=True)
        self._staging = None

    def commit(self, record: dict) -> dict:
        """Write the completion record (``record`` plus run id and file hashes) and move the set into place.

        Returns the record written. An ``OSError`` before the commit point leaves the result
        directory as it was (the journal is rolled back here, or by the next run after a kill).
        """
        st = self.stage()
        files = sorted(q.name for q in st.iterdir() if q.is_file())
        doc = {"run_id": self.run_id, **record,
               "files": {n: {"bytes": (st / n).stat().st_size, "sha256": _sha256(st / n)} for n in files},
               "committed": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        (st / RECORD).write_text(json.dumps(doc, indent=2) + "\n")
        for n in (*files, RECORD):
            _fsync_file(st / n)
        _fsync_dir(st)
        _step()
        p = self.path
        if not p.exists():
            os.rename(st, p)  # the whole set appears at once
            _step()
        else:
            trash = p / f"{OLD_PREFIX}{self.run_id}"
            try:
                trash.mkdir()
                _step()
                for n in _old_set(p, self.names):  # the record first: DIR is no valid set from here on
                    os.replace(p / n, trash / n)
                    _step()
                _fsync_dir(trash)
                _fsync_dir(p)
                for n in files:
                    os.replace(st / n, p / n)
                    _step()
                _fsync_dir(p)
                os.replace(st / RECORD, p / RECORD)  # the commit point
                _step()
            except OSError:
                _finish_journal(p, trash)  # roll back: DIR holds the old set again
                raise
            _fsync_dir(p)
            shutil.rmtree(trash)
            _step()
            os.rmdir(st)
        _fsync_dir(p.parent)
        self._staging = None
        self.committed = True
        return doc


def _step() -> None:
    """One step of a commit done (the crash-test hook :data:`KILL_ENV`)."""
    global _steps
    _steps += 1
    if os.environ.get(KILL_ENV) == str(_steps):
        os._exit(137)


def _old_set(p: Path, names) -> list[str]:
    """The files of the set now in ``p``: its record first, then every result file (those the record
    lists too, so that a set of another kind is moved out whole)."""
    listed = []
    try:
        listed = list(json.loads((p / RECORD).read_text()).get("files", {}))
    except (OSError, ValueError, AttributeError):
        pass
    out = [RECORD] + sorted({*names, *(n for n in listed if isinstance(n, str) and "/" not in n)} - {RECORD})
    return [n for n in out if os.path.isfile(p / n)]


def _finish_journal(p: Path, trash: Path) -> None:
    """Finish a commit into ``p`` that stopped with the old set in ``trash`` (see the module docstring)."""
    run_id = trash.name[len(OLD_PREFIX):]
    try:
        committed = json.loads((p / RECORD).read_text()).get("run_id") == run_id
    except (OSError, ValueError, AttributeError):
        committed = False
    if not committed:
        st = p / f"{STAGING_PREFIX}{run_id}"
        try:
            new = list(json.loads((st / RECORD).read_text()).get("files", {}))
        except (OSError, ValueError, AttributeError):
            new = []
        for n in new:  # moved in before the kill: not in staging any more
            if isinstance(n, str) and "/" not in n and not (st / n).exists():
                (p / n).unlink(missing_ok=True)
        for q in trash.iterdir():
            os.replace(q, p / q.name)
        _fsync_dir(p)
    shutil.rmtree(trash, ignore_errors=True)


def recover(p: Path) -> None:
    """Finish the commit of a writer of ``p`` that was killed (call holding its lock)."""
    if p.is_dir():
        for trash in sorted(p.glob(glob.escape(OLD_PREFIX) + "*")):
            if trash.is_dir():
                _finish_journal(p, trash)


def clean_stale(p: Path, names) -> None:
    """Remove staging directories and temporary files of killed writers of ``p`` (call holding its lock)."""
    stale = list(p.parent.glob(glob.escape(f".{p.name}") + ".staging-*"))
    if p.is_dir():
        stale += list(p.glob(glob.escape(STAGING_PREFIX) + "*"))
        stale += [q for q in p.glob(".*.tmp*") if q.name.split(".tmp")[0].lstrip(".") in (*names, RECORD)]
    for q in stale:
        shutil.rmtree(q, ignore_errors=True) if q.is_dir() else q.unlink(missing_ok=True)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def read_record(out) -> dict:
    """The completion record of a result directory, after checking that every file matches it.

    Raises ``ValueError`` naming the problem when there is no record, a file is missing or
    its size or SHA-256 differs (a set mixed from two runs, or damaged).
    """
    p = Path(out)
    try:
        doc = json.loads((p / RECORD).read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{p}: no valid completion record {RECORD} ({exc}); not a complete result set") from None
    for n, meta in doc.get("files", {}).items():
        q = p / n
        if not q.is_file():
            raise ValueError(f"{p}: {n} listed in {RECORD} is missing")
        if q.stat().st_size != meta["bytes"] or _sha256(q) != meta["sha256"]:
            raise ValueError(f"{p}: {n} does not match {RECORD} (another run's file, or damaged)")
    return doc
