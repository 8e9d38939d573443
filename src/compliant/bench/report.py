"""Targets (PASS / MISS and by how much) and the readable table of a `compliant bench` result."""

from __future__ import annotations

from .control import TARGET_MEDIAN_US, TARGET_P99_US, TARGET_X_FLOOR


def _target(subject, metric, value, limit, unit, relation: str) -> dict:
    """relation "<=", "<" (an upper limit) or ">=" (a lower one). `factor` > 1 means PASS."""
    upper = relation in ("<=", "<")
    base = {"target": f"{subject}: {metric}", "subject": subject, "metric": metric, "value": value,
            "relation": relation, "limit": limit, "unit": unit}
    if value is None:
        return base | {"passed": None, "factor": None, "verdict": "n/a"}
    factor = (limit / value if value > 0 else float("inf")) if upper else value / limit
    passed = {"<=": value <= limit, "<": value < limit, ">=": value >= limit}[relation]
    if passed:
        verdict = f"PASS ({factor:.2f}x margin)"
    else:
        verdict = f"MISS ({1 / factor:.2f}x {'over' if upper else 'short'})"
    return base | {"passed": bool(passed), "factor": factor, "verdict": verdict}


def targets(res: dict) -> list[dict]:
    """Every target of issues 6, 7, 9, 16 and 19 that this result measured."""
    out = []
    ctrl = res.get("sections", {}).get("control")
    if ctrl:
        for row in ctrl["rows"]:
            if row["role"] != "step":
                continue
            n = row["name"]
            if row["x_floor"] is not None:
                out.append(_target(n, "median / floor", row["x_floor"], TARGET_X_FLOOR, "x", "<="))
            out.append(_target(n, "median", row["median_us"], TARGET_MEDIAN_US, "us", "<"))
            out.append(_target(n, "p99", row["p99_us"], TARGET_P99_US, "us", "<"))
    e2e = res.get("sections", {}).get("end_to_end")
    if e2e:
        for run in e2e["runs"]:
            lim = e2e["targets_rtf"].get(run["experiment"])
            if lim is not None:
                out.append(_target(run["experiment"], "real-time factor", run["real_time_factor"], lim, "x", ">="))
    build = (res.get("sections", {}).get("cell") or {}).get("build")
    if build:  # issue 16: a cell from a URDF arm with meshes in under 2 s
        out.append(_target(BUILD_SUBJECT, "build time", build["urdf_s"], build["target_s"], "s", "<"))
    sc = res.get("sections", {}).get("scenarios")
    if sc:  # issue 16: per control period, 6-joint arm <= 1.0x and 7-joint <= 1.3x of the RX160 run
        for run in sc["runs"]:
            lim = sc["targets_x_floor"].get(run["experiment"])
            if lim is not None:
                out.append(_target(run["experiment"], f"us per period / {sc['floor']}", run["x_floor"], lim, "x", "<="))
    vw = res.get("sections", {}).get("viewer")
    if vw and not vw.get("skipped"):  # issue 19: run --view at most 1.10x the run without it
        out.append(_target(f"{vw['experiment']} --view", "us per period / without", vw["x_floor"], vw["target_x_floor"], "x", "<="))
    rd = res.get("sections", {}).get("render")
    if rd:  # issue 19: compliant render at least 3x faster than real time at 640x480, 30 fps
        w, h = rd["size"]
        out.append(_target(f"compliant render {w}x{h} {rd['fps']:g} fps", "x real time", rd["x_real_time"],
                           rd["target_x_real_time"], "x", ">="))
    ml = res.get("sections", {}).get("memory_length")
    if ml:  # a run's peak memory independent of its length; the longest run's end-of-run work in seconds
        out.append(_target(ml["experiment"], "peak RSS longest / shortest run", ml["rss_ratio"], ml["target_ratio"], "x", "<="))
        out.append(_target(ml["experiment"], f"end of run after {ml['rows'][-1]['sim_time_s']:.0f} s simulated",
                           ml["longest_end_of_run_s"], END_OF_RUN_TARGET_S, "s", "<"))
    return out


END_OF_RUN_TARGET_S = 10.0  # metrics and figures of the 1800 s run


BUILD_SUBJECT = "cell from a URDF arm with meshes"


# ---------------------------------------------------------------------- text table
def _f(x, fmt="{:.2f}", none="-"):
    return none if x is None else fmt.format(x)


def _timed_section(title: str, sec: dict, show_targets: bool = False) -> list[str]:
    rows = sec["rows"]
    w = max(len(r["name"]) for r in rows) + 2
    lines = [title, f"  {'call':<{w}}{'median us':>10}{'p99 us':>10}{'n':>7}{'x floor':>9}{'(seq.)':>8}  floor / verdict"]
    for r in rows:
        tag = ""
        if r["role"] == "floor":
            tag = "[floor]" + (f" {r['note']}" if r["note"] else "")
        elif r["floor"]:
            tag = f"vs {r['floor']}"
        if show_targets and r["role"] == "step":
            t = r["targets"]
            marks = [f"x{'PASS' if t['x_floor'] else 'MISS'}" if t["x_floor"] is not None else "x n/a",
                     f"med {'PASS' if t['median_us'] else 'MISS'}", f"p99 {'PASS' if t['p99_us'] else 'MISS'}"]
            tag = (tag + "  " if tag else "") + ", ".join(marks)
        unstable = "" if r["stable"] else " (median not settled)"
        name = ("  " if r["role"] == "part" else "") + r["name"]
        lines.append(f"  {name:<{w}}{r['median_us']:>10.2f}{r['p99_us']:>10.2f}{r['n']:>7d}"
                     f"{_f(r['x_floor'], '{:.2f}'):>9}{_f(r.get('x_floor_sequential'), '{:.2f}'):>8}  {tag}{unstable}")
    if any(r.get("x_floor") is not None for r in rows):
        lines.append("  x floor: paired, floor and row blocks alternating (bench.timing.paired_ratio); "
                     "(seq.): this row's median / the floor row's")
    return lines


def _cell_section(sec: dict) -> list[str]:
    lines = [f"Simulated cell ({sec['experiment_cell']} cell, nv = {sec['nv']}, dt = {sec['physics_dt_s'] * 1e3:g} ms, "
             f"{sec['substeps']} physics steps per control period; at rest, no contact); per simulated second, "
             f"best of {sec['rows'][0]['repeats']} x {sec['sim_seconds']:g} s",
             f"  {'':<42}{'ms / sim s':>11}{'x floor':>9}{'real time':>11}"]
    for r in sec["rows"]:
        lines.append(f"  {r['name']:<42}{r['ms_per_sim_s']:>11.2f}{r['x_floor']:>9.2f}{r['real_time_factor']:>10.1f}x")
    lines.append(f"  bare mj_step: {sec['mj_step_us']:.2f} us per call")
    b = sec.get("build")
    if b:
        lines.append(f"  build, {b['name']}, {b['meshes']} meshes: {b['urdf_s']:.2f} s best ({b['urdf_s_median']:.2f} s "
                     f"median); the DH cell of the RX160 pair {b['dh_s']:.2f} s ({b['dh_s_median']:.2f} s): "
                     f"{_f(b['x_floor'])} x floor; target < {b['target_s']:g} s")
    elif "build" in sec:
        lines.append("  build from a URDF arm with meshes: not measured (example-robot-data not installed)")
    return lines


def _scenarios_section(sec: dict) -> list[str]:
    lines = [f"Scenario arms per control period (whole runs, shortened; median of {sec['rounds']} interleaved "
             f"round(s)); floor: {sec['floor']}",
             f"  {'':<22}{'arms':<18}{'us / period':>12}{'MuJoCo us':>11}{'x floor':>9}{'x best':>8}  target"]
    for r in sec["runs"]:
        arms = r["robot1"] + (f" + {r['robot2']}" if r["robot2"] != "none" else "")
        if r.get("skipped"):
            lines.append(f"  {r['experiment']:<22}{arms:<18}  skipped: {r['skipped']}")
            continue
        tgt = "[floor]" if r["role"] == "floor" else f"<= {r['target_x_floor']:g}x"
        lines.append(f"  {r['experiment']:<22}{arms:<18}{r['wall_us_per_cycle']:>12.0f}"
                     f"{_f(r['plant_period_us'], '{:.0f}'):>11}{_f(r['x_floor']):>9}{_f(r.get('x_floor_best')):>8}  {tgt}"
                     + ("" if r["completed"] else "  (run did not complete)"))
    lines.append("  us / period: the runner loop's wall time per control period; MuJoCo us: the physics part "
                 "(physics thread); x floor: median of the per-round ratios; x best: best run / the floor's best run")
    return lines


def _viewer_section(sec: dict) -> list[str]:
    head = f"Streaming to the 3D viewer (run --view into an .rrd file), {sec['experiment']} shortened"
    if sec.get("skipped"):
        return [head, f"  skipped: {sec['skipped']}"]
    return [head + f"; median of {sec['rounds']} interleaved round(s)",
            f"  without {sec['floor_us_per_cycle']:.0f} us / period, with {sec['view_us_per_cycle']:.0f} us / period: "
            f"x floor {sec['x_floor']:.3f} (x best {sec['x_floor_best']:.3f}; target <= {sec['target_x_floor']:g}x)",
            f"  the stream's own time {sec['hook_us_per_cycle']:.1f} us / period: x {sec['x_hook']:.3f} if none of it were hidden; "
            f"CPU time, all threads: x {sec['x_cpu']:.3f}",
            f"  {sec['frames']} frames over {sec['sim_time_s']:.1f} s simulated, final send {1e3 * sec['close_s']:.0f} ms, "
            f"recording {sec['recording_mb']:.2f} MB" + ("" if sec["completed"] else "  (a run did not complete)")]


def _render_section(sec: dict) -> list[str]:
    w, h = sec["size"]
    lines = [f"compliant render, {w}x{h} at {sec['fps']:g} fps, {sec['frames']} frames ({sec['video_s']:.1f} s of run time), "
             f"best of {sec.get('repeats', 2)} passes",
             f"  {'':<32}{'frames/s':>10}{'x floor':>9}{'x real time':>13}{'cpu ms/frame':>14}{'ffmpeg ms/frame':>17}"]
    for r in sec["rows"]:
        lines.append(f"  {r['name']:<32}{r['frames_per_s']:>10.1f}{r['x_floor']:>9.2f}{r['x_real_time']:>13.2f}"
                     f"{r['cpu_ms_per_frame']:>14.2f}{r['child_cpu_ms_per_frame']:>17.2f}")
    return lines


def _link_section(sec: dict) -> list[str]:
    lines = ["Robot link authentication (HMAC-SHA256, 16-byte tag), per call",
             f"  {'':<46}{'median us':>10}{'p99 us':>10}{'n':>7}"]
    for r in sec["rows"]:
        lines.append(f"  {r['name']:<46}{r['median_us']:>10.2f}{r['p99_us']:>10.2f}{r['n']:>7d}"
                     + ("" if r["stable"] else " (median not settled)"))
    period_ms = sec["period_s"] * 1e3
    for name, p in sec["per_datagram"].items():
        lines.append(f"  {name}: tag {p['sign_us']:.2f} + check {p['check_us']:.2f} = {p['per_datagram_us']:.2f} us "
                     f"per datagram, {100 * p['period_fraction']:.2f} % of the {period_ms:g} ms period")
    lines.append(f"  per control period (STATE, TRUTH, TORQUE, both ends): {sec['per_period_us']:.1f} us, "
                 f"{100 * sec['per_period_fraction']:.2f} % of the period")
    return lines


def _e2e_section(sec: dict, top: int = 10) -> list[str]:
    lines = ["End to end (runner loop: identification + task; figures not drawn)"]
    for run in sec["runs"]:
        lim = sec["targets_rtf"].get(run["experiment"])
        rtfs = ", ".join(f"{x:.1f}" for x in run["rtf_runs"])
        lines.append(f"  {run['experiment']}: {run['real_time_factor']:.1f}x real time ({run['rtf_from']}: {rtfs})"
                     + (f"; target >= {lim:g}x" if lim else "")
                     + f"; sampled run {run['sampled_run']['real_time_factor']:.1f}x"
                     + (f" (sampler slows it {100 * run['sampler_slowdown']:.0f} %)"
                        if run.get("sampler_slowdown") is not None else ""))
        lines.append(f"    {run['sim_time_s']:.1f} s simulated, {run['cycles']} control cycles, "
                     f"{run['wall_us_per_cycle']:.0f} us wall per cycle (40x real time needs "
                     f"{1e6 * run['control_period_s'] / 40:.0f} us)")
        period_us = run.get("plant_period_us")
        if period_us:  # the compiled period is MuJoCo's substeps and forward pass, no Python
            lines.append(f"    MuJoCo alone caps this run near {1e6 * run['control_period_s'] / period_us:.0f}x real time "
                         f"on this host ({period_us:.0f} us of MuJoCo per {1e3 * run['control_period_s']:.0f} ms period, "
                         f"timed on the physics thread)")
        p = run["profile"]
        lines.append(f"    shares ({p['samples_loop']} samples in the loop; {p['method']}):")
        for cat, sh in p["shares"].items():
            lines.append(f"      {cat:<14}{100 * sh:>6.1f} %  {run['us_per_cycle'][cat]:>7.1f} us/cycle")
        lines.append("    hot spots (own time incl. the C calls they make, share of loop wall time):")
        for h in p["hot_own"][:top]:
            lines.append(f"      {100 * h['share']:>5.1f} %  {h['function']}  [{h['category']}]")
        if p.get("hot_lines"):
            lines.append("    hot lines (the line of the function above that was running):")
            for h in p["hot_lines"][:top]:
                lines.append(f"      {100 * h['share']:>5.1f} %  {h['line']}  ({h['function']})")
        cp = run.get("cprofile")
        if cp:
            eng = ", ".join(f"{k} {v:.1f} us" for k, v in cp.get("engine_us_per_call", {}).items())
            if eng:
                lines.append(f"    MuJoCo per call inside the run (cProfile): {eng}")
            lines.append(f"    cProfile, top own time ({cp['method']}):")
            for h in cp["top_own"][:top]:
                cpc = _f(h["calls_per_cycle"], "{:.2f}")
                lines.append(f"      {100 * h['own_share']:>5.1f} %  {h['calls']:>8d} calls ({cpc}/cycle)  "
                             f"{h['function']}")
    return lines


def _memory_section(sec: dict) -> list[str]:
    lines = [f"Peak memory ({sec['experiment']}, {sec['method']})",
             f"  RSS after import {sec['rss_after_import_mb']:.0f} MB, peak RSS of the run {sec['peak_rss_mb']:.0f} MB"
             f", log on disk {sec['log_on_disk_mb']:.1f} MB"]
    if sec.get("tracemalloc_peak_mb") is not None:
        lines.append(f"  tracemalloc peak of Python allocations during the run: {sec['tracemalloc_peak_mb']:.1f} MB")
    return lines


def _memory_length_section(sec: dict) -> list[str]:
    lines = [f"Peak memory against run length ({sec['experiment']}, {sec['method']})"]
    for r in sec["rows"]:
        lines.append(f"  ~{r['length_s']:>5d} s: {r['sim_time_s']:7.1f} s simulated, peak RSS {r['peak_rss_mb']:5.0f} MB, "
                     f"end of run (metrics, figures) {r['end_of_run_s']:5.1f} s, log on disk {r['log_on_disk_mb']:.1f} MB")
    lines.append(f"  largest / smallest peak RSS {sec['rss_ratio']:.3f} (target <= {sec['target_ratio']:g})")
    return lines


def format_report(res: dict) -> str:
    m = res["meta"]
    libs = ", ".join(f"{k} {v}" for k, v in m["libraries"].items() if v)
    lines = [
        f"compliant bench ({res['mode']}), {m['date']}, compliant {m['compliant']} ({m['git_commit'] or 'no git'})",
        f"machine: {m['cpu']}, {m['cpu_count']} cores, {m['platform']}; load average (1/5/15 min) "
        f"{m['load_start']} at start, {m.get('load_end')} at end",
        f"Python {m['python']}, {libs}; clock {m['clock']} (overhead {m['clock_overhead_ns']:.0f} ns, not subtracted)",
        f"sampling: warm-up, blocks of {res['settings']['block']} until the last {res['settings']['stable_blocks']} "
        f"block medians agree within {100 * res['settings']['tol']:g} % (max {res['settings']['max_samples']} samples, "
        f"{res['settings']['budget_s']:g} s per row); n = samples per row",
    ]
    d = m.get("drift_check")
    if d:
        lines.append(f"drift check (busy loops, true ratio {d['true_ratio']:g}, host slowed 3x between them): "
                     f"sequential ratio {d['sequential_ratio']:.2f}, paired {d['paired_ratio']:.2f}")
    lines += [
        "",
    ]
    S = res["sections"]
    if "kinematics" in S:
        lines += _timed_section(f"Kinematics ({S['kinematics']['robot']}), per call", S["kinematics"]) + [""]
    if "dynamics" in S:
        lines += _timed_section(f"Dynamics ({S['dynamics']['robot']}), per call", S["dynamics"]) + [""]
    if "control" in S:
        t = S["control"]["targets"]
        title = (f"Controller step ({S['control']['robot']}); targets: median <= {t['x_floor']:g} x floor, "
                 f"median < {t['median_us']:g} us, p99 < {t['p99_us']:g} us")
        lines += _timed_section(title, S["control"], True) + [""]
    if "cell" in S:
        lines += _cell_section(S["cell"]) + [""]
    if "link" in S:
        lines += _link_section(S["link"]) + [""]
    if "end_to_end" in S:
        lines += _e2e_section(S["end_to_end"]) + [""]
    if "scenarios" in S:
        lines += _scenarios_section(S["scenarios"]) + [""]
    if "viewer" in S:
        lines += _viewer_section(S["viewer"]) + [""]
    if "render" in S:
        lines += _render_section(S["render"]) + [""]
    if "memory" in S:
        lines += _memory_section(S["memory"]) + [""]
    if "memory_length" in S:
        lines += _memory_length_section(S["memory_length"]) + [""]
    tg = res.get("targets", [])
    if tg:
        n_pass = sum(1 for x in tg if x["passed"])
        lines.append(f"Targets: {n_pass} of {len(tg)} pass")
        subjects = list(dict.fromkeys(x["subject"] for x in tg))
        w = max(len(s) for s in subjects) + 2
        for subj in subjects:
            parts = [f"{x['metric']} {_f(x['value'], '{:.2f}')} {x['unit']} ({x['relation']} {x['limit']:g}): "
                     f"{x['verdict']}" for x in tg if x["subject"] == subj]
            lines.append(f"  {subj:<{w}}" + "; ".join(parts))
    for name, err in res.get("errors", {}).items():
        lines.append(f"section {name} FAILED: {err}")
    return "\n".join(lines)
