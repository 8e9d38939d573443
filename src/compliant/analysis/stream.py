"""A log read in bounded chunks, and NumPy's reductions reproduced on it bit for bit.

A run's log grows with its length (85 float columns, ~680 bytes a control
cycle: 0.6 GB for an hour at 250 Hz); what reads it back after the run
(metrics, figures, export) must not hold it whole. `log_chunks` yields
consecutive row blocks of a log directory (one Parquet part at a time, a few
thousand rows a block) or of an in-memory log (views, no copy), group name ->
`(n,)` or `(n, k)` array as `read_log` gives them, for the groups asked for.
A run writes a part a second (`LogWriter.flush_every`), so an hour's log is
thousands of small files whose per-file cost (the footer, one column chunk
per column) dominates the read: the parts are read on `READ_THREADS` threads
(pyarrow releases the GIL) up to `READ_AHEAD` parts ahead of the consumer, in
order, so memory stays bounded and the blocks are the same.

Exact reductions. The metrics are NumPy's batch figures (`a.mean()`,
`a.std()`, `np.median`), and a streamed sum generally differs from them in
the last bits. `PairwiseSum(n)` gives the same bits as `np.add.reduce` of a
contiguous float64 array of `n` values fed in pieces of any size: NumPy sums a
contiguous array pairwise (numpy/_core/src/umath/loops_utils.h.src,
`pairwise_sum`): blocks of at most 128 values are summed by NumPy itself
(eight interleaved accumulators), larger ranges are split at half their
length rounded down to a multiple of 8, and the two halves added. The split
points depend on `n` only, so `n` must be known first (a counting pass).
`ExactMedian` is `np.median` of a stream of values with few distinct ones
(the time steps of a log) in memory bounded by their number.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from ..errors import ConfigError
from .log import _parts, _read_part, _resolve, read_schema

__all__ = ["CHUNK_ROWS", "log_chunks", "log_groups", "PairwiseSum", "ExactMedian", "is_log_path"]

CHUNK_ROWS = 8192  # rows per block: ~0.7 MB for every column of the thesis's log
READ_THREADS = min(2, os.cpu_count() or 1)  # parts read at once (1: in the caller's thread)
READ_AHEAD = 8  # parts read ahead of the consumer: ~1 MB of a second's part each
_PW_BLOCK = 128    # NumPy's PW_BLOCKSIZE


def is_log_path(log) -> bool:
    """Whether `log` names a log on disk (a log directory, a run directory or a .parquet file)."""
    return isinstance(log, (str, Path))


def log_groups(log) -> dict[str, int]:
    """Group name -> width (0 for a scalar) of a log dict or a log on disk."""
    if is_log_path(log):
        return {c.name: (c.width if c.components else 0) for c in read_schema(log)}
    return {k: (np.shape(v)[1] if np.ndim(v) == 2 else 0) for k, v in log.items()}


def log_chunks(log, names, chunk_rows: int | None = None) -> Iterator[dict[str, np.ndarray]]:
    """Consecutive row blocks of `log` (a dict as `read_log` returns, or a log on disk): group -> array.

    Only the groups `names` are read (missing ones are a ConfigError). A block from disk holds whole
    parts, about `chunk_rows` rows (default `CHUNK_ROWS`; at least one part); an in-memory log is cut
    into views.
    """
    chunk_rows = CHUNK_ROWS if chunk_rows is None else int(chunk_rows)
    names = list(dict.fromkeys(names))
    if not is_log_path(log):
        if not isinstance(log, Mapping):
            raise ConfigError(f"a log is a dict group -> array or a log directory, got {type(log).__name__}")
        arrays = {k: np.asarray(log[k]) for k in names}
        n = len(arrays[names[0]]) if names else 0
        for k, a in arrays.items():
            if len(a) != n:
                raise ConfigError(f"log columns {names[0]!r} and {k!r} have different lengths ({n}, {len(a)})")
        for i in range(0, n, chunk_rows):
            yield {k: a[i:i + chunk_rows] for k, a in arrays.items()}
        return
    p = _resolve(log)
    cols = {c.name: c for c in read_schema(p)}
    missing = [k for k in names if k not in cols]
    if missing:
        raise ConfigError(f"log {p} has no column {missing[0]!r}; columns: {sorted(cols)}")
    flat = [f for k in names for f in cols[k].flat]
    files = _parts(p) if p.is_dir() else [p]
    pending: list = []
    rows = 0
    for table in _read_parts(files, flat):
        pending.append(table)
        rows += table.num_rows
        if rows >= chunk_rows:
            yield _groups(pending, names, cols)
            pending, rows = [], 0
    if pending and rows:
        yield _groups(pending, names, cols)


def _read_parts(files, flat, threads: int | None = None, ahead: int = READ_AHEAD):
    """The columns `flat` of each part file, in order; read on `threads` threads up to `ahead` parts ahead."""
    def read(file):
        return _read_part(lambda f: pq.ParquetFile(f).read(columns=flat, use_threads=False), file)

    threads = READ_THREADS if threads is None else threads
    if threads < 2 or len(files) < 2:
        yield from map(read, files)
        return
    with ThreadPoolExecutor(threads, thread_name_prefix="log-read") as pool:
        it = iter(files)
        queued = deque(pool.submit(read, f) for _, f in zip(range(ahead), it))
        try:
            while queued:
                table = queued.popleft().result()  # a damaged part raises here, in order
                nxt = next(it, None)
                if nxt is not None:
                    queued.append(pool.submit(read, nxt))
                yield table
        finally:
            for f in queued:  # a consumer that stops early: the rest is not read
                f.cancel()


def _groups(tables, names, cols) -> dict[str, np.ndarray]:
    out = {}
    for k in names:
        c = cols[k]
        arrs = [np.concatenate([t.column(f).to_numpy() for t in tables]) for f in c.flat]
        out[k] = np.stack(arrs, axis=1) if c.components else arrs[0]
    return out


def _tree(n: int):
    """NumPy's pairwise summation of n values as a coroutine: yields how many values the next leaf takes,
    receives them (a contiguous array), returns the sum."""
    if n <= _PW_BLOCK:
        a = yield n
        return float(np.add.reduce(a))
    n2 = n // 2
    n2 -= n2 % 8
    left = yield from _tree(n2)
    right = yield from _tree(n - n2)
    return left + right


class PairwiseSum:
    """`np.add.reduce(a)` of a float64 array `a` of `n` values given in pieces (`add`), to the last bit.

    Memory: one leaf (at most 128 values) and the recursion's depth (log2 n). `value` once all n came.
    """

    def __init__(self, n: int):
        self.n = int(n)
        self._seen = 0
        self._buf: list[np.ndarray] = []
        self._have = 0
        self.value = 0.0 if self.n == 0 else None  # numpy: the sum of nothing is 0.0
        if self.n:
            self._gen = _tree(self.n)
            self._need = next(self._gen)

    def add(self, a) -> None:
        a = np.ascontiguousarray(a, dtype=float).ravel()
        if self._seen + a.size > self.n:
            raise ConfigError(f"PairwiseSum: {self._seen + a.size} values given for a sum of {self.n}")
        self._seen += a.size
        i = 0
        while i < a.size:
            take = a[i:i + self._need - self._have]
            i += take.size
            if self._have == 0 and take.size == self._need:
                leaf = take
            else:
                self._buf.append(take)
                self._have += take.size
                if self._have < self._need:
                    continue
                leaf = np.concatenate(self._buf)
                self._buf, self._have = [], 0
            try:
                self._need = self._gen.send(leaf)
            except StopIteration as done:
                self.value = 0.0 + done.value  # numpy adds the tree to its identity, 0.0


class ExactMedian:
    """`np.median` of a stream of float values, kept as value -> count (exact while few are distinct).

    A log's time steps take a handful of distinct values (t advances by one control period, rounded);
    above `max_distinct` distinct values the values themselves are kept, a simplification that holds
    memory proportional to the stream only for irregularly sampled logs.
    """

    def __init__(self, max_distinct: int = 4096):
        self._counts: dict[float, int] = {}
        self._spill: list[np.ndarray] = []
        self._max = max_distinct
        self.nan = False
        self.n = 0

    def add(self, a) -> None:
        a = np.asarray(a, dtype=float).ravel()
        if a.size == 0:
            return
        self.n += a.size
        if np.isnan(a).any():
            self.nan = True
        if self._spill:
            self._spill.append(a.copy())
            return
        v, c = np.unique(a, return_counts=True)
        for x, k in zip(v.tolist(), c.tolist()):
            self._counts[x] = self._counts.get(x, 0) + k
        if len(self._counts) > self._max:  # irregular steps: keep the values themselves
            self._spill = [np.repeat(np.array(list(self._counts), float), list(self._counts.values()))]
            self._counts = {}

    @property
    def value(self) -> float:
        if self.n == 0:
            raise ConfigError("median of no values")
        if self.nan:
            return float("nan")
        if self._spill:
            return float(np.median(np.concatenate(self._spill)))
        keys = sorted(self._counts)
        lo_rank, hi_rank = (self.n - 1) // 2, self.n // 2  # the middle value(s), 0-based ranks
        mid, seen = [], 0
        for x in keys:
            c = self._counts[x]
            for r in (lo_rank, hi_rank):
                if seen <= r < seen + c:
                    mid.append(x)
            seen += c
            if seen > hi_rank:
                break
        return float(np.median(np.array(mid[:1] if lo_rank == hi_rank else mid[:2])))
