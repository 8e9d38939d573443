"""Markdown tables of a `compliant bench` result (for docs/benchmarks.md and the README)."""

from __future__ import annotations


def _f(x, fmt="{:.2f}"):
    return "-" if x is None else fmt.format(x)


def _table(head, rows) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


def _calls(sec: dict, steps: bool = False) -> list[str]:
    by = {r["name"]: r for r in sec["rows"]}
    rows = []
    for r in sec["rows"]:
        if r["role"] == "floor" or (steps and r["role"] != "step") or (not steps and r["role"] == "part"):
            continue
        f = by.get(r["floor"]) if r["floor"] else None
        row = [f"`{r['name']}`", _f(r["median_us"]), _f(r["p99_us"]),
               f"{f['name']}" + (f" ({f['note']})" if f and f["note"] and not steps else "") if f else "-",
               _f(f["median_us"]) if f else "-", _f(r["x_floor"])]
        if steps:
            t = r["targets"]
            row.append(" / ".join("n/a" if v is None else ("PASS" if v else "MISS")
                                  for v in (t["x_floor"], t["median_us"], t["p99_us"])))
        rows.append(row)
    head = ["call", "median us", "p99 us", "floor", "floor us", "x floor (paired)"]
    return _table(head + (["x floor / median / p99"] if steps else []), rows)


def to_markdown(res: dict, command: str | None = None) -> str:
    m, S = res["meta"], res["sections"]
    libs = ", ".join(f"{k} {v}" for k, v in m["libraries"].items() if v)
    cmd = command or ("compliant bench --quick" if res["mode"] == "quick" else "compliant bench")
    out = [f"Command: `{cmd}` ({res['mode']}, {m['total_wall_s']:.0f} s); {m['date']}; compliant {m['compliant']} "
           f"({m['git_commit'] or 'no git'}).", "",
           f"Machine: {m['cpu']}, {m['cpu_count']} cores, {m['platform']}; Python {m['python']}, {libs}. "
           f"Load average (1/5/15 min): {m['load_start']} at start, {m.get('load_end')} at end "
           f"(the machine is shared).", ""]
    if "kinematics" in S:
        out += [f"**Kinematics** ({S['kinematics']['robot']}), per call:", ""] + _calls(S["kinematics"])
    if "dynamics" in S:
        out += [f"**Dynamics** ({S['dynamics']['robot']}), per call:", ""] + _calls(S["dynamics"])
    if "control" in S:
        c = S["control"]
        t = c["targets"]
        out += [f"**Controller step** ({c['robot']}); targets median <= {t['x_floor']:g} x floor, median < "
                f"{t['median_us']:g} us, p99 < {t['p99_us']:g} us. Floors: "
                + "; ".join(f"*{k}* = {v}" for k, v in c["floors"].items()) + ".", ""] + _calls(c, steps=True)
    if "cell" in S:
        c = S["cell"]
        dt_ms = c["physics_dt_s"] * 1e3
        out += [f"**Simulated cell** ({c['experiment_cell']} cell, nv = {c['nv']}, dt = {dt_ms:g} ms, "
                f"{c['substeps']} physics steps per control period, at rest), per simulated second:", ""]
        out += _table(["", "ms / sim s", "x floor", "real-time factor"],
                      [[r["name"], _f(r["ms_per_sim_s"]), _f(r["x_floor"]), _f(r["real_time_factor"], "{:.1f}x")]
                       for r in c["rows"]])
        b = c.get("build")
        if b:
            out += [f"**Cell build** from a URDF arm with meshes ({b['name']}, {b['meshes']} meshes): "
                    f"{b['urdf_s']:.2f} s best ({b['urdf_s_median']:.2f} s median), target < {b['target_s']:g} s; "
                    f"the DH cell of the RX160 pair (floor) {b['dh_s']:.2f} s, {_f(b['x_floor'])} x floor.", ""]
    if "link" in S:
        lk = S["link"]
        out += ["**Robot link authentication** (HMAC-SHA256 tag and its check, per datagram, sender and receiver "
                "together):", ""]
        out += _table(["message", "tag us", "check us", "per datagram us", "of the period"],
                      [[k, _f(p["sign_us"]), _f(p["check_us"]), _f(p["per_datagram_us"]),
                        f"{100 * p['period_fraction']:.2f} %"] for k, p in lk["per_datagram"].items()])
    if "end_to_end" in S:
        e = S["end_to_end"]
        cats = list(e["runs"][0]["profile"]["shares"]) if e["runs"] else []
        out += ["**End to end** (real-time factor of the runner loop; shares of its wall time from the sampler, "
                "with us per control cycle):", ""]
        rows = []
        for r in e["runs"]:
            lim = e["targets_rtf"].get(r["experiment"])
            rows.append([r["experiment"], _f(r["real_time_factor"], "{:.1f}x"), f">= {lim:g}x" if lim else "-",
                         _f(r["wall_us_per_cycle"], "{:.0f}")]
                        + [f"{100 * r['profile']['shares'].get(k, 0):.0f} % ({r['us_per_cycle'].get(k, 0):.0f})"
                           for k in cats])
        out += _table(["experiment", "real time", "target", "us / cycle"] + cats, rows)
    if "scenarios" in S:
        sc = S["scenarios"]
        out += [f"**Scenario arms** per control period (whole runs, shortened; median of {sc['rounds']} interleaved "
                f"round(s); MuJoCo us: the physics part, timed on the physics thread):", ""]
        rows = []
        for r in sc["runs"]:
            arms = r["robot1"] + (f" + {r['robot2']}" if r["robot2"] != "none" else "")
            if r.get("skipped"):
                rows.append([r["experiment"], arms, "-", "-", "-", "-", f"skipped: {r['skipped']}"])
                continue
            rows.append([r["experiment"], arms, _f(r["wall_us_per_cycle"], "{:.0f}"), _f(r["plant_period_us"], "{:.0f}"),
                         "floor" if r["role"] == "floor" else _f(r["x_floor"]), _f(r.get("x_floor_best")),
                         "-" if r["role"] == "floor" else f"<= {r['target_x_floor']:g}x"])
        out += _table(["run", "arms", "us / period", "MuJoCo us", "x floor (median)", "x best", "target"], rows)
    if "viewer" in S:
        vw = S["viewer"]
        if vw.get("skipped"):
            out += [f"**Streaming to the 3D viewer** (run --view): skipped, {vw['skipped']}.", ""]
        else:
            out += [f"**Streaming to the 3D viewer** (run --view into an .rrd, {vw['experiment']} shortened, median of "
                    f"{vw['rounds']} interleaved round(s)): {vw['floor_us_per_cycle']:.0f} us / period without, "
                    f"{vw['view_us_per_cycle']:.0f} with, x floor {vw['x_floor']:.3f} (x best {vw['x_floor_best']:.3f}; "
                    f"target <= {vw['target_x_floor']:g}x); the stream's own time {vw['hook_us_per_cycle']:.1f} us / period "
                    f"(x {vw['x_hook']:.3f} if none of it were hidden), CPU time of all threads x {vw['x_cpu']:.3f}; recording {vw['recording_mb']:.2f} MB.", ""]
    if "render" in S:
        rd = S["render"]
        w, h = rd["size"]
        out += [f"**compliant render** ({w}x{h}, {rd['fps']:g} fps, {rd['frames']} frames, best of {rd.get('repeats', 2)} passes; "
                f"target >= {rd['target_x_real_time']:g}x real time):", ""]
        out += _table(["", "frames/s", "x floor", "x real time", "cpu ms/frame", "ffmpeg ms/frame"],
                      [[r["name"], _f(r["frames_per_s"], "{:.1f}"), _f(r["x_floor"]), _f(r["x_real_time"]),
                        _f(r["cpu_ms_per_frame"]), _f(r["child_cpu_ms_per_frame"])] for r in rd["rows"]])
    if "memory" in S:
        mm = S["memory"]
        tm = f"; tracemalloc peak {mm['tracemalloc_peak_mb']:.1f} MB" if mm.get("tracemalloc_peak_mb") else ""
        out += [f"**Peak memory** ({mm['experiment']}): RSS {mm['peak_rss_mb']:.0f} MB (after import "
                f"{mm['rss_after_import_mb']:.0f} MB){tm}; log on disk {mm['log_on_disk_mb']:.1f} MB.", ""]
    tg = res.get("targets", [])
    if tg:
        n = sum(1 for x in tg if x["passed"])
        out += [f"**Targets**: {n} of {len(tg)} pass.", ""]
        out += _table(["subject", "metric", "value", "target", "verdict"],
                      [[x["subject"], x["metric"], f"{_f(x['value'])} {x['unit']}", f"{x['relation']} {x['limit']:g}",
                        x["verdict"]] for x in tg])
    return "\n".join(out)
