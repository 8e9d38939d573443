"""The thesis experiments end to end in the simulated cell (issue 7 acceptance).

All six built-in experiments run once (session fixture, ~45 s of wall time on
a 2-core machine) with the thesis's gains; the tests then check what the
issue accepts: completion, contact and safety, the error bounds of the four
main cases, the y travel against the thesis, and that every output file is
there and readable.
"""

import json
import os
import math

import numpy as np
import pytest

from compliant.analysis.log import LOG_DIRNAME, read_log
from compliant.analysis.report import THESIS_RESULTS
from compliant.config import load_toml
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


@pytest.mark.parametrize("name", MAIN)
def test_error_bounds_of_the_main_cases(runs, name):
    m = runs[name].metrics
    assert m["position_error_mm"]["mean"] <= 2.0
    assert m["force_error_n"]["mean"] <= 3.0


@pytest.mark.parametrize("name", MAIN)
def test_y_travel_within_20_percent_of_the_thesis(runs, name):
    ours, theirs = runs[name].metrics["normal_travel_mm_max"], THESIS_RESULTS[name]["normal_travel_mm_max"]
    nominal = 15.0 if name.startswith("task1") else 60.0
    assert abs(ours - nominal) <= 0.2 * nominal, (ours, theirs)


def test_force_error_ordering_of_the_impedances(runs):
    """Thesis Table 4.4: Z1 < Z2 < Z3 in mean force error (the explicit force loop's share shrinks)."""
    f = [runs[n].metrics["force_error_n"]["mean"] for n in ("task2-parallel", "task2-z2", "task2-z3")]
    assert f[0] < f[1] < f[2], f


@pytest.mark.parametrize("name", ("task1-hybrid", "task2-z3"))
def test_run_directory_contents(runs, name):
    d = runs[name].out_dir
    for f in ("config.toml", "metrics.json", "identification.json", "position_error.png", "force_y.png"):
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
    assert m["force_error_n"]["mean"] <= 3.0 and m["position_error_mm"]["mean"] <= 2.0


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
    assert m["position_error_mm"]["mean"] <= 2.0 and m["force_error_n"]["mean"] <= 3.0
    assert m["orientation_error_deg"]["psi"]["max"] < 1.0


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
    from compliant.sim.cell import Reading
    from compliant.tasks.runner import Experiment

    ex = Experiment(load_config("task1-parallel", None, ["identification.enabled=false"], 0), tmp_path)
    r0 = ex.cell.reset()
    T, v = ex.T, 1.5  # joint 6 of both arms turning at 1.5 rad/s
    ex._t_plant = 0.0  # the filters hold the state at t = 0
    ex.kv1.reset(r0.q1, np.r_[0, 0, 0, 0, 0, v])
    ex.kv2.reset(r0.q2, np.r_[0, 0, 0, 0, 0, v])
    seen = []
    k = 0
    for step in [1] * 20 + [0, 0, 3, 1, 0, 5, 1, 1, 2] + [1] * 10:  # plant periods between readings
        k += step
        dq = np.r_[0, 0, 0, 0, 0, v * k * T]
        r = Reading(k * T, r0.q1 + dq, r0.q2 + dq, r0.wrench, r0.raw, 0, k)
        ex._measure1(r, k * T)
        seen.append((ex._periods, ex.m1.qd[5], ex.kv2.step(r.q2, ex._periods)[5] if ex._periods else ex.kv2.qd[5]))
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
