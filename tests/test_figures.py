"""The run's figures read through matplotlib's objects: titles, labels, legend entries, spans, reference lines."""

import logging

import numpy as np
import pytest

from compliant.analysis import compute_metrics, figures
from compliant.analysis.report import THESIS_RESULTS, write_report
from compliant.analysis.view import SPEED_ROWS, ViewBuilder, log_view
from compliant.errors import ConfigError

DT = 0.004
LABEL = "task1 parallel (seed 0)"
TAU_MAX = np.array([692.0, 574.0, 242.0, 58.0, 29.0, 29.0])
R = 0.05
CENTRE = np.array([0.6, 0.9, 1.0])


def circle_log(nan_plate=False):
    """Phases 0 (0-1 s), 1 (1-2 s: p_ref along +y at 10 mm/s after a linear start), 2 (2-2.5 s), 3 (2.5-8.5 s:
    p_ref on a circle of 50 mm in the x-z plane, the tip 0.5 mm sin(5 a) off its radius), 4 (8.5-9 s)."""
    n = int(round(9.0 / DT))
    t = np.arange(n) * DT
    phase = np.select([t < 1.0, t < 2.0, t < 2.5, t < 8.5], [0, 1, 2, 3], 4).astype(np.int8)
    c = phase == 3
    a = np.where(c, 2 * np.pi * (t - 2.5) / 6.0, 0.0)
    a[phase == 4] = 2 * np.pi
    y = 0.9 + 0.010 * np.clip(t - 1.0, 0.0, 1.0)  # 10 mm/s in phase 1
    e = np.where(phase >= 3, 0.5e-3 * np.sin(5 * a), 0.0)
    p_ref = np.stack([CENTRE[0] + R * np.cos(a), y, CENTRE[2] + R * np.sin(a)], axis=1)
    p = np.stack([CENTRE[0] + (R + e) * np.cos(a), y, CENTRE[2] + (R + e) * np.sin(a)], axis=1)
    f_ref = np.zeros((n, 6))
    f_ref[phase >= 2, 1] = 30.0
    f_true = f_ref + np.where(c, 1.5 * np.sin(3 * a), 0.0)[:, None] * np.eye(6)[1]
    tau = 0.5 * TAU_MAX * np.sin(t[:, None] + np.arange(6))
    plate = np.zeros((n, 3))
    plate[:, 0] = np.radians(3.5) * np.sin(2 * np.pi * t / 6.0)
    f_e = f_true + 0.05
    if nan_plate:  # as on hardware: neither the plate's pose nor the true contact force is measured
        plate[:] = np.nan
        f_true = np.full_like(f_true, np.nan)
    return {"t": t, "phase": phase, "p": p, "p_ref": p_ref, "e_pos": e, "e_f": f_e[:, 1] - f_ref[:, 1],
            "f_e": f_e, "f_true": f_true, "f_ref": f_ref, "euler": np.zeros((n, 3)),
            "euler_ref": np.zeros((n, 3)), "qd_hat": np.zeros((n, 6)), "tau": tau, "plate_euler": plate}


def info(log, **kw):
    return figures.RunInfo(label=LABEL, thesis=THESIS_RESULTS["task1-parallel"], metrics=compute_metrics(log, 0.8),
                           tau_max=TAU_MAX, plate_amplitude_deg=3.5, **kw)


def legend_texts(fig):
    legs = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return [t.get_text() for leg in legs for t in leg.get_texts()]


def lines_labelled(fig, label):
    return [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_label() == label]


@pytest.fixture(scope="module")
def run_figs():
    log = circle_log()
    return log, figures.draw_run(log, 0.8, info=info(log))


def test_every_figure_names_the_run_and_the_phase_3_plots_say_what_their_clock_is(run_figs):
    log, figs = run_figs
    assert list(figs) == ["overview", "torques", "plate_angle", "position_error", "force_y", "travel_y",
                          "orientation_error", "path"]
    for name, fig in figs.items():
        assert fig._suptitle.get_text().startswith(LABEL + ": "), name
        texts = legend_texts(fig)
        assert any(LABEL in s for s in texts) or name in ("torques", "plate_angle"), (name, texts)
        assert "run" not in texts, name  # the legend names the run, never "run"
    for name in ("position_error", "force_y", "travel_y", "orientation_error"):
        fig = figs[name]
        assert fig.axes[-1].get_xlabel() == "time since the circle began (phase 3) [s]"
        assert "settling ends (0.8 s): metrics from here" in legend_texts(fig), name
        settle = lines_labelled(fig, "settling ends (0.8 s): metrics from here")
        assert settle and settle[0].get_xdata()[0] == 0.8
    assert figs["position_error"].axes[0].get_ylabel() == "radius error on the circle [mm]"


def test_the_timeline_shades_each_phase_and_draws_the_approach_speed_against_its_reference(run_figs):
    log, figs = run_figs
    fig = figs["overview"]
    ax_f, ax_v = fig.axes[:2]
    t, ph = log["t"], log["phase"]
    changes = t[np.flatnonzero(np.diff(ph) != 0) + 1]
    for ax in fig.axes:
        spans = sorted((round(p.get_x(), 9), round(p.get_x() + p.get_width(), 9)) for p in ax.patches)
        assert [s[0] for s in spans] == [0.0, *np.round(changes, 9)]  # one span a phase, from each change
        assert spans[-1][1] == pytest.approx(t[-1])
    phases = [s for s in legend_texts(fig) if s.startswith("phase ")]
    assert phases == ["phase 0: bias/identification", "phase 1: approach", "phase 2: contact switch/force ramp",
                      "phase 3: circle", "phase 4: done/safe"]
    assert ax_v.get_ylabel().startswith("speed along y")
    (ref,) = lines_labelled(fig, "reference\n(the logged p_ref's)")
    (tip,) = lines_labelled(fig, f"tip, over {SPEED_ROWS} cycles")
    x, v = ref.get_xdata(), ref.get_ydata()
    assert np.nanmax(v) == pytest.approx(10.0, abs=1e-9)  # 10 mm/s, the simulated approach
    assert np.all(np.isnan(v[:SPEED_ROWS]))  # no window before the log's first SPEED_ROWS rows
    assert np.nanmax(tip.get_ydata()) == pytest.approx(10.0, abs=1e-9)
    assert np.all(np.abs(v[(x > 1.1) & (x < 1.9)] - 10.0) < 1e-9)
    assert ax_f.get_ylabel() == "force along y [N]"


def test_speed_windows_carry_across_chunks():
    log = circle_log()
    whole = log_view(log)
    vb = ViewBuilder.of(log)
    for i in range(0, len(log["t"]), 37):  # chunks shorter than the window
        vb.feed({k: v[i:i + 37] for k, v in log.items()})
    pieces = vb.view()
    np.testing.assert_array_equal(whole["v_y"], pieces["v_y"])
    np.testing.assert_array_equal(whole["v_ref_y"], pieces["v_ref_y"])
    y = log["p"][:, 1]
    k = SPEED_ROWS
    np.testing.assert_allclose(whole["v_y"][k:], (y[k:] - y[:-k]) / (k * DT) * 1e3, rtol=0, atol=1e-9)


def test_thesis_values_are_reference_lines_and_a_table(run_figs):
    _, figs = run_figs
    th = THESIS_RESULTS["task1-parallel"]
    fig = figs["position_error"]
    (hi,) = lines_labelled(fig, "thesis max |e| = 1.60 mm")
    assert hi.get_ydata()[0] == th["position_error_mm"]["max"]
    assert any(np.all(np.asarray(ln.get_ydata()) == -1.6) for ln in fig.axes[0].get_lines())
    table = [t.get_text() for t in fig.axes[0].texts]
    assert any("this run" in s and "thesis" in s and "1.60   0.69" in s for s in table), table
    force = figs["force_y"]
    (band,) = lines_labelled(force, "f_ref +- thesis max |e_f| = 5.02 N")
    assert band.get_ydata()[0] == pytest.approx(30.0 + 5.02)
    assert any("15.60" in t.get_text() for t in figs["travel_y"].axes[0].texts)  # the thesis's y range p-p


def test_the_path_is_the_circle_seen_from_the_front_and_the_radius_error_runs_along_its_angle(run_figs):
    log, figs = run_figs
    fig = figs["path"]
    ax_xz, ax_e = fig.axes
    assert ax_xz.get_xlabel() == "x - x_centre [mm]" and ax_xz.get_ylabel() == "z - z_centre [mm]"
    (ref,) = lines_labelled(fig, "reference path (p_ref)")
    (tip,) = lines_labelled(fig, f"{LABEL}: tip path")
    np.testing.assert_allclose(np.hypot(ref.get_xdata(), ref.get_ydata()), 50.0, atol=1e-6)  # the fitted centre
    r_tip = np.hypot(tip.get_xdata(), tip.get_ydata())
    assert r_tip.max() == pytest.approx(50.5, abs=0.01) and r_tip.min() == pytest.approx(49.5, abs=0.01)
    assert ax_e.get_xlabel() == "angle along the path (phase 3) [deg]"
    (err,) = lines_labelled(fig, f"{LABEL}: radius error")
    a, e = err.get_xdata(), err.get_ydata()
    assert a.max() == pytest.approx(360.0, abs=1.0)
    np.testing.assert_allclose(e, 0.5 * np.sin(5 * np.radians(a)), atol=2e-3)  # e(a) as simulated
    assert lines_labelled(fig, "before settling (not in the metrics)")
    assert lines_labelled(fig, "thesis max |e| = 1.60 mm")


def test_joint_torques_against_their_limits_and_the_plate_angle(run_figs):
    log, figs = run_figs
    fig = figs["torques"]
    (lim,) = lines_labelled(fig, "limits +-tau_max")
    assert lim.get_ydata()[0] == 100.0
    (j4,) = lines_labelled(fig, "joint 4 (58 N m)")
    assert np.nanmax(np.abs(j4.get_ydata())) == pytest.approx(50.0, abs=0.01)  # tau = 0.5 tau_max sin
    plate = figs["plate_angle"]
    (phi,) = lines_labelled(plate, r"plate $\varphi$ (about x)")
    assert np.nanmax(phi.get_ydata()) == pytest.approx(3.5, abs=1e-3)
    assert lines_labelled(plate, "robot 2's amplitude +-3.5 deg")[0].get_ydata()[0] == 3.5
    with pytest.raises(ConfigError, match="tau_max"):
        figures.draw_torques(log, TAU_MAX[:5])


def test_a_log_without_the_plate_angle_skips_its_figure_with_a_debug_line(caplog, tmp_path):
    log = circle_log(nan_plate=True)  # hardware: plate_euler not measured
    with caplog.at_level(logging.DEBUG, logger="compliant.analysis.figures"):
        figs = figures.draw_run(log, 0.8, info=info(log))
        paths = figures.plot_run(log, tmp_path, 0.8, info=info(log))
    assert "plate_angle.png" not in {p.name for p in paths} and len(paths) == 7
    assert "plate_angle" not in figs and "overview" in figs and "path" in figs
    assert "plate angle figure skipped" in caplog.text
    assert figures.draw_plate_angle(log, 3.5) is None


def test_a_path_without_a_plane_is_skipped_with_its_reason(caplog):
    log = circle_log()
    with caplog.at_level(logging.DEBUG, logger="compliant.analysis.figures"):
        figs = figures.draw_run(log, 0.8, info=info(log, path_plane=None, path_skip="a scenario's path"))
    assert "path" not in figs and "path figure skipped: a scenario's path" in caplog.text
    line = {k: v[:len(v)] for k, v in log.items()}
    line["p_ref"] = line["p_ref"].copy()
    line["p_ref"][:, 2] = line["p_ref"][:, 0]  # a straight line in x-z: no circle to fit
    assert figures.draw_path(line, 0.8) is None


def test_a_tripped_run_gets_every_figure_with_the_trip_marked():
    log = circle_log()
    figs = figures.draw_run(log, 0.8, trip=(5.0, "non_finite"), info=info(log))
    assert set(figs) == {"overview", "torques", "plate_angle", "position_error", "force_y", "travel_y",
                         "orientation_error", "path"}
    for name, fig in figs.items():
        assert fig._suptitle.get_text().startswith("safety trip at t = 5.00 s (non_finite): "), name
        trips = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_color() == figures.TRIP_COLOR]
        assert trips, name
        x = trips[0].get_xdata()[0]
        if name in ("overview", "torques", "plate_angle"):
            assert x == 5.0  # the run's clock
        elif name == "path":  # the angle the reference had reached at the trip, and a cross on the path
            (at,) = [ln for ln in fig.axes[1].get_lines() if ln.get_color() == figures.TRIP_COLOR]
            assert at.get_xdata()[0] == pytest.approx(np.degrees(2 * np.pi * 2.5 / 6.0), abs=0.5)
            assert trips[0].get_marker() == "x"
        else:
            assert x == pytest.approx(2.5)  # phase 3 began at 2.5 s
        assert "safety trip" in legend_texts(fig), name
    ev = [{"t": 4.0, "reason": "velocity", "trip": False}, {"t": 5.0, "reason": "non_finite", "trip": True}]
    ov = figures.draw_overview(log, (5.0, "non_finite"), label=LABEL, events=ev)
    (warn,) = lines_labelled(ov, "safety event (velocity)")
    assert warn.get_xdata()[0] == 4.0


def test_error_bars_never_go_below_zero_and_z3_is_called_basic_impedance(tmp_path, monkeypatch):
    m = {"position_error_mm": {"max": 1.0, "mean": 0.3, "std": 0.5}, "force_error_n": {"max": 9.0, "mean": 1.0, "std": 2.5}}
    fig = figures.draw_error_bars({"hybrid": m, "parallel": m}, thesis={"hybrid": THESIS_RESULTS["task1-hybrid"]})
    for ax in fig.axes:
        bars = [c for c in ax.containers if type(c).__name__ == "ErrorbarContainer"]
        assert bars
        for c in bars:
            for seg in c.lines[2][0].get_segments():
                assert min(seg[:, 1]) >= 0.0  # was mean - std = -0.2 mm
                assert max(seg[:, 1]) == pytest.approx(min(seg[:, 1]) + next(
                    s for s in (0.5, 2.5, 0.417, 1.272) if abs(max(seg[:, 1]) - min(seg[:, 1]) - s) < 1e-9))
        assert ax.get_ylim()[0] == 0.0
    saved = []
    orig = figures._save
    monkeypatch.setattr(figures, "_save", lambda f, p, formats=("png",): saved.append((f, p)) or orig(f, p, formats))
    cases = [{"name": n, "metrics": {**m, "tip_y_range_mm": 40.0, "settle_s": 0.8}, "log": circle_log()}
             for n in ("task2-parallel", "task2-z2", "task2-z3")]
    for c in cases:
        c["seed_list"] = [0]
    write_report(cases, tmp_path / "rep", formats=("png", "svg"))
    by = {p.name: f for f, p in saved}
    ticks = [t.get_text() for t in by["impedance_mean_errors.png"].axes[0].get_xticklabels()]
    assert ticks == ["parallel (Z1)", "parallel (Z2)", "basic impedance (Z3)"]
    pos = by["impedance_position_error.png"]
    assert {"parallel (Z1)", "parallel (Z2)", "basic impedance (Z3)"} <= set(legend_texts(pos))
    assert pos._suptitle.get_text() == "Task 2, parallel control with impedances Z1, Z2, Z3: radius error on the circle (seed 0)"
    assert any("thesis basic impedance (Z3)" in t.get_text() for t in pos.axes[0].texts)
    assert (tmp_path / "rep" / "figures" / "impedance_position_error.svg").stat().st_size > 1000


def test_formats_png_always_plus_a_vector_copy(tmp_path):
    assert figures.parse_formats("png,svg") == ("png", "svg") == figures.parse_formats("svg")
    assert figures.parse_formats("pdf,png") == ("png", "pdf")
    with pytest.raises(ConfigError, match="'eps' is invalid; valid: png, svg, pdf"):
        figures.parse_formats("png,eps")
    log = circle_log()
    paths = figures.plot_run(log, tmp_path, 0.8, info=info(log), formats=("png", "pdf"))
    for p in paths:
        assert p.suffix == ".png" and p.read_bytes()[:4] == b"\x89PNG"
        assert p.with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"
    from compliant.app import cli, outdirs

    assert cli.FIGURE_FORMATS == figures.FIGURE_FORMATS
    assert {p.name for p in paths} | {p.with_suffix(".pdf").name for p in paths} <= set(outdirs.RUN_FIGURES)
    assert set(outdirs.RUN_FIGURE_STEMS) == {p.stem for p in paths}


def test_cli_refuses_a_bad_figure_format_in_one_line(tmp_path, capsys):
    from compliant.app.cli import main

    for cmd in (["run", "task1-parallel"], ["compare"]):
        with pytest.raises(SystemExit) as e:
            main([*cmd, "--figure-format", "png,tiff", "--out", str(tmp_path / "x")])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and "'tiff' is invalid; valid: png, svg, pdf" in err
    assert not (tmp_path / "x").exists()


def test_run_labels_name_experiment_scheme_and_seed():
    from compliant.tasks.experiments import load_config
    from compliant.tasks.runner import figure_info, run_label

    assert run_label(load_config("task1-parallel", seed=0)) == "task1 parallel (seed 0)"
    assert run_label(load_config("task2-parallel", seed=3)) == "task2 parallel Z1 (seed 3)"
    assert run_label(load_config("task2-z3", seed=0)) == "task2 basic impedance Z3 (seed 0)"
    cfg = load_config("task2-hybrid", overrides=["task.force_n=20"], seed=1)
    fi = figure_info(cfg, {"task_changes": {"task.force_n": {"thesis": 30.0, "run": 20.0}}, "safety_events": []}, None)
    assert fi.label == "task2 hybrid (seed 1)" and fi.thesis is THESIS_RESULTS["task2-hybrid"]
    assert fi.plate_amplitude_deg == 3.5 and fi.path_plane == "xz" and "task.force_n" in fi.thesis_note
    follow = figure_info(load_config("task2-parallel-follow", seed=0), {}, None)
    assert follow.path_plane is None and "compliance.frame" in follow.path_skip and follow.thesis is None
    t1 = figure_info(load_config("task1-hybrid", seed=0), {}, None)
    assert t1.plate_amplitude_deg is None and not t1.scenario  # the plate is held still in task 1
    sc = figure_info(load_config("ur5-cylinder-line", seed=0), {}, None)
    assert sc.scenario and sc.path_plane is None and "tangent plane" in sc.path_skip and sc.thesis is None


def test_a_scenario_s_position_error_is_not_called_a_radius_error():
    log = circle_log()
    figs = figures.draw_run(log, 0.8, info=figures.RunInfo(label="ur5-cylinder-line (seed 0)", scenario=True,
                                                            path_plane=None))
    assert figs["position_error"].axes[0].get_ylabel() == "distance to the reference\nin the tangent plane [mm]"
    assert figs["position_error"]._suptitle.get_text() == "ur5-cylinder-line (seed 0): position error on the path"
    assert figs["overview"].axes[1].get_ylabel() == "speed along y of W [mm/s]"


def test_the_report_links_each_case_s_own_run_figures(tmp_path):
    m = {"position_error_mm": {"max": 1.0, "mean": 0.3, "std": 0.2}, "force_error_n": {"max": 3.0, "mean": 1.0, "std": 0.5},
         "tip_y_range_mm": 15.0, "settle_s": 0.8}
    run = tmp_path / "rep" / "task1-parallel" / "seed-0"
    run.mkdir(parents=True)
    for f in ("overview.png", "path.png", "torques.png"):
        (run / f).write_bytes(b"\x89PNG")
    md = write_report([{"name": "task1-parallel", "metrics": m, "run_dir": run},
                       {"name": "task1-hybrid", "metrics": m}], tmp_path / "rep").read_text()
    assert ("Figures of `task1-parallel/seed-0`: [whole-run timeline](task1-parallel/seed-0/overview.png), "
            "[tip path on the plate](task1-parallel/seed-0/path.png), "
            "[joint torques against their limits](task1-parallel/seed-0/torques.png).") in md
    assert md.count("Figures of `") == 1  # a case without its run folder links none


def test_figure_format_reaches_the_runner_and_the_comparison(tmp_path, monkeypatch):
    from compliant.app.cli import main
    from compliant.tasks import compare, runner

    seen = {}

    class Res:
        metrics = {"completed": True, "safety_events": []}

    def fake_run(cfg, out, **kw):
        seen["run"] = kw["figure_formats"]
        return Res()

    def fake_compare(out, **kw):
        seen["compare"] = kw["figure_formats"]
        raise SystemExit(0)
    monkeypatch.setattr(runner, "run_experiment", fake_run)
    monkeypatch.setattr(compare, "compare_all", fake_compare)
    main(["run", "task1-parallel", "--quiet", "--figure-format", "svg", "--out", str(tmp_path / "r")])
    with pytest.raises(SystemExit):
        main(["compare", "--quiet", "--figure-format", "png,pdf", "--out", str(tmp_path / "c")])
    assert seen == {"run": ("png", "svg"), "compare": ("png", "pdf")}


def test_the_travel_table_names_the_thesis_row_whole():
    log = circle_log()
    one = figures.draw_normal_travel(log, 0.8, label=LABEL, thesis=THESIS_RESULTS["task1-parallel"])
    (table,) = [t.get_text() for t in one.axes[0].texts]
    assert table.splitlines()[1].split() == ["thesis", "15.60"], table  # one run: its row is the thesis's
    labels = {"task2 basic impedance (Z3)": log, "task2 parallel (Z1)": log}
    both = figures.draw_normal_travel(labels, 0.8, thesis={k: THESIS_RESULTS["task2-z3"] for k in labels})
    (table,) = [t.get_text() for t in both.axes[0].texts]
    assert all(any(r.startswith(k + " ") for r in table.splitlines()) for k in labels), table  # not cut to 16


def test_a_bad_figure_format_is_refused_before_a_run_writes_anything(tmp_path):
    from compliant.tasks.compare import compare_all
    from compliant.tasks.experiments import load_config
    from compliant.tasks.runner import run_experiment

    cfg = load_config("task1-parallel", overrides=["identification.enabled=false"])
    with pytest.raises(ConfigError, match="figure format 'xyz' is invalid; valid: png, svg, pdf"):
        run_experiment(cfg, tmp_path / "run", progress=False, figure_formats=("png", "xyz"))
    with pytest.raises(ConfigError, match="figure format 'eps' is invalid"):
        compare_all(tmp_path / "cmp", progress=False, names=("task1-parallel",), seeds=1, figure_formats="png,eps")
    assert list(tmp_path.iterdir()) == []


def _inside(fig, artist):
    box = artist.get_window_extent(fig.canvas.get_renderer())
    return box.x0 >= 0 and box.y0 >= 0 and box.x1 <= fig.bbox.x1 + 0.5 and box.y1 <= fig.bbox.y1 + 0.5


def test_the_bar_chart_title_fits_its_figure():
    m = {"position_error_mm": {"mean": 0.3, "std": 0.2}, "force_error_n": {"mean": 1.0, "std": 0.5}}
    title = "Task 2, parallel control with impedances Z1, Z2, Z3: mean absolute errors (means over 3 seeds)"
    bars = figures.draw_error_bars({"parallel (Z1)": m, "basic impedance (Z3)": m}, title=title)
    bars.canvas.draw()
    assert _inside(bars, bars._suptitle), bars._suptitle.get_window_extent()
    assert " ".join(bars._suptitle.get_text().split()) == title  # wrapped, not changed


def test_a_scenario_s_error_label_fits_its_figure():
    log = circle_log()
    fig = figures.draw_run(log, 0.8, info=info(log, scenario=True, path_plane=None))["position_error"]
    fig.canvas.draw()
    assert _inside(fig, fig.axes[0].yaxis.label), fig.axes[0].yaxis.label.get_window_extent()
