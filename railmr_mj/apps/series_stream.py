"""``timeseries.arrow``: a run's time series written chunk by chunk, complete and checked or absent.

One job: append the pieces of a chunked run (``sim/chunked_run.py``) to an Arrow IPC file
(the Feather v2 format: ``pyarrow.ipc.open_file``, ``pandas.read_feather``, polars, R's
arrow) one record batch per chunk, so that a run of any length is written in the memory of one
chunk. Columns: ``t`` (s), then one per component of the arrays of ``timeseries.npz``, named as
``--export`` names them (``q_0`` … ``q_8``, ``force_0`` …); :func:`read_series` gives them back as
``timeseries.npz``'s arrays. ``decimate`` N keeps every N-th row (rows 0, N, 2N, …: samples,
not averages).

Uncompressed: LZ4 through pyarrow wrote 3× slower than the uncompressed file on these signals
and saved next to nothing (measured, docs/performance.md "Long runs"); the format keeps the
choice to a reader.

Written as ``atomic_io.replacing`` writes (a temp file beside the target, renamed at the end):
the bytes go through a SHA-256 as pyarrow hands them over, the closed file is read back and
must give the same digest (every byte on disk as written), and reopened as an Arrow file it
must have the schema and the number of record batches written; the digest is the file's
(``summary.json``'s ``files``). Any failure removes the temp file and raises an OSError naming
the target.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np
import pyarrow as pa

from railmr_mj.apps import atomic_io

__all__ = ["SERIES_FILE", "SeriesStream", "open_stream", "read_series", "column_names"]

SERIES_FILE = "timeseries.arrow"
_BLOCK = 1 << 22  # bytes per read when checking the file


def column_names(name: str, value: np.ndarray) -> list[str]:
    """The columns of array ``name``: itself if 1-D, else ``name_0`` … (``--export``'s names)."""
    return [name] if value.ndim == 1 else [f"{name}_{j}" for j in range(value.shape[1])]


class _Hashing:
    """A binary file that hashes what is written to it (pyarrow writes through ``write``)."""

    def __init__(self, fh) -> None:
        self.fh, self.sha, self.closed = fh, hashlib.sha256(), False

    def write(self, data) -> int:
        self.sha.update(data)
        return self.fh.write(data)

    def flush(self) -> None:
        self.fh.flush()

    def close(self) -> None:
        self.closed = True

    def tell(self) -> int:
        return self.fh.tell()

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False


class SeriesStream:
    """The open ``timeseries.arrow`` of one run: :meth:`append` each chunk's arrays in order."""

    def __init__(self, fh, names: Sequence[str], decimate: int = 1) -> None:
        if decimate < 1:
            raise ValueError(f"decimate must be a whole number >= 1, got {decimate}")
        self._sink = _Hashing(fh)
        self._names = tuple(names)
        self._decimate = decimate
        self._writer = None
        self.schema: pa.Schema | None = None
        self.batches = 0
        self.rows = 0

    def append(self, row0: int, arrays: Mapping[str, np.ndarray]) -> None:
        """Rows ``row0`` … of the run (``arrays``: the series of ``timeseries.npz``, these rows)."""
        first = (-row0) % self._decimate
        columns, labels = [], []
        for name in self._names:
            value = np.asarray(arrays[name])[first::self._decimate]
            if value.ndim == 1:
                columns.append(pa.array(value))
            else:
                columns.extend(pa.array(np.ascontiguousarray(value[:, j])) for j in range(value.shape[1]))
            labels.extend(column_names(name, value))
        batch = pa.record_batch(columns, names=labels)
        if self._writer is None:
            self.schema = batch.schema
            self._writer = pa.ipc.new_file(self._sink, self.schema)
        self._writer.write_batch(batch)
        self.batches += 1
        self.rows += batch.num_rows

    def close(self) -> str:
        """Finish the file (its footer); returns the SHA-256 of every byte written."""
        if self._writer is None:
            raise OSError(errno.EIO, "nothing was written", SERIES_FILE)
        self._writer.close()
        self._sink.flush()
        return self._sink.sha.hexdigest()


def _check(path: Path, digest: str, stream: SeriesStream, target: Path) -> None:
    sha = hashlib.sha256()
    block = bytearray(_BLOCK)  # one buffer, reused: the check's memory does not grow with the file
    view = memoryview(block)
    with open(path, "rb", buffering=0) as fh:
        while n := fh.readinto(block):
            sha.update(view[:n])
    if sha.hexdigest() != digest:
        raise OSError(errno.EIO, "the time series reads back differently", str(target))
    with pa.memory_map(str(path)) as source:
        reader = pa.ipc.open_file(source)
        if reader.schema != stream.schema or reader.num_record_batches != stream.batches:
            raise OSError(errno.EIO, "the time series file lacks columns or chunks", str(target))


@contextlib.contextmanager
def open_stream(target: str | Path, names: Sequence[str], decimate: int = 1) -> Iterator[SeriesStream]:
    """A :class:`SeriesStream` into a temp file beside ``target``; when the block ends the file
    is closed, checked (module docstring) and renamed over ``target``, and ``stream.digest``
    holds its SHA-256. On any failure (the run's included) nothing is left at ``target``."""
    target = Path(target)
    with atomic_io.replacing(target) as tmp:
        with open(tmp, "wb") as fh:
            stream = SeriesStream(fh, names, decimate)
            yield stream
            stream.digest = stream.close()
            fh.flush()
        _check(tmp, stream.digest, stream, target)


def read_series(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a ``timeseries.arrow`` as ``timeseries.npz`` holds them: ``t`` (T,), ``q``
    (T, 9), … (columns ``name_j`` stacked in order)."""
    with pa.memory_map(str(path)) as source:
        table = pa.ipc.open_file(source).read_all()
    groups: dict[str, list[str]] = {}
    for label in table.column_names:
        base, _, j = label.rpartition("_")
        key = base if j.isdigit() and base else label
        groups.setdefault(key, []).append(label)
    out = {}
    for key, labels in groups.items():
        cols = [table.column(c).to_numpy() for c in labels]
        out[key] = cols[0] if labels == [key] else np.column_stack(cols)
    return out
