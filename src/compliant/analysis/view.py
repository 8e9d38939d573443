"""A bounded view of a log for plotting: the min/max envelope of each plotted series per bin.

A figure is some 700 pixels wide; an hour at 250 Hz is 900 000 samples. `log_view`
reads a log (a dict as `read_log` returns, or a log on disk, in chunks) and
keeps, for each *bin* of consecutive rows, the first time, the last time and,
of every plotted series (`SERIES`), its smallest and its largest value in the
order they occurred. A line through those two points per bin covers exactly the
band the full line covers in that bin, so every spike stays visible; a bin is a
small fraction of a pixel column (`BINS` to `2 * BINS` bins over the run), so
the figure looks like the one of every sample. Bins never straddle a phase
change or, in phase 3, the start of the evaluation window (`settle_s` on the
phase-3 clock): the dotted phase lines, the phase-3 clock and the travel plot's
range and largest offset over the window are exact. The bins are built as the
rows stream past (no need to know the log's length first): while there are
more than `2 * BINS`, pairs of bins merge (the rows per bin double); at the end
they merge to about `BINS` (the same number of points whatever the length). A
log of at most `2 * BINS` rows is kept whole (one row per bin, drawn as logged).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .log import PHASE_CIRCLE
from .metrics import EULER_NAMES, wrap_angle
from .stream import is_log_path, log_chunks, log_groups

__all__ = ["LogView", "ViewBuilder", "log_view", "BINS", "SERIES", "SAMPLES", "SPEED_ROWS"]

BINS = 2048  # at least this many bins over a run once it is decimated (~3 per pixel column of a figure)
SPEED_ROWS = 10  # the speeds' window: 10 rows, 40 ms at 250 Hz (the metrics' APPROACH_WINDOW_S)
_XYZ = "xyz"


def _series_of(groups) -> dict:
    """Plotted series name -> (the log groups it needs, its values from a chunk), for the groups a log has."""
    s = {}
    if "e_pos" in groups:
        s["e_pos_mm"] = (("e_pos",), lambda c: np.asarray(c["e_pos"]) * 1e3)
    for g in ("f_e", "f_ref", "f_true", "p"):
        for j in range(min(3, groups.get(g, 0))):
            s[f"{g}_{_XYZ[j]}"] = ((g,), lambda c, g=g, j=j: np.asarray(c[g])[:, j])
    if "euler_ref" in groups and "euler" in groups:
        for j, name in enumerate(EULER_NAMES):
            s[f"d_{name}"] = (("euler_ref", "euler"), lambda c, j=j: np.degrees(
                wrap_angle(np.asarray(c["euler_ref"])[:, j] - np.asarray(c["euler"])[:, j])))
    for j in range(groups.get("qd_hat", 0)):
        s[f"qd_{j + 1}"] = (("qd_hat",), lambda c, j=j: np.asarray(c["qd_hat"])[:, j])
    for j in range(groups.get("tau", 0)):
        s[f"tau_{j + 1}"] = (("tau",), lambda c, j=j: np.asarray(c["tau"])[:, j])
    if groups.get("plate_euler", 0) == 3:
        for j, name in enumerate(EULER_NAMES):
            s[f"plate_{name}"] = (("plate_euler",), lambda c, j=j: np.degrees(np.asarray(c["plate_euler"])[:, j]))
    for g, name in (("p", "v_y"), ("p_ref", "v_ref_y")):  # filled in by ViewBuilder.feed (a window over rows)
        if groups.get(g, 0) >= 2:
            s[name] = ((g,), lambda c, name=name: c[name])
    return s


def _samples_of(groups) -> dict:
    """Sampled series (one row a bin) -> its values from a chunk, for the groups a log has."""
    s = {}
    for g in ("p", "p_ref"):
        if groups.get(g, 0) == 3:
            for j in (0, 2):
                s[f"{g}_{_XYZ[j]}"] = lambda c, g=g, j=j: np.asarray(c[g])[:, j]
    if "e_pos" in groups:
        s["e_pos_mm"] = lambda c: np.asarray(c["e_pos"]) * 1e3
    return s


SERIES = ("e_pos_mm [mm]", "f_e_x/y/z, f_ref_x/y/z, f_true_x/y/z [N]", "p_x/y/z [m]",
          "d_phi/theta/psi: wrap(euler_ref - euler) [deg]", "qd_1..k [rad/s]", "tau_1..k [N m]",
          "plate_phi/theta/psi [deg]", "v_y, v_ref_y: speed along W y over SPEED_ROWS rows [mm/s]")  # `log_view`'s
SAMPLES = ("p_x, p_z, p_ref_x, p_ref_z [m]", "e_pos_mm [mm]")  # kept at each bin's first row


@dataclass
class LogView:
    """Rows of the envelope (`t`, `phase`, `series[name]`), the series at the log's first row (`first`)
    and at its first phase-3 row (`first3`, None without phase 3); `rows` of the log, `width` rows per bin."""

    t: np.ndarray
    phase: np.ndarray
    series: dict = field(default_factory=dict)
    first: dict = field(default_factory=dict)
    first3: dict | None = None
    rows: int = 0
    width: int = 1
    settle_s: float | None = None
    ts: np.ndarray | None = None
    phase_s: np.ndarray | None = None
    samples: dict = field(default_factory=dict)

    def __getitem__(self, name) -> np.ndarray:
        return self.series[name]

    def __contains__(self, name) -> bool:
        return name in self.series


class _Bins:
    """The envelope as it is built: per bin, its key (segment, block), first row, times, phase and,
    per series, min / max with the row each occurred at."""

    def __init__(self, names, bins):
        self.names, self.bins, self.width = list(names), int(bins), 1
        self.done: list[dict] = []  # closed bins, in chunks
        self.open: dict | None = None  # the last bin (rows of the next chunk may join it)
        self.n_done = 0

    def add(self, rec: dict) -> None:
        """rec: per-row (or per-bin) records of consecutive rows, oldest first."""
        if self.open is not None:
            rec = {k: np.concatenate([self.open[k], v]) for k, v in rec.items()}
        rec = _combine(rec, self.names, self.width)
        n = len(rec["row0"])
        self.open = {k: v[n - 1:] for k, v in rec.items()}
        if n > 1:
            self.done.append({k: v[:n - 1] for k, v in rec.items()})
            self.n_done += n - 1
        while self.n_done + 1 > 2 * self.bins:  # too many: double the rows per bin and merge
            self.width *= 2
            allb = _combine(self.all(), self.names, self.width)
            n = len(allb["row0"])
            self.done = [{k: v[:n - 1] for k, v in allb.items()}]
            self.open = {k: v[n - 1:] for k, v in allb.items()}
            self.n_done = n - 1
            if n == allb["seg"][-1] - allb["seg"][0] + 1:  # one bin a segment: nothing left to merge
                break

    def all(self) -> dict:
        parts = self.done + ([self.open] if self.open is not None else [])
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _combine(rec: dict, names, width: int) -> dict:
    """Merge consecutive records with the same (segment, row0 // width) into one bin each."""
    blk = rec["row0"] // width
    new = np.r_[True, (rec["seg"][1:] != rec["seg"][:-1]) | (blk[1:] != blk[:-1])]
    if new.all():
        return rec
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], len(new)] - 1
    out = {"row0": rec["row0"][starts], "seg": rec["seg"][starts], "phase": rec["phase"][starts],
           "t0": rec["t0"][starts], "t1": rec["t1"][ends]}
    for k in rec:
        if k.endswith(":first"):
            out[k] = rec[k][starts]
    group = np.cumsum(new) - 1
    big = np.iinfo(np.int64).max
    for s in names:
        for ext, red in (("min", np.fmin), ("max", np.fmax)):
            v, i = rec[f"{s}:{ext}"], rec[f"{s}:i{ext}"]
            g = red.reduceat(v, starts)
            hit = np.where(v == g[group], i, big)  # the earliest row at the extreme (NaN: none)
            gi = np.minimum.reduceat(hit, starts)
            out[f"{s}:{ext}"], out[f"{s}:i{ext}"] = g, np.where(gi == big, out["row0"], gi)
    return out


class ViewBuilder:
    """`log_view` fed chunk by chunk (`feed`), for a reader that already goes through the log (the
    runner's metrics pass, `metrics.compute_metrics(..., feed=...)`); `groups` are the ones it needs."""

    def __init__(self, groups, settle_s: float | None = None, bins: int = BINS):
        for g in ("t", "phase"):
            if g not in groups:
                raise ConfigError(f"log has no column {g!r} to plot; columns: {sorted(groups)}")
        self.series = _series_of(groups)
        self.sampled = _samples_of(groups)
        sampled_groups = {g for g in ("p", "p_ref", "e_pos") if g in groups}
        self.groups = ["t", "phase"] + sorted({g for gs, _ in self.series.values() for g in gs} | sampled_groups)
        self._carry = None  # the last SPEED_ROWS rows of t, p_y, p_ref_y (the speeds' window across chunks)
        self.settle_s, self.bins = settle_s, int(bins)
        self._b = _Bins(self.series, bins)
        self._first, self._first3 = {}, None
        self._row, self._seg, self._label, self._t3 = 0, -1, None, None

    @classmethod
    def of(cls, log, settle_s: float | None = None, bins: int = BINS) -> ViewBuilder:
        """A builder for the groups `log` (a dict or a log on disk) has."""
        return cls(log_groups(log), settle_s, bins)

    def feed(self, c) -> None:
        t = np.asarray(c["t"], dtype=float)
        n = t.size
        if not n:
            return
        phase = np.asarray(c["phase"])
        c = self._speeds(c, t)
        vals = {s: np.asarray(f(c), dtype=float) for s, (_, f) in self.series.items()}
        circle = phase == PHASE_CIRCLE
        if self._t3 is None and circle.any():
            i = np.flatnonzero(circle)[0]
            self._t3 = t[i]
            self._first3 = {s: float(v[i]) for s, v in vals.items()}
        if self._row == 0:
            self._first = {s: float(v[0]) for s, v in vals.items()}
        settle = 0.0 if self.settle_s is None else float(self.settle_s)
        settled = circle & ((t - self._t3) >= settle - 1e-9) if self._t3 is not None else np.zeros(n, bool)
        label = phase.astype(np.int64) * 2 + settled
        change = np.r_[self._label is None or label[0] != self._label, label[1:] != label[:-1]]
        segs = self._seg + np.cumsum(change)
        self._seg, self._label = int(segs[-1]), label[-1]
        rows = np.arange(self._row, self._row + n, dtype=np.int64)
        rec = {"row0": rows, "seg": segs, "phase": phase, "t0": t, "t1": t}
        for s, v in vals.items():
            rec[f"{s}:min"] = rec[f"{s}:max"] = v
            rec[f"{s}:imin"] = rec[f"{s}:imax"] = rows
        for s, f in self.sampled.items():
            rec[f"{s}:first"] = np.asarray(f(c), dtype=float)
        self._b.add(rec)
        self._row += n

    def _speeds(self, c, t):
        """The chunk with `v_y` / `v_ref_y`: (x[i] - x[i - SPEED_ROWS]) / (t[i] - t[i - SPEED_ROWS]) [mm/s]
        along W y, NaN for the log's first SPEED_ROWS rows."""
        names = [(g, v) for g, v in (("p", "v_y"), ("p_ref", "v_ref_y")) if v in self.series]
        if not names:
            return c
        k = SPEED_ROWS
        cur = [t] + [np.asarray(c[g])[:, 1] for g, _ in names]
        full = cur if self._carry is None else [np.concatenate([a, b]) for a, b in zip(self._carry, cur)]
        m = len(full[0]) - t.size  # rows carried in front of this chunk
        out = dict(c)
        tt = full[0]
        for (_, v), x in zip(names, full[1:]):
            sp = np.full(tt.size, np.nan)
            if tt.size > k:
                with np.errstate(divide="ignore", invalid="ignore"):
                    sp[k:] = (x[k:] - x[:-k]) / (tt[k:] - tt[:-k]) * 1e3
            out[v] = sp[m:]
        self._carry = [a[-k:] for a in full]
        return out

    def view(self) -> LogView:
        series, row, b = self.series, self._row, self._b
        if row == 0:
            return LogView(np.zeros(0), np.zeros(0, np.int8), {s: np.zeros(0) for s in series}, {}, None, 0, 1,
                           self.settle_s, np.zeros(0), np.zeros(0, np.int8), {s: np.zeros(0) for s in self.sampled})
        a = b.all()
        if b.width == 1:  # every row, as logged
            return LogView(a["t0"], a["phase"], {s: a[f"{s}:min"] for s in series}, self._first, self._first3,
                           row, 1, self.settle_s, a["t0"], a["phase"], {s: a[f"{s}:first"] for s in self.sampled})
        # about `bins` bins whatever the length (the doubling leaves 1-2x that): rows per bin need not be a power of 2
        width = max(b.width, -(-row // self.bins))
        a = _combine(a, series, width)
        samples = {s: a[f"{s}:first"] for s in self.sampled}
        # two points a bin, the extremes in the order they occurred, at the bin's first and last time
        t = np.stack([a["t0"], a["t1"]], axis=1).ravel()
        phase = np.repeat(a["phase"], 2)
        out = {}
        for s in series:
            lo, hi = a[f"{s}:min"], a[f"{s}:max"]
            min_first = a[f"{s}:imin"] <= a[f"{s}:imax"]
            out[s] = np.stack([np.where(min_first, lo, hi), np.where(min_first, hi, lo)], axis=1).ravel()
        return LogView(t, phase, out, self._first, self._first3, row, width, self.settle_s, a["t0"], a["phase"],
                       samples)


def log_view(log, settle_s: float | None = None, bins: int = BINS) -> LogView:
    """The envelope view of `log` (dict or log on disk, read in chunks; see the module doc)."""
    if isinstance(log, LogView):
        return log
    if not is_log_path(log) and not isinstance(log, Mapping):
        raise ConfigError(f"a log is a dict group -> array or a log directory, got {type(log).__name__}")
    vb = ViewBuilder.of(log, settle_s, bins)
    for c in log_chunks(log, vb.groups):
        vb.feed(c)
    return vb.view()
