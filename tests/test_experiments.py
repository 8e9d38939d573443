"""The thesis experiments end to end in the simulated cell (issue 7 acceptance).

All six built-in experiments run once (session fixture, ~45 s of wall time on
a 2-core machine) with the thesis's gains; the tests then check what the
issue accepts: completion, contact and safety, the error bounds of the four
main cases, the y travel against the thesis, and that every output file is
there and readable.
"""

import io
import json
import math
import os
import re
import sys

import numpy as np
import pytest

from compliant.analysis.log import LOG_DIRNAME, read_log
from compliant.analysis.report import ACCEPTANCE, THESIS_RESULTS
from compliant.config import load_toml
from compliant.errors import ConfigError
from compliant.tasks.experiments import ALL, load_config
from compliant.tasks.runner import run_experiment

MAIN = ("task1-hybrid", "task1-parallel", "task2-hybrid", "task2-parallel")


@pytest.fixture(scope="session")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("experiments")
    out = {}
    for name in ALL:
        res = run_experiment(load_config(name, seed=0), base / name, progress=False)
        out[name] = res
    return out


@pytest.mark.parametrize("name", ALL)
def test_experiment_completes_without_safety_trip(runs, name):
    m = runs[name].metrics
    trips = [e for e in m["safety_events"] if e["trip"]]
    assert trips == [], trips
    assert m["completed"], name
    assert m["mujoco_warnings"] == {}
    # phase 3 lasted the whole circle
    assert m["window_s"][1] - m["window_s"][0] == pytest.approx(1.875 * 2 * math.pi * 0.05 / 0.02 - 2.0, abs=0.05)


@pytest.mark.parametrize("name", [n for n in ALL if n != "task2-z3"])
def test_contact_held_through_phase_3(runs, name):
    # Z2's lightly damped contact axis may graze zero force for a few cycles; nothing else may lose contact
    assert runs[name].metrics["contact_lost_s"] <= (0.5 if name == "task2-z2" else 0.0)


def test_z3_loses_contact_as_basic_impedance_must(runs):
    """Z3 (no force loop) cannot follow a plate receding more than f/K: it is recorded, not tripped."""
    m = runs["task2-z3"].metrics
    assert m["contact_lost_s"] > 0.0
    assert m["completed"]


def _within_acceptance(m) -> bool:
    """The report's acceptance bounds (analysis.report.ACCEPTANCE) on the mean position and force errors."""
    return (m["position_error_mm"]["mean"] <= ACCEPTANCE["position_mean_mm"]
            and m["force_error_n"]["mean"] <= ACCEPTANCE["force_mean_n"])


@pytest.mark.parametrize("name", MAIN)
def test_error_bounds_of_the_main_cases(runs, name):
    assert name in ACCEPTANCE["bounded_cases"]
    assert _within_acceptance(runs[name].metrics)


@pytest.mark.parametrize("name", MAIN)
def test_y_travel_within_the_reports_band_of_the_thesis(runs, name):
    ours, theirs = runs[name].metrics["tip_y_range_mm"], THESIS_RESULTS[name]["tip_y_range_mm"]
    assert abs(ours - theirs) <= ACCEPTANCE["travel_rel_tol"] * theirs, (ours, theirs)


def test_force_error_ordering_of_the_impedances(runs):
    """Thesis Table 4.4: Z1 < Z2 < Z3 in mean force error (the explicit force loop's share shrinks)."""
    f = [runs[n].metrics["force_error_n"]["mean"] for n in ("task2-parallel", "task2-z2", "task2-z3")]
    assert f[0] < f[1] < f[2], f


@pytest.mark.parametrize("name", ("task1-hybrid", "task2-z3"))
def test_run_directory_contents(runs, name):
    d = runs[name].out_dir
    for f in ("config.toml", "metrics.json", "identification.json", "overview.png", "position_error.png", "force_y.png"):
        assert (d / f).is_file(), f
    cfg = load_toml(d / "config.toml")
    assert cfg["experiment.name"] == name
    log = read_log(d / LOG_DIRNAME)
    n = len(log["t"])
    assert n > 10000 and np.all(np.diff(log["t"]) > 0)
    assert {0, 1, 2, 3} <= set(np.unique(log["phase"]).tolist()) <= {0, 1, 2, 3, 4}
    metrics = json.loads((d / "metrics.json").read_text())
    assert metrics["samples"] > 0 and metrics["sim_time_s"] > 40
    ident = json.loads((d / "identification.json").read_text())
    # the three-orientation identification recovers the sensor bias to a fraction of a newton
    np.testing.assert_allclose(ident["bias"][:3], ident["true_bias"][:3], atol=0.2)


def test_same_seed_same_result(runs, tmp_path):
    """Reproducible: the same configuration and seed give the same log."""
    cfg = load_config("task1-parallel", seed=0)
    again = run_experiment(cfg, tmp_path / "again", progress=False)
    a, b = runs["task1-parallel"].metrics, again.metrics
    assert a["force_error_n"] == b["force_error_n"] and a["position_error_mm"] == b["position_error_mm"]


@pytest.mark.parametrize(
    "name, sets",
    [
        ("task1-hybrid", ["task.force_n=80", "plate.incline_deg=15"]),
        ("task2-parallel", ["robot2.amplitude_deg=6", "circle.radius_m=0.08", "task.force_n=50"]),
    ],
)
def test_overrides_at_the_edges_of_their_ranges_run_stably(tmp_path, name, sets):
    res = run_experiment(load_config(name, overrides=sets + ["identification.enabled=false"], seed=0), tmp_path / "r", progress=False)
    m = res.metrics
    assert m["completed"] and not [e for e in m["safety_events"] if e["trip"]]
    assert m["contact_lost_s"] == 0.0
    assert _within_acceptance(m)


def test_tuning_report_in_metrics_and_z2_at_the_sampled_stability_limit(runs):
    """Table 4.3: Z1 11.95 rad/s / 0.12, Z2 37.8 / 0.04 (on the 250 Hz stability boundary), Z3 24.5 / 0.12."""
    tz = {n: runs[n].metrics["tuning"]["y"] for n in ("task2-parallel", "task2-z2", "task2-z3")}
    assert tz["task2-parallel"]["wn_rad_s"] == pytest.approx(11.95, abs=0.01) and tz["task2-parallel"]["zeta"] == pytest.approx(0.12, abs=0.005)
    assert tz["task2-z2"]["wn_rad_s"] == pytest.approx(37.8, abs=0.05) and not tz["task2-z2"]["stable"]
    assert tz["task2-z3"]["wn_rad_s"] == pytest.approx(24.5, abs=0.05)
    assert "y" not in runs["task1-hybrid"].metrics["tuning"]  # force-controlled axis: no position loop


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("name", MAIN)
def test_acceptance_holds_for_other_plant_perturbations(tmp_path, name, seed):
    """The seed draws the plant's mass, centre-of-mass and friction perturbation and the sensor noise:
    the schemes must hold the bounds for plants other than seed 0's (a model that over-estimates the
    plant's friction once made the lightly damped rotation axes limit-cycle at ~10 Hz)."""
    m = run_experiment(load_config(name, seed=seed), tmp_path / "r", progress=False).metrics
    assert m["completed"] and not [e for e in m["safety_events"] if e["trip"]]
    assert _within_acceptance(m)
    assert m["orientation_error_deg"]["psi"]["max"] < 1.0
    _assert_constant_speed_approach(m)


def _assert_constant_speed_approach(m):
    """Issue 14 item 3: at most 1.5x the commanded speed at the contact flag, within +-30 % of it over the
    last 80 % of the approach (40 ms windows, before the ball touches; metrics `steady_speed_mm_s`)."""
    a = m["approach"]
    v = a["reference_speed_mm_s"]
    assert v == pytest.approx(10.0, rel=1e-6)
    assert a["speed_at_contact_mm_s"] <= 1.5 * v, a
    s = a["steady_speed_mm_s"]
    assert 0.7 * v <= s["min"] and s["max"] <= 1.3 * v, a


@pytest.mark.parametrize("name", ALL)
def test_approach_moves_at_the_commanded_speed(runs, name):
    _assert_constant_speed_approach(runs[name].metrics)


def test_steady_approach_speed_sees_through_encoder_steps_but_not_stick_slip():
    """`steady_speed_mm_s`: 40 ms windows in the last 80 % of the approach, before the ball touches."""
    from compliant.analysis.metrics import steady_approach_speed

    T, n = 0.004, 600  # a 2.4 s approach at 10 mm/s, then contact
    t = np.arange(n) * T
    y_true = 0.01 * t
    y = np.floor(y_true / 15e-6) * 15e-6  # the encoders' 15 um steps at the tip
    log = {"t": t, "phase": np.ones(n, dtype=int), "p": np.c_[np.zeros(n), y, np.zeros(n)], "f_true": np.zeros((n, 6))}
    per_cycle = np.diff(y[n // 5:]) / T * 1e3
    assert set(np.round(per_cycle, 6).tolist()) == {7.5, 11.25}  # one 4 ms difference: 2 or 3 steps, +-25 %
    s = steady_approach_speed(log)
    assert s["window_s"] == pytest.approx(0.04) and 9.5 <= s["min"] and s["max"] <= 10.5
    # the ball touches at 2.2 s and stops: the windows after that are not free motion
    log["f_true"][550:, 1] = 3.0
    log["p"][550:, 1] = y[550]
    assert steady_approach_speed(log)["min"] >= 9.5
    # stick 0.5 s, jump 5 mm in 0.1 s
    log["p"][:, 1] = np.floor(t / 0.5) * 0.005 + np.clip(t % 0.5 - 0.4, 0, None) * 0.05
    s = steady_approach_speed(log)
    assert s["min"] == pytest.approx(0.0, abs=1e-9) and s["max"] == pytest.approx(50.0, rel=1e-6)


@pytest.mark.parametrize("name", ALL)
def test_no_torque_step_at_the_phase_hand_overs(runs, name):
    """Joint control -> the approach (references re-seeded from the measured pose) and the contact switch
    (BumplessSwitch) change the torque by less than safety.max_torque_step_nm in one cycle."""
    log = read_log(runs[name].out_dir / LOG_DIRNAME)
    ph, tau = log["phase"], log["tau"]
    bound = load_config(name)["safety.max_torque_step_nm"]
    for a, b in ((0, 1), (1, 2)):
        i = int(np.argmax((ph[:-1] == a) & (ph[1:] == b)))
        assert ph[i] == a and ph[i + 1] == b
        assert np.abs(tau[i + 1] - tau[i]).max() <= bound, (a, b, tau[i + 1] - tau[i])


def test_readings_that_skip_or_repeat_plant_periods_are_not_read_as_speed(tmp_path):
    """A networked plant may deliver a state several periods on, or the one already taken: the velocity
    estimate follows the plant's clock (Reading.t), not the count of readings."""
    from compliant.plant import Reading
    from compliant.tasks.runner import Experiment

    ex = Experiment(load_config("task1-parallel", None, ["identification.enabled=false"], 0), tmp_path)
    r0 = ex.cell.reset()
    T, v = ex.T, 1.5  # joint 6 of both arms turning at 1.5 rad/s
    ex.kv1.reset(r0.q1, np.r_[0, 0, 0, 0, 0, v])
    ex.kv2.reset(r0.q2, np.r_[0, 0, 0, 0, 0, v])
    seen = []
    k = 0
    for step in [1] * 20 + [0, 0, 3, 1, 0, 5, 1, 1, 2] + [1] * 10:  # plant periods between readings
        k += step
        dq = np.r_[0, 0, 0, 0, 0, v * k * T]
        r = Reading(k * T, r0.q1 + dq, r0.q2 + dq, r0.wrench, r0.raw, 0, k, k)
        ex.measure_robot1(r, k * T)
        n = ex.periods
        seen.append((n, ex.m1.qd[5], ex.kv2.step(r.q2, n)[5] if n else ex.kv2.qd[5]))
    periods = [p for p, _, _ in seen]
    assert periods[20:29] == [0, 0, 3, 1, 0, 5, 1, 1, 2]
    qd1 = np.array([q for _, q, _ in seen])
    qd2 = np.array([q for _, _, q in seen])
    assert np.abs(qd1 - v).max() < 0.01 * v and np.abs(qd2 - v).max() < 0.01 * v  # not 3x or 5x, not 0


def test_the_log_row_written_beside_the_physics_is_the_serial_runs_row(tmp_path):
    """With the compiled cell the runner writes each log row while the period's physics runs on a second
    core (`Cell.step(during=...)`); the log is that of the serial order (row, then physics) bit for bit."""
    from compliant.sim import substeps
    from compliant.tasks.runner import Experiment, Progress

    cfg = load_config("task2-parallel", None, ["identification.enabled=false", "task.max_time_s=10"], 0)
    logs = {}
    for overlap in (True, False):
        ex = Experiment(cfg, tmp_path / str(overlap))
        assert ex._overlap  # the in-process cell takes `during`
        ex._overlap = overlap
        ex.run(Progress(1.0, False, "t"))
        logs[overlap] = read_log(tmp_path / str(overlap) / LOG_DIRNAME)
    a, b = logs[True], logs[False]
    assert list(a) == list(b) and len(a["t"]) > 500
    assert not substeps.WHY_NOT or not os.environ.get("COMPLIANT_REQUIRE_NATIVE")
    assert np.asarray(a["phase"]).max() >= 3  # into the circle: contact, stick-slip, the plate swinging
    for k in a:
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k]), equal_nan=True), k


# ---- progress, the run summary and compare over seeds (issue 14) ---------------------------------------

SHORT = ["identification.enabled=false", "circle.peak_speed_mps=0.1", "task.settle_s=0.5"]
SHORT_IDENT = ["identification.move_s=0.5", "identification.average_s=0.1", "circle.peak_speed_mps=0.1",
               "task.settle_s=0.5"]


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_covers_the_whole_run_identification_included_and_ends_at_100(tmp_path, monkeypatch):
    from compliant.tasks.runner import run_line

    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    res = run_experiment(load_config("task1-parallel", None, SHORT_IDENT, 0), tmp_path / "r", progress=True)
    frames = term.getvalue().split("\r")[1:]
    pct = [int(re.search(r"\]\s+(\d+)%", f).group(1)) for f in frames]
    assert pct[0] == 0 and "bias/identification" in frames[0]
    assert sum("bias/identification" in f for f in frames) > 10  # drawn while identifying, not from 26 % on
    assert pct == sorted(pct) and pct[-1] == 100 and max(pct[:-1]) <= 99
    assert max(np.diff(pct)) <= 5  # no jumps
    # the last frame: 100 % at the run's end, then the run's final line
    bar, line, rest = frames[-1].split("\n")
    assert f"t = {res.metrics['sim_time_s']:6.1f} s" in bar and rest == ""
    assert line == run_line("task1-parallel", res.metrics) and line.startswith("task1-parallel: completed;")


def test_progress_off_a_terminal_is_one_plain_line_per_run_and_nothing_when_disabled(tmp_path, capsys):
    from compliant.tasks.runner import Progress, run_line

    res = run_experiment(load_config("task1-parallel", None, SHORT, 0), tmp_path / "r", progress=True)
    err = capsys.readouterr().err
    assert err == run_line("task1-parallel", res.metrics) + "\n" and "\r" not in err
    assert res.metrics["task_changes"] == {"circle.peak_speed_mps": {"thesis": 0.02, "run": 0.1},
                                           "task.settle_s": {"thesis": 2.0, "run": 0.5}}
    buf = _Terminal()
    p = Progress(10.0, False, "x", stream=buf)
    p.update(5.0, 1)
    p.close()
    p.done("x: completed")
    assert buf.getvalue() == ""


def test_the_thesis_gains_tuning_warnings_are_one_line_that_quiet_hides():
    from compliant.tasks import setup
    from compliant.tasks.summary import side_by_side

    results = [(n, {"tuning": setup.tuning_report(load_config(n))}) for n in ("task2-hybrid", "task2-parallel")]
    text = side_by_side(results, THESIS_RESULTS)
    tuning = [ln for ln in text.splitlines() if "tuning" in ln]
    assert len(tuning) == 1 and "the thesis's own gains" in tuning[0]  # was six lines, three per run
    assert "rx 0.048 of 0.117" in tuning[0] and "rz 0.053 of 0.124" in tuning[0]
    assert "tuning" not in side_by_side(results, THESIS_RESULTS, quiet=True)
    # a warning the user's own gains raise is that run's, and stays under --quiet
    mine = load_config("task2-parallel", overrides=["gains.parallel.b=[5,20,26,16,16,17.5]"])
    results[1] = ("task2-parallel", {"tuning": setup.tuning_report(mine)})
    for quiet in (False, True):
        lines = [ln for ln in side_by_side(results, THESIS_RESULTS, quiet=quiet).splitlines() if "tuning" in ln]
        assert [ln for ln in lines if ln.startswith("  task2-parallel: tuning: x: unstable when sampled")], lines
        assert len(lines) == (1 if quiet else 2)


def test_thesis_columns_are_marked_when_the_run_changed_the_task():
    from compliant.tasks.runner import task_changes
    from compliant.tasks.summary import side_by_side

    cfg = load_config("task1-hybrid", overrides=["task.force_n=20", "gains.hybrid.kfp=[10,10,10,10,10,10]"])
    ch = task_changes(cfg)
    assert ch == {"task.force_n": {"thesis": 30.0, "run": 20.0}}  # the gains are the user's choice, not the task
    assert task_changes(load_config("task1-hybrid")) == {} and task_changes(load_config(None)) == {}
    text = side_by_side([("task1-hybrid", {"task_changes": ch}), ("task1-parallel", {"task_changes": {}})],
                        THESIS_RESULTS)
    assert text.splitlines()[1].split() == ["sim", "thesis*", "sim", "thesis"]
    assert ("* task1-hybrid: the thesis column is the thesis's own task, not this run's: task.force_n = 20.0 "
            "(thesis 30.0)") in text
    assert "task1-parallel: the thesis column" not in text
    assert "y range p-p [mm]" in text and "y travel" not in text


def test_the_approach_line_judges_the_acceptance_speeds_not_one_cycles_encoder_step():
    """A tracking approach (40 ms windows within +-30 %, slow at contact) whose one-cycle speed peaks at
    2.9x from the encoders' steps gets no line (it did on every default run); a fast window does."""
    from compliant.tasks.compare import summary_table
    from compliant.tasks.summary import side_by_side

    a = {"duration_s": 2.27, "speed_mm_s": {"max": 29.2, "mean": 8.8, "p95": 16.9}, "reference_speed_mm_s": 10.0,
         "speed_at_contact_mm_s": 3.5, "steady_speed_mm_s": {"min": 7.7, "max": 12.2, "window_s": 0.04}}
    m = {"approach": a, "completed": True}
    assert "approach" not in side_by_side([("task1-parallel", m)], THESIS_RESULTS)
    assert "approach" not in summary_table([{"name": "task1-parallel", "seeds": [m]}])
    a["steady_speed_mm_s"]["max"] = 31.0
    (line,) = [ln for ln in side_by_side([("task1-parallel", m)], THESIS_RESULTS).splitlines() if "approach" in ln]
    assert line == ("  task1-parallel: approach reached 31 mm/s over 40 ms, 3.1x the commanded 10 mm/s "
                    "(4 mm/s at contact); metrics.json `approach`")
    a["steady_speed_mm_s"]["max"], a["speed_at_contact_mm_s"] = 12.2, 16.0  # too fast where it meets the plate
    assert ("  task1-parallel: approach met the plate at 16 mm/s, 1.6x the commanded 10 mm/s; metrics.json `approach`"
            in side_by_side([("task1-parallel", m)], THESIS_RESULTS).splitlines())
    assert "1.6x the commanded" in summary_table([{"name": "task1-parallel", "seeds": [m]}])


def test_an_approach_faster_than_1_5x_its_commanded_speed_gets_one_line():
    from compliant.tasks.summary import side_by_side

    a = {"duration_s": 3.0, "speed_mm_s": {"max": 105.0, "mean": 5.7, "p95": 40.0}, "reference_speed_mm_s": 10.0,
         "speed_at_contact_mm_s": 95.0}
    lines = [ln for ln in side_by_side([("task1-parallel", {"approach": a})], THESIS_RESULTS).splitlines()
             if "approach" in ln]
    assert lines == ["  task1-parallel: approach peaked at 105 mm/s, 10.5x the commanded 10 mm/s (95 mm/s at "
                     "contact); metrics.json `approach`"]
    a["speed_mm_s"]["max"] = 14.9
    assert "approach" not in side_by_side([("task1-parallel", {"approach": a})], THESIS_RESULTS)
    assert "approach" not in side_by_side([("task1-parallel", {"approach": None})], THESIS_RESULTS)
    ev = {"t": 3.0, "reason": "non_finite", "value": None, "limit": None, "message": "F/T wrench is not finite",
          "trip": True}
    assert ("  task1-parallel: safety event: F/T wrench is not finite at t = 3.00 s (trip)"
            in side_by_side([("task1-parallel", {"safety_events": [ev]})], THESIS_RESULTS).splitlines())


def test_compare_runs_seeds_with_progress_and_a_summary(tmp_path, capsys):
    from compliant.cli import main
    from compliant.tasks.compare import compare_all

    res = compare_all(tmp_path / "c", seed=3, seeds=2, names=("task1-hybrid", "task1-parallel"), overrides=SHORT)
    err = capsys.readouterr().err.splitlines()
    assert [ln.split(":")[0] for ln in err] == ["[1/4] task1-hybrid seed 3", "[2/4] task1-hybrid seed 4",
                                                "[3/4] task1-parallel seed 3", "[4/4] task1-parallel seed 4"]
    for name in ("task1-hybrid", "task1-parallel"):
        for s in (3, 4):
            assert (tmp_path / "c" / name / f"seed-{s}" / "metrics.json").is_file()
    md = res.report.read_text()
    assert "Each case ran with 2 seeds (seeds 3-4)" in md and "| task1-hybrid | seed range (max - min) |" in md
    assert "means over 2 seeds" in md
    assert "Figures of `task1-parallel/seed-3`: [whole-run timeline](task1-parallel/seed-3/overview.png)" in md
    assert (tmp_path / "c" / "task1-parallel" / "seed-3" / "path.png").is_file()
    table = res.summary().splitlines()
    assert table[0].split()[:3] == ["experiment", "seeds", "completed"]
    assert table[2].split()[:3] == ["task1-hybrid", "2", "2/2"] and table[3].split()[:3] == ["task1-parallel", "2", "2/2"]
    with pytest.raises(ConfigError, match="seeds = 0 is invalid"):
        compare_all(tmp_path / "d", seeds=0)
    with pytest.raises(SystemExit) as e:
        main(["compare", "--seeds", "0", "--out", str(tmp_path / "e")])
    assert e.value.code == 2 and "--seeds" in capsys.readouterr().err and not (tmp_path / "e").exists()
