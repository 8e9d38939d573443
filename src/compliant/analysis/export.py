"""Export a run's log as CSV or as a MATLAB file (the thesis analysed its data in MATLAB).

- `csv`: a header row of flat column names (`t, phase, q_1, ..., f_e_y, ...`,
  see `log.py`), then one row per control cycle; floats with 15 significant
  digits, integer columns as integers.
- `mat`: `scipy.io.savemat` (MATLAB 5 format, readable by MATLAB and Octave),
  one variable per column group: an `N x k` matrix for vectors (`q`, `f_e`,
  ...), an `N x 1` column for scalars (`t`, `phase`); plus a struct `columns`
  with, per group, its `components` (a char row, comma-separated), `unit`
  and `doc`. Group names are MATLAB identifiers by construction.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .log import read_log, read_schema

__all__ = ["export", "FORMATS"]

FORMATS = ("csv", "mat")


def export(run_dir, fmt: str, out=None) -> Path:
    """Write the log of `run_dir` (a run directory, a log directory or a .parquet file) as `fmt`.

    Default output: `<run_dir>/log.<fmt>`. Returns the written path.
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
    if fmt == "csv":
        flat = read_log(src, flat=True)
        names = list(flat)
        n = len(flat[names[0]]) if names else 0
        dt = {f: c.dtype for c in cols for f in c.flat}
        fmts = ["%d" if dt[f].startswith("int") or dt[f] == "bool" else "%.15g" for f in names]
        # float64 holds the int8/int32 codes exactly; "%d" prints them as integers
        data = np.column_stack([flat[f].astype(float) for f in names])
        with open(out, "w", newline="") as fh:
            fh.write(",".join(names) + "\n")
            if n:
                # savetxt with one format per column keeps integers integral
                np.savetxt(fh, data, fmt=fmts, delimiter=",")
    else:
        from scipy.io import savemat
        if "columns" in {c.name for c in cols}:
            raise ConfigError("a log column named 'columns' clashes with the metadata struct of the .mat export")
        log = read_log(src)
        mdict = {c.name: np.asarray(log[c.name]).reshape(len(log[c.name]), -1) for c in cols}
        mdict["columns"] = {c.name: {"components": ",".join(c.components), "unit": c.unit, "doc": c.doc}
                            for c in cols}
        savemat(out, mdict, do_compression=True, oned_as="column")
    return out
