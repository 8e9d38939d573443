"""A tuning's report: the tuned gains against the thesis's on seeds the tuning never saw, per metric, with the spread."""

from __future__ import annotations

import statistics
from pathlib import Path

from .space import as_sets, gains_of

METRICS = (("position_error_mean_mm", "mean position error [mm]"), ("position_error_max_mm", "max position error [mm]"),
           ("force_error_mean_n", "mean force error [N]"), ("force_error_max_n", "max force error [N]"),
           ("contact_lost_s", "contact lost [s]"), ("safety_events", "safety events"))
POLL_S = 0.5


def evaluate(tuning, study, pool) -> dict:
    """Run the thesis's and the best trial's gains on `tuning.eval_seeds` (one job per seed); rows per side."""
    b = tuning.best(study)
    sides = {"thesis": {p.name: 1.0 for p in tuning.space}}
    if b is not None:
        sides["tuned"] = {p.name: b.params[p.name] for p in tuning.space}
    for side, factors in sides.items():
        for s in tuning.eval_seeds:
            job = {"name": tuning.name, "config": tuning.config, "seeds": [s], "keep_logs": False,
                   "sets": tuning.sets + as_sets(gains_of(tuning.base, factors)), "out": str(tuning.out / "eval" / side)}
            pool.submit((side, s), job)
    rows: dict[str, list] = {k: [] for k in sides}
    while pool.pending:
        for (side, _), got in pool.wait(POLL_S):
            rows[side].extend(got)
    for v in rows.values():
        v.sort(key=lambda r: r["seed"])
    return rows


def _stats(vals):
    vals = [v for v in vals if v is not None]
    if not vals:
        return None
    return {"mean": statistics.fmean(vals), "std": statistics.pstdev(vals) if len(vals) > 1 else 0.0,
            "min": min(vals), "max": max(vals), "n": len(vals)}


def _cell(s) -> str:
    return "-" if s is None else f"{s['mean']:.4g} ± {s['std']:.2g} [{s['min']:.4g}, {s['max']:.4g}]"


def verdict(t, u) -> str:
    """tuned `u` against thesis `t` (smaller is better): apart only when their ranges over seeds do not overlap."""
    if t is None or u is None:
        return "-"
    if u["max"] < t["min"]:
        return "tuned better (ranges apart)"
    if u["min"] > t["max"]:
        return "thesis better (ranges apart)"
    return "tuned lower (within spread)" if u["mean"] < t["mean"] else ("equal" if u["mean"] == t["mean"] else "thesis lower (within spread)")


def dominates(rows: dict) -> bool | None:
    """The tuned gains' mean position and mean force errors are both below the thesis's (means over the seeds),
    every run completed with no safety event."""
    if "tuned" not in rows:
        return None
    ok = all(r.get("completed") and not r.get("safety_events") for side in rows.values() for r in side)
    m = {side: {k: _stats([r.get(k) for r in v]) for k in ("position_error_mean_mm", "force_error_mean_n")} for side, v in rows.items()}
    if any(x is None for side in m.values() for x in side.values()):
        return False
    return ok and all(m["tuned"][k]["mean"] < m["thesis"][k]["mean"] for k in m["tuned"])


def write_report(tuning, study, rows: dict, figs: list[Path], best_path: Path | None, elapsed_s: float) -> Path:
    TS = tuning.optuna.trial.TrialState
    trials = study.get_trials(deepcopy=False)
    count = {s: sum(t.state == s for t in trials) for s in (TS.COMPLETE, TS.PRUNED, TS.FAIL)}
    feasible = sum(1 for t in trials if t.state == TS.COMPLETE and t.user_attrs.get("feasible"))
    b = tuning.best(study)
    L = [f"# Tuning of {tuning.name}", ""]
    L.append(f"{len(trials)} trials ({count[TS.COMPLETE]} complete, of which {feasible} feasible; {count[TS.PRUNED]} pruned; "
             f"{count[TS.FAIL]} failed) with sampler {tuning.sampler_name}, objective {tuning.objective}"
             + (f" (weights {tuning.weights[0]:g} per mm, {tuning.weights[1]:g} per N)" if not tuning.pareto else "")
             + f", each on seeds {tuning.seeds}; study {tuning.study_url}; this session took {elapsed_s:.0f} s.")
    if tuning.sets:
        L.append("")
        L.append("Every run with: " + " ".join(f"`--set {s}`" for s in tuning.sets))
    L += ["", "## Gains", ""]
    if b is None:
        L.append("No trial was feasible: no best.toml was written.")
    else:
        L.append(f"Best feasible trial #{b.number}: mean position error {b.user_attrs['position_error_mm']:.4g} mm, mean force "
                 f"error {b.user_attrs['force_error_n']:.4g} N over the tuning seeds (worst seed {b.user_attrs['worst_position_error_mm']:.4g} mm, "
                 f"{b.user_attrs['worst_force_error_n']:.4g} N). Written to `{best_path.name}`.")
        L += ["", "| gain | thesis | tuned | factor |", "|---|---|---|---|"]
        tuned = gains_of(tuning.base, {p.name: b.params[p.name] for p in tuning.space})
        for p in tuning.space:
            for i in p.axes:
                L.append(f"| {p.key}[{i}] | {tuning.base[p.key][i]:.4g} | {tuned[p.key][i]:.4g} | {b.params[p.name]:.3f} |")
    L += ["", f"## On unseen seeds {tuning.eval_seeds}", "",
          "Mean ± standard deviation over the seeds [smallest, largest]; \"apart\" only when the two ranges do not overlap.", "",
          "| metric | thesis | tuned | |", "|---|---|---|---|"]
    for k, label in METRICS:
        t = _stats([r.get(k) for r in rows.get("thesis", [])])
        u = _stats([r.get(k) for r in rows.get("tuned", [])])
        L.append(f"| {label} | {_cell(t)} | {_cell(u)} | {verdict(t, u)} |")
    for side, rs in rows.items():
        bad = [r for r in rs if not r.get("completed") or r.get("safety_events")]
        if bad:
            L.append(f"\n{side}: {len(bad)} run(s) did not complete or had a safety event (seeds {[r['seed'] for r in bad]}).")
    d = dominates(rows)
    L += ["", "Tuned gains dominate the thesis's on mean position and mean force error on these seeds: "
          + ("-" if d is None else ("yes" if d else "no")) + "."]
    if tuning.pareto:
        L += ["", "## Pareto front (tuning seeds)", "", "| trial | mean pos [mm] | mean force [N] |", "|---|---|---|"]
        for t in sorted(tuning.front(study), key=lambda t: t.user_attrs["position_error_mm"]):
            L.append(f"| {t.number} | {t.user_attrs['position_error_mm']:.4g} | {t.user_attrs['force_error_n']:.4g} |")
    L += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figs]
    path = tuning.out / "report.md"
    path.write_text("\n".join(L) + "\n")
    return path
