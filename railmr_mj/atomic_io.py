"""Atomic, verified writes: a result file is complete or absent, never truncated or mixed.

Each writer puts the bytes into a temp file in the target's folder, reads them back (a
``.npz`` is reopened with every array checked), fsyncs, gives the file the mode a plain
``open`` would (0666 less the umask: ``mkstemp``'s 0600 would hide results from the other
users of a cluster), and renames it over the target. On any failure (a full disk, a signal)
the temp file is removed and an ``OSError`` naming the *target* is raised.

A module of the base layer, so that every writer uses it (the reproduction's reports too);
:mod:`railmr_mj.apps.atomic_io` is its name for the applications.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Iterator, Mapping

import numpy as np

__all__ = ["write_bytes", "write_text", "write_npz", "npz_headers", "replacing", "file_mode"]


def file_mode() -> int:
    """The mode ``open(path, "w")`` gives a new file: 0o666 less the process umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _commit(tmp: str, path: Path) -> None:
    os.chmod(tmp, file_mode())
    os.replace(tmp, path)
    try:  # the rename itself durable
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_bytes(path: str | Path, data: bytes, verify=None) -> str:
    """Write ``data`` to ``path`` atomically; ``verify(tmp_path)`` may check the temp file.

    Returns the SHA-256 (hex) of the bytes written. Raises OSError (filename = ``path``).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        with open(tmp, "rb") as fh:
            if fh.read() != data:
                raise OSError(errno.EIO, "written bytes read back differently", str(path))
        if verify is not None:
            verify(tmp)
        _commit(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and getattr(exc, "filename", None) != str(path):
            raise OSError(exc.errno or errno.EIO, exc.strerror or str(exc), str(path)) from None
        raise
    return hashlib.sha256(data).hexdigest()


def write_text(path: str | Path, text: str) -> str:
    """:func:`write_bytes` of ``text`` in UTF-8; returns its SHA-256."""
    return write_bytes(path, text.encode("utf-8"))


def write_npz(path: str | Path, arrays: Mapping[str, np.ndarray]) -> str:
    """An ``.npz`` of ``arrays`` (stored, not compressed: ``np.savez``), written atomically and
    checked; returns the file's SHA-256.

    The check: the file reads back byte for byte as ``np.savez`` made it (:func:`write_bytes`:
    every array's bytes, each float's bit pattern, NaN included), and reopened as an archive it
    lists every array with its dtype and shape (:func:`npz_headers`). Why stored: zlib
    (``np.savez_compressed``) took 0.7–1 s for a 10 s run's 10 MB, 2–3× the run's simulation,
    for 20 % less size (simulated signals compress little); ``np.load`` reads both forms alike.
    """
    # A buffer of the archive's size up front: growing one 10 MB buffer by doubling took as
    # long as writing the file.
    size = sum(np.asarray(v).nbytes for v in arrays.values()) + 1024 * (len(arrays) + 4)
    buf = io.BytesIO(bytes(size))
    np.savez(buf, **arrays)
    buf.truncate()
    expected = {f"{name}.npy": (np.asarray(value).dtype, np.shape(value)) for name, value in arrays.items()}

    def verify(tmp: str) -> None:
        if npz_headers(tmp) != expected:
            raise OSError(errno.EIO, "the written archive lacks arrays or reads back differently",
                          str(path))

    return write_bytes(path, buf.getvalue(), verify)


def npz_headers(path: str | Path) -> dict[str, tuple[np.dtype, tuple[int, ...]]]:
    """{member: (dtype, shape)} of an ``.npz`` archive, from each member's ``.npy`` header (no
    array is read)."""
    out = {}
    with zipfile.ZipFile(path) as archive:
        for name in archive.namelist():
            with archive.open(name) as member:
                version = np.lib.format.read_magic(member)
                read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                        else np.lib.format.read_array_header_2_0)
                shape, _fortran, dtype = read(member)
            out[name] = (dtype, shape)
    return out


@contextlib.contextmanager
def replacing(path: str | Path, verify=None) -> Iterator[Path]:
    """A temp path beside ``path`` for a writer that needs a file name (a Rerun recording):
    when the block ends the file must be non-empty and pass ``verify(tmp_path)`` (if given); it
    is then fsynced and renamed over ``path``. On any failure the temp file is removed and an
    ``OSError`` names ``path``, not the temp file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        if os.path.getsize(tmp) == 0:  # a writer that wrote nothing, or lost it
            raise OSError(errno.EIO, "nothing was written", str(path))
        if verify is not None:
            verify(tmp)
        with open(tmp, "rb") as fh:  # written by another library: made durable here
            os.fsync(fh.fileno())
        _commit(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and getattr(exc, "filename", None) != str(path):
            raise OSError(exc.errno or errno.EIO, exc.strerror or str(exc), str(path)) from None
        raise
