"""A study's figures: a sweep's line plot per swept key and heat map for two; a tuning's convergence and Pareto front."""

from __future__ import annotations

from pathlib import Path

import numpy as np

METRICS = (("position_error_mean_mm", "mean position error [mm]"), ("force_error_mean_n", "mean force error [N]"))


def _plt():
    import matplotlib  # noqa: PLC0415 (heavy: only when a figure is drawn)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 (as above)

    return plt


def _save(plt, fig, path: Path) -> Path:
    """Lay out, write at the studies' resolution, close; return `path`."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def sweep_lines(rows: list[dict], keys: list[str], out: Path) -> list[Path]:
    """Per swept key: each metric's mean over seeds (and the other keys) against the key, the seeds' range as a band."""
    plt = _plt()
    paths = []
    for key in keys:
        vals = sorted({r[key] for r in rows}, key=lambda v: (_num(v) is None, _num(v) or 0.0, str(v)))
        numeric = all(_num(v) is not None for v in vals)
        x = np.array([_num(v) for v in vals]) if numeric else np.arange(len(vals))
        fig, axes = plt.subplots(1, len(METRICS), figsize=(10, 3.6))
        for ax, (m, label) in zip(axes, METRICS):
            ys = [[r[m] for r in rows if r[key] == v and r.get(m) is not None] for v in vals]
            mean = np.array([np.mean(y) if y else np.nan for y in ys])
            lo = np.array([np.min(y) if y else np.nan for y in ys])
            hi = np.array([np.max(y) if y else np.nan for y in ys])
            ax.plot(x, mean, "o-")
            ax.fill_between(x, lo, hi, alpha=0.25, label="range over seeds" + (" and other keys" if len(keys) > 1 else ""))
            ax.set_xlabel(key)
            ax.set_ylabel(label)
            if not numeric:
                ax.set_xticks(x, [str(v) for v in vals], rotation=30, fontsize=7)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        paths.append(_save(plt, fig, out / f"sweep_{key}.png"))
    return paths


def sweep_heatmap(rows: list[dict], keys: list[str], out: Path) -> Path:
    """Two swept keys: each metric's mean over seeds on the grid of their values."""
    plt = _plt()
    kx, ky = keys
    xs = sorted({r[kx] for r in rows}, key=lambda v: (_num(v) is None, _num(v) or 0.0, str(v)))
    ys = sorted({r[ky] for r in rows}, key=lambda v: (_num(v) is None, _num(v) or 0.0, str(v)))
    fig, axes = plt.subplots(1, len(METRICS), figsize=(11, 4))
    for ax, (m, label) in zip(axes, METRICS):
        Z = np.full((len(ys), len(xs)), np.nan)
        for i, vy in enumerate(ys):
            for j, vx in enumerate(xs):
                v = [r[m] for r in rows if r[kx] == vx and r[ky] == vy and r.get(m) is not None]
                if v:
                    Z[i, j] = np.mean(v)
        im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), xs, rotation=30, fontsize=7)
        ax.set_yticks(range(len(ys)), ys, fontsize=7)
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        ax.set_title(label, fontsize=9)
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(Z[i, j]):
                    ax.text(j, i, f"{Z[i, j]:.3g}", ha="center", va="center", fontsize=6, color="w")
        fig.colorbar(im, ax=ax)
    return _save(plt, fig, out / "sweep_heatmap.png")


def convergence(values: list[float | None], out: Path, label: str) -> Path:
    """Each feasible trial's objective and the best so far, against the trial number."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    n = np.arange(len(values))
    v = np.array([np.nan if x is None else x for x in values], float)
    ax.plot(n, v, "o", ms=4, label="trial (feasible, complete)")
    best = np.fmin.accumulate(np.where(np.isfinite(v), v, np.inf))
    ax.step(n, np.where(np.isfinite(best), best, np.nan), where="post", label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel(label)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(plt, fig, out / "convergence.png")


def pareto(points: list[tuple[float, float]], front: list[tuple[float, float]], thesis: tuple[float, float] | None,
           out: Path) -> Path:
    """Mean position vs mean force error of every feasible trial, the Pareto front, and the thesis's gains."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    if points:
        P = np.array(points)
        ax.plot(P[:, 0], P[:, 1], "o", ms=4, alpha=0.5, label="feasible trials")
    if front:
        F = np.array(sorted(front))
        ax.plot(F[:, 0], F[:, 1], "s-", color="C3", label="Pareto front")
    if thesis is not None:
        ax.plot(*thesis, "*", ms=12, color="k", label="thesis gains (tuning seeds)")
    ax.set_xlabel("mean position error [mm]")
    ax.set_ylabel("mean force error [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(plt, fig, out / "pareto.png")
