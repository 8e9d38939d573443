"""Run log (Parquet part files) and export: round trips, crash safety, bad input."""

import subprocess
import sys
import textwrap

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.io import loadmat

from compliant.analysis import EXPERIMENT_COLUMNS, Column, LogWriter, export, flat_names, read_log, read_schema
from compliant.errors import ConfigError, SafetyTrip, ShapeError

COLS = {"t": "float64", "phase": "int8", "q": 6, "p": ("x", "y", "z")}


def _row(i):
    return {"t": 0.004 * i, "phase": i % 5, "q": np.arange(6) + 0.1 * i, "p": [i, -i, 0.5 * i]}


def test_round_trip_parts_dtypes_and_flat_names(tmp_path):
    with LogWriter(tmp_path / "log", COLS, flush_every=3) as w:
        for i in range(7):
            w.append(_row(i))
    assert sorted(p.name for p in (tmp_path / "log").glob("part-*.parquet")) == [
        "part-00000.parquet", "part-00001.parquet", "part-00002.parquet"]
    assert w.rows_written == 7
    log = read_log(tmp_path / "log")
    assert list(log) == ["t", "phase", "q", "p"]
    assert log["q"].shape == (7, 6) and log["p"].shape == (7, 3) and log["t"].shape == (7,)
    assert log["phase"].dtype == np.int8
    np.testing.assert_array_equal(log["t"], 0.004 * np.arange(7))
    np.testing.assert_array_equal(log["q"][5], np.arange(6) + 0.5)
    np.testing.assert_array_equal(log["p"][:, 1], -np.arange(7))
    flat = read_log(tmp_path / "log", flat=True)
    assert list(flat) == ["t", "phase", "q_1", "q_2", "q_3", "q_4", "q_5", "q_6", "p_x", "p_y", "p_z"]
    # other readers see the same rows: pyarrow reads the directory as a dataset
    # and skips _schema.json
    table = pq.read_table(tmp_path / "log")
    assert table.num_rows == 7 and table.column_names == list(flat)


def test_experiment_schema_full_row(tmp_path):
    names = flat_names(EXPERIMENT_COLUMNS)
    assert len(names) == len(set(names))
    for n in ("t", "phase", "q_1", "q_6", "f_e_y", "f_true_mz", "euler_ref_phi", "p_ref_z", "e_pos", "e_f",
              "q2_6", "plate_euler_psi", "safety"):
        assert n in names
    rng = np.random.default_rng(0)
    rows = [{c.name: (rng.normal(size=c.width) if c.components else (3 if c.dtype == "int8" else rng.normal()))
             for c in EXPERIMENT_COLUMNS} for _ in range(5)]
    rows[2]["f_true"] = np.full(6, np.nan)          # not measured: NaN is allowed
    with LogWriter(tmp_path / "run" / "log") as w:
        for r in rows:
            w.append(r)
    log = read_log(tmp_path / "run")                 # a run directory resolves to run/log
    np.testing.assert_array_equal(log["f_e"], np.array([r["f_e"] for r in rows]))
    assert np.isnan(log["f_true"][2]).all() and log["safety"].dtype == np.int8
    assert [c.unit for c in read_schema(tmp_path / "run")][:3] == ["s", "", "rad"]


CRASH = textwrap.dedent("""
    import os, sys
    import numpy as np
    from compliant.analysis import LogWriter
    w = LogWriter(sys.argv[1], {"t": "float64", "phase": "int8", "q": 6}, flush_every=4)
    for i in range(10):                    # 2 flushes (8 rows), 2 rows still buffered
        w.append({"t": 0.004 * i, "phase": 3, "q": np.full(6, float(i))})
    # a half-written part, as if the process died inside flush()
    open(os.path.join(sys.argv[1], ".part-00002.parquet.tmp"), "wb").write(b"PAR1 garbage")
    os._exit(3)                            # no close(), no atexit, no flush
""")


def test_crash_leaves_flushed_rows_readable(tmp_path):
    d = tmp_path / "log"
    r = subprocess.run([sys.executable, "-c", CRASH, str(d)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 3, r.stderr
    log = read_log(d)
    np.testing.assert_array_equal(log["q"][:, 0], np.arange(8.0))
    np.testing.assert_array_equal(log["t"], 0.004 * np.arange(8))
    assert pq.read_table(d).num_rows == 8            # the hidden .tmp is skipped by pyarrow too


def test_safety_stop_in_with_block_flushes(tmp_path):
    with pytest.raises(SafetyTrip):
        with LogWriter(tmp_path / "log", COLS, flush_every=250) as w:
            w.append(_row(0))
            w.append(_row(1))
            raise SafetyTrip("joint 2 torque limit", t=0.004)
    assert read_log(tmp_path / "log")["q"].shape == (2, 6)
    with pytest.raises(ConfigError, match="closed"):
        w.append(_row(2))


def test_empty_log_has_its_schema(tmp_path):
    LogWriter(tmp_path / "log", COLS)                # opened, nothing flushed (crash before first flush)
    log = read_log(tmp_path / "log")
    assert log["q"].shape == (0, 6) and log["t"].shape == (0,)


def test_bad_rows_and_specs(tmp_path):
    w = LogWriter(tmp_path / "log", COLS)
    with pytest.raises(ShapeError, match="'q' must have 6"):
        w.append({**_row(0), "q": np.zeros(5)})
    with pytest.raises(ShapeError, match="'q'"):
        w.append({**_row(0), "q": 1.0})              # a scalar must not broadcast into a vector
    with pytest.raises(ShapeError, match="'t'"):
        w.append({**_row(0), "t": [1.0, 2.0]})
    with pytest.raises(ConfigError, match=r"missing \['p'\]"):
        w.append({k: v for k, v in _row(0).items() if k != "p"})
    with pytest.raises(ConfigError, match=r"unknown \['zz'\]"):
        w.append({**{k: v for k, v in _row(0).items() if k != "p"}, "zz": 1})
    assert w._n == 0                                 # nothing half-appended counts as a row
    w.append(_row(0))
    w.close()
    with pytest.raises(ConfigError, match="already holds 1 part"):
        LogWriter(tmp_path / "log", COLS)
    assert read_log(tmp_path / "log")["t"].size == 1
    LogWriter(tmp_path / "log", COLS, overwrite=True).close()
    assert read_log(tmp_path / "log")["t"].size == 0
    for bad in ({"1q": 3}, {"q": 0}, {"q": "complex128"}, {"q": 2, "q_1": 1}, {}):
        with pytest.raises(ConfigError):
            LogWriter(tmp_path / "x", bad)
    with pytest.raises(ConfigError, match="flush_every"):
        LogWriter(tmp_path / "x", COLS, flush_every=0)
    with pytest.raises(ConfigError, match="no log"):
        read_log(tmp_path / "nothing-here")


def _written(tmp_path, n=6):
    cols = [Column("t", (), "float64", "s"), Column("phase", (), "int8"),
            Column("q", tuple("123456"), "float64", "rad", "joint angles"), Column("e_f", (), "float64", "N")]
    with LogWriter(tmp_path / "run" / "log", cols, flush_every=4) as w:
        for i in range(n):
            w.append({"t": 0.004 * i, "phase": 3, "q": np.linspace(-1, 1, 6) * (i + 1) / 3.0, "e_f": np.pi * i})
    return tmp_path / "run"


def test_export_csv_round_trip(tmp_path):
    run = _written(tmp_path)
    out = export(run, "csv")
    assert out == run / "log.csv"
    lines = out.read_text().splitlines()
    assert lines[0] == "t,phase,q_1,q_2,q_3,q_4,q_5,q_6,e_f" and len(lines) == 7
    assert lines[1].split(",")[1] == "3"             # integer column written as an integer
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    flat = read_log(run, flat=True)
    for j, name in enumerate(flat):
        np.testing.assert_allclose(data[:, j], flat[name], rtol=1e-14, atol=0)


def test_export_mat_round_trip(tmp_path):
    run = _written(tmp_path)
    out = export(run / "log", "mat", out=tmp_path / "m" / "x.mat")
    m = loadmat(out, squeeze_me=False)
    log = read_log(run)
    assert m["q"].shape == (6, 6) and m["t"].shape == (6, 1)
    np.testing.assert_array_equal(m["q"], log["q"])
    np.testing.assert_array_equal(m["e_f"][:, 0], log["e_f"])
    assert m["phase"].dtype == np.int8 and (m["phase"] == 3).all()
    cols = loadmat(out, squeeze_me=True, struct_as_record=False)["columns"]
    assert cols.q.unit == "rad" and cols.q.components == "1,2,3,4,5,6" and cols.e_f.unit == "N"


def test_export_bad_format_names_valid_ones(tmp_path):
    run = _written(tmp_path)
    with pytest.raises(ConfigError, match="'xlsx'.*csv, mat"):
        export(run, "xlsx")
    assert not (run / "log.xlsx").exists()


@pytest.mark.parametrize("flush_every", [1, 3, 250])
def test_background_writer_writes_the_same_parts_in_order(tmp_path, flush_every):
    rows = [_row(i) for i in range(20)]
    for name, bg in (("fg", False), ("bg", True)):
        with LogWriter(tmp_path / name, COLS, flush_every=flush_every, background=bg) as w:
            for r in rows:
                w.append(r)
                w.append_values((r["t"], r["phase"], r["q"], r["p"]))
    fg, bg = sorted((tmp_path / "fg").glob("part-*")), sorted((tmp_path / "bg").glob("part-*"))
    assert [p.name for p in fg] == [p.name for p in bg] and len(bg) == -(-40 // flush_every)
    for a, b in zip(fg, bg):
        assert pq.read_table(a).equals(pq.read_table(b))
    assert not list((tmp_path / "bg").glob(".*.tmp")) and w._thread is None  # joined on close


def test_background_writer_error_reaches_the_loop_and_a_safety_stop_still_flushes(tmp_path, monkeypatch):
    w = LogWriter(tmp_path / "log", COLS, flush_every=2, background=True)

    def broken(final, bufs, n):
        raise OSError("disk full (test)")

    monkeypatch.setattr(w, "_write_part", broken)
    with pytest.raises(ConfigError, match="writing a part failed: disk full"):
        for i in range(4):  # two parts for the writer: the next flush or the close reports the failure
            w.append(_row(i))
        w.close()
    w.close()  # the writer is gone either way; closing again is a no-op
    assert w._thread is None and not list((tmp_path / "log").glob("part-*"))
    with pytest.raises(SafetyTrip):
        with LogWriter(tmp_path / "ok", COLS, flush_every=250, background=True) as w2:
            w2.append(_row(0))
            raise SafetyTrip("joint 2 torque limit", t=0.004)
    assert read_log(tmp_path / "ok")["q"].shape == (1, 6)


def test_after_a_writer_failure_appends_are_refused_by_name_and_the_count_is_of_rows_on_disk(tmp_path):
    w = LogWriter(tmp_path / "log", COLS, flush_every=2, background=True)
    real, calls = w._write_part, []

    def second_fails(final, bufs, n):
        calls.append(final.name)
        if len(calls) == 2:
            raise OSError("disk full (test)")
        real(final, bufs, n)

    w._write_part = second_fails
    with pytest.raises(ConfigError, match="writing a part failed: disk full"):
        for i in range(50):
            w.append_values((float(i), 0, np.zeros(6), np.zeros(3)))
    with pytest.raises(ConfigError, match="writing a part failed"):  # not an IndexError of a full buffer
        w.append(_row(99))
    try:
        w.close()
    except ConfigError:
        pass
    assert w.rows_written == 2 == len(read_log(tmp_path / "log")["t"])  # the part on disk, not the parts queued


def test_a_log_error_on_close_does_not_replace_the_exception_in_flight(tmp_path):
    w = LogWriter(tmp_path / "log", COLS, flush_every=250, background=True)
    w._write_part = lambda *a: (_ for _ in ()).throw(OSError("disk full (test)"))
    with pytest.raises(KeyboardInterrupt) as e:
        with w:
            w.append(_row(0))
            raise KeyboardInterrupt
    assert any("closing the log failed as well" in n for n in e.value.__notes__)


def test_a_program_that_never_closes_its_background_log_still_writes_the_flushed_parts(tmp_path):
    code = ("import numpy as np, sys\nfrom compliant.analysis.log import LogWriter\n"
            "w = LogWriter(sys.argv[1], {'t': 'float64', 'q': 6}, flush_every=100000, background=True)\n"
            "for i in range(100000 - 1):\n    w.append_values((float(i), np.zeros(6)))\n"
            "print(w.flush().name)\n")  # the interpreter ends at once, the writer thread is a daemon
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "log")], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "part-00000.parquet"
    assert len(read_log(tmp_path / "log")["t"]) == 100000 - 1
