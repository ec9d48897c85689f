"""Append-only columns of numbers, in memory or spilled to a temporary file.

The offline validator keeps one value per sample and method (omega_hat, phi,
the variance) until the metrics, the CSV and the plot are computed after the
last sample. In memory that is 8 bytes a value; a two-hour log at 20 kHz has
144 M samples. :class:`Columns` with a ``directory`` writes each column to its
own raw file as it grows and reads it back in chunks, so memory stays bounded
whatever the record's length; without one it keeps the arrays.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

#: Samples per chunk read back from the columns.
CHUNK = 65536


class Columns:
    """Named 1-D columns of equal length that grow at the end.

    Parameters
    ----------
    dtypes : dict
        Column name -> numpy dtype.
    directory : path or None
        Where to spill (a temporary folder is made inside it and removed by
        :meth:`close`); None keeps the columns in memory.
    """

    def __init__(self, dtypes: dict[str, np.dtype | type], directory: str | Path | None = None):
        self.dtypes = {k: np.dtype(v) for k, v in dtypes.items()}
        self.n = 0
        self._dir: tempfile.TemporaryDirectory | None = None
        self._mem: dict[str, list[np.ndarray]] | None = None
        self._files: dict[str, object] = {}
        if directory is None:
            self._mem = {k: [] for k in self.dtypes}
        else:
            self._dir = tempfile.TemporaryDirectory(prefix="sensorless_", dir=directory)
            for k in self.dtypes:
                self._files[k] = open(Path(self._dir.name) / f"{k}.bin", "w+b")

    @property
    def spilled(self) -> bool:
        return self._mem is None

    def append(self, **cols: np.ndarray) -> None:
        """Append equal-length arrays, one per column (all columns)."""
        lengths = {np.shape(v)[0] for v in cols.values()}
        if set(cols) != set(self.dtypes) or len(lengths) != 1:
            raise ValueError(f"append needs all of {sorted(self.dtypes)} with one length")
        m = lengths.pop()
        if m == 0:
            return
        for k, v in cols.items():
            a = np.ascontiguousarray(v, dtype=self.dtypes[k])
            if self._mem is not None:
                self._mem[k].append(a.copy())
            else:
                f = self._files[k]
                f.seek(0, os.SEEK_END)
                f.write(a.tobytes())
        self.n += m

    def __len__(self) -> int:
        return self.n

    def read(self, start: int = 0, stop: int | None = None, names=None) -> dict[str, np.ndarray]:
        """Copies of rows [start, stop) of the columns ``names`` (all by default)."""
        stop = self.n if stop is None else min(stop, self.n)
        start = max(0, min(start, stop))
        out = {}
        for k in names or self.dtypes:
            dt = self.dtypes[k]
            if self._mem is not None:
                self._compact(k)
                out[k] = self._mem[k][0][start:stop].copy() if self._mem[k] else np.zeros(0, dt)
            else:
                f = self._files[k]
                f.flush()
                f.seek(start * dt.itemsize)
                out[k] = np.fromfile(f, dtype=dt, count=stop - start)
        return out

    def _compact(self, k: str) -> None:
        parts = self._mem[k]
        if len(parts) > 1:
            self._mem[k] = [np.concatenate(parts)]

    def chunks(
        self, start: int = 0, stop: int | None = None, size: int = CHUNK, names=None
    ) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
        """(first row, columns) of rows [start, stop) in chunks of ``size`` rows."""
        stop = self.n if stop is None else min(stop, self.n)
        for a in range(start, stop, size):
            yield a, self.read(a, min(a + size, stop), names)

    def search(
        self, name: str, values, side: str = "left", start: int = 0, stop: int | None = None
    ) -> np.ndarray:
        """np.searchsorted of ``values`` in rows [start, stop) of a sorted column.

        Indices are relative to ``start``. A spilled column is mapped for this
        call only, so the pages the binary search touched are released after it.
        """
        stop = self.n if stop is None else min(stop, self.n)
        if stop <= start:
            return np.zeros(np.shape(values), dtype=np.intp)
        if self._mem is not None:
            self._compact(name)
            return np.searchsorted(self._mem[name][0][start:stop], values, side=side)
        f = self._files[name]
        f.flush()
        mm = np.memmap(f, dtype=self.dtypes[name], mode="r", shape=(self.n,))
        try:
            return np.searchsorted(mm[start:stop], values, side=side)
        finally:
            del mm

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` rows."""
        n = max(0, min(n, self.n))
        for k, dt in self.dtypes.items():
            if self._mem is not None:
                self._compact(k)
                if self._mem[k]:
                    self._mem[k] = [self._mem[k][0][:n].copy()]
            else:
                self._files[k].truncate(n * dt.itemsize)
        self.n = n

    def close(self) -> None:
        for f in self._files.values():
            f.close()
        self._files = {}
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None
        if self._mem is not None:
            self._mem = {k: [] for k in self.dtypes}

    def __enter__(self) -> Columns:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
