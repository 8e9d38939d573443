"""Comparison report: our simulated runs beside the thesis's real-robot results.

`write_report(cases, out_dir, explanations)` writes `report.md` and PNG
figures into `out_dir`. Every comparison sentence is generated from the
numbers (which scheme tracks position or force better, the Z1 < Z2 < Z3
ordering, travel within 20 %, the acceptance bounds of issue 7), so the
report changes when the numbers do. Explanations of the differences are
text supplied by a person through `explanations` (case or group name -> str);
where none is given the report leaves a marked placeholder.

`THESIS_RESULTS` holds the thesis's reported numbers exactly as printed
(section 4.3 text, Figs 4.7/4.12, Table 4.4; see thesis-errata.md "Reported
results"). The thesis gives no std for Z2 and Z3 (None). For task 2
parallel (Z1) the text says 0.60 mm mean position error and Table 4.4 says
0.66 mm: the text value is used, the table value is kept in `variants`.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from . import figures

__all__ = ["THESIS_RESULTS", "CASE_LABELS", "GROUPS", "ACCEPTANCE", "write_report", "comparison_sentences"]


def _res(pos, force, travel, source, variants=None):
    keys = ("max", "mean", "std")
    return {"position_error_mm": dict(zip(keys, pos)), "force_error_n": dict(zip(keys, force)),
            "normal_travel_mm_max": travel, "source": source, "variants": variants or {}}


THESIS_RESULTS = {
    "task1-hybrid": _res((1.4, 0.65, 0.417), (8.63, 1.12, 1.272), 15.35, "section 4.3.1, Figs 4.3-4.7"),
    "task1-parallel": _res((1.6, 0.69, 0.404), (5.02, 0.72, 0.681), 15.60, "section 4.3.1, Figs 4.3-4.7"),
    "task2-hybrid": _res((1.31, 0.46, 0.336), (6.95, 2.01, 1.535), 62.08, "section 4.3.2, Figs 4.8-4.12"),
    "task2-parallel": _res((1.77, 0.60, 0.433), (5.94, 1.29, 1.115), 60.95, "section 4.3.2 text, Table 4.4 (Z1)",
                           {"position_error_mm.mean": (0.66, "Table 4.4 (the text says 0.60)")}),
    "task2-z2": _res((1.67, 0.65, None), (28.08, 9.65, None), 54.62, "Table 4.4 (Z2), Fig. 4.15"),
    "task2-z3": _res((1.82, 0.91, None), (48.38, 18.78, None), 43.57, "Table 4.4 (Z3), Fig. 4.15"),
}

CASE_LABELS = {"task1-hybrid": "hybrid", "task1-parallel": "parallel", "task2-hybrid": "hybrid",
               "task2-parallel": "parallel Z1", "task2-z2": "parallel Z2", "task2-z3": "parallel Z3"}

GROUPS = (
    ("task1", "Task 1: plate held still by robot 2", ("task1-hybrid", "task1-parallel")),
    ("task2", "Task 2: robot 2 turns the plate", ("task2-hybrid", "task2-parallel")),
    ("impedance", "Task 2, parallel control with impedances Z1, Z2, Z3", ("task2-parallel", "task2-z2", "task2-z3")),
)

# issue 7 acceptance: bounds on the mean errors for these cases, travel band for all
ACCEPTANCE = {"position_mean_mm": 2.0, "force_mean_n": 3.0, "travel_rel_tol": 0.20,
              "bounded_cases": ("task1-hybrid", "task1-parallel", "task2-hybrid", "task2-parallel")}

_QUANT = {"position_error_mm": ("position", "mm"), "force_error_n": ("force", "N")}


def _get(m, key, stat="mean"):
    v = (m or {}).get(key)
    if isinstance(v, dict):
        v = v.get(stat)
    return None if v is None else float(v)


def _label(name):
    return CASE_LABELS.get(name, name)


def _fmt(v, unit="", thesis=False):
    if v is None:
        return "-"
    s = f"{v:g}" if thesis else f"{v:.2f}"
    return f"{s} {unit}".strip()


def _ranking(cases: list[dict], key: str, source: str):
    """[(name, value)] sorted by mean |error| from `source` ('metrics' or 'thesis'); None if a value is missing."""
    vals = [(c["name"], _get(c.get(source), key)) for c in cases]
    if any(v is None for _, v in vals):
        return None
    return sorted(vals, key=lambda nv: nv[1])


def _variant_ranking(cases, key):
    """Thesis ranking with the alternative printed values (`variants`), or None if there are none."""
    vals, notes = [], []
    for c in cases:
        th = c.get("thesis") or {}
        v = _get(th, key)
        var = th.get("variants", {}).get(f"{key}.mean")
        if var is not None:
            v = float(var[0])
            notes.append(f"{_label(c['name'])}: {var[0]:g} in {var[1].split(' (')[0]}")
        if v is None:
            return None
        vals.append((c["name"], v))
    return (sorted(vals, key=lambda nv: nv[1]), "; ".join(notes)) if notes else None


def _order_text(rank, unit):
    parts = [f"{_label(n)} ({_fmt(v, unit)})" for n, v in rank]
    out = parts[0]
    for (_, a), (_, b), p in zip(rank, rank[1:], parts[1:]):
        out += (" = " if abs(a - b) < 1e-12 else " < ") + p
    return out


def comparison_sentences(cases: list[dict]) -> list[str]:
    """Sentences comparing the cases of one group, ours against the thesis's, from the numbers."""
    out = []
    for key, (what, unit) in _QUANT.items():
        ours, theirs = _ranking(cases, key, "metrics"), _ranking(cases, key, "thesis")
        if ours is None:
            out.append(f"The {what} tracking cannot be ranked: a simulated mean {what} error is missing.")
            continue
        if len(cases) == 2:
            (best, vb), (other, vo) = ours
            if abs(vb - vo) < 1e-12:
                s = f"In simulation {_label(best)} and {_label(other)} track {what} equally well ({_fmt(vb, unit)} mean error)"
            else:
                s = (f"In simulation {_label(best)} tracks {what} better than {_label(other)} "
                     f"(mean absolute {what} error {_fmt(vb, unit)} vs {_fmt(vo, unit)})")
            if theirs is not None:
                tb = theirs[0][0]
                agree = tb == best and abs(theirs[0][1] - theirs[1][1]) > 1e-12
                s += (f"; the thesis also found {_label(tb)} better ({_fmt(theirs[0][1], unit, True)} vs "
                      f"{_fmt(theirs[1][1], unit, True)}): agreement." if agree else
                      f"; the thesis found {_label(tb)} better ({_fmt(theirs[0][1], unit, True)} vs "
                      f"{_fmt(theirs[1][1], unit, True)}): the simulation disagrees.")
            out.append(s + ("" if s.endswith(".") else "."))
        else:
            s = f"Ordering by mean absolute {what} error in simulation: {_order_text(ours, unit)}"
            if theirs is not None:
                same = [n for n, _ in ours] == [n for n, _ in theirs]
                s += (f"; thesis: {_order_text(theirs, unit)}; "
                      + ("the same ordering." if same else "a different ordering."))
            out.append(s if s.endswith(".") else s + ".")
            alt = _variant_ranking(cases, key)
            if alt is not None and theirs is not None and [n for n, _ in alt[0]] != [n for n, _ in theirs]:
                out.append(f"With the thesis's other printed value ({alt[1]}) its ordering becomes "
                           f"{_order_text(alt[0], unit)}.")
            names = [c["name"] for c in cases]
            expected = " < ".join(_label(n) for n in names)
            vals = [v for v in (_get(c.get("metrics"), key) for c in cases)]
            holds = all(a < b for a, b in zip(vals, vals[1:]))
            if key == "force_error_n":
                out.append(f"The expected ordering {expected} in mean force error "
                           f"{'holds' if holds else 'does not hold'} in simulation.")
    return out


def case_sentences(case: dict) -> list[str]:
    """Per-case statements: each mean against the thesis, travel band, acceptance bounds, contact, safety."""
    name, m, th = case["name"], case.get("metrics") or {}, case.get("thesis") or {}
    out = []
    if m.get("completed") is False:
        out.append("The run did **not** complete.")
    ev = m.get("safety_events")
    if ev:
        out.append(f"Safety events: {len(ev)} ({'; '.join(str(e) for e in ev[:3])}{' ...' if len(ev) > 3 else ''}).")
    elif ev is not None:
        out.append("No safety limit tripped.")
    for key, (what, unit) in _QUANT.items():
        ours, theirs = _get(m, key), _get(th, key)
        if ours is None:
            out.append(f"No simulated {what} error (empty evaluation window).")
        elif theirs:
            out.append(f"Mean absolute {what} error {_fmt(ours, unit)}, {ours / theirs:.2f} times the thesis's "
                       f"{_fmt(theirs, unit, True)}.")
    yo, yt = _get(m, "normal_travel_mm_max"), _get(th, "normal_travel_mm_max")
    tol = ACCEPTANCE["travel_rel_tol"]
    if yo is not None and yt:
        rel = (yo - yt) / yt
        out.append(f"Tip travel along y {_fmt(yo, 'mm')} vs the thesis's {_fmt(yt, 'mm', True)} ({rel:+.1%}): "
                   + (f"within the {tol:.0%} band." if abs(rel) <= tol else f"outside the {tol:.0%} band."))
    if name in ACCEPTANCE["bounded_cases"]:
        for key, bound, unit in (("position_error_mm", ACCEPTANCE["position_mean_mm"], "mm"),
                                 ("force_error_n", ACCEPTANCE["force_mean_n"], "N")):
            v = _get(m, key)
            if v is not None:
                out.append(f"Acceptance: mean {_QUANT[key][0]} error {_fmt(v, unit)} "
                           + ("meets" if v <= bound else "**exceeds**") + f" the {bound:g} {unit} bound.")
    lost = m.get("contact_lost_s")
    if lost is not None:
        out.append("Contact held through the evaluation window." if lost == 0 else
                   f"Contact lost for {lost:.3f} s of the evaluation window.")
    return out


def _table(cases):
    head = ("| case | source | pos. max (mm) | pos. mean (mm) | pos. std (mm) | force max (N) | "
            "force mean (N) | force std (N) | y travel (mm) |\n|---|---|---|---|---|---|---|---|---|")
    rows = [head]
    for c in cases:
        for src, data, th in (("simulation", c.get("metrics"), False), ("thesis", c.get("thesis"), True)):
            if data is None:
                continue
            cells = [_fmt(_get(data, k, s), thesis=th) for k in _QUANT for s in ("max", "mean", "std")]
            if th and "position_error_mm.mean" in data.get("variants", {}):
                alt, where = data["variants"]["position_error_mm.mean"]
                cells[1] += f" ({alt:g} in {where.split(' (')[0]})"
            cells.append(_fmt(_get(data, "normal_travel_mm_max"), thesis=th))
            rows.append(f"| {c['name']} | {src} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _explanation(key, explanations):
    text = (explanations or {}).get(key)
    if text:
        return f"**Why it differs.** {text.strip()}"
    return (f"<!-- EXPLANATION NEEDED: {key} -->\n"
            f"> **Why it differs: explanation not yet written** (pass `explanations[{key!r}]`).")


def _normalise_cases(cases):
    if not cases:
        raise ConfigError("write_report needs at least one case")
    out = []
    for c in cases:
        if not isinstance(c, dict) or "name" not in c or "metrics" not in c:
            raise ConfigError(f"each case must be a dict with 'name' and 'metrics' (and optional 'log', "
                              f"'thesis'); got {c!r:.80}")
        c = dict(c)
        c.setdefault("thesis", THESIS_RESULTS.get(c["name"]))
        out.append(c)
    names = [c["name"] for c in out]
    if len(set(names)) != len(names):
        raise ConfigError(f"case names must be unique, got {names}")
    return out


def write_report(cases: list[dict], out_dir, explanations: dict[str, str] | None = None,
                 title: str = "Simulation vs thesis: compliance control experiments") -> Path:
    """Write `out_dir/report.md` with figures in `out_dir/figures/`; return the report path.

    `cases`: dicts with `name` (e.g. "task2-hybrid"), `metrics` (as
    `compute_metrics` plus the runner's fields), optional `log` (for the time
    plots) and optional `thesis` (defaults to `THESIS_RESULTS[name]`).
    `explanations`: case or group key ("task1", "task2", "impedance") -> text.
    """
    cases = _normalise_cases(cases)
    by_name = {c["name"]: c for c in cases}
    out = Path(out_dir)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    md = [f"# {title}", "",
          "Our numbers come from the simulated work cell; the thesis's from the real Stäubli RX160 cell. "
          "Errors are statistics of the absolute error over phase 3 (the circle) after each run's settling "
          "time; the position error is the radius error on the circle, the force error `f_y - f_ref_y`.", "",
          _table(cases), ""]
    grouped = set()
    groups = [(k, t, [by_name[n] for n in names if n in by_name]) for k, t, names in GROUPS]
    rest = [c for c in cases if not any(c["name"] in names for _, _, names in GROUPS)]
    if rest:
        groups.append(("other", "Other cases", rest))
    for key, heading, members in groups:
        if not members:
            continue
        md += [f"## {heading}", ""]
        if len(members) > 1:
            md += [f"- {s}" for s in comparison_sentences(members)] + [""]
        logs = {_label(c["name"]): c["log"] for c in members if c.get("log") is not None}
        settle = max((_get(c["metrics"], "settle_s") or 0.0) for c in members)
        figs = []
        if logs:
            figs += [figures.plot_position_error(logs, fig_dir / f"{key}_position_error.png", settle),
                     figures.plot_force(logs, fig_dir / f"{key}_force_y.png", settle_s=settle),
                     figures.plot_normal_travel(logs, fig_dir / f"{key}_travel_y.png", settle)]
            if key != "impedance":
                figs.append(figures.plot_orientation_error(logs, fig_dir / f"{key}_orientation_error.png", settle))
        figs.append(figures.plot_error_bars({_label(c["name"]): c["metrics"] for c in members},
                                            fig_dir / f"{key}_mean_errors.png",
                                            thesis={_label(c["name"]): c["thesis"] for c in members if c["thesis"]}))
        md += [f"![{p.stem}](figures/{p.name})" for p in figs] + [""]
        md += [_explanation(key, explanations), ""]
        for c in members:
            if c["name"] in grouped:
                continue
            grouped.add(c["name"])
            src = (c["thesis"] or {}).get("source")
            md += [f"### {c['name']}" + (f" (thesis: {src})" if src else " (no thesis result)"), ""]
            md += [f"- {s}" for s in case_sentences(c)] + ["", _explanation(c["name"], explanations), ""]
    path = out / "report.md"
    path.write_text("\n".join(md).rstrip() + "\n")
    return path
