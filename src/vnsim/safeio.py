"""Reading input files within bounds: only a regular file, and at most a given number of bytes.

``os.stat``'s size cannot be trusted to bound a read: a character device (``/dev/zero``) or a
FIFO reports 0 bytes and then yields without end, or blocks forever. So a file is opened
without blocking (``O_NONBLOCK``: opening a FIFO with no writer returns at once), its type is
checked on the open descriptor (no race with a rename), and at most ``cap + 1`` bytes are
read, whatever the size says.
"""

from __future__ import annotations

import os
import stat

#: what a file is, for the messages (``S_ISREG`` files are read)
_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


class NotRegular(ValueError):
    """The path names something other than a regular file (its message says what it is)."""


class TooLarge(ValueError):
    """The file has more bytes than the cap."""


def kind(mode: int) -> str | None:
    """``None`` for a regular file, else what the ``st_mode`` ``mode`` names (``"a FIFO (named pipe)"`` …)."""
    if stat.S_ISREG(mode):
        return None
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def path_kind(path) -> str | None:
    """:func:`kind` of what ``path`` names (symbolic links followed); ``None`` also when it does not exist."""
    try:
        return kind(os.stat(path).st_mode)
    except (OSError, ValueError):
        return None


def read_capped(path, cap: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``cap`` of them.

    Raises
    ------
    NotRegular
        ``path`` is a directory, FIFO, device or socket (nothing is read from it).
    TooLarge
        it holds more than ``cap`` bytes (``cap + 1`` are read at most).
    OSError
        it cannot be opened or read (``FileNotFoundError`` …), for the caller's message.
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        what = kind(os.fstat(fd).st_mode)
        if what is not None:
            raise NotRegular(f"{what}, not a regular file")
        chunks, n = [], 0
        while n <= cap:
            b = os.read(fd, min(1 << 20, cap + 1 - n))
            if not b:
                break
            chunks.append(b)
            n += len(b)
    finally:
        os.close(fd)
    if n > cap:
        raise TooLarge(f"more than {cap} bytes")
    return b"".join(chunks)
