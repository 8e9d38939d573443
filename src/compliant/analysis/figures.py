"""Figures like the thesis's Figs 4.3-4.15, drawn from logs and metrics only.

Matplotlib is used through `matplotlib.figure.Figure` and the Agg canvas: no
pyplot, no GUI, no global backend switch (safe in tests and headless runs).
Every function takes one log or a mapping label -> log (overlays, e.g. hybrid
vs parallel, or Z1/Z2/Z3), an output path, and returns the path of the PNG.
Time axes start at the beginning of phase 3 (the circle), so runs overlay;
`settle_s` draws the start of the evaluation window as a dotted line.
`plot_overview` draws the whole run on the run's own clock (identification
included), with the phase changes; `trip=(t, reason)` marks a safety trip on
every figure of a run (a red line at the trip time, and the title).

A log is a dict as `read_log` returns, a log on disk (read in chunks) or a
`view.LogView`: every figure draws from the log's bounded view (`view.log_view`,
the min/max envelope of each plotted series over a few thousand bins), so a
run of an hour plots as fast as a short one and looks like it. `plot_run` builds
the view once for its five figures.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..errors import ConfigError
from .log import PHASE_CIRCLE
from .metrics import EULER_NAMES
from .stream import is_log_path
from .view import LogView, log_view

__all__ = ["plot_position_error", "plot_force", "plot_normal_travel", "plot_orientation_error",
           "plot_error_bars", "plot_run", "plot_overview"]

_EULER_TEX = {"phi": r"$\varphi$", "theta": r"$\vartheta$", "psi": r"$\psi$"}


def _runs(logs, settle_s=None) -> dict:
    """label -> LogView of one log or a mapping label -> log."""
    if isinstance(logs, LogView) or is_log_path(logs) or (isinstance(logs, Mapping) and "t" in logs):
        return {"run": log_view(logs, settle_s)}
    if not isinstance(logs, Mapping) or not logs:
        raise ConfigError("logs must be one log (dict with 't', a log directory or a LogView) "
                          "or a non-empty mapping label -> log")
    return {k: log_view(v, settle_s) for k, v in logs.items()}


def _circle(v: LogView):
    """(time since phase 3 began [s], phase-3 mask) of a view; ConfigError if there is no phase 3."""
    t = v.t
    m = v.phase == PHASE_CIRCLE
    if not m.any():
        raise ConfigError("log has no phase-3 (circle) samples to plot")
    return t[m] - t[m][0], m


def _new(nrows=1, height=3.2):
    fig = Figure(figsize=(7.0, height * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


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
        ax.axvline(t_axis, color="tab:red", linewidth=1.5, label="safety trip" if ax is axes[0] else None)


def _finish(fig, axes, path, settle_s, title, trip=None, t_trip_axis=None, xlabel="time in phase 3 [s]"):
    for ax in axes:
        if settle_s:
            ax.axvline(settle_s, color="0.5", linestyle=":", linewidth=1.0)
        ax.grid(True, alpha=0.3)
    _mark_trip(list(axes), t_trip_axis)
    axes[-1].set_xlabel(xlabel)
    title = _trip_title(trip, title)
    if title:
        fig.suptitle(title)
    h, lab = axes[0].get_legend_handles_labels()
    if lab:
        axes[0].legend(loc="best", fontsize="small")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context({"agg.path.chunksize": AGG_CHUNK}):  # the rasteriser's memory: bounded by a chunk
        fig.savefig(path, dpi=110)
    return path


AGG_CHUNK = 1000  # vertices per piece Agg rasterises a line in (a taller envelope otherwise costs it ~10 MB more)


def _trip_in_phase3(runs, trip):
    """The trip time on the phase-3 clock of a single run's plot (None if off it or overlaid)."""
    if trip is None or len(runs) != 1:
        return None
    (v,) = runs.values()
    t3 = v.t[v.phase == PHASE_CIRCLE][0]
    return trip[0] - t3 if trip[0] >= t3 else None


def plot_position_error(logs, path, settle_s: float | None = None, title: str | None = None, trip=None) -> Path:
    """Radius error of the tip on the circle vs time [mm] (Figs 4.3, 4.8, 4.13)."""
    fig, (ax,) = _new()
    runs = _runs(logs, settle_s)
    for label, v in runs.items():
        tc, m = _circle(v)
        ax.plot(tc, v["e_pos_mm"][m], label=label, linewidth=1.0)
    ax.set_ylabel("position error on the circle [mm]")
    return _finish(fig, [ax], path, settle_s, title, trip, _trip_in_phase3(runs, trip))


def plot_force(logs, path, axis: int = 1, settle_s: float | None = None, title: str | None = None, trip=None) -> Path:
    """Measured contact force along `axis` (y) vs time with its reference [N] (Figs 4.4, 4.9, 4.14)."""
    fig, (ax,) = _new()
    refs = []
    runs = _runs(logs, settle_s)
    for label, v in runs.items():
        tc, m = _circle(v)
        ax.plot(tc, v[f"f_e_{'xyz'[axis]}"][m], label=label, linewidth=1.0)
        ref = v[f"f_ref_{'xyz'[axis]}"][m]
        if not any(r.shape == ref.shape and np.allclose(r, ref) for r in refs):
            refs.append(ref)
            ax.plot(tc, ref, "k--", linewidth=1.0, label="reference" if len(refs) == 1 else None)
    ax.set_ylabel(f"force along {'xyz'[axis]} [N]")
    return _finish(fig, [ax], path, settle_s, title, trip, _trip_in_phase3(runs, trip))


def plot_normal_travel(logs, path, settle_s: float | None = None, title: str | None = None, trip=None) -> Path:
    """Tip offset along y from where phase 3 began [mm] (Figs 4.5, 4.10, 4.15).

    Each run's legend entry gives its peak-to-peak range and its largest offset over the
    evaluation window (from `settle_s` on), the metrics' `tip_y_range_mm` and `tip_y_offset_max_mm`.
    """
    fig, (ax,) = _new()
    runs = _runs(logs, settle_s)
    for label, v in runs.items():
        tc, m = _circle(v)
        dy = (v["p_y"][m] - v.first3["p_y"]) * 1e3
        w = dy[tc >= (settle_s or 0.0) - 1e-9]
        note = f" (range p-p {np.ptp(w):.1f} mm, largest offset {np.abs(w).max():.1f} mm)" if w.size else ""
        ax.plot(tc, dy, label=f"{label}{note}", linewidth=1.0)
    ax.set_ylabel("tip y - y at phase 3 start [mm]")
    return _finish(fig, [ax], path, settle_s, title, trip, _trip_in_phase3(runs, trip))


def plot_orientation_error(logs, path, settle_s: float | None = None, title: str | None = None, trip=None) -> Path:
    """Orientation error in XYZ Euler angles vs time [deg], one panel per angle (Figs 4.6, 4.11)."""
    fig, axes = _new(3, height=2.0)
    runs = _runs(logs, settle_s)
    for label, v in runs.items():
        tc, m = _circle(v)
        for j, ax in enumerate(axes):
            ax.plot(tc, v[f"d_{EULER_NAMES[j]}"][m], label=label, linewidth=1.0)
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"error in {_EULER_TEX[EULER_NAMES[j]]} [deg]")
    return _finish(fig, list(axes), path, settle_s, title, trip, _trip_in_phase3(runs, trip))


def plot_error_bars(metrics: Mapping, path, thesis: Mapping | None = None, title: str | None = None) -> Path:
    """Mean absolute position and force errors with std error bars, cases side by side (Figs 4.7, 4.12).

    `metrics`: label -> metrics dict; `thesis`: optional label -> thesis
    result (same keys, see `report.THESIS_RESULTS`), drawn beside ours
    (hatched; no error bar where the thesis gives no std).
    """
    if not isinstance(metrics, Mapping) or not metrics:
        raise ConfigError("metrics must be a non-empty mapping label -> metrics dict")
    labels = list(metrics)
    x = np.arange(len(labels))
    fig = Figure(figsize=(max(5.0, 1.6 * len(labels) + 2.0), 3.6), layout="constrained")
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
                ax.errorbar(xs[have], [mean[i] for i in have], yerr=[std[i] for i in have],
                            fmt="none", ecolor="k", capsize=3, linewidth=1.0)
        ax.set_xticks(x, labels, rotation=20, ha="right", fontsize="small")
        ax.set_ylabel(f"mean absolute {'position' if unit == 'mm' else 'force'} error [{unit}]")
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize="small")
    if title:
        fig.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _stat(m, key, stat):
    if not m or key not in m or m[key] is None:
        return None
    return m[key].get(stat)


def plot_overview(log, path, trip=None, title: str | None = None) -> Path:
    """The whole run on its own clock: force along y (measured, reference, true), the tip's offset from
    where the run began (x, y, z) and the joint speeds, with the phase changes dotted; `trip=(t, reason)`
    marks a safety trip (red line, title). Needs `t`, `phase`, `f_e`, `f_ref`, `f_true`, `p`; the
    joint-speed panel is drawn where the log has `qd_hat`.
    """
    v = log_view(log)
    t = v.t
    if t.size == 0:
        raise ConfigError("log has no rows to plot")
    qd = [s for s in v.series if s.startswith("qd_")]
    fig, axes = _new(3 if qd else 2, height=2.2)
    axes[0].plot(t, v["f_e_y"], linewidth=1.0, label="measured f_y")
    axes[0].plot(t, v["f_ref_y"], "k--", linewidth=1.0, label="reference")
    axes[0].plot(t, v["f_true_y"], linewidth=0.8, alpha=0.7, label="true f_y")
    axes[0].set_ylabel("force along y [N]")
    for c in "xyz":
        axes[1].plot(t, (v[f"p_{c}"] - v.first[f"p_{c}"]) * 1e3, linewidth=1.0, label=c)
    axes[1].set_ylabel("tip offset [mm]")
    axes[1].legend(loc="best", fontsize="small")
    if qd:
        for j, s in enumerate(qd):
            axes[2].plot(t, v[s], linewidth=0.8, label=f"q{j + 1}")
        axes[2].set_ylabel("joint speed [rad/s]")
        axes[2].legend(loc="best", fontsize="small", ncol=3)
    phase = v.phase
    for i in np.flatnonzero(np.diff(phase) != 0) + 1:
        for ax in axes:
            ax.axvline(t[i], color="0.6", linestyle=":", linewidth=1.0)
    title = title or "whole run (dotted: phase changes)"
    return _finish(fig, list(axes), path, None, title, trip, None if trip is None else trip[0], xlabel="time [s]")


def plot_run(log, out_dir, settle_s: float | None = None, prefix: str = "", trip=None) -> list[Path]:
    """The time plots of one run into `out_dir`; returns their paths.

    Always the whole-run overview (`overview.png`); the four phase-3 plots when the log reached
    phase 3. `trip=(t, reason)` marks a safety trip on each of them.
    """
    out = Path(out_dir)
    log = log_view(log, settle_s)  # read once, for the five figures
    paths = [plot_overview(log, out / f"{prefix}overview.png", trip)]
    if not np.any(log.phase == PHASE_CIRCLE):
        return paths
    return paths + [plot_position_error(log, out / f"{prefix}position_error.png", settle_s, trip=trip),
                    plot_force(log, out / f"{prefix}force_y.png", settle_s=settle_s, trip=trip),
                    plot_normal_travel(log, out / f"{prefix}travel_y.png", settle_s, trip=trip),
                    plot_orientation_error(log, out / f"{prefix}orientation_error.png", settle_s, trip=trip)]
