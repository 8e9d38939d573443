"""Comparison report: our simulated runs beside the thesis's real-robot results.

`write_report(cases, out_dir, explanations)` writes `report.md` and PNG
figures into `out_dir`. Every comparison sentence is generated from the
numbers (which scheme tracks position or force better, the Z1 < Z2 < Z3
ordering, travel within 20 %, the acceptance bounds of issue 7), so the
report changes when the numbers do.

A case may carry the metrics of several seeds (`seeds`, one metrics dict
per seed; the seed draws the plant perturbation and the sensor noise). Its
`metrics` are then the means over the seeds, and an ordering "A better than
B" is stated only when the two means differ by more than the *seed spread*:
the larger of the two cases' ranges (max - min over the seeds) of the
compared statistic (`seed_spread`). Otherwise the two are called even. The
range rather than a standard deviation because with the few seeds a
comparison can afford (3 by default) a standard deviation is itself poorly
known, while the range is what the seeds were seen to do: a gap larger than
any seed-to-seed change of either case is one another seed would not be
expected to undo. With one seed there is no spread, and no ordering is stated
(the cases are "not ranked"). Explanations of the differences are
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
from .metrics import DEPRECATED_KEYS

__all__ = ["THESIS_RESULTS", "CASE_LABELS", "FIGURE_LABELS", "GROUPS", "ACCEPTANCE", "write_report", "comparison_sentences",
           "aggregate", "seed_spread", "event_text"]


def _res(pos, force, travel, source, variants=None):
    keys = ("max", "mean", "std")
    # the thesis's "maximum displacement" along y: the tip's peak-to-peak range (metrics.tip_y_range_mm);
    # normal_travel_mm_max: the old name, kept for one release as metrics.json keeps it
    return {"position_error_mm": dict(zip(keys, pos)), "force_error_n": dict(zip(keys, force)),
            "tip_y_range_mm": travel, "normal_travel_mm_max": travel, "source": source, "variants": variants or {}}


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
# the figures' legends and bars: Z3 is basic impedance control (f_d = 0 in its law, no force loop to speak of)
FIGURE_LABELS = {**CASE_LABELS, "task2-parallel": "parallel (Z1)", "task2-z2": "parallel (Z2)",
                 "task2-z3": "basic impedance (Z3)"}

GROUPS = (
    ("task1", "Task 1: plate held still by robot 2", ("task1-hybrid", "task1-parallel")),
    ("task2", "Task 2: robot 2 turns the plate", ("task2-hybrid", "task2-parallel")),
    ("impedance", "Task 2, parallel control with impedances Z1, Z2, Z3", ("task2-parallel", "task2-z2", "task2-z3")),
)

# issue 7 acceptance: bounds on the mean errors for these cases, travel band for all
ACCEPTANCE = {"position_mean_mm": 2.0, "force_mean_n": 3.0, "travel_rel_tol": 0.20,
              "bounded_cases": ("task1-hybrid", "task1-parallel", "task2-hybrid", "task2-parallel")}

_QUANT = {"position_error_mm": ("position", "mm"), "force_error_n": ("force", "N")}
_STATS = ("max", "mean", "std")
_RANGE = "tip_y_range_mm"
_OLD_KEYS = {new: old for old, new in DEPRECATED_KEYS.items()}  # to read metrics written before the renames


def _get(m, key, stat="mean"):
    m = m or {}
    v = m.get(key, m.get(_OLD_KEYS.get(key, ""), None))
    if isinstance(v, dict):
        v = v.get(stat)
    return None if v is None else float(v)


def _seed_values(runs, key, stat="mean"):
    """The per-seed values of one statistic; None if any seed lacks it."""
    vals = [_get(m, key, stat) for m in runs]
    return None if any(v is None for v in vals) else vals


def aggregate(runs: list[dict], seed_list=None) -> dict:
    """Metrics over seeds: each statistic's mean over the seeds, `seed_range` (max - min) beside it.

    `completed` only if every seed completed; `safety_events` of every seed, each tagged `seed`
    (from `seed_list`, else the run's index); `contact_lost_s` the mean; `seeds` the count.
    """
    if not runs:
        raise ConfigError("aggregate needs the metrics of at least one seed")
    out = {"seeds": len(runs), "seed_range": {}, "settle_s": max((_get(m, "settle_s") or 0.0) for m in runs)}
    for key in _QUANT:
        out[key], out["seed_range"][key] = {}, {}
        for st in _STATS:
            v = _seed_values(runs, key, st)
            out[key][st] = None if v is None else sum(v) / len(v)
            out["seed_range"][key][st] = None if v is None else max(v) - min(v)
    for key in (_RANGE, "contact_lost_s"):
        v = _seed_values(runs, key, None)
        out[key] = None if v is None else sum(v) / len(v)
        out["seed_range"][key] = None if v is None else max(v) - min(v)
    out["completed"] = all(m.get("completed") is not False for m in runs)
    if any("safety_events" in m for m in runs):
        tags = list(seed_list) if seed_list is not None else list(range(len(runs)))
        out["safety_events"] = [{**e, "seed": s} if isinstance(e, dict) else f"seed {s}: {e}"
                                for s, m in zip(tags, runs) for e in (m.get("safety_events") or [])]
    changes = [m.get("task_changes") for m in runs if m.get("task_changes")]
    if changes:
        out["task_changes"] = changes[0]
    return out


def seed_spread(a: dict, b: dict, key: str) -> float | None:
    """The spread two cases' means of `key` are judged against: the larger of their seed ranges.

    None when either case ran one seed (no spread known) or lacks the statistic.
    """
    ranges = []
    for c in (a, b):
        m = c.get("metrics") or {}
        ranges.append(_get(m.get("seed_range"), key) if m.get("seeds", 1) > 1 else None)
    return None if None in ranges else max(ranges)


def _relation(a: dict, b: dict, key: str):
    """(-1 a better, +1 b better, 0 even, None not ranked (one seed: no spread); difference; spread or None)."""
    va, vb = _get(a.get("metrics"), key), _get(b.get("metrics"), key)
    d, spread = abs(va - vb), seed_spread(a, b, key)
    if d < 1e-12 or (spread is not None and d <= spread):
        return 0, d, spread
    if spread is None:
        return None, d, spread
    return (-1 if va < vb else 1), d, spread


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


def _order_text(rank, unit, even=None):
    """`rank` joined by " < ", or " ≈ " (even) where `even(name_a, name_b)` says so (default: equal values)."""
    parts = [f"{_label(n)} ({_fmt(v, unit)})" for n, v in rank]
    out = parts[0]
    for (na, a), (nb, b), p in zip(rank, rank[1:], parts[1:]):
        tie = even(na, nb) if even is not None else abs(a - b) < 1e-12
        out += (" ≈ " if tie else " < ") + p
    return out


def _seed_note(cases, key, unit):
    """ "over N seeds, seed ranges ..." or the one-seed caveat."""
    n = min((c.get("metrics") or {}).get("seeds", 1) for c in cases)
    if n < 2:
        return "one seed: no spread to judge a difference against, so not ranked"
    rng = ", ".join(f"{_label(c['name'])} {_fmt(_get(c['metrics'].get('seed_range'), key), unit)}" for c in cases)
    return f"means over {n} seeds; seed ranges {rng}"


def comparison_sentences(cases: list[dict]) -> list[str]:
    """Sentences comparing the cases of one group, ours against the thesis's, from the numbers.

    An ordering between two simulated cases is stated only when their means differ by more than
    the seed spread (`seed_spread`); otherwise they are even (module docstring).
    """
    out = []
    by = {c["name"]: c for c in cases}
    for key, (what, unit) in _QUANT.items():
        ours, theirs = _ranking(cases, key, "metrics"), _ranking(cases, key, "thesis")
        if ours is None:
            out.append(f"The {what} tracking cannot be ranked: a simulated mean {what} error is missing.")
            continue
        note = _seed_note(cases, key, unit)
        spread_known = min((c.get("metrics") or {}).get("seeds", 1) for c in cases) > 1
        if len(cases) == 2:
            (best, vb), (other, vo) = ours
            rel, d, spread = _relation(by[best], by[other], key)
            if rel is None:
                s = (f"In simulation {_label(best)} and {_label(other)} are not ranked in {what} tracking "
                     f"(mean absolute {what} error {_fmt(vb, unit)} vs {_fmt(vo, unit)}; {note})")
            elif rel == 0:
                within = (f"the difference {_fmt(d, unit)} is within the seed spread {_fmt(spread, unit)}"
                          if spread is not None and d >= 1e-12 else "no difference")
                s = (f"In simulation {_label(best)} and {_label(other)} are even in {what} tracking "
                     f"(mean absolute {what} error {_fmt(vb, unit)} vs {_fmt(vo, unit)}: {within}; {note})")
            else:
                s = (f"In simulation {_label(best)} tracks {what} better than {_label(other)} "
                     f"(mean absolute {what} error {_fmt(vb, unit)} vs {_fmt(vo, unit)}; {note})")
            if theirs is not None:
                tb = theirs[0][0]
                t_txt = f"{_fmt(theirs[0][1], unit, True)} vs {_fmt(theirs[1][1], unit, True)}"
                if abs(theirs[0][1] - theirs[1][1]) <= 1e-12:
                    s += f"; the thesis found them equal ({t_txt})."
                elif rel in (0, None):
                    s += (f"; the thesis found {_label(tb)} better ({t_txt}), which the simulation can neither "
                          "confirm nor contradict.")
                elif tb == best:
                    s += f"; the thesis also found {_label(tb)} better ({t_txt}): agreement."
                else:
                    s += f"; the thesis found {_label(tb)} better ({t_txt}): the simulation disagrees."
            out.append(s + ("" if s.endswith(".") else "."))
        else:
            def even(na, nb, key=key):  # a tie, or not ranked (one seed)
                return _relation(by[na], by[nb], key)[0] in (0, None)

            s = f"Ordering by mean absolute {what} error in simulation: {_order_text(ours, unit, even)} ({note})"
            if theirs is not None:
                pos = {n: i for i, (n, _) in enumerate(theirs)}
                pairs = [(a, b) for i, (a, _) in enumerate(ours) for b, _ in ours[i + 1:]]
                told = [(a, b) for a, b in pairs if not even(a, b)]
                if any(pos[a] > pos[b] for a, b in told):
                    verdict = "a different ordering."
                elif not told:
                    verdict = ("the simulation cannot tell any of them apart within the seed spread." if spread_known
                               else "one seed cannot tell them apart.")
                elif len(told) == len(pairs):
                    verdict = "the same ordering."
                else:
                    verdict = "the same ordering where the seed spread can tell the cases apart."
                s += f"; thesis: {_order_text(theirs, unit)}; {verdict}"
            out.append(s if s.endswith(".") else s + ".")
            alt = _variant_ranking(cases, key)
            if alt is not None and theirs is not None and [n for n, _ in alt[0]] != [n for n, _ in theirs]:
                out.append(f"With the thesis's other printed value ({alt[1]}) its ordering becomes "
                           f"{_order_text(alt[0], unit)}.")
            if key == "force_error_n":
                names = [c["name"] for c in cases]
                expected = " < ".join(_label(n) for n in names)
                rels = [_relation(by[a], by[b], key)[0] for a, b in zip(names, names[1:])]
                if not spread_known:
                    verdict = "is not judged on one seed"
                elif all(r == -1 for r in rels):
                    verdict = "holds"
                elif any(r == 1 for r in rels):
                    verdict = "does not hold"
                else:
                    ties = [f"{_label(a)} ≈ {_label(b)}" for (a, b), r in zip(zip(names, names[1:]), rels) if r == 0]
                    verdict = f"cannot be told within the seed spread ({', '.join(ties)})"
                out.append(f"The expected ordering {expected} in mean force error {verdict} in simulation.")
    return out


def _seed_range_text(case, key, unit, stat="mean"):
    """ " (seeds 0.38-0.42 mm)" for a case of several seeds, "" for one."""
    vals = _seed_values(case.get("runs") or [], key, stat)
    if not vals or len(vals) < 2:
        return ""
    return f" (seeds {_fmt(min(vals))}-{_fmt(max(vals), unit)})"


def case_sentences(case: dict) -> list[str]:
    """Per-case statements: each mean against the thesis, travel band, acceptance bounds, contact, safety.

    For a case of several seeds the means are over the seeds, each with the seeds' range; the
    acceptance bounds are judged on the worst seed.
    """
    name, m, th = case["name"], case.get("metrics") or {}, case.get("thesis") or {}
    runs = case.get("runs") or [m]
    out = []
    if m.get("completed") is False:
        failed = [i for i, r in enumerate(runs) if r.get("completed") is False]
        which = f" ({len(failed)} of {len(runs)} seeds)" if len(runs) > 1 else ""
        out.append(f"The run did **not** complete{which}.")
    changes = m.get("task_changes")
    if changes:
        out.append("The task differs from the thesis's (" + _changes_text(changes) + "): the thesis's numbers "
                   "are shown for reference, not as a like-for-like comparison.")
    ev = m.get("safety_events")
    if ev:
        out.append(f"Safety events: {len(ev)} ({'; '.join(event_text(e) for e in ev[:3])}{' ...' if len(ev) > 3 else ''}).")
    elif ev is not None:
        out.append("No safety limit tripped.")
    for key, (what, unit) in _QUANT.items():
        ours, theirs = _get(m, key), _get(th, key)
        if ours is None:
            out.append(f"No simulated {what} error (empty evaluation window).")
        elif theirs:
            out.append(f"Mean absolute {what} error {_fmt(ours, unit)}{_seed_range_text(case, key, unit)}, "
                       f"{ours / theirs:.2f} times the thesis's {_fmt(theirs, unit, True)}.")
    yo, yt = _get(m, _RANGE), _get(th, _RANGE)
    tol = ACCEPTANCE["travel_rel_tol"]
    if yo is not None and yt:
        rel = (yo - yt) / yt
        out.append(f"Tip range along y (peak to peak) {_fmt(yo, 'mm')}{_seed_range_text(case, _RANGE, 'mm', None)} "
                   f"vs the thesis's {_fmt(yt, 'mm', True)} ({rel:+.1%}): "
                   + (f"within the {tol:.0%} band." if abs(rel) <= tol else f"outside the {tol:.0%} band."))
    if name in ACCEPTANCE["bounded_cases"]:
        for key, bound, unit in (("position_error_mm", ACCEPTANCE["position_mean_mm"], "mm"),
                                 ("force_error_n", ACCEPTANCE["force_mean_n"], "N")):
            vals = _seed_values(runs, key)
            if vals is not None:
                v = max(vals)
                worst = f" (worst of {len(vals)} seeds)" if len(vals) > 1 else ""
                out.append(f"Acceptance: mean {_QUANT[key][0]} error {_fmt(v, unit)}{worst} "
                           + ("meets" if v <= bound else "**exceeds**") + f" the {bound:g} {unit} bound.")
    lost = m.get("contact_lost_s")
    if lost is not None:
        out.append("Contact held through the evaluation window." if lost == 0 else
                   f"Contact lost for {lost:.3f} s of the evaluation window"
                   + (" (mean over the seeds)." if len(runs) > 1 else "."))
    return out


def event_text(e) -> str:
    """A safety event as "seed 1: joint 6 torque saturated at t = 0.14 s (trip)"."""
    if not isinstance(e, dict):
        return str(e)
    seed = f"seed {e['seed']}: " if "seed" in e else ""
    t = f" at t = {e['t']:.2f} s" if isinstance(e.get("t"), (int, float)) else ""
    return f"{seed}{e.get('message') or e.get('reason')}{t}{' (trip)' if e.get('trip') else ''}"


def _changes_text(changes: dict) -> str:
    return ", ".join(f"{k} {v['thesis']!r} -> {v['run']!r}" if isinstance(v, dict) else f"{k}: {v}"
                     for k, v in changes.items())


def _table(cases):
    head = ("| case | source | pos. max (mm) | pos. mean (mm) | pos. std (mm) | force max (N) | "
            "force mean (N) | force std (N) | y range p-p (mm) |\n|---|---|---|---|---|---|---|---|---|")
    rows = [head]
    for c in cases:
        m = c.get("metrics")
        n = (m or {}).get("seeds", 1)
        sources = [(f"simulation, mean of {n} seeds" if n > 1 else "simulation", m, False)]
        if n > 1:
            sources.append(("seed range (max - min)", m.get("seed_range"), False))
        sources.append(("thesis" + (" (its own task, not this one)" if (m or {}).get("task_changes") else ""),
                        c.get("thesis"), True))
        for src, data, th in sources:
            if data is None:
                continue
            cells = [_fmt(_get(data, k, s), thesis=th) for k in _QUANT for s in _STATS]
            if th and "position_error_mm.mean" in data.get("variants", {}):
                alt, where = data["variants"]["position_error_mm.mean"]
                cells[1] += f" ({alt:g} in {where.split(' (')[0]})"
            cells.append(_fmt(_get(data, _RANGE), thesis=th))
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
        if c.get("seeds"):  # several seeds: the means over them, with their ranges
            c["runs"] = list(c["seeds"])
            c["metrics"] = aggregate(c["runs"], c.get("seed_list"))
            if c.get("seed_list"):
                c["metrics"]["seed_list"] = list(c["seed_list"])
        else:
            c["runs"] = [c["metrics"]]
        out.append(c)
    names = [c["name"] for c in out]
    if len(set(names)) != len(names):
        raise ConfigError(f"case names must be unique, got {names}")
    return out


def _seeds_paragraph(cases) -> str:
    counts = sorted({(c["metrics"] or {}).get("seeds", 1) for c in cases})
    if counts == [1]:
        return ("Each case ran with one seed, so there is no seed spread to judge a difference against: "
                "no ordering of the simulated cases is stated (`compliant compare --seeds N` runs more).")
    n = "/".join(str(k) for k in counts)
    seeds = (cases[0]["metrics"] or {}).get("seed_list")
    which = f" (seeds {seeds[0]}-{seeds[-1]})" if seeds else ""
    return (f"Each case ran with {n} seeds{which}, which draw different plant perturbations (link masses, centres "
            "of mass, friction) and sensor noise. The simulation rows are the means over the seeds and the "
            "seed-range rows the spread of each statistic (max - min over the seeds); the time plots show the "
            "first seed. Two cases are called better or worse only when their means differ by more than the "
            "larger of their two seed ranges, and **even** otherwise: with so few seeds a standard deviation is "
            "itself poorly known, while the range is what the seeds were seen to do, and a gap larger than any "
            "seed-to-seed change of either case is one another seed would not be expected to undo.")


RUN_FIGURE_LINKS = (("overview", "whole-run timeline"), ("path", "tip path on the plate"),
                    ("torques", "joint torques against their limits"), ("plate_angle", "robot 2's plate angle"))


def _run_figures_md(case, out) -> list[str]:
    """Links to the per-run figures of the case's first seed (`run_dir`, under the report's folder)."""
    d = case.get("run_dir")
    if d is None:
        return []
    d = Path(d)
    try:
        rel = d.relative_to(out)
    except ValueError:
        return []
    links = [f"[{what}]({(rel / f'{stem}.png').as_posix()})" for stem, what in RUN_FIGURE_LINKS
             if (d / f"{stem}.png").is_file()]
    return [f"Figures of `{rel.as_posix()}`: " + ", ".join(links) + ".", ""] if links else []


def _first_seed(members) -> str:
    """" (seed 0)": the seed the time plots show (a case's first), "" when the cases do not say."""
    seeds = {tuple(c.get("seed_list") or ())[:1] for c in members}
    return f" (seed {next(iter(seeds))[0]})" if len(seeds) == 1 and () not in seeds else ""


def _seeds_note(members) -> str:
    n = {(c["metrics"] or {}).get("seeds") for c in members}
    return f" (means over {n.pop()} seeds)" if len(n) == 1 and None not in n else ""


def write_report(cases: list[dict], out_dir, explanations: dict[str, str] | None = None,
                 title: str = "Simulation vs thesis: compliance control experiments", formats=("png",)) -> Path:
    """Write `out_dir/report.md` with figures in `out_dir/figures/`; return the report path.

    `cases`: dicts with `name` (e.g. "task2-hybrid"), `metrics` (as
    `compute_metrics` plus the runner's fields), optional `seeds` (the
    metrics of each seed, in seed order: `metrics` is then replaced by their
    `aggregate`; `seed_list` the seed numbers, for the text), optional `log` (for the time plots; with several seeds the
    first seed's), optional `run_dir` (that seed's run folder, under `out_dir`: its own figures are linked)
    and optional `thesis` (defaults to `THESIS_RESULTS[name]`).
    `explanations`: case or group key ("task1", "task2", "impedance") -> text. `formats`: the figures'
    ("png",) and a vector format ("svg", "pdf") written beside each PNG.
    """
    cases = _normalise_cases(cases)
    by_name = {c["name"]: c for c in cases}
    out = Path(out_dir)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    md = [f"# {title}", "",
          "Our numbers come from the simulated work cell; the thesis's from the real Stäubli RX160 cell. "
          "Errors are statistics of the absolute error over phase 3 (the circle) after each run's settling "
          "time; the position error is the radius error on the circle, the force error `f_y - f_ref_y`; "
          "the y range is the tip's peak-to-peak range along y over the same window (the thesis's "
          "\"maximum displacement\").", "",
          _seeds_paragraph(cases), "",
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
        fl = {c["name"]: FIGURE_LABELS.get(c["name"], c["name"]) for c in members}
        logs = {fl[c["name"]]: c["log"] for c in members if c.get("log") is not None}
        thesis = {fl[c["name"]]: c["thesis"] for c in members if c["thesis"]}
        mets = {fl[c["name"]]: c["metrics"] for c in members}
        settle = max((_get(c["metrics"], "settle_s") or 0.0) for c in members)
        seed = _first_seed(members)
        figs = []
        if logs:
            kw = {"formats": formats}
            figs += [figures.plot_position_error(logs, fig_dir / f"{key}_position_error.png", settle,
                                                 f"{heading}: radius error on the circle{seed}", thesis=thesis,
                                                 metrics=mets, **kw),
                     figures.plot_force(logs, fig_dir / f"{key}_force_y.png", settle_s=settle,
                                        title=f"{heading}: contact force along y{seed}", thesis=thesis, metrics=mets, **kw),
                     figures.plot_normal_travel(logs, fig_dir / f"{key}_travel_y.png", settle,
                                                f"{heading}: tip travel along y{seed}", thesis=thesis, **kw)]
            if key != "impedance":
                figs.append(figures.plot_orientation_error(logs, fig_dir / f"{key}_orientation_error.png", settle,
                                                           f"{heading}: orientation error{seed}", **kw))
        figs.append(figures.plot_error_bars(mets, fig_dir / f"{key}_mean_errors.png", thesis=thesis,
                                            title=f"{heading}: mean absolute errors{_seeds_note(members)}",
                                            formats=formats))
        md += [f"![{p.stem}](figures/{p.name})" for p in figs] + [""]
        md += [_explanation(key, explanations), ""]
        for c in members:
            if c["name"] in grouped:
                continue
            grouped.add(c["name"])
            src = (c["thesis"] or {}).get("source")
            md += [f"### {c['name']}" + (f" (thesis: {src})" if src else " (no thesis result)"), ""]
            md += [f"- {s}" for s in case_sentences(c)] + ["", _explanation(c["name"], explanations), ""]
            md += _run_figures_md(c, out)
    path = out / "report.md"
    path.write_text("\n".join(md).rstrip() + "\n")
    return path
