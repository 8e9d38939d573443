"""A log read back in bounded chunks: exact metrics, bounded memory, envelope figures, streamed export."""

import io
import tracemalloc

import numpy as np
import pytest
from scipy.io import loadmat

from compliant.analysis import compute_metrics, export, figures, read_log, stream
from compliant.analysis.log import LogWriter
from compliant.analysis.stream import ExactMedian, PairwiseSum, log_chunks
from compliant.analysis.view import log_view
from compliant.errors import ConfigError

DT = 0.004
COLS = {"t": "float64", "phase": "int8", "e_pos": "float64", "e_f": "float64", "p": 3, "p_ref": 3,
        "euler_ref": 3, "euler": 3, "f_true": 6, "f_e": 6, "f_ref": 6, "qd_hat": 6}


def long_log(circle_s: float, seed: int = 0, spike: bool = False) -> dict:
    """Phases 0 (1 s), 1 (1 s), 2 (0.2 s), 3 (circle_s), 4 (0.5 s); noisy errors, contact lost now and then."""
    rng = np.random.default_rng(seed)
    n = int(round((2.7 + circle_s) / DT))
    t = np.zeros(n)
    for i in range(1, n):  # the runner's clock: t += T, rounding as it goes
        t[i] = t[i - 1] + DT
    phase = np.full(n, 4, np.int8)
    phase[t < 2.2 + circle_s - 1e-9] = 3
    phase[t < 2.2 - 1e-9] = 2
    phase[t < 2.0 - 1e-9] = 1
    phase[t < 1.0 - 1e-9] = 0
    c = phase == 3
    p = np.zeros((n, 3))
    p[:, 1] = 0.7 + np.cumsum(rng.normal(0, 1e-5, n))
    p[phase == 1, 1] += 0.01 * (t[phase == 1] - 1.0)
    f_true = np.zeros((n, 6))
    f_true[c, 1] = 30 + rng.normal(0, 5, c.sum())
    f_true[c & (rng.random(n) < 0.01), 1] = 0.3  # contact lost in 1 % of the samples
    eul = rng.normal(0, 1e-3, (n, 3))
    eul[:, 2] += np.pi - 1e-3                    # psi wraps across +-pi
    log = {"t": t, "phase": phase, "e_pos": np.where(c, rng.normal(0, 5e-4, n), np.nan),
           "e_f": np.where(c, rng.normal(0, 2.0, n), 0.0), "p": p, "p_ref": p + 1e-4, "euler_ref": eul,
           "euler": eul + rng.normal(0, 1e-3, (n, 3)), "f_true": f_true, "f_e": f_true + rng.normal(0, 0.5, (n, 6)),
           "f_ref": np.tile([0, 30.0, 0, 0, 0, 0], (n, 1)), "qd_hat": rng.normal(0, 0.01, (n, 6))}
    if spike:  # one sample far off, in the middle of phase 3
        log["e_pos"][np.flatnonzero(c)[c.sum() // 2]] = 0.05
    return log


def write(log: dict, path, flush_every=250):
    with LogWriter(path, COLS, flush_every=flush_every) as w:
        names = w.names
        for i in range(len(log["t"])):
            w.append_values([log[k][i] for k in names])
    return path


def batch_metrics(log, settle_s, contact_loss_n=1.0):
    """The metrics' batch formulas (before the log was streamed): NumPy on whole arrays."""
    t = log["t"]
    circle = log["phase"] == 3
    w = circle & (t >= t[circle][0] + settle_s - 1e-9)

    def st(e, k=1.0):
        a = np.abs(e) * k
        return {"max": float(a.max()), "mean": float(a.mean()), "std": float(a.std())}

    d = np.pi - np.mod(np.pi - (log["euler_ref"][w] - log["euler"][w]), 2 * np.pi)  # wrapped, as abs_stats got it
    dur = np.append(np.diff(t), np.median(np.diff(t)))
    f = np.linalg.norm(log["f_true"][w][:, :3], axis=1)
    py = log["p"][w][:, 1]
    return {"position_error_mm": st(log["e_pos"][w], 1e3), "force_error_n": st(log["e_f"][w]),
            "orientation_error_deg": {n: {k: v for k, v in st(d[:, j], 180.0 / np.pi).items() if k != "std"}
                                      for j, n in enumerate(("phi", "theta", "psi"))},
            "tip_y_range_mm": float((py.max() - py.min()) * 1e3),
            "tip_y_offset_max_mm": float(np.abs(py - log["p"][np.flatnonzero(circle)[0], 1]).max() * 1e3),
            "contact_lost_s": float(dur[w][f < contact_loss_n].sum()),
            "sim_time_s": float(t[-1] - t[0] + np.median(np.diff(t))), "samples": int(w.sum())}


# ------------------------------------------------------------------ exact reductions
@pytest.mark.parametrize("n", [0, 1, 7, 8, 127, 128, 129, 1000, 8191, 8193, 40_000, 123_457])
def test_pairwise_sum_is_numpys_sum_to_the_last_bit_in_any_pieces(n):
    rng = np.random.default_rng(n)
    a = np.abs(rng.standard_normal(n)) * 10 ** rng.uniform(-4, 4, n)
    for pieces in (1, 3, 97):
        s = PairwiseSum(n)
        for part in np.array_split(a, pieces):
            s.add(part)
        assert s.value == np.add.reduce(a) == a.sum()
    if n:
        assert PairwiseSum(n).value is None  # not all values seen: no sum yet


def test_exact_median_is_numpys_median():
    t = np.cumsum(np.full(50_001, DT))
    for d in (np.diff(t), np.diff(t[:-1]), np.array([3.0]), np.array([1.0, 2.0])):
        m = ExactMedian()
        for part in np.array_split(d, 7):
            m.add(part)
        assert m.value == np.median(d)
    m = ExactMedian(max_distinct=4)
    x = np.random.default_rng(0).normal(size=1001)
    m.add(x[:500])
    m.add(x[500:])
    assert m.value == np.median(x)


# ------------------------------------------------------------------ metrics from the log on disk
def test_metrics_from_the_log_on_disk_equal_the_batch_figures_to_the_last_bit(tmp_path):
    log = long_log(60.0)
    d = write(log, tmp_path / "log")
    for settle in (0.0, 1.0, 1.37):
        m = compute_metrics(d, settle)
        assert m == compute_metrics(read_log(d), settle)  # the dict and the directory alike
        ref = batch_metrics(log, settle)
        for k, v in ref.items():
            assert m[k] == v, k
        assert m["contact_lost_s"] > 0 and m["samples"] > 8192  # exercised: losses, several chunks


def _peak_traced(fn) -> float:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def test_metrics_figures_and_export_memory_does_not_grow_with_the_log(tmp_path, monkeypatch):
    """Peak Python/NumPy allocations of the end-of-run work for a log and one four times as long."""
    monkeypatch.setattr(stream, "CHUNK_ROWS", 2000)  # several chunks in either log
    peaks = {}
    for circle_s in (40.0, 160.0):
        d = write(long_log(circle_s), tmp_path / f"log{circle_s:g}", flush_every=500)
        csv, mat = tmp_path / f"x{circle_s:g}.csv", tmp_path / f"x{circle_s:g}.mat"
        peaks[circle_s] = (_peak_traced(lambda d=d: compute_metrics(d, 1.0)),
                           _peak_traced(lambda d=d: log_view(d, 1.0)),
                           _peak_traced(lambda d=d, csv=csv: export(d, "csv", csv)),
                           _peak_traced(lambda d=d, mat=mat: export(d, "mat", mat)))
    for short, long_ in zip(peaks[40.0], peaks[160.0]):
        assert long_ < 1.3 * short + 0.5, peaks  # reading the log whole: 4x


# ------------------------------------------------------------------ figures from the envelope
def _lines(monkeypatch, draw):
    """The Line2D objects of the figure `draw()` makes (captured before it is saved)."""
    figs = []
    orig = figures._finish

    def keep(fig, *a, **k):
        figs.append(fig)
        return orig(fig, *a, **k)
    monkeypatch.setattr(figures, "_finish", keep)
    draw()
    return [ln for ax in figs[-1].axes for ln in ax.get_lines()]


def test_long_log_figures_draw_the_min_max_envelope_and_keep_every_spike(tmp_path, monkeypatch):
    log = long_log(200.0, spike=True)           # 50 000 rows
    d = write(log, tmp_path / "log", flush_every=1000)
    v = log_view(d, 1.0, bins=256)
    assert v.rows == len(log["t"]) and v.width > 1
    assert len(v.t) <= 2 * 2 * 256 + 2 * 8      # two points a bin, a few more bins at phase changes
    c = log["phase"] == 3
    t3 = log["t"][c][0]
    line = _lines(monkeypatch, lambda: figures.plot_position_error(v, tmp_path / "pos.png", settle_s=1.0))[0]
    x, y = line.get_xdata(), line.get_ydata()
    assert len(x) <= 2 * 2 * 256
    e = log["e_pos"][c] * 1e3
    assert y.max() == e.max() == 50.0 and y.min() == e.min()  # the spike and the extremes are drawn
    # every pixel-sized stretch of time: the envelope spans exactly what the samples span
    tc = log["t"][c] - t3
    assert v.width * DT < 1.1  # ~256 bins: under a second each
    for lo in np.linspace(0, tc[-1] - 6.0, 13):
        hi = lo + 6.0
        inb = (tc >= lo) & (tc < hi)
        sel = (x >= lo + 1.5) & (x < hi - 1.5)  # well inside: points of bins within [lo, hi)
        assert e[inb].min() <= y[sel].min() and y[sel].max() <= e[inb].max()
        inner = (tc >= lo + 1.5) & (tc < hi - 1.5)
        assert y[(x >= lo + 0.3) & (x < hi - 0.3)].max() >= e[inner].max()
    # the travel note (range and largest offset over the window) is the exact one
    lines = _lines(monkeypatch, lambda: figures.plot_normal_travel(v, tmp_path / "y.png", settle_s=1.0))
    dy = (log["p"][c, 1] - log["p"][c, 1][0]) * 1e3
    w = dy[tc >= 1.0 - 1e-9]
    assert lines[0].get_label().endswith(f"(range p-p {np.ptp(w):.1f} mm, largest offset {np.abs(w).max():.1f} mm)")
    # the overview's phase lines sit at the exact phase changes
    ov = _lines(monkeypatch, lambda: figures.plot_overview(v, tmp_path / "ov.png"))
    changes = log["t"][np.flatnonzero(np.diff(log["phase"]) != 0) + 1]
    vlines = sorted({ln.get_xdata()[0] for ln in ov if ln.get_linestyle() == ":"})
    assert np.array_equal(vlines, changes)


def test_a_short_log_is_drawn_as_logged(tmp_path, monkeypatch):
    log = long_log(2.0)                          # 1175 rows: below 2 * BINS, every row
    line = _lines(monkeypatch, lambda: figures.plot_position_error(log, tmp_path / "pos.png", settle_s=0.5))[0]
    c = log["phase"] == 3
    assert np.array_equal(line.get_ydata(), log["e_pos"][c] * 1e3)
    assert np.array_equal(line.get_xdata(), log["t"][c] - log["t"][c][0])


# ------------------------------------------------------------------ export, streamed
def test_streamed_export_writes_what_the_whole_log_gives(tmp_path):
    log = long_log(10.0)
    d = write(log, tmp_path / "run" / "log")
    csv = export(tmp_path / "run", "csv")
    flat = read_log(d, flat=True)
    head, *rows = csv.read_text().splitlines()
    assert head.split(",") == list(flat)
    assert len(rows) == len(log["t"])
    whole = io.StringIO()  # what the export wrote from the whole log before it streamed
    np.savetxt(whole, np.column_stack([a.astype(float) for a in flat.values()]), delimiter=",",
               fmt=["%d" if k == "phase" else "%.15g" for k in flat])
    assert csv.read_text() == ",".join(flat) + "\n" + whole.getvalue()
    m = loadmat(export(tmp_path / "run", "mat"))
    whole = read_log(d)
    for k, a in whole.items():
        np.testing.assert_array_equal(m[k], a.reshape(len(a), -1))
    assert "columns" in m and set(m) - {"__header__", "__version__", "__globals__", "columns"} == set(whole)


def test_chunks_of_a_log_on_disk_are_bounded_and_in_order(tmp_path):
    log = long_log(30.0)
    d = write(log, tmp_path / "log")
    got = list(log_chunks(d, ["t", "p"], chunk_rows=1000))
    assert all(len(c["t"]) <= 1000 + 250 for c in got) and len(got) > 5
    np.testing.assert_array_equal(np.concatenate([c["p"] for c in got]), log["p"])


def test_parts_read_ahead_on_threads_give_the_same_blocks_and_a_damaged_part_stops_in_order(tmp_path, monkeypatch):
    log = long_log(20.0)
    path = write(log, tmp_path / "log", flush_every=100)  # 57 parts
    blocks = {}
    for threads in (1, 2):
        monkeypatch.setattr(stream, "READ_THREADS", threads)
        blocks[threads] = list(log_chunks(path, ["t", "p"], chunk_rows=300))
    assert len(blocks[1]) == len(blocks[2]) > 10
    for a, b in zip(blocks[1], blocks[2]):
        assert a["t"].tobytes() == b["t"].tobytes() and a["p"].tobytes() == b["p"].tobytes()
    bad = sorted(path.glob("part-*.parquet"))[30]
    bad.write_bytes(bad.read_bytes()[:200])  # truncated: no footer
    seen = []
    with pytest.raises(ConfigError, match=f"log part .*{bad.name} cannot be read"):
        for c in log_chunks(path, ["t"], chunk_rows=100):
            seen.append(c["t"])
    assert np.array_equal(np.concatenate(seen), log["t"][:3000])  # every part before the damaged one, in order
