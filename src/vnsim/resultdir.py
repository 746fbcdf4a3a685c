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

   A writer killed anywhere in a–d leaves the journal; the next writer *or reader* of ``DIR``
   (holding the lock) finishes it (:func:`recover`): after c, the old set is deleted; before
   c, the new files (those matching the staged record's hashes) are deleted and the old set is
   renamed back, its record last, so ``DIR`` holds the old result again. Every step of that
   recovery can be redone: a recovery killed half-way is finished by the next one, and an old
   file is never deleted (it is recognised by its hash, not its name). Derived files
   (``derived``: the figure ``summary.png``) are part of the old set for the journal: moved
   out in a, back on a rollback, deleted with the journal on a roll-forward, so a figure never
   outlives the set it was drawn from. Every file carries the run id (JSON key ``run_id``,
   parquet schema metadata ``vnsim_run_id``), so a set is valid exactly when
   ``_complete.json`` exists and every file's run id and hash match it (:func:`read_record`).
5. Any error while writing (disk full included) removes the staging directory and leaves
   ``DIR`` as it was; leaving the ``with`` block without a commit does the same.
6. Lock, then check: whether ``DIR`` already holds results is decided in :meth:`ResultDir.open`,
   after the lock is taken and the journal of a killed writer is finished, so two runs
   that both found ``DIR`` empty cannot both write (the second is refused).

7. Readers recover (:func:`read_set`, which ``vnsim.load_result`` and ``vnsim plot`` use),
   as SQLite's readers roll back a hot journal: a reader that finds a journal takes the lock
   when no writer holds it, finishes the journal as the next writer would, then reads. A
   writer that holds the lock is computing into its staging directory, which leaves ``DIR``
   alone, so a reader reads the old set without waiting; only during that writer's commit
   (the journal present) does it wait, at most ``wait`` seconds (:data:`READ_WAIT_S`), and
   then says that a commit is in progress (:class:`CommitInProgress`). The files a reader
   returns are read once, into memory, and checked against the record's SHA-256, so they
   are one set even if a commit starts while it reads. A directory where the recovery cannot
   be written (read-only) is read as the recovery would leave it (the old set from the
   journal, or the new one past the commit point), with a :class:`RecoveryWarning`.

Every step of a commit is a ``rename(2)`` inside one directory (``DIR``, or its parent for
the first write), which is atomic on local file systems and on NFS (the server performs
it).
"""

from __future__ import annotations

import errno
import fcntl
import glob
import hashlib
import json
import os
import shutil
import stat
import time
import uuid
import warnings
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
#: the same for the steps of a recovery (:func:`recover`): kill a recovery half-way
RECOVERY_KILL_ENV = "VNSIM_TEST_KILL_AT_RECOVERY_STEP"
_steps = 0
_rsteps = 0
#: How long a reader waits for a live writer's commit to finish, and a writer or ``vnsim plot``
#: for a reader's recovery (seconds): a commit is renames, well under a second.
READ_WAIT_S = 10.0
#: The completion record may be at most this large (it lists a few files).
MAX_RECORD_BYTES = 1 << 20
_VIRTUAL = ("/proc", "/sys", "/dev")


class OutDirError(ValueError):
    """The output directory cannot take results; found before any work (bad input, exit 2)."""


class OutDirBusy(OutDirError):
    """Another process holds the lock of the output directory (exit 2)."""


class ResultWriteError(RuntimeError):
    """Writing the result set failed (disk full, I/O error); nothing was changed (exit 1)."""


class ResultSetError(ValueError):
    """A directory holds no complete, valid result set; the message names the file and what is wrong.

    The one error of every reader (``vnsim.load_result``, ``vnsim plot``): no directory, no or
    a malformed completion record, a file missing, damaged or from another run, a record or a
    statistics file that does not follow its schema.
    """


class CommitInProgress(ResultSetError):
    """A live writer's commit into the directory did not finish within the reader's wait."""


class RecoveryWarning(UserWarning):
    """A reader found an interrupted commit it could not finish (read-only directory)."""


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

    def open(self, role: str = "writer", wait_for_readers: float = READ_WAIT_S) -> None:
        """Take the lock as ``role`` (``"writer"``, ``"reader"``: written into the lock file).

        A lock held by a reader (a short recovery) is waited for, at most ``wait_for_readers``
        seconds; one held by a writer raises :class:`OutDirBusy` at once.
        """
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
            self._fd = self._acquire(self._lock_path, role, time.monotonic() + wait_for_readers)
        except OSError as exc:
            self.remove_created()
            raise OutDirError(f"{self.label}: cannot write there: {exc.strerror or exc}") from None

    def _acquire(self, path: Path, role: str, deadline: float) -> int:
        for _ in range(100000):
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 64).decode(errors="replace").split()
                os.close(fd)
                if holder[1:2] == ["reader"] and time.monotonic() < deadline:
                    time.sleep(0.01)  # a reader finishing a killed writer's journal: short
                    continue
                self.remove_created()
                what = "reading (recovering)" if holder[1:2] == ["reader"] else "writing"
                raise OutDirBusy(f"{self.label}: another vnsim process (pid {holder[0] if holder else '?'}) is "
                                 f"{what} there (lock {path}); wait for it to finish or choose another "
                                 "directory") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:  # not a lock file its previous holder unlinked while we opened it
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()} {role}\n".encode())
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
    extra_dirs : directory names that also mark results (see :func:`check_out`)
    derived : files drawn from a set but not listed in its record (``summary.png``): moved
        out with the old set by a commit, so none outlives its set; a directory of that name
        is refused like one named after a result file

    Use as a context manager: ``with ResultDir(out, names) as tx:`` locks;
    ``tx.stage()`` gives the staging directory to write into; ``tx.commit(record)`` moves the
    set into place; leaving the block without a commit removes what was staged.
    """

    def __init__(self, out, names, force: bool = False, option: str = "--out", extra_dirs=(), derived=()):
        self.given = str(os.fspath(out)) if out is not None else ""
        self.option = option
        self.names = tuple(names)
        self.derived = tuple(derived)
        # the path is checked now; whether it holds results only under the lock (open)
        self.path = check_out(out, (*self.names, *self.derived), True, option, extra_dirs)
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
            clean_stale(self.path, (*self.names, *self.derived))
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
                for n in _old_set(p, (*self.names, *self.derived)):  # the record first: no valid set from here on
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


def _rstep() -> None:
    """One step of a recovery done (the crash-test hook :data:`RECOVERY_KILL_ENV`)."""
    global _rsteps
    _rsteps += 1
    if os.environ.get(RECOVERY_KILL_ENV) == str(_rsteps):
        os._exit(137)


def _record_files(path: Path) -> dict:
    """``name → {"bytes", "sha256"}`` of the record at ``path`` (``{}`` if it is missing or malformed)."""
    try:
        doc = json.loads(path.read_text())
        files = doc.get("files", {}) if isinstance(doc, dict) else {}
    except (OSError, ValueError):
        return {}
    if not isinstance(files, dict):
        return {}
    return {n: m for n, m in files.items() if _safe_name(n) and isinstance(m, dict)}


def _record_id(path: Path):
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc.get("run_id") if isinstance(doc, dict) else None


def _is_file_of(q: Path, meta: dict) -> bool:
    """Whether ``q`` is the file ``meta`` (size and SHA-256 of a record's entry) describes."""
    try:
        return q.is_file() and q.stat().st_size == meta.get("bytes") and _sha256(q) == meta.get("sha256")
    except OSError:
        return False


def _finish_journal(p: Path, trash: Path) -> None:
    """Finish a commit into ``p`` that stopped with the old set in ``trash`` (see the module docstring).

    Past the commit point (``p``'s record is the new run's) the old set is deleted; before it,
    the old set is put back. Each step can be redone, so a recovery that is itself killed is
    finished by the next one without loss: a file is deleted only if it matches the *new*
    record's hash (never an old file restored under the same name), and the old record goes
    back last, when every old file is in place again.
    """
    run_id = trash.name[len(OLD_PREFIX):]
    if _record_id(p / RECORD) != run_id:  # before the commit point: roll back
        new = _record_files(p / f"{STAGING_PREFIX}{run_id}" / RECORD)
        in_trash = {q.name for q in trash.iterdir()}
        old = in_trash | set(_record_files(trash / RECORD if RECORD in in_trash else p / RECORD))
        for n, meta in sorted(new.items()):  # the new files moved in before the kill
            # one whose old namesake is already back is left alone: it *is* the old file
            if (n in in_trash or n not in old) and _is_file_of(p / n, meta):
                (p / n).unlink()
                _rstep()
        for q in sorted(trash.iterdir()):  # the old files back (those not back yet)
            if q.name != RECORD:
                os.replace(q, p / q.name)
                _rstep()
        _fsync_dir(p)
        if (trash / RECORD).exists():
            os.replace(trash / RECORD, p / RECORD)  # the old set is whole again: its record last
            _rstep()
        _fsync_dir(p)
    shutil.rmtree(trash)
    _rstep()


def journals(p: Path) -> list[Path]:
    """The commit journals ``DIR/.vnsim-old-RUNID`` in ``p`` (a commit in progress, or a killed one)."""
    try:
        return sorted(q for q in p.glob(glob.escape(OLD_PREFIX) + "*") if q.is_dir())
    except OSError:
        return []


def recover(p: Path) -> None:
    """Finish the commit of a writer of ``p`` that was killed (call holding its lock)."""
    if p.is_dir():
        for trash in journals(p):
            _finish_journal(p, trash)


def clean_stale(p: Path, names) -> None:
    """Remove staging directories and temporary files of killed writers of ``p`` (call holding its lock)."""
    stale = list(p.parent.glob(glob.escape(f".{p.name}") + ".staging-*"))
    if p.is_dir():
        stale += list(p.glob(glob.escape(STAGING_PREFIX) + "*"))
        stale += [q for q in p.glob(".*.tmp*") if q.name.split(".tmp")[0].lstrip(".") in (*names, RECORD)]
    for q in stale:
        shutil.rmtree(q, ignore_errors=True) if q.is_dir() else q.unlink(missing_ok=True)


def _safe_name(n) -> bool:
    """A record may only name plain files of the directory itself."""
    return isinstance(n, str) and n not in ("", ".", "..") and "/" not in n and "\0" not in n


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


class _Unsettled(Exception):
    """The directory changed while it was read (a commit in progress): read again."""


def _reader_path(out) -> Path:
    """``out`` as a directory to read, or :class:`ResultSetError` saying why it is none."""
    if out is None or isinstance(out, bool) or not isinstance(out, (str, os.PathLike)):
        raise ResultSetError(f"a result directory must be a path (str or os.PathLike), got "
                             f"{'None' if out is None else type(out).__name__}")
    s = os.fspath(out)
    if not str(s).strip() or "\0" in str(s):
        raise ResultSetError(f"{str(s)!r}: not a directory name")
    p = Path(s)
    if not p.exists():
        raise ResultSetError(f"{p}: no such directory")
    if not p.is_dir():
        raise ResultSetError(f"{p}: not a directory (a result set is a directory written by vnsim run)")
    return p


def validate_record(raw: bytes, where) -> dict:
    """The completion record in ``raw`` (the bytes of ``where``), checked against its schema.

    Raises :class:`ResultSetError` naming ``where`` and the first field that is wrong: the
    record must be a JSON object with a string ``run_id``, ``status`` ``"complete"`` or
    ``"partial"`` and ``files`` an object mapping plain file names to ``{"bytes": int >= 0,
    "sha256": 64 hex digits}``.
    """
    def bad(what):
        return ResultSetError(f"{where}: {what}; not a valid completion record (damaged, or not written by vnsim)")

    if len(raw) > MAX_RECORD_BYTES:
        raise bad(f"{len(raw)} bytes, more than a record's {MAX_RECORD_BYTES}")
    try:
        doc = json.loads(raw)
    except (ValueError, RecursionError) as exc:
        raise bad(f"not valid JSON ({str(exc)[:80]})") from None
    if not isinstance(doc, dict):
        raise bad(f"a JSON {type(doc).__name__}, not an object")
    if not isinstance(doc.get("run_id"), str) or not doc["run_id"]:
        raise bad("'run_id' missing or not a string")
    if doc.get("status") not in ("complete", "partial"):
        raise bad(f"'status' is {doc.get('status')!r}, not 'complete' or 'partial'")
    files = doc.get("files")
    if not isinstance(files, dict):
        raise bad(f"'files' is a {type(files).__name__}, not an object of file name -> size and SHA-256")
    for n, meta in files.items():
        if not _safe_name(n) or n == RECORD:
            raise bad(f"'files' names {n!r}, not a file of the set")
        if (not isinstance(meta, dict) or type(meta.get("bytes")) is not int or meta["bytes"] < 0
                or not isinstance(meta.get("sha256"), str) or len(meta["sha256"]) != 64
                or any(c not in "0123456789abcdef" for c in meta["sha256"])):
            raise bad(f"'files'.{n!r} is not {{'bytes': size, 'sha256': 64 hex digits}}")
    return doc


def _read_from(p: Path, record: Path, dirs, load) -> tuple[dict, dict]:
    """Read the record at ``record`` and check its files, each looked up in ``dirs`` in order.

    Returns ``(record, {name: bytes})`` for the names in ``load`` (read once, checked against the
    record's SHA-256: what is returned is one set). Raises :class:`_Unsettled` when a file is
    missing or differs while a journal is present (a commit in progress), else
    :class:`ResultSetError`.
    """
    try:
        with open(record, "rb") as f:
            raw = f.read(MAX_RECORD_BYTES + 1)
    except FileNotFoundError:
        if journals(p):
            raise _Unsettled() from None
        raise ResultSetError(f"{p}: no valid completion record {RECORD} (missing); not a complete result set "
                             "(not written by vnsim, or its first write was interrupted)") from None
    except OSError as exc:
        raise ResultSetError(f"{record}: cannot be read: {exc.strerror or exc}") from None
    doc = validate_record(raw, record)
    data = {}
    for n, meta in doc["files"].items():
        q = next((d / n for d in dirs if os.path.lexists(d / n)), p / n)
        try:
            st = q.stat()
            if not stat.S_ISREG(st.st_mode):
                raise ResultSetError(f"{q}: listed in {RECORD} but not a regular file")
            h = hashlib.sha256()
            buf = bytearray() if n in load else None
            with open(q, "rb") as f:
                for block in iter(lambda: f.read(1 << 20), b""):
                    h.update(block)
                    if buf is not None:
                        buf += block
            ok = h.hexdigest() == meta["sha256"]
        except FileNotFoundError:
            if journals(p):
                raise _Unsettled() from None
            raise ResultSetError(f"{p}: {n} listed in {RECORD} is missing") from None
        except OSError as exc:
            raise ResultSetError(f"{q}: cannot be read: {exc.strerror or exc}") from None
        if not ok:
            if journals(p):
                raise _Unsettled()
            raise ResultSetError(f"{p}: {n} does not match {RECORD} (another run's file, or damaged)")
        if buf is not None:
            data[n] = bytes(buf)
    return doc, data


def _try_recover(p: Path, names) -> str:
    """Finish a killed writer's journal in ``p`` as a reader: ``"done"``, ``"busy"`` (a live writer
    holds the lock: the journal is its commit in progress) or ``"readonly"`` (cannot be written)."""
    lock = DirLock(p, str(p))
    try:
        lock.open(role="reader", wait_for_readers=0.0)
    except OutDirBusy:
        return "busy"
    except OutDirError:
        return "readonly"
    try:
        recover(p)
        clean_stale(p, names)
    except OSError as exc:
        if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
            return "readonly"
        raise ResultSetError(f"{p}: finishing an interrupted commit failed: {exc.strerror or exc}") from None
    finally:
        lock.close()
    return "done"


def _read_reconstructed(p: Path, load) -> tuple[dict, dict]:
    """Read ``p`` as its recovery would leave it, without writing (a read-only directory)."""
    for trash in journals(p):
        if _record_id(p / RECORD) == trash.name[len(OLD_PREFIX):]:
            continue  # past its commit point: the set in p is the new one
        record = trash / RECORD if (trash / RECORD).exists() else p / RECORD
        doc, data = _read_from(p, record, (trash, p), load)
        which = "the set from before it"
        break
    else:
        doc, data = _read_from(p, p / RECORD, (p,), load)
        which = "the set it committed"
    warnings.warn(f"{p}: an interrupted commit could not be finished here (not writable); read {which} "
                  f"(run {doc['run_id']}); the next vnsim run into it with write access finishes it",
                  RecoveryWarning, stacklevel=3)
    return doc, data


def read_set(out, names=(), load=(), wait: float | None = None) -> tuple[dict, dict]:
    """Read the result set in ``out`` as the next writer would find it: recover first, then read.

    Parameters
    ----------
    out : the result directory
    names : the file names of this kind of set (its temporary files are removed by a recovery)
    load : the names whose bytes are returned (read once and checked against the record)
    wait : seconds to wait for a live writer's commit (default :data:`READ_WAIT_S`)

    Returns
    -------
    (dict, dict)
        the completion record, and ``{name: bytes}`` for the names in ``load``.

    Raises
    ------
    ResultSetError
        no complete set (the message names the file and what is wrong).
    CommitInProgress
        a live writer's commit did not finish within ``wait`` seconds.

    A reader that finds a journal and no live writer finishes it under the lock (rolled back
    before the commit point, forward after it); in a read-only directory it reads what the
    recovery would leave, with a :class:`RecoveryWarning`. A live writer that is computing
    leaves the old set in place, so the old set is read without waiting.
    """
    p = _reader_path(out)
    deadline = time.monotonic() + (READ_WAIT_S if wait is None else wait)
    while True:
        if journals(p) and _try_recover(p, names) == "readonly":
            return _read_reconstructed(p, load)
        try:
            return _read_from(p, p / RECORD, (p,), load)
        except _Unsettled:
            pass
        if time.monotonic() >= deadline:
            raise CommitInProgress(f"{p}: a commit into it is in progress ({_holder(p)}) and did not finish "
                                   f"within {READ_WAIT_S if wait is None else wait:g} s; read it again when it has")
        time.sleep(0.01)


def _holder(p: Path) -> str:
    for lock in (p.parent / f".{p.name}{LOCK_SUFFIX}", p / LOCK_SUFFIX):
        try:
            return f"vnsim process {lock.read_text().split()[0]}"
        except (OSError, IndexError):
            pass
    return "another vnsim process"


def read_record(out) -> dict:
    """The completion record of a result directory, after checking that every file matches it.

    Recovers an interrupted commit first, as :func:`read_set` does. Raises
    :class:`ResultSetError` (a ``ValueError``) naming the problem when there is no record, a
    file is missing or its size or SHA-256 differs (a set mixed from two runs, or damaged).
    """
    return read_set(out)[0]


class held:
    """The lock of an existing result directory, for a process that writes a derived file into it
    (``vnsim plot``): waits for a reader's recovery, refuses a writer (:class:`OutDirBusy`), and
    finishes a killed writer's journal before its body runs.

    Parameters
    ----------
    out : the result directory
    names : the file names of its kind (with the derived ones), for the recovery's clean-up
    label : how the directory is named in messages
    """

    def __init__(self, out, names=(), label: str | None = None):
        self.path = _reader_path(out)
        self.names = tuple(names)
        self._lock = DirLock(self.path, label or str(out))

    def __enter__(self) -> Path:
        self._lock.open(role="writer")
        try:
            recover(self.path)
            clean_stale(self.path, self.names)
        except BaseException:
            self._lock.close()
            raise
        return self.path

    def __exit__(self, *exc):
        self._lock.close()
        return False
