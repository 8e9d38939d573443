"""The short results table `compliant run` prints: our numbers beside the thesis's."""

from __future__ import annotations


def _g(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d or d[k] is None:
            return None
        d = d[k]
    return d


def _f(v, fmt="{:.2f}"):
    return "-" if v is None else fmt.format(v)


ROWS = (
    ("pos. err max [mm]", ("position_error_mm", "max")),
    ("pos. err mean [mm]", ("position_error_mm", "mean")),
    ("pos. err std [mm]", ("position_error_mm", "std")),
    ("force err max [N]", ("force_error_n", "max")),
    ("force err mean [N]", ("force_error_n", "mean")),
    ("force err std [N]", ("force_error_n", "std")),
    ("y travel max [mm]", ("normal_travel_mm_max",)),
    ("contact lost [s]", ("contact_lost_s",)),
)


def side_by_side(results: list[tuple[str, dict]], thesis: dict) -> str:
    """Table: one pair of columns (ours | thesis) per experiment."""
    head = f"{'':20s}" + "".join(f"{name:>24s}" for name, _ in results)
    sub = f"{'':20s}" + "".join(f"{'sim':>12s}{'thesis':>12s}" for _ in results)
    lines = [head, sub]
    for label, keys in ROWS:
        row = f"{label:20s}"
        for name, m in results:
            row += f"{_f(_g(m, *keys)):>12s}{_f(_g(thesis.get(name, {}), *keys)):>12s}"
        lines.append(row)
    row = f"{'completed':20s}"
    for _, m in results:
        row += f"{('yes' if m.get('completed') else 'NO'):>12s}{'':>12s}"
    lines.append(row)
    for name, m in results:
        for e in m.get("safety_events") or []:
            lines.append(f"  {name}: safety event {e}")
        for axis, a in (m.get("tuning") or {}).items():
            if a.get("warning"):
                lines.append(f"  {name}: tuning: {a['warning']}")
        rtf = m.get("sim_time_s", 0) / m["wall_time_s"] if m.get("wall_time_s") else None
        lines.append(f"  {name}: {_f(m.get('sim_time_s'), '{:.1f}')} s simulated in {_f(m.get('wall_time_s'), '{:.1f}')} s wall ({_f(rtf, '{:.0f}')}x real time)")
    return "\n".join(lines)
