"""Reading a user's input file with limits: a regular file, of bounded size.

A device (``/dev/zero``), a FIFO or a runaway file would otherwise be read until memory runs
out; :func:`read_bounded` refuses them in one line, through the caller's error class.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["open_regular", "read_bounded"]


def open_regular(path: str | Path, what: str, error: type[Exception]) -> int:
    """A read-only descriptor of ``path`` if it is a regular file, else ``error`` (one line).

    Opened non-blocking, so that a FIFO without a writer is refused instead of waited on (for a
    regular file the flag changes nothing). FileNotFoundError propagates.
    """
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise error(f"{path}: not a regular file, so not a {what}")
    return fd


def read_bounded(path: str | Path, limit: int, what: str, error: type[Exception]) -> bytes:
    """The bytes of ``path`` (a regular file of at most ``limit`` bytes), else ``error``.

    ``what`` names the file's role in the message ("parameter file", "track file", …).
    FileNotFoundError propagates (callers word it their own way).
    """
    path = Path(path)
    try:
        with open(open_regular(path, what, error), "rb") as fh:
            data = fh.read(limit + 1)
    except (FileNotFoundError, error):
        raise
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise error(f"{path}: larger than {limit} bytes, so not a {what}")
    return data
