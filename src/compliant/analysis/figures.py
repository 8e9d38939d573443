"""Figures like the thesis's Figs 4.3-4.15, drawn from logs and metrics only.

Matplotlib is used through `matplotlib.figure.Figure` and the Agg canvas: no
pyplot, no GUI, no global backend switch (safe in tests and headless runs).
Every `plot_*` function takes one log or a mapping label -> log (overlays, e.g.
hybrid vs parallel, or Z1/Z2/Z3), an output path, and returns the path of the
PNG; `formats=("png", "svg")` (or "pdf") writes the vector copy beside it. Its
`draw_*` twin returns the `Figure` itself (tests read titles, labels, legend
entries and lines from it). One log's legend names the run by `label`
("task1 parallel (seed 0)"), an overlay's by its mapping's keys.

Time axes of the phase-3 plots start at the beginning of phase 3 (the circle),
so runs overlay; `settle_s` draws the end of the settling time, where the
metrics' window begins, as a labelled dotted line. `thesis` (the thesis's
result, `report.THESIS_RESULTS[name]`; an overlay: label -> result) and
`metrics` (the run's, label -> metrics for an overlay) add the thesis's max /
mean as reference lines and a small table beside the run's own numbers.
`plot_overview` is the whole-run timeline on the run's own clock
(identification, approach, contact switch, circle shaded), `plot_path` the
tip's path in the plate's plane, `plot_torques` the joint torques against
their limits, `plot_plate_angle` robot 2's plate in task 2. `trip=(t, reason)`
marks a safety trip on every figure of a run (a red line at the trip time,
and the title); `events` (metrics' `safety_events`) marks the others.

A log is a dict as `read_log` returns, a log on disk (read in chunks) or a
`view.LogView`: every figure draws from the log's bounded view (`view.log_view`,
the min/max envelope of each plotted series over a few thousand bins), so a
run of an hour plots as fast as a short one and looks like it. `plot_run` builds
the view once for all its figures.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..errors import ConfigError
from .log import PHASE_CIRCLE, PHASE_NAMES
from .metrics import EULER_NAMES
from .stream import is_log_path
from .view import SPEED_ROWS, LogView, log_view

__all__ = ["plot_position_error", "plot_force", "plot_normal_travel", "plot_orientation_error",
           "plot_error_bars", "plot_run", "plot_overview", "plot_path", "plot_torques", "plot_plate_angle",
           "draw_position_error", "draw_force", "draw_normal_travel", "draw_orientation_error", "draw_error_bars",
           "draw_overview", "draw_path", "draw_torques", "draw_plate_angle", "draw_run", "RunInfo",
           "FIGURE_FORMATS", "parse_formats"]

_logger = logging.getLogger(__name__)

_EULER_TEX = {"phi": r"$\varphi$", "theta": r"$\vartheta$", "psi": r"$\psi$"}
FIGURE_FORMATS = ("png", "svg", "pdf")  # PNG always; svg / pdf: a vector copy for papers
T3_LABEL = "time since the circle began (phase 3) [s]"
TRIP_COLOR = "tab:red"
_PHASE_COLORS = {0: "0.85", 1: "#c6dbef", 2: "#fdd0a2", 3: "#c7e9c0", 4: "0.93", 5: "#dadaeb"}


@dataclass
class RunInfo:
    """What a run's figures say beyond its log: `label` names the run in titles and legends
    ("task1 parallel (seed 0)"); `thesis` the thesis's result for its experiment and `thesis_note` why
    it is not like for like (a changed task); `metrics` the run's; `events` its safety events;
    `tau_max` robot 1's torque limits [N m]; `plate_amplitude_deg` robot 2's swing (task 2; None: no plate
    figure); `path_plane`: None when the tip's path has no plane the log gives (`path_skip` says why);
    `scenario`: a scenario's path (its position error is no radius error, its approach not along W y)."""

    label: str = "run"
    thesis: Mapping | None = None
    thesis_note: str = ""
    metrics: Mapping | None = None
    events: Sequence = ()
    tau_max: Sequence | None = None
    plate_amplitude_deg: float | None = None
    path_plane: str | None = "xz"
    path_skip: str = ""
    scenario: bool = False  # a scenario's path: e_pos is the distance to the reference, W y not its approach axis


def parse_formats(text) -> tuple[str, ...]:
    """"png,svg" -> ("png", "svg"): PNG always, first; ConfigError naming a format that is not one of FIGURE_FORMATS."""
    parts = [p.strip().lower() for p in (text.split(",") if isinstance(text, str) else text)]
    for p in parts:
        if p not in FIGURE_FORMATS:
            raise ConfigError(f"figure format {p!r} is invalid; valid: png, svg, pdf, comma-separated (PNG is always written)")
    return ("png",) + tuple(dict.fromkeys(p for p in parts if p != "png"))


def _runs(logs, settle_s=None, label="run") -> dict:
    """label -> LogView of one log or a mapping label -> log."""
    if _single(logs):
        return {label: log_view(logs, settle_s)}
    if not isinstance(logs, Mapping) or not logs:
        raise ConfigError("logs must be one log (dict with 't', a log directory or a LogView) "
                          "or a non-empty mapping label -> log")
    return {k: log_view(v, settle_s) for k, v in logs.items()}


def _single(logs) -> bool:
    return isinstance(logs, LogView) or is_log_path(logs) or (isinstance(logs, Mapping) and "t" in logs)


def _per_label(x, runs, single) -> dict:
    """label -> value of `x` (one run's value, or a mapping label -> value for an overlay)."""
    if not x:
        return {}
    if single:
        return {next(iter(runs)): x}
    return {k: v for k, v in x.items() if k in runs and v}


def _circle(v: LogView):
    """(time since phase 3 began [s], phase-3 mask) of a view; ConfigError if there is no phase 3."""
    t = v.t
    m = v.phase == PHASE_CIRCLE
    if not m.any():
        raise ConfigError("log has no phase-3 (circle) samples to plot")
    return t[m] - t[m][0], m


def _new(nrows=1, height=3.2, ncols=1, width=7.0, sharex=True):
    """A figure of `nrows` x `ncols` axes, laid out by `_place` (fixed margins in inches: a layout engine
    measures every artist before each save, about a fifth of a run's figure time)."""
    fig = Figure(figsize=(width, height * nrows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, (axes[:, 0] if ncols == 1 else axes.ravel())


def _place(fig, legend_rows=0, right_in=0.25, top_in=0.45, left_in=1.0, wspace_in=0.0):
    """Fixed margins [in]: the y labels (two lines fit in `left_in`), the title on top, the x label and
    `legend_rows` rows of a legend below, `right_in` on the right (the whole-run figures' legends)."""
    w, h = fig.get_size_inches()
    bottom_in = 0.55 + 0.19 * legend_rows + (0.1 if legend_rows else 0.0)
    ncols = max(1, len({round(ax.get_subplotspec().colspan.start) for ax in fig.axes if ax.get_subplotspec()}))
    panel_w = (w - left_in - right_in - wspace_in * (ncols - 1)) / ncols
    fig.subplots_adjust(left=left_in / w, right=1 - right_in / w, top=1 - top_in / h, bottom=bottom_in / h,
                        hspace=0.12 * 3.2 / max(0.8, (h - top_in - bottom_in) / max(1, len(fig.axes) // ncols)),
                        wspace=wspace_in / panel_w if ncols > 1 else 0.2)


def _trip_title(trip, title):
    """The title with the trip's time and reason in front ("safety trip at t = 12.34 s (stale)")."""
    if trip is None:
        return title
    head = f"safety trip at t = {trip[0]:.2f} s ({trip[1]})"
    return f"{head}: {title}" if title else head


def _mark_trip(axes, t_axis):
    """A red vertical line at the trip, `t_axis` on the axes' own time scale (None: off this plot's span)."""
    if t_axis is None:
        return
    for ax in axes:
        ax.axvline(t_axis, color=TRIP_COLOR, linewidth=1.5, label="safety trip" if ax is axes[0] else None)


def _settle_line(axes, settle_s):
    for ax in axes:
        ax.axvline(settle_s, color="0.5", linestyle=":", linewidth=1.0,
                   label=f"settling ends ({settle_s:g} s): metrics from here" if ax is axes[0] else None)


def _finish(fig, axes, settle_s, title, trip=None, t_trip_axis=None, xlabel=T3_LABEL, legend=True):
    """Settling line, grid, trip line, x label, title and one legend below the axes; returns `fig`."""
    if settle_s:
        _settle_line(list(axes), settle_s)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    _mark_trip(list(axes), t_trip_axis)
    axes[-1].set_xlabel(xlabel)
    title = _trip_title(trip, title)
    if title:
        fig.suptitle(title, fontsize="medium")
    if legend:
        _place(fig, _legend(fig, axes))
    return fig


def _legend(fig, axes, ncol=None) -> int:
    """One legend for the figure, below its axes (it hides no data); returns its number of rows."""
    handles, labels = {}, []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    if labels:
        if ncol is None:  # as many columns as fit the width (about 110 characters of small type)
            ncol = max(1, min(len(labels), 3, 110 // (max(len(k) for k in labels) + 6)))
        fig.legend([handles[k] for k in labels], labels, loc="lower center", bbox_to_anchor=(0.5, 0.0),
                   fontsize="small", ncol=ncol, frameon=False)
        return -(-len(labels) // ncol) + sum(k.count("\n") for k in labels[::ncol])
    return 0


def _save(fig, path, formats=("png",)) -> Path:
    """Write `fig` as PNG to `path` and, per extra format ("svg", "pdf"), beside it; returns the PNG's path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context({"agg.path.chunksize": AGG_CHUNK}):  # the rasteriser's memory: bounded by a chunk
        fig.savefig(path, dpi=110)
        for f in formats:
            if f != "png":
                fig.savefig(path.with_suffix(f".{f}"))
    return path


AGG_CHUNK = 1000  # vertices per piece Agg rasterises a line in (a taller envelope otherwise costs it ~10 MB more)


def _trip_in_phase3(runs, trip):
    """The trip time on the phase-3 clock of a single run's plot (None if off it or overlaid)."""
    if trip is None or len(runs) != 1:
        return None
    (v,) = runs.values()
    t3 = v.t[v.phase == PHASE_CIRCLE][0]
    return trip[0] - t3 if trip[0] >= t3 else None


def _table(ax, rows, loc="upper left"):
    """A small monospaced table in a corner of `ax` (rows of strings, the first the header)."""
    if len(rows) < 2:
        return None
    # headroom above the data for the table: ~8.6 pt a line of x-small type over the axes' height
    n = sum(r.count("\n") + 1 for r in rows)
    h_pt = max(60.0, (ax.figure.get_size_inches()[1] / max(1, len(ax.figure.axes)) - 1.3) * 72.0)
    frac = min(0.6, (n * 8.6 + 8.0) / h_pt)
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, lo + (hi - lo) / (1.0 - frac))
    x, ha = (0.01, "left") if loc.endswith("left") else (0.99, "right")
    return ax.text(x, 0.98, "\n".join(rows), transform=ax.transAxes, ha=ha, va="top", family="monospace",
                   multialignment="left",
                   fontsize="x-small", bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85, "edgecolor": "0.7"})


def _stat_rows(key, unit, thesis, metrics, labels, note=""):
    """Table rows "label  max  mean" of the run's own statistic (after settling) and the thesis's, where they
    exist; one run's rows are "this run" and "thesis", an overlay's name their labels. `note`: a last line."""
    rows = [f"|error| [{unit}]".ljust(28) + "   max   mean"]
    for lab in labels:
        for who, src in (("", metrics.get(lab)), ("thesis", thesis.get(lab))):
            mx, mean = _stat(src, key, "max"), _stat(src, key, "mean")
            if mx is None and mean is None:
                continue
            name = (f"{who} {lab}".strip() if len(labels) > 1 else (who or "this run"))
            rows.append(f"{name[:28]:28s} {_num(mx):>5s} {_num(mean):>6s}")
    return rows + ([note] if note and len(rows) > 1 else [])


def _num(v):
    return "-" if v is None else f"{v:.2f}"


def _wrap(note, width=40):
    """A note broken into lines of at most about `width` characters (for the tables)."""
    lines, cur = [], ""
    for w in (note or "").split():
        if cur and len(cur) + 1 + len(w) > width:
            lines.append(cur)
            cur = w
        else:
            cur = f"{cur} {w}".strip()
    return "\n".join(lines + ([cur] if cur else []))


def draw_position_error(logs, settle_s: float | None = None, title: str | None = None, trip=None, *, label="run",
                        thesis=None, metrics=None, thesis_note: str = "",
                        ylabel: str = "radius error on the circle [mm]") -> Figure:
    """Radius error of the tip on the circle vs time [mm] (Figs 4.3, 4.8, 4.13); the thesis's max |e| as
    dashed lines at +-max (one run) and a table of max / mean |e| (this run, the thesis)."""
    fig, (ax,) = _new()
    runs = _runs(logs, settle_s, label)
    single = _single(logs)
    th, me = _per_label(thesis, runs, single), _per_label(metrics, runs, single)
    for lab, v in runs.items():
        tc, m = _circle(v)
        ax.plot(tc, v["e_pos_mm"][m], label=lab, linewidth=1.0)
    if single and th:
        mx = _stat(next(iter(th.values())), "position_error_mm", "max")
        if mx is not None:
            for s in (1, -1):
                ax.axhline(s * mx, color="k", linestyle="--", linewidth=0.8,
                           label=f"thesis max |e| = {mx:.2f} mm" if s == 1 else None)
    _table(ax, _stat_rows("position_error_mm", "mm", th, me, list(runs), _wrap(thesis_note)))
    ax.set_ylabel(ylabel)
    return _finish(fig, [ax], settle_s, title, trip, _trip_in_phase3(runs, trip))


def draw_force(logs, axis: int = 1, settle_s: float | None = None, title: str | None = None, trip=None, *,
               label="run", thesis=None, metrics=None, thesis_note: str = "") -> Figure:
    """Measured contact force along `axis` (y) vs time with its reference [N] (Figs 4.4, 4.9, 4.14); the
    thesis's max |f - f_ref| as dashed lines around the reference level (one run) and a table."""
    fig, (ax,) = _new()
    refs = []
    runs = _runs(logs, settle_s, label)
    single = _single(logs)
    th, me = _per_label(thesis, runs, single), _per_label(metrics, runs, single)
    c = "xyz"[axis]
    for lab, v in runs.items():
        tc, m = _circle(v)
        ax.plot(tc, v[f"f_e_{c}"][m], label=lab, linewidth=1.0)
        ref = v[f"f_ref_{c}"][m]
        if not any(r.shape == ref.shape and np.allclose(r, ref) for r in refs):
            refs.append(ref)
            ax.plot(tc, ref, "k--", linewidth=1.0, label="force reference f_ref" if len(refs) == 1 else None)
    if single and th and refs and axis == 1:
        mx = _stat(next(iter(th.values())), "force_error_n", "max")
        level = float(np.median(refs[0]))
        if mx is not None:
            for s in (1, -1):
                ax.axhline(level + s * mx, color="0.3", linestyle="-.", linewidth=0.8,
                           label=f"f_ref +- thesis max |e_f| = {mx:.2f} N" if s == 1 else None)
    _table(ax, _stat_rows("force_error_n", "N", th, me, list(runs), _wrap(thesis_note)), loc="upper right")
    ax.set_ylabel(f"contact force along {c} [N]")
    return _finish(fig, [ax], settle_s, title, trip, _trip_in_phase3(runs, trip))


def draw_normal_travel(logs, settle_s: float | None = None, title: str | None = None, trip=None, *, label="run",
                       thesis=None, thesis_note: str = "") -> Figure:
    """Tip offset along y from where phase 3 began [mm] (Figs 4.5, 4.10, 4.15).

    Each run's legend entry gives its peak-to-peak range and its largest offset over the
    evaluation window (from `settle_s` on), the metrics' `tip_y_range_mm` and `tip_y_offset_max_mm`;
    a table gives the thesis's peak-to-peak range ("maximum displacement") where it exists.
    """
    fig, (ax,) = _new()
    runs = _runs(logs, settle_s, label)
    th = _per_label(thesis, runs, _single(logs))
    for lab, v in runs.items():
        tc, m = _circle(v)
        dy = (v["p_y"][m] - v.first3["p_y"]) * 1e3
        w = dy[tc >= (settle_s or 0.0) - 1e-9]
        note = f" (range p-p {np.ptp(w):.1f} mm, largest offset {np.abs(w).max():.1f} mm)" if w.size else ""
        ax.plot(tc, dy, label=f"{lab}{note}", linewidth=1.0)
    have = {("thesis" if len(runs) == 1 else lab): r["tip_y_range_mm"] for lab, r in th.items()
            if r.get("tip_y_range_mm") is not None}  # one run: its row is the thesis's (the legend names the run)
    w = max(map(len, have), default=0)
    rows = ["thesis y range p-p [mm]"] + [f"{lab:{w}s} {r:6.2f}" for lab, r in have.items()]
    _table(ax, rows + ([_wrap(thesis_note)] if thesis_note and len(rows) > 1 else []))
    ax.set_ylabel("tip y - y at phase 3 start [mm]")
    return _finish(fig, [ax], settle_s, title, trip, _trip_in_phase3(runs, trip))


def draw_orientation_error(logs, settle_s: float | None = None, title: str | None = None, trip=None, *,
                           label="run") -> Figure:
    """Orientation error in XYZ Euler angles vs time [deg], one panel per angle (Figs 4.6, 4.11)."""
    fig, axes = _new(3, height=2.0)
    runs = _runs(logs, settle_s, label)
    for lab, v in runs.items():
        tc, m = _circle(v)
        for j, ax in enumerate(axes):
            ax.plot(tc, v[f"d_{EULER_NAMES[j]}"][m], label=lab, linewidth=1.0)
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"error in {_EULER_TEX[EULER_NAMES[j]]} [deg]")
    return _finish(fig, list(axes), settle_s, title, trip, _trip_in_phase3(runs, trip))


def plot_position_error(logs, path, settle_s: float | None = None, title: str | None = None, trip=None,
                        formats=("png",), **kw) -> Path:
    """`draw_position_error` written to `path`."""
    return _save(draw_position_error(logs, settle_s, title, trip, **kw), path, formats)


def plot_force(logs, path, axis: int = 1, settle_s: float | None = None, title: str | None = None, trip=None,
               formats=("png",), **kw) -> Path:
    """`draw_force` written to `path`."""
    return _save(draw_force(logs, axis, settle_s, title, trip, **kw), path, formats)


def plot_normal_travel(logs, path, settle_s: float | None = None, title: str | None = None, trip=None,
                       formats=("png",), **kw) -> Path:
    """`draw_normal_travel` written to `path`."""
    return _save(draw_normal_travel(logs, settle_s, title, trip, **kw), path, formats)


def plot_orientation_error(logs, path, settle_s: float | None = None, title: str | None = None, trip=None,
                           formats=("png",), **kw) -> Path:
    """`draw_orientation_error` written to `path`."""
    return _save(draw_orientation_error(logs, settle_s, title, trip, **kw), path, formats)


def draw_error_bars(metrics: Mapping, thesis: Mapping | None = None, title: str | None = None) -> Figure:
    """Mean absolute position and force errors, cases side by side (Figs 4.7, 4.12).

    `metrics`: label -> metrics dict; `thesis`: optional label -> thesis
    result (same keys, see `report.THESIS_RESULTS`), drawn beside ours
    (hatched; no error bar where the thesis gives no std). The error bar is the
    std of the absolute error drawn one-sided, upward: mean - std of an absolute
    error can be below zero, which no absolute error is.
    """
    if not isinstance(metrics, Mapping) or not metrics:
        raise ConfigError("metrics must be a non-empty mapping label -> metrics dict")
    labels = list(metrics)
    x = np.arange(len(labels))
    fig = Figure(figsize=(max(5.0, 1.6 * len(labels) + 2.0), 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, squeeze=True)
    sources = [("simulation", metrics, None)]
    if thesis:
        sources.append(("thesis", thesis, "//"))
    width = 0.8 / len(sources)
    for ax, key, unit in ((axes[0], "position_error_mm", "mm"), (axes[1], "force_error_n", "N")):
        for k, (src, data, hatch) in enumerate(sources):
            mean = [_stat(data.get(lab), key, "mean") for lab in labels]
            std = [_stat(data.get(lab), key, "std") for lab in labels]
            xs = x + (k - (len(sources) - 1) / 2) * width
            ax.bar(xs, [np.nan if v is None else v for v in mean], width, label=src, hatch=hatch,
                   color=f"C{k}", alpha=0.85, edgecolor="k", linewidth=0.5)
            have = [i for i, s in enumerate(std) if s is not None and mean[i] is not None]
            if have:
                ax.errorbar(xs[have], [mean[i] for i in have], yerr=[[0.0] * len(have), [std[i] for i in have]],
                            fmt="none", ecolor="k", capsize=3, linewidth=1.0,
                            label="+ 1 std of |error| (one-sided)" if k == 0 else None)
        ax.set_xticks(x, labels, rotation=20, ha="right", fontsize="small")
        ax.set_ylabel(f"mean absolute {'position' if unit == 'mm' else 'force'} error [{unit}]")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, axis="y", alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", fontsize="small", ncol=3,
               frameon=False)
    if title:  # wrapped to the figure's width (~0.08 in a character): a narrow chart of two cases clipped it
        fig.suptitle(_wrap(title, int(fig.get_size_inches()[0] / 0.08)), fontsize="medium")
    return fig


def plot_error_bars(metrics: Mapping, path, thesis: Mapping | None = None, title: str | None = None,
                    formats=("png",)) -> Path:
    """`draw_error_bars` written to `path`."""
    return _save(draw_error_bars(metrics, thesis, title), path, formats)


def _stat(m, key, stat):
    if not m or key not in m or m[key] is None:
        return None
    return m[key].get(stat) if isinstance(m[key], Mapping) else None


# ------------------------------------------------------------------ the whole run
def _phase_spans(v: LogView):
    """(t0, t1, phase) of each stretch of one phase, on the run's clock."""
    t, ph = v.t, v.phase
    if t.size == 0:
        return []
    cut = np.flatnonzero(np.diff(ph) != 0) + 1
    starts, ends = np.r_[0, cut], np.r_[cut, t.size]
    return [(float(t[a]), float(t[b]) if b < t.size else float(t[-1]), int(ph[a])) for a, b in zip(starts, ends)]


def _shade_phases(axes, spans):
    """Each phase's stretch shaded in its colour (one legend entry a phase) and a dotted line at each change."""
    for k, (t0, t1, p) in enumerate(spans):
        for ax in axes:
            ax.axvspan(t0, t1, color=_PHASE_COLORS.get(p, "0.9"), alpha=0.6, linewidth=0, zorder=0)
            if k:
                ax.axvline(t0, color="0.6", linestyle=":", linewidth=1.0)


def _phase_handles(spans):
    seen = dict.fromkeys(p for _, _, p in spans)
    return [Patch(color=_PHASE_COLORS.get(p, "0.9"), alpha=0.6, label=f"phase {p}: {PHASE_NAMES.get(p, '?')}")
            for p in seen]


def _mark_events(axes, events, trip):
    """Safety events that did not trip (warnings), dashed orange; the trip itself is `_mark_trip`'s."""
    seen = set()
    for e in events or ():
        if not isinstance(e, Mapping) or e.get("trip") or e.get("t") is None:
            continue
        if trip is not None and abs(float(e["t"]) - trip[0]) < 1e-12 and e.get("reason") == trip[1]:
            continue
        name = f"safety event ({e.get('reason', '?')})"
        for ax in axes:
            ax.axvline(float(e["t"]), color="tab:orange", linestyle="--", linewidth=1.0,
                       label=name if ax is axes[0] and name not in seen else None)
        seen.add(name)


def _whole_run(fig, axes, v, spans, title, trip, events, ncol=3):
    _shade_phases(axes, spans)
    _mark_events(list(axes), events, trip)
    _finish(fig, axes, None, title, trip, None if trip is None else trip[0], xlabel="time since the run began [s]",
            legend=False)
    for ax in axes:  # each panel's lines beside it; the phases (and the marks) below
        h, lab = ax.get_legend_handles_labels()
        keep = [(a, b) for a, b in zip(h, lab) if b != "safety trip" and not b.startswith("safety event")]
        if keep:
            ax.legend(*zip(*keep), loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="x-small", frameon=False)
    marks = [(a, b) for a, b in zip(*axes[0].get_legend_handles_labels())
             if b == "safety trip" or b.startswith("safety event")]
    ph = _phase_handles(spans)
    n = len(marks) + len(ph)
    fig.legend([a for a, _ in marks] + ph, [b for _, b in marks] + [h.get_label() for h in ph],
               loc="lower center", bbox_to_anchor=(0.5, 0.0), fontsize="small", ncol=ncol, frameon=False)
    _place(fig, -(-n // ncol), right_in=1.9)
    return fig


def draw_overview(log, trip=None, title: str | None = None, *, label="run", events=(), approach_axis=True) -> Figure:
    """The whole-run timeline on its own clock, its phases shaded (identification, approach, contact
    switch, circle, done): force along y (measured, reference, true), the tip's speed along the approach
    axis (W y) against its reference, the tip's offset from where the run began (x, y, z) and the joint
    speeds; the phase changes dotted, safety events dashed, a trip red. Needs `t`, `phase`, `f_e`,
    `f_ref`, `f_true`, `p`; the speed panel is drawn where the log has `p` (the reference where it has
    `p_ref`: the approach reference is the logged one, differenced), the joint speeds where it has `qd_hat`.
    `approach_axis=False` (a scenario, whose approach runs along its surface's normal): the speed along W y
    is labelled as such only.
    """
    v = log_view(log)
    t = v.t
    if t.size == 0:
        raise ConfigError("log has no rows to plot")
    qd = [s for s in v.series if s.startswith("qd_")]
    speed = "v_y" in v
    fig, axes = _new(2 + speed + bool(qd), height=1.9, width=9.0)
    a = iter(axes)
    ax = next(a)
    ax.plot(t, v["f_e_y"], linewidth=1.0, label=f"{label}:\nmeasured f_y")
    ax.plot(t, v["f_ref_y"], "k--", linewidth=1.0, label="reference f_ref_y")
    ax.plot(t, v["f_true_y"], linewidth=0.8, alpha=0.7, label="true f_y (simulation)")
    ax.set_ylabel("force along y [N]")
    if speed:
        ax = next(a)
        ax.plot(t, v["v_y"], linewidth=1.0, color="C2", label=f"tip, over {SPEED_ROWS} cycles")
        if "v_ref_y" in v:
            ax.plot(t, v["v_ref_y"], "k--", linewidth=1.0, label="reference\n(the logged p_ref's)")
        ax.set_ylabel("speed along y\n(approach axis) [mm/s]" if approach_axis else "speed along y of W [mm/s]")
    ax = next(a)
    for k, c in enumerate("xyz"):
        ax.plot(t, (v[f"p_{c}"] - v.first[f"p_{c}"]) * 1e3, linewidth=1.0, color=f"C{k + 3}", label=c)
    ax.set_ylabel("tip offset from\nthe start [mm]")
    if qd:
        ax = next(a)
        for j, s in enumerate(qd):
            ax.plot(t, v[s], linewidth=0.8, label=f"joint {j + 1}")
        ax.set_ylabel("joint speed [rad/s]")
    title = title or f"{label}: whole run"
    return _whole_run(fig, list(axes), v, _phase_spans(v), title, trip, events, ncol=3)


def plot_overview(log, path, trip=None, title: str | None = None, formats=("png",), **kw) -> Path:
    """`draw_overview` written to `path`."""
    return _save(draw_overview(log, trip, title, **kw), path, formats)


def draw_torques(log, tau_max, trip=None, title: str | None = None, *, label="run", events=()) -> Figure:
    """Robot 1's commanded joint torques as a share of their limits, tau_j / tau_max_j [%], against +-100 %,
    on the run's clock with its phases shaded. Needs the log's `tau`."""
    v = log_view(log)
    taus = [s for s in v.series if s.startswith("tau_")]
    if v.t.size == 0 or not taus:
        raise ConfigError("log has no rows or no 'tau' column to plot the joint torques from")
    tau_max = np.asarray(tau_max, dtype=float).ravel()
    if tau_max.size != len(taus) or not np.all(tau_max > 0):
        raise ConfigError(f"tau_max must give {len(taus)} positive limits (one a joint), got {tau_max.tolist()}")
    fig, (ax,) = _new(1, height=3.2, width=8.0)
    for j, s in enumerate(taus):
        ax.plot(v.t, 100.0 * v[s] / tau_max[j], linewidth=0.8, label=f"joint {j + 1} ({tau_max[j]:.0f} N m)")
    for s in (1, -1):
        ax.axhline(100.0 * s, color="k", linestyle="--", linewidth=1.0, label="limits +-tau_max" if s == 1 else None)
    ax.set_ylabel("torque / tau_max [%]")
    title = title or f"{label}: robot 1 joint torques against their limits"
    return _whole_run(fig, [ax], v, _phase_spans(v), title, trip, events, ncol=3)


def plot_torques(log, path, tau_max, trip=None, title: str | None = None, formats=("png",), **kw) -> Path:
    """`draw_torques` written to `path`."""
    return _save(draw_torques(log, tau_max, trip, title, **kw), path, formats)


def draw_plate_angle(log, amplitude_deg: float | None = None, trip=None, title: str | None = None, *,
                     label="run", events=()) -> Figure | None:
    """Robot 2's plate: its XYZ Euler angles' change from the run's start [deg] (task 2 swings it about x),
    with the commanded amplitude as +-lines. None (and a debug line) when the log's `plate_euler` is not
    finite (hardware logs leave it NaN)."""
    v = log_view(log)
    names = [f"plate_{n}" for n in EULER_NAMES]
    if v.t.size == 0 or not all(n in v for n in names):
        raise ConfigError("log has no rows or no 'plate_euler' column to plot the plate angle from")
    first = np.array([v.first.get(n, np.nan) for n in names])
    if not np.isfinite(first).all() or not all(np.isfinite(v[n]).any() for n in names):
        _logger.debug("plate angle figure skipped: the log's plate_euler is not finite (not measured, e.g. hardware)")
        return None
    fig, (ax,) = _new(1, height=3.0, width=8.0)
    for k, n in enumerate(names):
        ax.plot(v.t, v[n] - first[k], linewidth=1.0, label=f"plate {_EULER_TEX[EULER_NAMES[k]]} (about {'xyz'[k]})")
    if amplitude_deg:
        for s in (1, -1):
            ax.axhline(s * amplitude_deg, color="k", linestyle="--", linewidth=0.8,
                       label=f"robot 2's amplitude +-{amplitude_deg:g} deg" if s == 1 else None)
    ax.set_ylabel("plate angle change [deg]")
    title = title or f"{label}: robot 2's plate angle"
    return _whole_run(fig, [ax], v, _phase_spans(v), title, trip, events)


def plot_plate_angle(log, path, amplitude_deg: float | None = None, trip=None, title: str | None = None,
                     formats=("png",), **kw) -> Path | None:
    """`draw_plate_angle` written to `path`; None when it is skipped."""
    fig = draw_plate_angle(log, amplitude_deg, trip, title, **kw)
    return None if fig is None else _save(fig, path, formats)


# ------------------------------------------------------------------ the path in the plate's plane
def _fit_circle(x, z):
    """Centre and radius of the circle through points (x, z), least squares (Kasa: x^2 + z^2 = a x + b z + c);
    None when they do not fix one (fewer than 8 points, or all on a line)."""
    if x.size < 8:
        return None
    A = np.stack([x, z, np.ones_like(x)], axis=1)
    sol, *_ = np.linalg.lstsq(A, x * x + z * z, rcond=None)
    cx, cz = sol[0] / 2, sol[1] / 2
    r2 = sol[2] + cx * cx + cz * cz
    if not np.isfinite(r2) or r2 <= 0 or np.linalg.cond(A) > 1e8:
        return None
    r = float(np.sqrt(r2))
    if np.abs(np.hypot(x - cx, z - cz) - r).max() > 1e-3 * r:  # not a circle (a line, a scenario's path)
        return None
    return float(cx), float(cz), r


def draw_path(log, settle_s: float | None = None, trip=None, title: str | None = None, *, label="run",
              thesis=None) -> Figure | None:
    """The thesis's circle seen from the front (along +y, the plate's x-z plane of W): the tip's path in
    phase 3 against its reference [mm, from the circle's centre], and the radius error along the path's
    angle [deg, from +x toward +z], before the settling time in grey; the thesis's max |e| as +-lines.

    From the view's samples (one row a bin) for the path and the angle, the radius error its envelope
    (`e_pos`, the logged signed radius error). The centre is fitted to the reference's samples (it is
    not logged). None (and a debug line) when phase 3 has too few samples or its reference is no circle.
    """
    v = log_view(log)
    if v.ts is None or not all(k in v.samples for k in ("p_x", "p_z", "p_ref_x", "p_ref_z")):
        _logger.debug("path figure skipped: the log has no p / p_ref to draw the path from")
        return None
    m = v.phase_s == PHASE_CIRCLE
    S = {k: a[m] for k, a in v.samples.items()}
    fit = _fit_circle(S["p_ref_x"], S["p_ref_z"]) if m.any() else None
    if fit is None:
        _logger.debug("path figure skipped: phase 3's reference has too few samples or is no circle in the x-z plane")
        return None
    cx, cz, r = fit
    ts = v.ts[m]
    fig, axes = _new(1, height=3.8, ncols=2, width=9.5, sharex=False)
    ax = axes[0]
    ax.plot((S["p_ref_x"] - cx) * 1e3, (S["p_ref_z"] - cz) * 1e3, "k--", linewidth=1.0, label="reference path (p_ref)")
    ax.plot((S["p_x"] - cx) * 1e3, (S["p_z"] - cz) * 1e3, linewidth=1.0, color="C0", label=f"{label}: tip path")
    ax.plot((S["p_x"][0] - cx) * 1e3, (S["p_z"][0] - cz) * 1e3, "o", color="C0", markersize=4, label="start of phase 3")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x - x_centre [mm]")
    ax.set_ylabel("z - z_centre [mm]")
    ax.set_title(f"path in the x-z plane (r = {r * 1e3:.1f} mm), seen along +y", fontsize="small")
    ang = np.degrees(np.unwrap(np.arctan2(S["p_ref_z"] - cz, S["p_ref_x"] - cx)))
    if ang[-1] < ang[0]:  # clockwise as seen: count the angle along the path
        ang = -ang
    ax = axes[1]
    tc, mv = _circle(v)
    t3 = v.t[mv][0]
    a_env = np.interp(v.t[mv], ts, ang)
    e = v["e_pos_mm"][mv]
    settle = (settle_s or 0.0)
    early = tc < settle - 1e-9
    if early.any():
        ax.plot(a_env[early], e[early], color="0.6", linewidth=0.8, label="before settling (not in the metrics)")
    ax.plot(a_env[~early], e[~early], color="C0", linewidth=1.0, label=f"{label}: radius error")
    th = thesis and _stat(thesis, "position_error_mm", "max")
    if th:
        for s in (1, -1):
            ax.axhline(s * th, color="k", linestyle="--", linewidth=0.8,
                       label=f"thesis max |e| = {th:.2f} mm" if s == 1 else None)
    ax.set_xlabel("angle along the path (phase 3) [deg]")
    ax.set_ylabel("radius error [mm]")
    ax.set_title("radius error along the path", fontsize="small")
    if trip is not None and trip[0] >= t3:
        at = float(np.interp(trip[0], ts, ang))
        ax.axvline(at, color=TRIP_COLOR, linewidth=1.5, label="safety trip")
        i = min(np.searchsorted(ts, trip[0]), ts.size - 1)
        axes[0].plot((S["p_x"][i] - cx) * 1e3, (S["p_z"][i] - cz) * 1e3, "x", color=TRIP_COLOR, markersize=9,
                     markeredgewidth=2)
    for a in axes:
        a.grid(True, alpha=0.3)
    title = _trip_title(trip, title or f"{label}: tip path on the plate")
    fig.suptitle(title, fontsize="medium")
    _place(fig, _legend(fig, list(axes)), top_in=0.65, wspace_in=1.0)
    return fig


def plot_path(log, path, settle_s: float | None = None, trip=None, title: str | None = None, formats=("png",),
              **kw) -> Path | None:
    """`draw_path` written to `path`; None when it is skipped."""
    fig = draw_path(log, settle_s, trip, title, **kw)
    return None if fig is None else _save(fig, path, formats)


# ------------------------------------------------------------------ one run's set
def _run_figures(log, settle_s, trip, info: RunInfo):
    """(file stem, Figure) of one run's figures, drawn one at a time (each saved and dropped before the next)."""
    lab, ev = info.label, info.events
    thesis, note, mets = info.thesis, info.thesis_note, info.metrics
    yield "overview", draw_overview(log, trip, label=lab, events=ev, approach_axis=not info.scenario)
    if info.tau_max is not None and any(s.startswith("tau_") for s in log.series):
        yield "torques", draw_torques(log, info.tau_max, trip, label=lab, events=ev)
    if info.plate_amplitude_deg is not None and "plate_phi" in log:
        fig = draw_plate_angle(log, info.plate_amplitude_deg, trip, label=lab, events=ev)
        if fig is not None:
            yield "plate_angle", fig
    if not np.any(log.phase == PHASE_CIRCLE):
        return
    what = ("position error on the path", "distance to the reference\nin the tangent plane [mm]") if info.scenario \
        else ("radius error on the circle", "radius error on the circle [mm]")
    yield "position_error", draw_position_error(log, settle_s, f"{lab}: {what[0]}", trip, label=lab, thesis=thesis,
                                               metrics=mets, thesis_note=note, ylabel=what[1])
    yield "force_y", draw_force(log, 1, settle_s, f"{lab}: contact force along y", trip, label=lab, thesis=thesis,
                                metrics=mets, thesis_note=note)
    yield "travel_y", draw_normal_travel(log, settle_s, f"{lab}: tip travel along y" + ("" if info.scenario else " (the plate's normal)"), trip,
                                         label=lab, thesis=thesis, thesis_note=note)
    yield "orientation_error", draw_orientation_error(log, settle_s, f"{lab}: orientation error", trip, label=lab)
    if info.path_plane is None:
        _logger.debug("path figure skipped: %s", info.path_skip or "the run's path has no plane the log gives")
        return
    fig = draw_path(log, settle_s, trip, label=lab, thesis=thesis)
    if fig is not None:
        yield "path", fig


def draw_run(log, settle_s: float | None = None, trip=None, info: RunInfo | None = None) -> dict:
    """file stem -> Figure of one run's figures (`plot_run` without writing them)."""
    return dict(_run_figures(log_view(log, settle_s), settle_s, trip, info or RunInfo()))


def plot_run(log, out_dir, settle_s: float | None = None, prefix: str = "", trip=None, info: RunInfo | None = None,
             formats=("png",)) -> list[Path]:
    """The figures of one run into `out_dir`; returns their PNGs' paths.

    Always the whole-run timeline (`overview.png`), the joint torques (`torques.png`, with
    `info.tau_max`) and, in task 2, the plate angle (`plate_angle.png`, with `info.plate_amplitude_deg`);
    the four phase-3 plots and the path in the plate's plane (`path.png`) once the log reached phase 3.
    `trip=(t, reason)` marks a safety trip on each of them; `info` names the run (see `RunInfo`).
    """
    out = Path(out_dir)
    log = log_view(log, settle_s)  # read once, for every figure
    paths = []
    for stem, fig in _run_figures(log, settle_s, trip, info or RunInfo()):
        paths.append(_save(fig, out / f"{prefix}{stem}.png", formats))
    return paths
