"""Metrics against hand-computed synthetic logs; figures; the comparison report."""

import copy
import math

import numpy as np
import pytest
from matplotlib.image import imread

from compliant.analysis import (
    EXPERIMENT_COLUMNS,
    LogWriter,
    circle_radius_error,
    compute_metrics,
    figures,
    load_metrics,
    read_log,
    save_metrics,
)
from compliant.analysis.report import THESIS_RESULTS, _normalise_cases, comparison_sentences, write_report
from compliant.errors import ConfigError, ShapeError

DT = 0.004


def synthetic_log(A=1e-3, B=2.0, P=0.8, t3=2.0, circle_s=4.0, vy=2e-3, deul=(0.01, -0.02, 0.0),
                  lost=(0, 0)):
    """Phases 0 (0..1 s), 1 (1..t3), 3 (t3..t3+circle_s), 4 (1 s). During phase 3:
    e_pos = A sin(2 pi tau / P) [m], e_f = B cos(2 pi tau / P) [N], p_y = vy tau,
    euler_ref - euler = deul (psi wraps across +-pi), |f_true| = 30 N except samples lost[0]:lost[1]
    of phase 3 where it is 0.2 N."""
    n = int(round((t3 + circle_s + 1.0) / DT))
    t = np.arange(n) * DT
    phase = np.where(t < 1.0, 0, 1).astype(np.int8)
    c = (t >= t3 - 1e-9) & (t < t3 + circle_s - 1e-9)
    phase[c] = 3
    phase[t >= t3 + circle_s - 1e-9] = 4
    tau = np.where(c, t - t3, 0.0)
    euler = np.zeros((n, 3))
    euler[:, 2] = -np.pi + 0.005
    euler_ref = euler.copy()
    euler_ref[c] += deul
    euler_ref[:, 2] += np.where(c, 2 * np.pi, 0.0)  # ref psi near +pi, actual near -pi: differ by 2 pi + d
    f_true = np.zeros((n, 6))
    f_true[c, 1] = 30.0
    i3 = np.flatnonzero(c)[0]
    f_true[i3 + lost[0]:i3 + lost[1], 1] = 0.2
    p = np.zeros((n, 3))
    p[:, 1] = 0.7 + vy * tau
    return {"t": t, "phase": phase, "e_pos": np.where(c, A * np.sin(2 * np.pi * tau / P), 0.0),
            "e_f": np.where(c, B * np.cos(2 * np.pi * tau / P), 0.0), "p": p, "euler_ref": euler_ref,
            "euler": euler, "f_true": f_true, "f_e": f_true + 0.1, "f_ref": np.tile([0, 30.0, 0, 0, 0, 0], (n, 1)),
            "p_ref": p.copy()}


def test_sinusoidal_errors_match_closed_form():
    A, B, P, settle = 1.5e-3, 2.0, 0.8, 0.8      # window: 4 whole periods after one settling period
    m = compute_metrics(synthetic_log(A=A, B=B, P=P, deul=(0.01, -0.02, -0.03)), settle_s=settle)
    assert m["samples"] == round((4.0 - settle) / DT)
    assert m["window_s"][0] == pytest.approx(2.0 + settle)
    # |sin| sampled M = 100 times per half period (whole periods): mean = cot(pi / 2M) / M exactly
    # (sum of sin(pi k / M), k = 0..M-1), -> 2/pi as M -> oo; mean of sin^2 = 1/2 exactly
    M = round(P / 2 / DT)
    mean_abs = 1 / math.tan(math.pi / (2 * M)) / M
    std_abs = math.sqrt(0.5 - mean_abs ** 2)
    assert mean_abs == pytest.approx(2 / math.pi, rel=2e-4)
    pe, fe = m["position_error_mm"], m["force_error_n"]
    assert pe["max"] == pytest.approx(A * 1e3, rel=1e-12)               # the peak lies on a sample
    assert pe["mean"] == pytest.approx(A * 1e3 * mean_abs, rel=1e-10)
    assert pe["std"] == pytest.approx(A * 1e3 * std_abs, rel=1e-9)
    assert pe["mean"] == pytest.approx(A * 1e3 * 2 / math.pi, rel=2e-4)  # the thesis's continuous 2A/pi
    # |cos| samples are the |sin| samples shifted by a whole number (M/2) of samples
    assert fe["max"] == pytest.approx(B) and fe["mean"] == pytest.approx(B * mean_abs, rel=1e-10)
    assert fe["std"] == pytest.approx(B * std_abs, rel=1e-9)
    # y range: p_y = vy * tau, max - min over the window (last sample at 4 s - DT); the largest offset is
    # from where phase 3 began (tau = 0), before the window: vy * (4 s - DT)
    assert m["tip_y_range_mm"] == pytest.approx(2e-3 * (4.0 - DT - settle) * 1e3, rel=1e-9)
    assert m["tip_y_offset_max_mm"] == pytest.approx(2e-3 * (4.0 - DT) * 1e3, rel=1e-9)
    # the renamed keys keep their old names for one release, with the same values
    assert m["normal_travel_mm_max"] == m["tip_y_range_mm"]
    assert m["contact_threshold_n"] == m["contact_loss_threshold_n"] == 1.0
    assert m["deprecated_keys"] == {"normal_travel_mm_max": "tip_y_range_mm",
                                    "contact_threshold_n": "contact_loss_threshold_n"}
    o = m["orientation_error_deg"]
    assert o["phi"]["mean"] == pytest.approx(math.degrees(0.01)) and o["phi"]["max"] == pytest.approx(0.573, abs=1e-3)
    assert o["theta"]["mean"] == pytest.approx(math.degrees(0.02))
    # psi: reference at pi - 0.025, actual at -pi + 0.005; the raw difference 2 pi - 0.03 wraps to -0.03
    assert o["psi"]["max"] == pytest.approx(math.degrees(0.03), rel=1e-9)
    assert m["contact_lost_s"] == 0.0
    assert m["sim_time_s"] == pytest.approx(len(synthetic_log()["t"]) * DT)


def test_small_hand_case_and_settling():
    log = synthetic_log()
    w = np.flatnonzero(log["phase"] == 3)
    log["e_pos"][w[:5]] = np.array([1.0, -2.0, 3.0, -4.0, 0.0]) * 1e-3
    log["phase"][w[5:]] = 4                           # only 5 circle samples
    m = compute_metrics(log, settle_s=0.0)
    assert m["samples"] == 5
    assert m["position_error_mm"] == pytest.approx({"max": 4.0, "mean": 2.0, "std": math.sqrt(2.0)})
    m2 = compute_metrics(log, settle_s=2 * DT)        # drops the first two samples: |e| = 3, 4, 0
    assert m2["samples"] == 3
    assert m2["position_error_mm"]["mean"] == pytest.approx(7 / 3)


def test_contact_lost_time_and_axis():
    log = synthetic_log(lost=(300, 325))               # 25 samples after 1.2 s of the circle
    assert compute_metrics(log, settle_s=1.0)["contact_lost_s"] == pytest.approx(25 * DT)
    assert compute_metrics(log, settle_s=1.4)["contact_lost_s"] == 0.0       # before the window
    m = compute_metrics(log, settle_s=1.0, contact_loss_n=0.1)
    assert m["contact_lost_s"] == 0.0 and m["contact_loss_threshold_n"] == 0.1
    log["f_true"][:, 0] = 5.0                          # tangential 5 N: the norm stays above 1 N
    assert compute_metrics(log, settle_s=1.0)["contact_lost_s"] == 0.0
    assert compute_metrics(log, settle_s=1.0, contact_axis=1)["contact_lost_s"] == pytest.approx(25 * DT)


def test_empty_window_and_bad_input(tmp_path):
    log = synthetic_log()
    m = compute_metrics(log, settle_s=10.0)            # longer than the circle
    assert m["samples"] == 0 and m["position_error_mm"]["mean"] is None and m["contact_lost_s"] is None
    assert m["sim_time_s"] > 0
    for bad in (-1.0, float("nan"), "1"):
        with pytest.raises(ConfigError, match="settle_s"):
            compute_metrics(log, settle_s=bad)
    with pytest.raises(ConfigError, match="'e_f'"):
        compute_metrics({k: v for k, v in log.items() if k != "e_f"}, settle_s=0.0)
    with pytest.raises(ConfigError, match="contact_axis"):
        compute_metrics(log, settle_s=0.0, contact_axis=3)
    with pytest.raises(ConfigError, match="contact_loss_n"):
        compute_metrics(log, settle_s=0.0, contact_loss_n=-1.0)
    m["nan_value"] = float("nan")
    path = save_metrics(m, tmp_path / "metrics.json")
    back = load_metrics(tmp_path)
    assert back["nan_value"] is None and back["samples"] == 0 and "NaN" not in path.read_text()


def test_circle_radius_error():
    c = np.array([1.0, 0.7, 1.2])
    ang = np.linspace(0, 2 * np.pi, 9)
    p = c + np.stack([0.051 * np.cos(ang), np.linspace(-0.1, 0.1, 9), 0.051 * np.sin(ang)], axis=1)
    np.testing.assert_allclose(circle_radius_error(p, c, 0.05), 0.001, atol=1e-15)
    with pytest.raises(ShapeError):
        circle_radius_error(p[:, :2], c, 0.05)
    with pytest.raises(ConfigError, match="radius_m"):
        circle_radius_error(p, c, 0.0)


def _png_ok(path):
    img = imread(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and img.shape[0] > 100
    assert img[..., :3].std() > 0.01                   # not a blank canvas


def test_figures_write_nonempty_pngs(tmp_path):
    logs = {"Z1": synthetic_log(), "Z2": synthetic_log(A=2e-3, B=5.0), "Z3": synthetic_log(vy=1e-3)}
    paths = figures.plot_run(logs["Z1"], tmp_path / "run", settle_s=0.8)
    assert [p.name for p in paths] == ["overview.png", "position_error.png", "force_y.png", "travel_y.png",
                                       "orientation_error.png"]
    for p in paths:
        _png_ok(p)
    _png_ok(figures.plot_force(logs, tmp_path / "overlay_force.png", title="Z1/Z2/Z3"))
    mets = {k: compute_metrics(v, 0.8) for k, v in logs.items()}
    th = {"Z1": THESIS_RESULTS["task2-parallel"], "Z2": THESIS_RESULTS["task2-z2"]}  # Z2 has no std
    _png_ok(figures.plot_error_bars(mets, tmp_path / "bars.png", thesis=th))
    with pytest.raises(ConfigError, match="phase-3"):
        figures.plot_position_error({**synthetic_log(), "phase": np.zeros(1750)}, tmp_path / "x.png")


def _red_pixels(path):
    """Pixels of the trip line's colour (tab:red, #d62728), which the single-run phase-3 plots use for nothing else."""
    img = imread(path)[..., :3]
    return int((np.abs(img - np.array([0xd6, 0x27, 0x28]) / 255).max(axis=-1) < 0.05).sum())


def test_a_safety_trip_is_marked_on_every_figure_and_a_run_without_phase_3_gets_the_overview(tmp_path):
    log = synthetic_log()  # phase 3 from 2 s to 6 s
    clean = figures.plot_run(log, tmp_path / "clean", settle_s=0.8)
    tripped = figures.plot_run(log, tmp_path / "trip", settle_s=0.8, trip=(4.5, "non_finite"))
    for a, b in zip(clean, tripped):  # (the synthetic log has no qd_hat, whose six lines would use red too)
        assert a.name == b.name
        assert _red_pixels(a) == 0 and _red_pixels(b) > 200, a.name  # a vertical line across the axes
    assert figures._trip_title((4.5, "non_finite"), "force") == "safety trip at t = 4.50 s (non_finite): force"
    # a trip before phase 3 (here in the approach): the whole-run overview alone, marked
    early = {k: v[:400] for k, v in log.items()}  # 1.6 s: bias and approach only
    paths = figures.plot_run(early, tmp_path / "early", settle_s=0.8, trip=(1.2, "stale"))
    assert [p.name for p in paths] == ["overview.png"]
    _png_ok(paths[0])
    with pytest.raises(ConfigError, match="no rows"):
        figures.plot_overview({k: v[:0] for k, v in log.items()}, tmp_path / "empty.png")


def _metrics(pos, force, travel):
    return {"position_error_mm": {"max": 2 * pos, "mean": pos, "std": pos / 2},
            "force_error_n": {"max": 3 * force, "mean": force, "std": force / 2},
            "tip_y_range_mm": travel, "contact_lost_s": 0.0, "safety_events": [], "completed": True,
            "settle_s": 1.0}


def _cases(z_force=(1.0, 5.0, 9.0), t1_pos=(0.4, 0.5), t1_travel=15.0):
    return [{"name": "task1-hybrid", "metrics": _metrics(t1_pos[0], 1.5, t1_travel)},
            {"name": "task1-parallel", "metrics": _metrics(t1_pos[1], 0.8, 15.2)},
            {"name": "task2-hybrid", "metrics": _metrics(0.5, 2.5, 58.0)},
            {"name": "task2-parallel", "metrics": _metrics(0.55, z_force[0], 59.0)},
            {"name": "task2-z2", "metrics": _metrics(0.6, z_force[1], 50.0)},
            {"name": "task2-z3", "metrics": _metrics(0.7, z_force[2], 40.0)}]


def test_thesis_numbers_as_printed():
    t = THESIS_RESULTS
    assert t["task1-hybrid"]["force_error_n"] == {"max": 8.63, "mean": 1.12, "std": 1.272}
    assert t["task2-parallel"]["position_error_mm"]["mean"] == 0.60
    assert t["task2-parallel"]["variants"]["position_error_mm.mean"][0] == 0.66
    assert t["task2-z3"]["force_error_n"]["std"] is None and t["task2-z3"]["tip_y_range_mm"] == 43.57


def test_report_numbers_sentences_and_placeholders(tmp_path):
    cases = _cases()
    cases[0]["log"], cases[1]["log"] = synthetic_log(), synthetic_log(A=2e-3)
    path = write_report(cases, tmp_path / "rep", explanations={"task1-hybrid": "Friction is modelled lower."})
    md = path.read_text()
    for num in ("8.63", "1.272", "15.35", "62.08", "0.66", "48.38", "18.78", "54.62"):
        assert num in md
    # one seed: no spread to judge a difference against, so no ordering is claimed (issue: not from noise)
    assert ("In simulation hybrid and parallel are not ranked in position tracking (mean absolute position error "
            "0.40 mm vs 0.50 mm; one seed: no spread to judge a difference against, so not ranked)") in md
    assert "Each case ran with one seed" in md and "no ordering of the simulated cases is stated" in md
    assert "the thesis found hybrid better (0.65 mm vs 0.69 mm), which the simulation can neither confirm" in md
    assert "tracks position better" not in md and "tracks force better" not in md and "agreement" not in md
    assert "The expected ordering parallel Z1 < parallel Z2 < parallel Z3 in mean force error is not judged" in md
    assert "Tip range along y (peak to peak) 15.00 mm vs the thesis's 15.35 mm (-2.3%): within the 20% band." in md
    assert "y range p-p (mm)" in md
    assert "its ordering becomes parallel Z2 (0.65 mm) < parallel Z1 (0.66 mm) < parallel Z3" in md
    assert "meets the 2 mm bound" in md and "**Why it differs.** Friction is modelled lower." in md
    assert "<!-- EXPLANATION NEEDED: task2-z3 -->" in md and "<!-- EXPLANATION NEEDED: task1-hybrid -->" not in md
    figs = sorted((tmp_path / "rep" / "figures").glob("*.png"))
    assert {"task1_position_error.png", "task1_mean_errors.png", "impedance_mean_errors.png"} <= {f.name for f in figs}
    for f in figs:
        assert f"figures/{f.name}" in md
        _png_ok(f)


def _three_seeds(cases, spread=0.01):
    """`cases` as if each ran 3 seeds whose every statistic spread by `spread`."""
    for c in cases:
        m = c["metrics"]
        m["seeds"] = 3
        m["seed_range"] = {k: {st: spread for st in ("max", "mean", "std")} for k in ("position_error_mm", "force_error_n")}
    return cases


def test_report_sentences_follow_the_numbers(tmp_path):
    md = write_report(_three_seeds(_cases(z_force=(6.0, 5.0, 9.0), t1_pos=(0.6, 0.5), t1_travel=10.0)), tmp_path).read_text()
    assert "parallel tracks position better than hybrid" in md and "the simulation disagrees" in md
    assert "mean force error does not hold" in md and "a different ordering" in md
    assert "(-34.9%): outside the 20% band." in md
    bad = _cases()
    bad[2]["metrics"]["force_error_n"]["mean"] = 3.5
    bad[2]["metrics"]["safety_events"] = ["joint 3 velocity limit"]
    s = write_report(bad, tmp_path / "b").read_text()
    assert "mean force error 3.50 N **exceeds** the 3 N bound" in s and "Safety events: 1" in s
    with pytest.raises(ConfigError, match="unique"):
        write_report(_cases() + [copy.deepcopy(_cases()[0])], tmp_path / "c")
    three = [{**c, "thesis": THESIS_RESULTS[c["name"]]} for c in _three_seeds(_cases())[3:]]
    assert any("same ordering" in s for s in comparison_sentences(three))


def _seeded(pos_per_seed, force_per_seed, travel=15.0):
    return [_metrics(p, f, travel) for p, f in zip(pos_per_seed, force_per_seed)]


def test_report_over_seeds_states_an_ordering_only_beyond_the_seed_spread(tmp_path):
    """Means over seeds; "A better than B" only when |mean_A - mean_B| exceeds the larger seed range."""
    hy = _seeded((0.40, 0.44, 0.36), (1.5, 1.6, 1.4))  # position mean 0.40, range 0.08
    pa = _seeded((0.41, 0.47, 0.35), (0.8, 0.9, 0.7))  # 0.41, range 0.12: 0.01 apart -> even
    cases = [{"name": "task1-hybrid", "metrics": hy[0], "seeds": hy, "seed_list": [5, 6, 7]},
             {"name": "task1-parallel", "metrics": pa[0], "seeds": pa, "seed_list": [5, 6, 7]}]
    md = write_report(cases, tmp_path / "r").read_text()
    assert "hybrid tracks position better" not in md and "parallel tracks position better" not in md
    assert ("In simulation hybrid and parallel are even in position tracking (mean absolute position error "
            "0.40 mm vs 0.41 mm: the difference 0.01 mm is within the seed spread 0.12 mm; means over 3 seeds") in md
    assert "the thesis found hybrid better (0.65 mm vs 0.69 mm), which the simulation can neither confirm" in md
    # force: 0.8 vs 1.5 N apart by 0.7 N, ranges 0.2 N: an ordering, and the thesis agrees
    assert "parallel tracks force better than hybrid (mean absolute force error 0.80 N vs 1.50 N; means over 3 seeds" in md
    assert "agreement" in md
    assert "Each case ran with 3 seeds (seeds 5-7)" in md and "larger of their two seed ranges" in md
    assert "| task1-hybrid | simulation, mean of 3 seeds | 0.80 | 0.40 | 0.20 |" in md
    assert "| task1-hybrid | seed range (max - min) | 0.16 | 0.08 | 0.04 |" in md
    assert "Mean absolute position error 0.40 mm (seeds 0.36-0.44 mm)" in md
    assert "Acceptance: mean position error 0.47 mm (worst of 3 seeds) meets the 2 mm bound." in md
    # the same numbers from one seed each are not ranked either: one seed has no spread
    one = write_report([{"name": "task1-hybrid", "metrics": hy[1]}, {"name": "task1-parallel", "metrics": pa[1]}],
                       tmp_path / "one").read_text()
    assert "hybrid and parallel are not ranked in position tracking" in one and "tracks position better" not in one


def test_three_case_ordering_over_seeds_marks_the_even_pairs(tmp_path):
    z1, z2, z3 = (_seeded((0.50, 0.55, 0.60), f) for f in ((1.0, 1.1, 1.2), (1.2, 1.3, 1.5), (9.0, 9.5, 10.0)))
    cases = [{"name": n, "metrics": s[0], "seeds": s, "thesis": THESIS_RESULTS[n]}
             for n, s in (("task2-parallel", z1), ("task2-z2", z2), ("task2-z3", z3))]
    text = " ".join(comparison_sentences(_normalise_cases(cases)))
    # force: Z1 1.10 vs Z2 1.33 differ by 0.23 < the larger range 0.30: even; Z2 -> Z3 far apart
    assert "parallel Z1 (1.10 N) ≈ parallel Z2 (1.33 N) < parallel Z3 (9.50 N)" in text
    assert "the same ordering where the seed spread can tell the cases apart" in text
    assert "in mean force error cannot be told within the seed spread (parallel Z1 ≈ parallel Z2)" in text
    # position: all three identical over the seeds: nothing told apart
    assert "the simulation cannot tell any of them apart within the seed spread" in text
    # an ordering the seeds do resolve, against the thesis's: reversed Z1/Z2 force -> does not hold
    z2_low = _seeded((0.5, 0.5, 0.5), (0.2, 0.25, 0.3))
    cases[1] = {"name": "task2-z2", "metrics": z2_low[0], "seeds": z2_low, "thesis": THESIS_RESULTS["task2-z2"]}
    text = " ".join(comparison_sentences(_normalise_cases(cases)))
    assert "a different ordering" in text and "in mean force error does not hold" in text


def test_report_reads_metrics_written_before_the_rename(tmp_path):
    old = _metrics(0.4, 1.5, 15.0)
    old["normal_travel_mm_max"] = old.pop("tip_y_range_mm")
    md = write_report([{"name": "task1-hybrid", "metrics": old}], tmp_path).read_text()
    assert "Tip range along y (peak to peak) 15.00 mm" in md


def test_logged_run_end_to_end(tmp_path):
    """A run written through LogWriter with the experiment schema gives the same metrics as the arrays."""
    src = synthetic_log(lost=(300, 310))
    n = len(src["t"])
    with LogWriter(tmp_path / "run" / "log") as w:
        for i in range(n):
            w.append({c.name: (src[c.name][i] if c.name in src else
                               (np.zeros(c.width) if c.components else 0)) for c in EXPERIMENT_COLUMNS})
    log = read_log(tmp_path / "run")
    assert compute_metrics(log, 0.8) == compute_metrics(src, 0.8)
    assert compute_metrics(log, 0.8)["contact_lost_s"] == pytest.approx(10 * DT)


def test_approach_speed_metrics_catch_stick_slip():
    log = synthetic_log(t3=3.0)
    a = np.flatnonzero(log["phase"] == 1)
    ref = 0.01 * (log["t"] - 1.0).clip(0.0)  # 10 mm/s from t = 1 s
    log["p_ref"] = np.zeros((log["t"].size, 3))
    log["p_ref"][:, 1] = 0.7 + ref
    smooth = compute_metrics(log, settle_s=0.0)["approach"]
    assert smooth is not None and smooth["duration_s"] == pytest.approx(a.size * DT)
    assert smooth["reference_speed_mm_s"] == pytest.approx(10.0)
    # a tip that sticks for 0.5 s and then jumps 5 mm in one cycle
    y = 0.7 + np.floor((log["t"] - 1.0).clip(0.0) / 0.5) * 0.005
    log["p"][a, 1] = y[a]
    m = compute_metrics(log, settle_s=0.0)["approach"]
    assert m["speed_mm_s"]["max"] == pytest.approx(5.0 / DT)  # 1250 mm/s in the jump cycle
    assert m["speed_mm_s"]["mean"] == pytest.approx(10.0, rel=0.25)  # the average still about right
    del log["p_ref"]
    assert compute_metrics(log, settle_s=0.0)["approach"]["reference_speed_mm_s"] is None
    log["phase"][log["phase"] == 1] = 0
    assert compute_metrics(log, settle_s=0.0)["approach"] is None
