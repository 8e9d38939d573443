"""A study's rows as one table: Parquet (typed) and CSV beside it."""

from __future__ import annotations

import csv
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


def write_table(rows: list[dict], path_stem: Path) -> tuple[Path, Path]:
    """`rows` -> `<stem>.parquet` and `<stem>.csv` (columns: the union of the rows' keys, first-seen order)."""
    cols: list[str] = []
    for r in rows:
        cols.extend(k for k in r if k not in cols)
    table = pa.table({c: [r.get(c) for r in rows] for c in cols})
    pq_path, csv_path = path_stem.with_suffix(".parquet"), path_stem.with_suffix(".csv")
    pq.write_table(table, pq_path)
    with open(csv_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({c: ("" if r.get(c) is None else r.get(c)) for c in cols})
    return pq_path, csv_path
