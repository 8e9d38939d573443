"""Incremental columnar run log: one small Parquet part file per flushed batch.

Format choice: **Parquet** (through pyarrow, already a dependency) rather than
HDF5. pandas (`pd.read_parquet(log_dir)`), polars
(`pl.read_parquet(f"{log_dir}/*.parquet")`), pyarrow (`pq.read_table(log_dir)`)
and MATLAB (`parquetread` since R2019a; `readall(parquetDatastore(log_dir))`
for the whole directory) all open it without an extra dependency; HDF5 would
add h5py, and an HDF5 file left open by a crashed writer can be corrupt.

Crash safety. A Parquet file is readable only once its footer is written, so
a single `ParquetWriter` file is lost if the process dies before `close()`.
Instead each `flush()` writes its rows as a complete file
`part-00000.parquet`, `part-00001.parquet`, ... in the log directory: it is
first written as the hidden `.part-NNNNN.parquet.tmp` and then renamed
(atomic on POSIX), so a crash at any moment leaves only complete parts
(readers skip names starting with `.` or `_`). A crash or a safety stop
therefore loses at most the rows appended since the last flush
(`flush_every` rows, 1 s at 250 Hz by default); `with LogWriter(...)` flushes
on any exit, including an exception. Parts are not fsync'ed: this protects
against a dying process, not against power loss (pass `fsync=True` for that).

Background writing (`background=True`, what the experiment runner uses).
Encoding and writing a part takes about 2 ms, half a control period, once a
second: in the loop's thread that is an overrun on a real-time loop and
~9 us per cycle of a simulated run. With `background=True`, `flush()` hands
the full buffers to one writer thread (pyarrow releases the GIL while it
encodes and writes, so on a second core it costs the loop nearly nothing)
and the loop goes on in a second set of buffers. Parts keep their order and
their tmp-then-rename writing; `close()` (and so `with`) waits until every
part is on disk, and an error in the writer is raised by the next `flush` or
`close`. A crash of the process then loses at most the rows of the part in
flight as well (two flushes' worth).

Columns. A log has column *groups*: a scalar (`t`, `phase`) or a vector
(`q`, `f_e`). In the file each vector is split into flat columns named
`<group>_<component>`; components are `1..k` for joint vectors (`q_1..q_6`,
the thesis's joint numbering), `x, y, z` for positions, `phi, theta, psi` for
XYZ Euler angles (R = Rx(phi) Ry(theta) Rz(psi), thesis eq. 2.6), and
`x, y, z, mx, my, mz` for wrenches (linear part first). Group names are
identifiers (letters, digits, `_`), so they are valid MATLAB variable names.
The group layout, units and descriptions are stored as JSON in every part's
schema metadata (key `compliant.columns`) and in `_schema.json`, written when
the log is opened (so an empty log still has its schema); `read_log` uses
them to rebuild `(N, k)` arrays. NaN is allowed in any float column (for
example `f_true` on real hardware, where it is not measured).

The default schema of the thesis experiments is `EXPERIMENT_COLUMNS` (one
row per 4 ms control cycle); `PHASE_*` give the `phase` codes. `f_ref` is the
*task* force reference (30 N along y in the thesis), the one the thesis plots
and measures the force error against, also for Z3 whose controller uses
`f_d = 0` internally. `e_pos` is the signed radius error of the tip on the
circle in the xz-plane (`|p_xz - c_xz| - r`), `e_f = f_e_y - f_ref_y`.
"""

from __future__ import annotations

import atexit
import json
import os
import queue
import re
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import ConfigError, ShapeError

__all__ = [
    "Column", "EXPERIMENT_COLUMNS", "experiment_columns", "LogWriter", "read_log", "read_schema",
    "flat_names", "flat_units", "PHASE_BIAS", "PHASE_APPROACH", "PHASE_SWITCH", "PHASE_CIRCLE",
    "PHASE_DONE", "PHASE_RETREAT", "PHASE_NAMES", "LOG_DIRNAME",
]

LOG_DIRNAME = "log"             # a run directory keeps its log in <run_dir>/log/
RUN_MARKERS = ("config.toml", "metrics.json")  # a folder holding either is a run directory
_META_KEY = b"compliant.columns"
_SCHEMA_FILE = "_schema.json"
_PART_RE = re.compile(r"^part-(\d{5,})\.parquet$")
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_DTYPES = ("float64", "float32", "int8", "int16", "int32", "int64", "bool")

PHASE_BIAS = 0        # F/T bias and tool identification
PHASE_APPROACH = 1    # free motion toward the plate
PHASE_SWITCH = 2      # contact detected: controller switch and force ramp, the tip holds
PHASE_CIRCLE = 3      # the circle at constant force, from its first cycle (metrics window origin)
PHASE_DONE = 4        # finished or safe stop
PHASE_RETREAT = 5     # back off the work-piece after the path (task.retreat_m > 0)
PHASE_NAMES = {PHASE_BIAS: "bias/identification", PHASE_APPROACH: "approach",
               PHASE_SWITCH: "contact switch/force ramp", PHASE_CIRCLE: "circle",
               PHASE_DONE: "done/safe", PHASE_RETREAT: "retreat"}

JOINTS = tuple(str(i) for i in range(1, 7))
XYZ = ("x", "y", "z")
EULER = ("phi", "theta", "psi")
WRENCH = ("x", "y", "z", "mx", "my", "mz")


@dataclass(frozen=True)
class Column:
    """One column group: `components == ()` for a scalar, else one suffix per component."""

    name: str
    components: tuple[str, ...] = ()
    dtype: str = "float64"
    unit: str = ""
    doc: str = ""

    @property
    def width(self) -> int:
        return max(1, len(self.components))

    @property
    def flat(self) -> tuple[str, ...]:
        if not self.components:
            return (self.name,)
        return tuple(f"{self.name}_{c}" for c in self.components)

    @property
    def flat_units(self) -> tuple[str, ...]:
        """The unit of each flat column. `unit` is one unit for every component, one per component
        (comma-separated), or, for a 6-vector, two: linear part, then angular (a wrench: "N, N m")."""
        units = tuple(u.strip() for u in self.unit.split(",")) if "," in self.unit else (self.unit,)
        if len(units) == 1:
            return units * self.width
        if len(units) == self.width:
            return units
        if len(units) == 2 and self.width == 6:
            return (units[0],) * 3 + (units[1],) * 3
        raise ConfigError(f"column {self.name!r}: unit {self.unit!r} does not fit its {self.width} components; "
                          "valid: one unit, one per component, or 'linear, angular' for a 6-vector")


def experiment_columns(n1: int = 6, n2: int = 6, frame: bool = False) -> tuple[Column, ...]:
    """The run log's columns for robot 1 with n1 joints and robot 2 with n2 (0: no robot 2 columns' values, NaN);
    `frame`: with the moving compliance frame's columns (`FRAME_COLUMNS`, a run whose compliance.frame is not fixed)."""
    j1 = tuple(str(i) for i in range(1, n1 + 1))
    j2 = tuple(str(i) for i in range(1, max(n2, 1) + 1))
    cols = _base_columns(j1, j2)
    return cols + FRAME_COLUMNS if frame else cols


# a moving compliance frame's columns, after the others (runs with compliance.frame = work-piece / estimated)
FRAME_COLUMNS = (
    Column("frame_euler", EULER, "float64", "rad", "compliance frame C in use, XYZ Euler angles of R_WC (W's axes before contact)"),
    Column("frame_w", XYZ, "float64", "rad/s", "angular velocity of C in W, as the laws take it"),
    Column("frame_held", (), "int8", "", "1: the estimated frame holds its last valid value (force below compliance.estimate_min_force_n)"),
)


def _base_columns(j1, j2) -> tuple[Column, ...]:
    return (
        Column("t", (), "float64", "s", "time since the start of the run"),
        Column("phase", (), "int8", "", "task phase: " + ", ".join(f"{k} = {v}" for k, v in PHASE_NAMES.items())),
        Column("q", j1, "float64", "rad", "robot 1 joint angles (encoders)"),
        Column("qd_hat", j1, "float64", "rad/s", "robot 1 estimated joint velocities"),
        Column("tau", j1, "float64", "N m", "robot 1 commanded joint torques"),
        Column("p_ref", XYZ, "float64", "m", "tip position reference in W"),
        Column("p", XYZ, "float64", "m", "tip position in W"),
        Column("euler_ref", EULER, "float64", "rad", "tip orientation reference, XYZ Euler angles in W"),
        Column("euler", EULER, "float64", "rad", "tip orientation, XYZ Euler angles in W"),
        Column("f_e", WRENCH, "float64", "N, N m", "measured compensated wrench exerted by the tip, at the tip, in W"),
        Column("f_true", WRENCH, "float64", "N, N m", "true contact wrench exerted by the tip (simulation), at the tip, in W"),
        Column("f_ref", WRENCH, "float64", "N, N m", "task force reference, at the tip, in W"),
        Column("e_pos", (), "float64", "m", "thesis circle: signed radius error of the tip (xz-plane); "
               "other paths: distance from the tip to its reference in the surface's tangent plane"),
        Column("e_f", (), "float64", "N", "force error along the force axis y_C of the compliance frame, f_e_yC - f_ref_yC "
               "(the thesis: f_e_y - f_ref_y)"),
        Column("q2", j2, "float64", "rad", "robot 2 joint angles"),
        Column("plate_p", XYZ, "float64", "m", "work-piece origin in W"),
        Column("plate_euler", EULER, "float64", "rad", "work-piece orientation, XYZ Euler angles in W"),
        Column("safety", (), "int8", "", "safety supervisor state: 0 = normal, non-zero = tripped (code of compliant.control)"),
    )


EXPERIMENT_COLUMNS: tuple[Column, ...] = experiment_columns(6, 6)  # the thesis arms


def _as_column(name: str, spec) -> Column:
    """Normalise one `columns` entry: int width, dtype string, component tuple or Column."""
    if isinstance(spec, Column):
        col = spec if spec.name == name else Column(name, spec.components, spec.dtype, spec.unit, spec.doc)
    elif isinstance(spec, bool) or spec is None:
        raise ConfigError(f"column {name!r}: spec {spec!r} is not valid; use a width (int >= 1), "
                          f"a dtype {_DTYPES}, a tuple of component names or a Column")
    elif isinstance(spec, (int, np.integer)):
        if spec < 1:
            raise ConfigError(f"column {name!r}: width must be >= 1, got {spec}")
        col = Column(name, () if spec == 1 else tuple(str(i) for i in range(1, int(spec) + 1)))
    elif isinstance(spec, str):
        col = Column(name, (), spec)
    elif isinstance(spec, (tuple, list)):
        col = Column(name, tuple(str(c) for c in spec))
    else:
        raise ConfigError(f"column {name!r}: spec {spec!r} is not valid; use a width (int >= 1), "
                          f"a dtype {_DTYPES}, a tuple of component names or a Column")
    if not _NAME_RE.match(col.name):
        raise ConfigError(f"column name {col.name!r} is not valid: use letters, digits and '_', "
                          "starting with a letter (a MATLAB-compatible identifier)")
    if col.dtype not in _DTYPES:
        raise ConfigError(f"column {name!r}: dtype {col.dtype!r} is not valid; valid: {_DTYPES}")
    for c in col.components:
        if not re.match(r"^[A-Za-z0-9_]+$", c):
            raise ConfigError(f"column {name!r}: component {c!r} must use letters, digits and '_'")
    return col


def _normalise(columns) -> tuple[Column, ...]:
    if isinstance(columns, dict):
        cols = tuple(_as_column(k, v) for k, v in columns.items())
    else:
        cols = tuple(_as_column(c.name, c) if isinstance(c, Column) else None for c in columns)
        if any(c is None for c in cols):
            raise ConfigError("columns must be a dict name -> spec or a sequence of Column")
    if not cols:
        raise ConfigError("a log needs at least one column")
    flat = [f for c in cols for f in c.flat]
    dup = sorted({f for f in flat if flat.count(f) > 1})
    if dup or len({c.name for c in cols}) != len(cols):
        raise ConfigError(f"column names collide after splitting vectors: {dup or [c.name for c in cols]}")
    return cols


def _schema_json(cols) -> str:
    return json.dumps([{"name": c.name, "components": list(c.components), "dtype": c.dtype,
                        "unit": c.unit, "doc": c.doc} for c in cols])


def _cols_from_json(text) -> tuple[Column, ...]:
    return tuple(Column(d["name"], tuple(d["components"]), d["dtype"], d.get("unit", ""), d.get("doc", ""))
                 for d in json.loads(text))


def flat_names(columns=EXPERIMENT_COLUMNS) -> list[str]:
    """Flat column names in file order (`t, phase, q_1, ..., q_6, ...`)."""
    return [f for c in _normalise(columns) for f in c.flat]


def flat_units(columns=EXPERIMENT_COLUMNS) -> dict[str, str]:
    """Flat column name -> its unit ("" for a dimensionless number or a code), in file order."""
    return {f: u for c in _normalise(columns) for f, u in zip(c.flat, c.flat_units)}


class LogWriter:
    """Append one row per control cycle; every `flush_every` rows a part file is written.

    `path` is the log directory (created; for a run, `<run_dir>/log`).
    `columns` maps a group name to a width (float64 vector named `name_1..`),
    a dtype string (scalar), a tuple of component names, or a `Column`; a
    sequence of `Column` (such as `EXPERIMENT_COLUMNS`, the default) works too.
    A directory that already holds parts is refused unless `overwrite=True`.
    """

    def __init__(self, path, columns=EXPERIMENT_COLUMNS, flush_every: int = 250,
                 overwrite: bool = False, fsync: bool = False, compression: str = "snappy",
                 background: bool = False):
        if isinstance(flush_every, bool) or not isinstance(flush_every, (int, np.integer)) or flush_every < 1:
            raise ConfigError(f"flush_every must be an int >= 1 (rows), got {flush_every!r}")
        self.columns = _normalise(columns)
        self.path = Path(path)
        self.flush_every = int(flush_every)
        self._fsync = bool(fsync)
        self._compression = compression
        self.path.mkdir(parents=True, exist_ok=True)
        old = _parts(self.path)
        if old and not overwrite:
            raise ConfigError(f"log directory {self.path} already holds {len(old)} part files; "
                              "choose a new directory or pass overwrite=True")
        for p in old:
            p.unlink()
        self._stats = [f for c in self.columns if c.name in ("t", "phase") for f in c.flat] or False
        self._meta_json = _schema_json(self.columns)
        (self.path / _SCHEMA_FILE).write_text(self._meta_json)
        fields = []
        for c in self.columns:
            fields += [pa.field(f, pa.from_numpy_dtype(np.dtype(c.dtype))) for f in c.flat]
        self._schema = pa.schema(fields, metadata={_META_KEY: self._meta_json.encode()})
        self._vec = {c.name: (c.width if c.components else 0) for c in self.columns}
        self._use(self._new_buffers())
        self._n = 0
        self._last_full = None  # (buffers, index) of the last row of the last flushed part (`last_row`)
        self._part = 0
        self.rows_written = 0
        self.closed = False
        # background writing: the writer thread, its queue of (final path, buffers, rows) and a pool of
        # two buffer sets (the one being filled and the one being written; flush waits for a free one)
        self._thread = None
        self._error: BaseException | None = None  # the writer's first failure (later parts are not written)
        self._reported = False
        if background:
            self._free: queue.Queue = queue.Queue()
            self._free.put(self._new_buffers())
            self._jobs: queue.Queue = queue.Queue()
            self._thread = threading.Thread(target=self._writer, name=f"LogWriter {self.path}", daemon=True)
            self._thread.start()
            # a daemon thread dies with the interpreter: a program that ends without close() would lose
            # the parts flush() already named; at exit the queue is written out first (close)
            atexit.register(self._close_at_exit)

    def _new_buffers(self) -> dict[str, np.ndarray]:
        return {c.name: np.zeros((self.flush_every, c.width), dtype=c.dtype) for c in self.columns}

    def _use(self, bufs: dict[str, np.ndarray]) -> None:
        """Make `bufs` the buffers appends go to."""
        self._bufs = bufs
        self._slots = [(c.name, self._vec[c.name], bufs[c.name]) for c in self.columns]
        # append_values: one row setter per group (scalars through a 1-D view of their (rows, 1) buffer)
        self._setters = [(b if c.components else b[:, 0]).__setitem__ for c, b in
                         ((c, bufs[c.name]) for c in self.columns)]

    def append(self, row: dict) -> None:
        """Buffer one row: `row[name]` is a scalar or a length-k vector for every group."""
        self._check_open()
        i = self._n
        if len(row) != len(self._vec):
            self._key_error(row)
        try:
            for name, k, buf in self._slots:
                v = row[name]
                if k and len(v) != k:
                    raise ShapeError(f"log column {name!r} must have {k} values, got {len(v)}")
                buf[i] = v
        except KeyError:
            self._key_error(row)
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ShapeError):
                raise
            raise ShapeError(f"log column {name!r} must be {f'a length-{k} vector' if k else 'a scalar'}, "
                             f"got {v!r}") from None
        self._n = i + 1
        if self._n == self.flush_every:
            self.flush()

    def append_values(self, values) -> None:
        """Trusted fast path of `append`: one value per group, in `columns` order (`names`), no dict.

        For a producer whose rows are fixed by construction (the runner's
        control loop): the lengths and keys are not checked per call (NumPy's
        assignment still rejects a vector that does not fit). Same buffers,
        flushes and files as `append`.
        """
        self._check_open()
        if len(values) != len(self._setters):
            raise ShapeError(f"log row needs {len(self._setters)} values (columns {list(self._vec)}), got {len(values)}")
        i = self._n
        for put, v in zip(self._setters, values):
            put(i, v)
        self._n = i + 1
        if self._n == self.flush_every:
            self.flush()

    def last_row(self) -> dict[str, np.ndarray] | None:
        """The row appended last, group -> value (a scalar, or a view of a vector), None before the first.

        For a reader beside the producer (the runner's `watch` hook, the live viewer): the views stay
        valid until the next append or flush; the part in flight is only read by the writer thread.
        """
        if self._n:
            bufs, i = self._bufs, self._n - 1
        elif self._last_full is not None:
            bufs, i = self._last_full
        else:
            return None
        return {c.name: (bufs[c.name][i] if c.components else bufs[c.name][i, 0]) for c in self.columns}

    def _check_open(self) -> None:
        """Refuse a row once the log is closed or its writer failed (every append says so)."""
        if self.closed:
            raise ConfigError(f"log {self.path} is closed; open a new LogWriter to append")
        if self._error is not None:
            self._raise_writer_error()

    @property
    def names(self) -> tuple[str, ...]:
        """Group names in row order (the order `append_values` takes)."""
        return tuple(c.name for c in self.columns)

    def _key_error(self, row):
        missing = [n for n in self._vec if n not in row]
        extra = [n for n in row if n not in self._vec]
        raise ConfigError(f"log row does not match the schema: missing {missing}, unknown {extra}; "
                          f"columns are {list(self._vec)}")

    def flush(self) -> Path | None:
        """Write the buffered rows as the next part file; return its path (None if nothing was buffered).

        With `background=True` the part is written by the writer thread: the path is where it will be.
        """
        self._raise_writer_error()
        return self._flush()

    def _flush(self) -> Path | None:
        n = self._n
        if n == 0:
            return None
        final = self.path / f"part-{self._part:05d}.parquet"
        if self._thread is None:
            self._write_part(final, self._bufs, n)
            self.rows_written += n
        else:
            full = self._bufs
            self._use(self._free.get())  # the other set (waits only if the writer is a whole part behind)
            self._jobs.put((final, full, n))
        self._part += 1
        self._n = 0
        self._last_full = (full if self._thread is not None else self._bufs, n - 1)
        return final

    def _writer(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            final, bufs, n = job
            try:
                if self._error is None:
                    self._write_part(final, bufs, n)
                    self.rows_written += n  # on disk (this thread's count; read after close)
            except BaseException as e:  # noqa: BLE001  (handed to the loop's thread, raised there)
                self._error = e
            finally:
                self._free.put(bufs)

    def _raise_writer_error(self, again: bool = True) -> None:
        """Raise the writer thread's failure (every flush after it; `close` only if nobody was told yet)."""
        e = self._error
        if e is not None and (again or not self._reported):
            self._reported = True
            raise ConfigError(f"log {self.path}: writing a part failed: {e}") from e

    def _write_part(self, final: Path, bufs: dict[str, np.ndarray], n: int) -> None:
        arrays = []
        for c in self.columns:
            b = bufs[c.name]
            arrays += [pa.array(b[:n, j]) for j in range(c.width)]
        table = pa.Table.from_arrays(arrays, schema=self._schema)
        tmp = self.path / f".{final.name}.tmp"
        # no dictionary encoding (useless for float signals) and statistics only
        # on t and phase: halves the cost of a part (about 1 ms for 85 columns)
        pq.write_table(table, tmp, compression=self._compression, use_dictionary=False,
                       write_statistics=self._stats)
        if self._fsync:
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, final)

    def close(self) -> None:
        """Flush what is buffered and wait for every part to be written; later appends are refused.

        Safe to call twice. Raises (ConfigError) if the writer thread failed on a part.
        """
        if self.closed:
            return
        self.closed = True
        try:
            if self._error is None:
                self._flush()
        finally:
            self._stop_writer()
        self._raise_writer_error(again=False)

    def _stop_writer(self) -> None:
        """Let the writer thread write out its queue and end (a second stop signal is harmless)."""
        if self._thread is not None:
            self._jobs.put(None)
            self._thread.join()
            self._thread = None
            atexit.unregister(self._close_at_exit)

    def _close_at_exit(self) -> None:
        try:
            self.close()
            if self._thread is not None:  # a close interrupted (Ctrl-C) before or in its join
                self._stop_writer()
                self._raise_writer_error(again=False)
        except Exception as e:  # noqa: BLE001  at exit there is nobody left to raise to
            print(f"compliant: {e}", file=sys.stderr)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc is None:
            self.close()
            return False
        try:  # the body's exception (a safety stop, Ctrl-C) stays the one raised
            self.close()
        except Exception as e:  # noqa: BLE001
            note = f"closing the log failed as well: {e}"
            if hasattr(exc, "add_note"):  # Python >= 3.11
                exc.add_note(note)
            else:
                print(f"compliant: {note}", file=sys.stderr)
        return False


def _parts(path: Path) -> list[Path]:
    found = [(int(m.group(1)), p) for p in path.iterdir() if (m := _PART_RE.match(p.name))]
    return [p for _, p in sorted(found)]


def _resolve(path) -> Path:
    p = Path(path)
    if p.is_dir() and not _parts(p) and not (p / _SCHEMA_FILE).exists() and (p / LOG_DIRNAME).is_dir():
        p = p / LOG_DIRNAME   # a run directory
    if not p.exists():
        raise ConfigError(f"no log at {p}: give a log directory (with part-*.parquet), a run directory "
                          "or a .parquet file")
    return p


def read_schema(path) -> tuple[Column, ...]:
    """Column groups of a log (directory, run directory or single Parquet file)."""
    p = _resolve(path)
    if p.is_dir():
        if (p / _SCHEMA_FILE).exists():
            try:
                return _cols_from_json((p / _SCHEMA_FILE).read_text())
            except (OSError, ValueError, KeyError, TypeError) as e:  # damaged or not ours (JSON, UTF-8, fields)
                raise ConfigError(f"log schema {p / _SCHEMA_FILE} cannot be read ({type(e).__name__}: {e})") from None
        parts = _parts(p)
        if not parts:
            raise ConfigError(f"log directory {p} holds neither {_SCHEMA_FILE} nor part-*.parquet files")
        p = parts[0]
    return _schema_from_file(p)


def _read_part(read, file: Path):
    """`read(file)` (a pyarrow reader); a damaged or truncated part is a ConfigError naming it."""
    try:
        return read(file)
    except (pa.ArrowException, OSError, ValueError) as e:
        raise ConfigError(f"log part {file} cannot be read ({e})".replace("\n", " ")) from None


def _schema_from_file(file: Path) -> tuple[Column, ...]:
    schema = _read_part(pq.read_schema, file)
    meta = schema.metadata or {}
    if _META_KEY in meta:
        return _cols_from_json(meta[_META_KEY].decode())
    # a foreign Parquet file: every column is a scalar group
    cols = []
    for f in schema:
        try:
            dt = np.dtype(f.type.to_pandas_dtype()).name
        except (NotImplementedError, TypeError):
            dt = "object"
        if dt not in _DTYPES or not _NAME_RE.match(f.name):
            raise ConfigError(f"Parquet file {file}: column {f.name!r} of type {f.type} is not a log column "
                              f"(valid dtypes: {_DTYPES})")
        cols.append(Column(f.name, (), dt))
    return tuple(cols)


def read_log(path, flat: bool = False) -> dict[str, np.ndarray]:
    """Read a whole log into NumPy arrays (pyarrow only; pandas is not needed).

    `path`: a log directory, a run directory holding `log/`, or one `.parquet`
    file. Returns group name -> `(N,)` array for scalars and `(N, k)` for
    vectors, in schema order; with `flat=True`, flat column name -> `(N,)`.
    An empty log (opened, nothing flushed) gives arrays with `N = 0`.
    """
    p = _resolve(path)
    cols = read_schema(p)
    files = _parts(p) if p.is_dir() else [p]
    pieces: dict[str, list[np.ndarray]] = {f: [] for c in cols for f in c.flat}
    for file in files:
        table = _read_part(pq.read_table, file)
        if set(table.column_names) != set(pieces):
            raise ConfigError(f"log part {file} has columns {table.column_names}, "
                              f"the log schema has {list(pieces)}")
        for f in pieces:
            pieces[f].append(table.column(f).to_numpy())
    out: dict[str, np.ndarray] = {}
    for c in cols:
        arrs = [np.concatenate(pieces[f]) if pieces[f] else np.zeros(0, dtype=c.dtype) for f in c.flat]
        if flat:
            out.update(zip(c.flat, arrs))
        elif c.components:
            out[c.name] = np.stack(arrs, axis=1)
        else:
            out[c.name] = arrs[0]
    return out


def looks_like_run(d) -> bool:
    """Whether folder `d` holds a run (one of `RUN_MARKERS`): the runner and the CLI refuse to write over one."""
    return any((Path(d) / m).is_file() for m in RUN_MARKERS)
