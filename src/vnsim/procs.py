"""Child processes that die with their parent: sweep workers, Dask workers, live nodes.

A process started by vnsim must not outlive the process that started it, whatever ends that
one (``kill -9`` included): a worker left running holds memory and CPU, a live node its UDP
port. Two mechanisms, both set up in the child:

* :func:`die_with_parent`: Linux's ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (through ``ctypes``):
  the kernel kills the child the moment its parent dies (strictly: the parent *thread* that
  created it; vnsim starts its children from threads that live as long as the children are
  needed). Kept across ``exec``, so it can be set in ``preexec_fn`` of :class:`subprocess.Popen`.
* :func:`watch_parent`: a daemon thread that polls every :data:`WATCH_S` seconds whether a given
  process is still alive and ends this process (``os._exit``) when it is not. For children
  whose parent is not the process to follow (a Dask worker started by a nanny) and where
  ``prctl`` is missing (not Linux).

Both check once at once that the parent is still there, so a parent killed before the child
set them up is noticed too.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

#: seconds between two looks of :func:`watch_parent` (a dead parent is noticed within this)
WATCH_S = 0.25
_PR_SET_PDEATHSIG = 1


_prctl_fn = None


def _prctl():
    """libc's ``prctl`` (None where there is none); looked up once, so that a ``preexec_fn`` made
    by :func:`preexec` does no library loading between ``fork`` and ``exec``."""
    global _prctl_fn
    if _prctl_fn is None and sys.platform.startswith("linux"):
        try:
            import ctypes

            _prctl_fn = ctypes.CDLL(None, use_errno=True).prctl
        except (OSError, AttributeError):
            _prctl_fn = False
    return _prctl_fn or None


def die_with_parent(parent_pid: int | None = None, sig: int = signal.SIGKILL) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux); True if set.

    ``parent_pid``: the pid the caller expects as parent; if this process was already
    re-parented (the parent died first), it exits at once.
    """
    fn = _prctl()
    ok = bool(fn) and fn(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)
    return ok


def preexec(parent_pid: int | None = None):
    """A ``preexec_fn`` for :class:`subprocess.Popen`: the child dies with ``parent_pid`` (this process)."""
    parent_pid = os.getpid() if parent_pid is None else parent_pid
    _prctl()
    return lambda: die_with_parent(parent_pid)


def alive(pid: int) -> bool:
    """Whether process ``pid`` exists (and is not a zombie)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except OSError:
        return True


def watch_parent(pid: int, interval: float = WATCH_S) -> threading.Thread:
    """End this process (``os._exit(1)``) within ``interval`` s of process ``pid`` ending."""
    if not alive(pid):
        os._exit(1)

    def loop(ev=threading.Event()):
        while not ev.wait(interval):
            if not alive(pid):
                os._exit(1)

    t = threading.Thread(target=loop, name=f"vnsim-watch-{pid}", daemon=True)
    t.start()
    return t


def follow(pid: int) -> None:
    """Both: die with parent ``pid`` (prctl when it is our parent) and watch it (any case)."""
    if os.getppid() == pid:
        die_with_parent(pid)
    watch_parent(pid)
