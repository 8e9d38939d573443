"""The bench machinery on tiny repetition counts: structure, attribution and bookkeeping, never timing values."""

from __future__ import annotations

import json
import math
from collections import Counter

import numpy as np
import pytest

from compliant import bench
from compliant.bench import end_to_end, memory, profiling, report, timing
from compliant.bench.markdown import to_markdown
from compliant.errors import CompliantError, ConfigError

# a short task-2 run: no identification, a 5 mm circle at 0.1 m/s (about 1.5 s simulated)
SHORT = ["identification.enabled=false", "circle.radius_m=0.005", "circle.peak_speed_mps=0.1",
         "task.start_distance_m=0.005", "task.approach_speed_mps=0.05", "task.force_ramp_s=0.2", "task.settle_s=0"]
TIMING_KEYS = {"median_us", "p99_us", "mean_us", "min_us", "n", "blocks", "spread", "stable"}


def test_time_call_prepares_every_call_and_orders_statistics():
    seen, calls = [], []
    t = timing.time_call(lambda: calls.append(1), seen.append, timing.TINY)
    assert len(seen) == len(calls)  # prepare(i) before every call, warm-up included
    assert seen == list(range(len(seen)))
    assert len(calls) == timing.TINY.warmup_min + t.n
    assert 0 < t.n <= timing.TINY.max_samples
    assert t.min_us <= t.median_us <= t.p99_us
    assert set(t.as_dict()) == TIMING_KEYS


def test_run_cases_ratio_is_paired_and_floor_must_come_first():
    cases = [timing.Case("floor", lambda: None, role="floor"),
             timing.Case("api", lambda: sum(range(50)), floor="floor")]
    rows = timing.run_cases(cases, timing.TINY)
    assert [r["name"] for r in rows] == ["floor", "api"]
    assert rows[0]["x_floor"] is None and rows[0]["x_floor_sequential"] is None
    assert rows[1]["x_floor_sequential"] == pytest.approx(rows[1]["median_us"] / rows[0]["median_us"])
    pairs = rows[1]["x_floor_pairs"]
    assert len(pairs) == max(1, timing.TINY.min_blocks) and rows[1]["x_floor"] == pytest.approx(np.median(pairs))
    with pytest.raises(ConfigError, match="floor 'missing'"):
        timing.run_cases([timing.Case("api", lambda: None, floor="missing")], timing.TINY)


def test_paired_ratio_alternates_floor_and_row_blocks():
    """The order of the calls only; how well it cancels a drift is a figure (`timing.drift_check`,
    printed by `compliant bench`), not a test: it is timing on a host whose speed drifts."""
    order = []
    s = timing.Settings(warmup_s=0.0, warmup_min=2, block=20, min_blocks=4, stable_blocks=1, tol=1.0,
                        max_samples=40, budget_s=0.5)
    r = timing.paired_ratio(lambda: order.append("row"), None, lambda: order.append("floor"), None, s)
    assert len(r["pair_ratios"]) == 4
    timed = order[2 * s.warmup_min:]  # after the interleaved warm-up: blocks of 20, floor first
    assert timed[:20] == ["floor"] * 20 and timed[20:40] == ["row"] * 20 and timed[40:60] == ["floor"] * 20


def test_drift_check_is_a_reported_figure():
    d = timing.drift_check()
    assert set(d) == {"true_ratio", "sequential_ratio", "paired_ratio", "paired_spread"}
    assert all(math.isfinite(v) and v >= 0 for v in d.values())


def test_machine_info_names_versions_load_and_clock():
    m = timing.machine_info()
    for k in ("cpu", "cpu_count", "python", "libraries", "load_start", "clock_overhead_ns", "date"):
        assert k in m
    assert {"numpy", "scipy", "pinocchio", "mujoco"} <= set(m["libraries"])
    assert m["libraries"]["pinocchio"] and m["libraries"]["mujoco"]


@pytest.fixture(scope="module")
def micro():
    """Every per-call and cell section on tiny counts (structure only)."""
    return bench.run(quick=True, sections=("kinematics", "dynamics", "control", "cell"), settings=timing.TINY)


def test_sections_rows_and_floors_are_consistent(micro):
    assert not micro["errors"], micro.get("errors_traceback")
    assert set(micro["sections"]) == {"kinematics", "dynamics", "control", "cell"}
    for name in ("kinematics", "dynamics", "control"):
        rows = micro["sections"][name]["rows"]
        names = [r["name"] for r in rows]
        assert len(names) == len(set(names))
        for i, r in enumerate(rows):
            assert TIMING_KEYS <= set(r) and r["n"] > 0
            if r["floor"] is not None:
                assert r["floor"] in names[:i]  # compared with a row of the same run, timed before it
                assert rows[names.index(r["floor"])]["role"] == "floor"
                assert r["x_floor"] is not None
    kin = {r["name"] for r in micro["sections"]["kinematics"]["rows"]}
    assert {"fkine(q)", "jacob0(q)", "ikine(X, q_near)"} <= kin
    dyn = " ".join(r["name"] for r in micro["sections"]["dynamics"]["rows"])
    for call in ("rne(", "inertia(", "task_inertia(", "pin.rnea", "pin.crba"):
        assert call in dyn


def test_control_has_every_scheme_with_targets(micro):
    ctrl = micro["sections"]["control"]
    steps = [r for r in ctrl["rows"] if r["role"] == "step"]
    joined = " ".join(r["name"] for r in steps)
    for scheme in ("JointPID", "TaskPID", "JointComputedTorque", "TaskComputedTorque", "ForceControl",
                   "HybridControl", "ImpedanceControl", "ParallelControl"):
        assert scheme in joined
    for r in steps:
        assert set(r["targets"]) == {"x_floor", "median_us", "p99_us"}
        assert (r["targets"]["x_floor"] is None) == (r["floor"] is None)
    # three targets per scheme with a floor, two for the bare joint PID
    tg = [t for t in micro["targets"] if t["subject"] in {r["name"] for r in steps}]
    expected = sum(3 if r["floor"] else 2 for r in steps)
    assert len(tg) == expected
    assert all(t["verdict"].startswith("PASS" if t["passed"] else "MISS") for t in tg)


def test_cell_rows_are_ratios_to_bare_mj_step(micro):
    c = micro["sections"]["cell"]
    assert c["rows"][0]["x_floor"] == 1.0 and "mj_step" in c["rows"][0]["name"]
    for r in c["rows"]:
        assert r["x_floor"] == pytest.approx(r["ms_per_sim_s"] / c["rows"][0]["ms_per_sim_s"])
        assert r["real_time_factor"] == pytest.approx(1e3 / r["ms_per_sim_s"])
    assert c["substeps"] * c["physics_dt_s"] == pytest.approx(c["control_period_s"])


def test_cell_build_from_urdf_is_reported_and_a_target(micro):
    b = micro["sections"]["cell"]["build"]
    if b is None:
        pytest.skip("example-robot-data not installed (the build figure is None)")
    assert b["meshes"] > 0 and b["target_s"] == 2.0
    assert b["x_floor"] == pytest.approx(b["urdf_s"] / b["dh_s"])
    (t,) = [t for t in micro["targets"] if t["subject"] == report.BUILD_SUBJECT]
    assert t["value"] == b["urdf_s"] and t["limit"] == 2.0 and t["relation"] == "<" and t["unit"] == "s"
    assert f"{b['urdf_s']:.2f} s best" in bench.format_report(micro)
    assert "**Cell build** from a URDF arm with meshes" in to_markdown(micro)


def test_report_json_and_markdown_render(micro):
    text = bench.format_report(micro)
    for title in ("Kinematics", "Dynamics", "Controller step", "Simulated cell", "Targets:", "load average"):
        assert title in text
    md = to_markdown(micro)
    assert "| call | median us |" in md and "**Targets**" in md
    assert json.loads(json.dumps(micro))["mode"] == "quick"


def test_targets_verdicts():
    lo = report._target("s", "median", 30.0, 50.0, "us", "<")
    hi = report._target("s", "median", 80.0, 50.0, "us", "<")
    rtf = report._target("e", "real-time factor", 10.0, 40.0, "x", ">=")
    assert lo["passed"] and lo["factor"] == pytest.approx(50 / 30)
    assert not hi["passed"] and "1.60x over" in hi["verdict"]
    assert not rtf["passed"] and "4.00x short" in rtf["verdict"]
    assert report._target("s", "x", None, 1.5, "x", "<=")["passed"] is None


def test_unknown_section_refused():
    with pytest.raises(ConfigError, match="unknown bench section"):
        bench.run(sections=("kinematics", "warp-drive"), settings=timing.TINY)


# ---------------------------------------------------------------------- attribution
def _fr(mod, fn, line=1):
    return (mod, fn, f"Cls.{fn}", f"/x/{mod.replace('.', '/')}.py", 1, line)


def test_category_rules():
    c = profiling.category_of
    assert c("compliant.sim.cell", "step") == "physics"
    assert c("mujoco", "x") == "physics"
    assert c("compliant.control.terms", "update") == "control"
    assert c("compliant.sensors.filters", "step") == "estimation"
    assert c("compliant.analysis.log", "append") == "logging"
    assert c("compliant.tasks.runner", "_log") == "logging"
    assert c("compliant.tasks.phases", "update") == "reference"
    assert c("compliant.tasks.runner", "_advance") == "orchestration"
    assert c("numpy.linalg", "solve") is None and c("compliant.spatial.euler", "rot_to_euler") is None


def test_sampler_attributes_helpers_to_callers_and_log_context_wins():
    s = profiling.Sampler(0.001)
    loop = [_fr("compliant.tasks.runner", "_advance"), _fr("compliant.tasks.runner", "task"),
            _fr("compliant.tasks.runner", "run")]
    s.stacks = Counter({
        # numpy inside the controller's model update: control
        tuple([_fr("numpy.core", "dot"), _fr("compliant.control.terms", "update")] + loop): 6,
        # physics
        tuple([_fr("compliant.sim.cell", "step", 7)] + loop): 3,
        # the cell's truth read for the log row: logging, not physics
        tuple([_fr("compliant._check", "vec"), _fr("compliant.sim.cell", "truth"),
               _fr("compliant.tasks.runner", "_log")] + loop): 1,
        # setup, outside the loop
        (_fr("compliant.sim.cell", "__init__"), _fr("compliant.tasks.runner", "__init__")): 5,
    })
    out = s.summary()
    assert out["samples_loop"] == 10 and out["samples_outside_loop"] == 5
    assert out["shares"]["control"] == pytest.approx(0.6)
    assert out["shares"]["physics"] == pytest.approx(0.3)
    assert out["shares"]["logging"] == pytest.approx(0.1)
    assert math.fsum(out["shares"].values()) == pytest.approx(1.0)
    own = {h["function"]: h for h in out["hot_own"]}
    assert own["compliant/control/terms.py:Cls.update"]["share"] == pytest.approx(0.6)
    assert own["compliant/sim/cell.py:Cls.truth"]["category"] == "logging"
    incl = {h["function"]: h["share"] for h in out["hot_inclusive"]}
    assert incl["compliant/tasks/runner.py:Cls._advance"] == pytest.approx(1.0)
    assert "compliant/tasks/runner.py:Cls.task" not in incl
    lines = {h["line"]: h["share"] for h in out["hot_lines"]}
    assert lines["compliant/sim/cell.py:7"] == pytest.approx(0.3)


# ---------------------------------------------------------------------- end to end and memory (short runs)
def test_end_to_end_short_run_structure():
    r = end_to_end.bench_experiment("task2-parallel", clean_runs=0, overrides=SHORT, cprofile=True)
    run = r["sampled_run"]
    assert run["cycles"] == round(run["sim_time_s"] / run["control_period_s"])
    assert run["real_time_factor"] == pytest.approx(run["sim_time_s"] / run["wall_time_s"])
    assert r["real_time_factor"] == run["real_time_factor"] and r["rtf_runs"] == [run["real_time_factor"]]
    p = r["profile"]
    assert p["samples_loop"] > 0
    assert set(p["shares"]) <= set(profiling.ORDER)
    assert math.fsum(p["shares"].values()) == pytest.approx(1.0)
    assert sum(r["us_per_cycle"].values()) == pytest.approx(r["wall_us_per_cycle"])
    assert all("function" in h and "share" in h for h in p["hot_own"])
    # cProfile bookkeeping: one mj_step per physics step, period / dt of them per control cycle
    cp = r["cprofile"]
    from compliant.sim import substeps

    if substeps.WHY_NOT:  # the Python substeps: one mj_step per physics step, period / dt of them per cycle
        assert set(cp["engine_us_per_call"]) == {"mj_step", "mj_forward"}
        steps = [h for h in cp["top_own"] if h["function"].endswith(".mj_step>")]
        per_cycle = run["control_period_s"] / run["physics_dt_s"]
        assert run["plant_period_us"] is None and r["plant_period_us"] is None
    else:  # the compiled ones: one period per control cycle, started beside the log row, then waited for
        steps = [h for h in cp["top_own"] if h["function"].endswith("compliant._plant.finish>")]
        per_cycle = 1.0
        # timed on the physics thread: MuJoCo's share of a cycle, which the cycle's wall time includes
        assert 0 < run["plant_period_us"] < run["wall_us_per_cycle"]
    assert steps and steps[0]["calls_per_cycle"] == pytest.approx(per_cycle, rel=0.01)
    from compliant.bench.report import _e2e_section

    text = "\n".join(_e2e_section({"runs": [r], "targets_rtf": {"task2-parallel": 40.0}}))
    if not substeps.WHY_NOT:  # the compiled period is MuJoCo alone: its cost bounds the factor
        cap = 1e6 * run["control_period_s"] / r["plant_period_us"]
        assert f"MuJoCo alone caps this run near {cap:.0f}x real time" in text


# the scenarios section on SHORT-like runs: a 5 mm circle, a 1 cm line, fast approach, no settling
SCENARIOS_SHORT = ["circle.radius_m=0.005", "circle.peak_speed_mps=0.1", "path.points_uv_m=[[-0.005,0],[0.005,0]]",
                   "task.start_distance_m=0.005", "task.approach_speed_mps=0.05", "task.force_ramp_s=0.2",
                   "task.settle_s=0"]


def test_scenarios_section_ratios_to_the_rx160_run_and_targets():
    from compliant.bench import cell, scenarios

    if cell.erd_robots_dir() is None:
        pytest.skip("example-robot-data not installed (the scenario rows are skipped)")
    res = bench.run(quick=True, sections=("scenarios",), settings=timing.TINY, overrides=SCENARIOS_SHORT)
    assert not res["errors"], res.get("errors_traceback")
    sc = res["sections"]["scenarios"]
    assert sc["rounds"] == 1 and sc["order"] == ["task1-parallel", "ur5-cylinder-line", "panda-plate-circle"]
    runs = {r["experiment"]: r for r in sc["runs"]}
    floor = runs["task1-parallel"]
    assert floor["role"] == "floor" and floor["x_floor"] is None and floor["robot1"] == "rx160"
    assert runs["ur5-cylinder-line"]["robot1"] == "ur5" and runs["panda-plate-circle"]["robot1"] == "panda"
    for name in ("ur5-cylinder-line", "panda-plate-circle"):
        r = runs[name]
        assert r["cycles"] == round(r["sim_time_s"] / r["control_period_s"]) > 0
        assert r["x_floor"] == pytest.approx(r["wall_us_per_cycle"] / floor["wall_us_per_cycle"])
        assert r["x_floor_best"] == pytest.approx(r["x_floor"])  # one round: best = median
        assert "identification.enabled=false" in r["overrides"]
        (t,) = [t for t in res["targets"] if t["subject"] == name]
        assert t["value"] == r["x_floor"] and t["relation"] == "<=" and t["unit"] == "x"
        assert t["limit"] == {"ur5-cylinder-line": 1.0, "panda-plate-circle": 1.3}[name]
    # an extra override replaces the section's own short one of the same key, never doubles it
    ov = runs["panda-plate-circle"]["overrides"]
    assert "circle.radius_m=0.005" in ov and "circle.radius_m=0.01" not in ov
    assert "Scenario arms per control period" in bench.format_report(res)
    assert "| run | arms | us / period |" in to_markdown(res)
    with pytest.raises(ConfigError, match="rounds = 0"):
        scenarios.run(rounds=0)


def test_scenarios_rounds_interleave_and_ratio_per_round(monkeypatch):
    """The bookkeeping on made-up run figures (no simulation): order, per-round ratios, medians, bests."""
    from compliant.bench import cell, scenarios

    if cell.erd_robots_dir() is None:
        pytest.skip("example-robot-data not installed (the scenario rows are skipped)")
    us = {"task1-parallel": [400.0, 800.0, 500.0], "ur5-cylinder-line": [440.0, 720.0, 600.0],
          "panda-plate-circle": [500.0, 1200.0, 450.0]}
    order = []

    def fake_run_once(name, overrides=()):
        i = sum(1 for n in order if n == name)
        order.append(name)
        return {"wall_us_per_cycle": us[name][i], "plant_period_us": 100.0, "cycles": 10, "sim_time_s": 0.04,
                "control_period_s": 0.004, "completed": True}

    monkeypatch.setattr(scenarios, "run_once", fake_run_once)
    sc = scenarios.run(rounds=3)
    assert order == ["task1-parallel", "ur5-cylinder-line", "panda-plate-circle"] * 3
    runs = {r["experiment"]: r for r in sc["runs"]}
    assert runs["task1-parallel"]["wall_us_per_cycle"] == 500.0
    ur5, panda = runs["ur5-cylinder-line"], runs["panda-plate-circle"]
    assert ur5["x_floor_rounds"] == pytest.approx([1.1, 0.9, 1.2]) and ur5["x_floor"] == pytest.approx(1.1)
    assert panda["x_floor"] == pytest.approx(1.25) and panda["x_floor_best"] == pytest.approx(450 / 400)
    assert ur5["x_floor_best"] == pytest.approx(440 / 400) and ur5["wall_us_per_cycle"] == 600.0


def test_memory_child_reports_peaks():
    m = memory.measure("task2-parallel", overrides=SHORT)
    assert m["peak_rss_mb"] >= m["rss_after_import_mb"] > 0
    assert m["sim_time_s"] > 0 and m["log_on_disk_mb"] > 0 and m["tracemalloc"] is False
    with pytest.raises(CompliantError, match="memory benchmark child"):
        memory.measure("no-such-experiment")


def test_cli_bench_wiring(monkeypatch):
    from compliant.app import cli

    args = cli._parser().parse_args(["bench", "--quick", "--json", "out.json"])
    assert args.cmd == "bench" and args.quick and args.json == "out.json"
    got = {}
    monkeypatch.setattr("compliant.bench.main", lambda **kw: got.update(kw) or 0)
    assert cli.main(["bench", "--quick", "--json", "out.json"]) == 0
    assert got == {"quick": True, "json_path": "out.json"}


@pytest.mark.parametrize("script, argv", [
    ("bench_kinematics.py", ["--reps", "5", "--rounds", "1"]),
    ("bench_dynamics.py", ["--repeat", "5"]),
    ("bench_control.py", ["--samples", "5"]),
    ("bench_cell.py", ["--seconds", "0.02", "--repeat", "1"]),
])
def test_benchmark_scripts_keep_their_cli(script, argv, tmp_path, capsys):
    import runpy
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / script
    mod = runpy.run_path(str(path), run_name="bench_script")
    out = tmp_path / "r.json"
    mod["main"](argv + ["--json", str(out)])
    data = json.loads(out.read_text())
    assert "meta" in data and data["rows"]
    assert "floor" in capsys.readouterr().out


def test_memory_length_row_is_a_ratio_of_fresh_runs_with_its_targets(monkeypatch):
    calls = []

    def fake(name, overrides=(), trace=False, timeout_s=0.0, beyond=None):
        calls.append((tuple(overrides), beyond))
        n = len(calls)
        return {"sim_time_s": 45.0 * n, "peak_rss_mb": 250.0 + 10 * n, "rss_after_import_mb": 190.0,
                "end_of_run_s": 2.0 * n, "wall_s": 60.0 * n, "log_on_disk_mb": 4.0 * n}
    monkeypatch.setattr(memory, "measure", fake)
    sec = memory.lengths()
    assert [r["length_s"] for r in sec["rows"]] == [46, 300, 1800] and len(calls) == 3
    assert calls[0] == ((), None) and calls[2][1]["task.max_time_s"] > 600  # the long run goes past the schema
    assert sec["rss_ratio"] == pytest.approx(280.0 / 260.0) and sec["longest_end_of_run_s"] == 6.0
    tg = {t["metric"]: t for t in report.targets({"sections": {"memory_length": sec}})}
    assert tg["peak RSS longest / shortest run"]["passed"] is True
    assert tg["end of run after 135 s simulated"]["passed"] is True
    assert "largest / smallest peak RSS 1.077" in "\n".join(report._memory_length_section(sec))
