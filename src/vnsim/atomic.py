"""The one atomic file writer: a file is whole or absent, never half written.

Every file vnsim writes outside a result set's staging directory goes through
:func:`atomic_write` (result files, ``sweep.json``, sweep fragments, the live nodes' counters,
reports): written under a temporary name next to it, then renamed onto it (``os.replace`` is
atomic on one file system), so a reader, a crash or a full disk never leaves a partial file.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

#: the signals :func:`atomic_write` holds off with ``hold_signals`` (the ones that stop a node)
HELD_SIGNALS = (signal.SIGTERM, signal.SIGINT)


def atomic_write(path, write, *, fsync: bool = False, hold_signals: bool = False) -> None:
    """``write(tmp)`` then rename ``tmp`` onto ``path``; the temporary file never outlives a failure.

    Parameters
    ----------
    path : the file to write (its directory must exist)
    write : ``write(tmp)`` writes the whole content to the :class:`~pathlib.Path` ``tmp``
    fsync : flush the content to the disk before the rename, so that after a power loss the
        file is the old one or the new one, not an empty one (the sweep's fragments, which a
        resumed sweep trusts)
    hold_signals : ignore SIGTERM and SIGINT while writing and renaming (main thread only):
        a process told to stop right after it finished must still leave the whole file
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    held = {sig: signal.signal(sig, signal.SIG_IGN) for sig in HELD_SIGNALS} if hold_signals else {}
    try:
        write(tmp)
        if fsync:
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        for sig, handler in held.items():
            signal.signal(sig, handler)
