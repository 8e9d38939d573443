"""Export a run's log as CSV or as a MATLAB file (the thesis analysed its data in MATLAB).

- `csv`: a header row of flat column names (`t, phase, q_1, ..., f_e_y, ...`,
  see `log.py`), then one row per control cycle; floats with 15 significant
  digits, integer columns as integers. The units go to a sidecar
  `<stem>.units.json` (`log.units.json` beside `log.csv`): one object, flat
  column name -> unit ("" for a code or a plain number), in column order, from
  the log's own schema (`Column.unit`, `EXPERIMENT_COLUMNS` for a run). Not a
  units row or a `#` comment line in the CSV: either breaks the default read
  of `pandas.read_csv` and MATLAB `readtable` (a units row turns every column
  into text); the sidecar leaves the CSV a plain table and reads back with
  `json.load` or MATLAB `jsondecode(fileread(...))` (flat names are valid
  MATLAB field names).
- `mat`: `scipy.io.savemat` (MATLAB 5 format, readable by MATLAB and Octave),
  one variable per column group: an `N x k` matrix for vectors (`q`, `f_e`,
  ...), an `N x 1` column for scalars (`t`, `phase`); plus a struct `columns`
  with, per group, its `components` (a char row, comma-separated), `unit`
  and `doc`. Group names are MATLAB identifiers by construction.

Both stream: the log is read in bounded chunks (`stream.log_chunks`), so an
hour's log exports in the memory of a minute's. The CSV is written chunk by
chunk. MATLAB stores a matrix column by column, so for the `.mat` each flat
column goes to a scratch file beside the output as the chunks pass; each
group is then written as one zlib-compressed MAT-5 matrix element from them
(`_write_matrix`, the format scipy's `savemat(do_compression=True)` writes),
after the `columns` struct, which `savemat` writes.
"""

from __future__ import annotations

import json
import shutil
import struct
import tempfile
import zlib
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .log import flat_units, read_schema
from .stream import log_chunks

__all__ = ["export", "units_path", "FORMATS"]

FORMATS = ("csv", "mat")


def export(run_dir, fmt: str, out=None) -> Path:
    """Write the log of `run_dir` (a run directory, a log directory or a .parquet file) as `fmt`.

    Default output: `<run_dir>/log.<fmt>`; csv also writes `units_path(out)`. Returns the written path.
    """
    if fmt not in FORMATS:
        raise ConfigError(f"unknown export format {fmt!r}; valid formats: {', '.join(FORMATS)}")
    src = Path(run_dir)
    cols = read_schema(src)
    if out is None:
        base = src.parent if src.is_file() or src.name == "log" else src
        out = base / f"log.{fmt}"
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    names = [c.name for c in cols]
    if fmt == "csv":
        flat_cols = [f for c in cols for f in c.flat]
        fmts = ["%d" if c.dtype.startswith("int") or c.dtype == "bool" else "%.15g" for c in cols for _ in c.flat]
        with open(out, "w", newline="") as fh:
            fh.write(",".join(flat_cols) + "\n")
            for chunk in log_chunks(src, names):
                if not len(chunk[names[0]]):
                    continue
                # float64 holds the int8/int32 codes exactly; savetxt with one format per column keeps them integral
                data = np.column_stack([np.asarray(chunk[k], dtype=float).reshape(len(chunk[k]), -1) for k in names])
                np.savetxt(fh, data, fmt=fmts, delimiter=",")
        units = flat_units(cols)
        units_path(out).write_text(json.dumps({f: units[f] for f in flat_cols}, indent=1) + "\n")
    else:
        from scipy.io import savemat  # noqa: PLC0415 (heavy: scipy.io, only for the .mat format)
        if "columns" in set(names):
            raise ConfigError("a log column named 'columns' clashes with the metadata struct of the .mat export")
        savemat(out, {"columns": {c.name: {"components": ",".join(c.components), "unit": c.unit, "doc": c.doc}
                                  for c in cols}}, do_compression=True, oned_as="column")
        with tempfile.TemporaryDirectory(prefix=".export-", dir=out.parent) as tmp:
            files = {f: open(Path(tmp) / f, "wb") for c in cols for f in c.flat}  # noqa: SIM115 (closed below)
            n = 0
            try:
                for chunk in log_chunks(src, names):
                    n += len(chunk[names[0]])
                    for c in cols:
                        a = np.asarray(chunk[c.name], dtype=c.dtype).reshape(len(chunk[c.name]), -1)
                        for j, f in enumerate(c.flat):
                            files[f].write(np.ascontiguousarray(a[:, j]).tobytes())
            finally:
                for fh in files.values():
                    fh.close()
            with open(out, "ab") as fh:
                for c in cols:
                    _write_matrix(fh, c.name, c.dtype, n, [Path(tmp) / f for f in c.flat], Path(tmp) / ".z")
    return out


# MAT-5 (MATLAB "Level 5" MAT-file format): element types and array classes by NumPy dtype
_MI = {"int8": 1, "uint8": 2, "int16": 3, "int32": 5, "float32": 7, "float64": 9, "int64": 12}
_MX = {"int8": 8, "uint8": 9, "int16": 10, "int32": 12, "float32": 7, "float64": 6, "int64": 14}
_MI_INT8, _MI_INT32, _MI_UINT32, _MI_MATRIX, _MI_COMPRESSED = 1, 5, 6, 14, 15
_LOGICAL = 0x0200


def _pad8(n: int) -> int:
    return (8 - n % 8) % 8


def _write_matrix(fh, name: str, dtype: str, rows: int, columns, scratch: Path) -> None:
    """Append to `fh` the compressed MAT-5 element of the rows x len(columns) matrix `name` whose
    columns are the raw files `columns` (NumPy `dtype`; bool as a logical uint8 array, as scipy does)."""
    logical = dtype == "bool"
    key = "uint8" if logical else dtype
    item = np.dtype(key).itemsize
    data = rows * len(columns) * item
    flags = _MX[key] | (_LOGICAL if logical else 0)
    nm = name.encode()
    body = (struct.pack("<IIII", _MI_UINT32, 8, flags, 0)
            + struct.pack("<IIii", _MI_INT32, 8, rows, len(columns))
            + struct.pack("<II", _MI_INT8, len(nm)) + nm + b"\0" * _pad8(len(nm))
            + struct.pack("<II", _MI[key], data))
    size = len(body) + data + _pad8(data)
    z = zlib.compressobj()
    with open(scratch, "wb") as out:
        out.write(z.compress(struct.pack("<II", _MI_MATRIX, size) + body))
        for col in columns:
            with open(col, "rb") as src:
                while block := src.read(1 << 20):
                    out.write(z.compress(block))
        out.write(z.compress(b"\0" * _pad8(data)))
        out.write(z.flush())
    fh.write(struct.pack("<II", _MI_COMPRESSED, scratch.stat().st_size))
    with open(scratch, "rb") as src:
        shutil.copyfileobj(src, fh, 1 << 20)


def units_path(csv_path) -> Path:
    """The units sidecar of a CSV export: `log.csv` -> `log.units.json`."""
    p = Path(csv_path)
    return p.with_name(p.stem + ".units.json")
