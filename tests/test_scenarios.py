"""Scenarios: the built-in files, a user's file run by path, and the commented template."""

from __future__ import annotations

import pytest

from compliant.app.cli import main
from compliant.errors import ConfigError
from compliant.tasks.experiments import ALL, builtin_names, load_config, resolve, run_name
from compliant.tasks.template import scenario_template

NAMED = ("experiment.name", "experiment.description")


def test_the_thesis_six_are_built_in_scenarios_listed_first():
    assert builtin_names()[:6] == ALL


@pytest.mark.parametrize("name", ALL)
def test_template_loads_back_to_the_scenario_it_started_from(tmp_path, name):
    f = tmp_path / "mine.toml"
    f.write_text(scenario_template(name))
    mine, theirs = load_config(str(f)), load_config(name)
    assert mine["experiment.name"] == f"my-{name}"
    assert {k: v for k, v in mine.items() if k not in NAMED} == {k: v for k, v in theirs.items() if k not in NAMED}


def test_template_comments_every_key_with_its_valid_range():
    text = scenario_template("task2-parallel")
    assert "force_n = 30.0" in text
    assert "# desired contact force along the approach axis in phase 3 [N]; valid: a number in [5, 80] N" in text


def test_a_scenario_file_runs_under_its_own_name(tmp_path):
    f = tmp_path / "polish.toml"
    f.write_text('[experiment]\nname = "polish"\n[task]\nforce_n = 20.0\n')
    assert resolve(str(f)) == (str(f),)
    cfg = load_config(str(f))
    assert cfg["task.force_n"] == 20.0 and run_name(str(f), cfg) == "polish"
    g = tmp_path / "unnamed.toml"
    g.write_text("[task]\nforce_n = 20.0\n")
    assert run_name(str(g), load_config(str(g))) == "unnamed"


def test_bad_scenario_names_and_files_are_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown scenario 'nope'; valid: task1-hybrid, .*or a scenario file"):
        resolve("nope")
    with pytest.raises(ConfigError, match=r"scenario file 'missing.toml' not found"):
        resolve("missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[task]\nforce_n = 500\n")
    with pytest.raises(ConfigError, match=r"task.force_n = 500 is invalid; valid: a number in \[5, 80\] N"):
        load_config(str(bad))


def test_cli_scenarios_and_template(capsys, tmp_path):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert all(n in out for n in ALL)
    assert main(["scenario", "new", "--from", "task1-hybrid", "--name", "deburr"]) == 0
    text = capsys.readouterr().out
    f = tmp_path / "deburr.toml"
    f.write_text(text)
    assert load_config(str(f))["experiment.name"] == "deburr"
    with pytest.raises(SystemExit) as e:  # argparse's own usage error
        main(["scenario"])
    assert e.value.code == 2
    assert main(["scenario", "new", "--from", "nope"]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err


# ---------------------------------------------------------------------------- scenario cells (any arm, work-piece, path)
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from compliant.model import source_names  # noqa: E402
from compliant.tasks import setup  # noqa: E402
from compliant.tasks.schema import ARMS  # noqa: E402

OURS = tuple(n for n in builtin_names() if n not in ALL)
FIVE_JOINTS = """<?xml version="1.0"?>
<robot name="five">
  <link name="base"/>""" + "".join(
    f'<link name="l{i}"><inertial><mass value="1"/><origin xyz="0 0 0.05"/>'
    f'<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
    f'<joint name="j{i}" type="revolute"><parent link="{"base" if i == 1 else f"l{i - 1}"}"/><child link="l{i}"/>'
    f'<origin xyz="0 0 0.2"/><axis xyz="0 {i % 2} {1 - i % 2}"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>'
    for i in range(1, 6)) + "</robot>\n"


def test_the_schema_names_every_arm_the_sources_build():
    assert set(ARMS) == set(source_names())


def test_there_are_at_least_three_scenarios_of_ours():
    assert {"ur5-cylinder-line", "panda-plate-circle", "ur5-ur10-plate-swing"} <= set(OURS)


@pytest.mark.parametrize("name", [n for n in OURS if load_config(n)["experiment.cell"] == "scenario"])
def test_each_scenario_of_ours_lays_out_with_every_path_point_in_reach(name):
    cfg = load_config(name)
    q1, q2 = setup.scenario_homes(cfg)
    r1, r2 = setup.controller_robots(cfg)
    assert r1.in_range(q1) and (q2 is None) == (r2 is None)
    ph = setup.task_phases(cfg)
    X = r1.fkine(q1, "tip")  # the home stands off the path's start along the surface normal, tool along it
    start = ph.path.sample_frame(0.0)
    assert np.allclose(X[:3, 3] + cfg["task.start_distance_m"] * start.R[:, 1], start.p, atol=1e-6)
    assert np.allclose(X[:3, 2], start.R[:, 1], atol=1e-6)


def _cli(capsys, *args):
    code = main(list(args))
    return code, capsys.readouterr().err


def test_a_path_out_of_reach_is_refused_before_anything_is_written(capsys, tmp_path):
    out = tmp_path / "run"
    code, err = _cli(capsys, "run", "ur5-cylinder-line", "--out", str(out), "--set", "workpiece.xyz_m=[0,2.5,0.3]")
    assert code == 2 and not out.exists()
    assert err.startswith("compliant: the scenario's cell cannot be laid out: point") and err.count("\n") == 1


@pytest.mark.parametrize("sets, message", [
    ([], "has 5 joints"),
    (["robot1.tip_link="], "tip link"),
    (["robot1.tip_link=nope"], "'nope'"),
    (["robot1.base_link=l3", "robot1.tip_link=l1"], "not a serial chain"),
])
def test_a_users_urdf_arm_that_cannot_press_is_a_one_line_error(capsys, tmp_path, sets, message):
    urdf = tmp_path / "five.urdf"
    urdf.write_text(FIVE_JOINTS)
    base = ["robot1.arm=urdf", f"robot1.urdf={urdf}", "robot1.base_link=base", "robot1.tip_link=l5"]
    overrides = [s for s in base if not any(s.split("=")[0] == o.split("=")[0] for o in sets)] + sets
    args = ["run", "ur5-cylinder-line", "--out", str(tmp_path / "run")] + [a for s in overrides for a in ("--set", s)]
    code, err = _cli(capsys, *args)
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "run").exists()


def test_a_scenario_cell_is_not_served_over_the_network(capsys, tmp_path):
    code, err = _cli(capsys, "run", "ur5-cylinder-line", "--plant", "udp://127.0.0.1:50250", "--ft", "netft://127.0.0.1:49152")
    assert code == 2 and "serves the thesis cell only" in err


def test_a_urdf_arm_scenario_runs_end_to_end(tmp_path):
    """The UR5 on the cylinder (example-robot-data URDF, numeric IK, a curved surface) within the issue's targets."""
    out = tmp_path / "ur5"
    assert main(["run", "ur5-cylinder-line", "--quiet", "--out", str(out)]) == 0
    m = json.loads(Path(out, "metrics.json").read_text())
    assert m["completed"] and not m["safety_events"]
    assert m["position_error_mm"]["mean"] <= 2.0 and m["force_error_n"]["mean"] <= 3.0, (m["position_error_mm"], m["force_error_n"])


# ---------------------------------------------------------------------------- phase-3 force profiles
from compliant.tasks.phases import force_profile  # noqa: E402


def test_force_profiles_ramp_and_sequence():
    cfg = load_config("task1-parallel", overrides=["force.profile=sequence", "force.sequence=[[5, 20], [12, 40]]"])
    fp = force_profile(cfg)
    F = [float(fp.sample(t)[0][1]) for t in (0.0, 4.5, 4.75, 5.0, 11.5, 12.0, 30.0)]
    assert F == pytest.approx([30.0, 30.0, 25.0, 20.0, 20.0, 40.0, 40.0])
    ramp = force_profile(load_config("task1-parallel", overrides=["force.profile=ramp", "force.end_n=10"]), 20.0)
    assert [float(ramp.sample(t)[0][1]) for t in (0.0, 10.0, 20.0, 25.0)] == pytest.approx([30.0, 20.0, 10.0, 10.0])
    assert force_profile(load_config("task1-parallel")) is None  # constant: the thesis's code path


@pytest.mark.parametrize("sets, message", [
    (["force.sequence=[[0.2, 20]]"], r"force.sequence\[0\] = \[0.2, 20.0\] starts its level change at -0.3 s, before the path starts"),
    (["force.sequence=[[5, 20], [5.2, 30]]"], r"before force.sequence\[0\] ends at 5 s"),
    (["force.sequence=[[5, 1]]"], r"force.sequence\[0\]: F = 1 N is invalid; valid: a force in \[5, 80\] N"),
])
def test_bad_force_sequences_are_one_line_errors(sets, message):
    with pytest.raises(ConfigError, match=message):
        load_config("task1-parallel", overrides=["force.profile=sequence", *sets])


def test_the_force_follows_a_sequence_in_closed_loop(tmp_path):
    """Parallel control (Table 4.2) on the thesis plate: 30 N, then 20 N from 8 s into the circle."""
    from compliant.analysis.log import read_log  # noqa: PLC0415 (test-local)
    from compliant.tasks.runner import run_experiment  # noqa: PLC0415 (test-local)

    cfg = load_config("task1-parallel", overrides=["force.profile=sequence", "force.sequence=[[8, 20]]",
                                                   "identification.enabled=false", "circle.radius_m=0.02"], seed=0)
    res = run_experiment(cfg, tmp_path / "run", progress=False)
    assert res.metrics["completed"]
    log = read_log(tmp_path / "run" / "log")
    t, ph = log["t"], log["phase"]
    t3 = t[ph == 3][0]
    before = (ph == 3) & (t > t3 + 3.0) & (t < t3 + 7.0)
    after = (ph == 3) & (t > t3 + 9.0)
    assert np.all(log["f_ref"][before][:, 1] == 30.0) and np.all(log["f_ref"][after][:, 1] == 20.0)
    assert abs(log["f_e"][before][:, 1].mean() - 30.0) < 1.5 and abs(log["f_e"][after][:, 1].mean() - 20.0) < 1.5


# ---------------------------------------------------------------------------- found in review: refused before anything is written
from compliant.tasks import runner, scenario_cell  # noqa: E402


def test_scenario_home_stands_off_the_surface_by_start_distance_with_the_impedance_preload():
    """The preload (force_n / K_y into the surface, Z3) moves the reference, not the home's stand-off."""
    cfg = load_config("ur5-cylinder-line", overrides=[
        "task.impedance_preload=true", "gains.parallel.k=[5500,1500,5750,4700,4500,5000]", "task.force_n=30"])
    q1, _ = setup.scenario_homes(cfg)
    r1, _ = setup.controller_robots(cfg)
    tip = r1.fkine(q1, "tip")[:3, 3]
    tr = scenario_cell.trajectory(cfg, setup.cell_config(cfg).geometry)
    assert tr.depth == pytest.approx(0.02)
    gap = float((tr.point_W(*tr.path.start_uv) - tip) @ tr.sample_frame(0.0).R[:, 1])
    assert gap == pytest.approx(cfg["task.start_distance_m"], abs=1e-6)


@pytest.mark.parametrize("sets, message", [
    # identification's three orientations need the tool axis horizontal at home
    (["workpiece.shape=sphere", "path.points_uv_m=[[0,0.05],[0,0.1]]"], "identification at robot 1's home"),
    # a held piece whose pad would ring at the physics step (sim.scene)
    (["workpiece.shape=sphere", "workpiece.radius_m=0.05", "robot2.arm=ur10", "robot2.base_xyz_m=[0,1.2,0]",
      "path.points_uv_m=[[0,0],[0,0.03]]"], "rings on its pad"),
    (["experiment.task=task2"], "robot2.arm = 'none'"),
    (["robot1.urdf=/nonexistent/arm.urdf"], "is read only with robot1.arm = 'urdf'"),
])
def test_a_scenario_the_run_would_refuse_is_refused_before_anything_is_written(capsys, tmp_path, monkeypatch, sets, message):
    def ran(*a, **k):
        raise AssertionError(f"the run started with {sets}")

    monkeypatch.setattr(runner, "run_experiment", ran)
    out = tmp_path / "run"
    code, err = _cli(capsys, "run", "ur5-cylinder-line", "--quiet", "--out", str(out), *[a for s in sets for a in ("--set", s)])
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.parametrize("sets", [["robot1.arm=ur5"], ["workpiece.shape=cylinder"], ["path.kind=line"]])
def test_scenario_keys_in_a_thesis_cell_are_refused_not_ignored(sets):
    with pytest.raises(ConfigError, match="applies to a scenario cell only; valid: experiment.cell = 'scenario'"):
        load_config("task2-parallel", overrides=sets)


def test_robot2_that_cannot_follow_the_swing_is_refused_before_anything_is_written(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "run_experiment", lambda *a, **k: pytest.fail("the run started"))
    out = tmp_path / "run"
    code, err = _cli(capsys, "run", "ur5-ur10-plate-swing", "--quiet", "--out", str(out),
                     "--set", "robot2.base_xyz_m=[0,1.96,0]", "--set", "robot2.amplitude_deg=6")
    assert code == 2 and "robot 2 cannot turn the work-piece" in err and err.count("\n") == 1, err
    assert not out.exists()


def test_a_moved_base_carries_its_meshes_in_its_own_frame():
    """Base meshes are given in the base frame B (the scene puts the base body at X_WB): moving the base moves nothing in B."""
    from compliant.model import robot_from_source  # noqa: PLC0415 (test-local)

    X = scenario_cell.pose((0.0, 1.2, 0.0), (0.0, 0.0, 90.0))
    at_origin = {i: V for i, V in enumerate(robot_from_source("ur10").visuals) if V[0] == 0}
    moved = {i: V for i, V in enumerate(robot_from_source("ur10", X_WB=X).visuals) if V[0] == 0}
    assert at_origin and all(np.allclose(at_origin[i][1], moved[i][1]) for i in at_origin)


def test_sensor_mount_and_robot2_rigid_tool_reach_the_models():
    cfg = load_config("ur5-ur10-plate-swing", overrides=["robot1.sensor_mount_deg=30", "robot2.tool_length_m=0.25",
                                                         "robot2.tool_mass_kg=3"])
    r1, r2 = setup.controller_robots(cfg)
    q = np.zeros(r1.n)
    R_FS = (np.linalg.inv(r1.fkine(q, "flange")) @ r1.fkine(q, "sensor"))[:3, :3]
    assert np.degrees(np.arctan2(R_FS[1, 0], R_FS[0, 0])) == pytest.approx(30.0)
    assert r2.tool.length(0.0) == 0.25 and r2.tool.mass == 3.0 and not r2.tool.spring
    default = setup.controller_robots(load_config("ur5-ur10-plate-swing"))[1].tool
    assert default.name == "gripper" and default.length(0.0) == 0.195  # the thesis's gripper, unchanged


@pytest.mark.parametrize("name, sets", [
    ("task1-parallel", ["circle.radius_m=0.02"]),  # the thesis cell: back along -y of W
    ("ur5-cylinder-line", ["path.points_uv_m=[[-0.02,0],[0.02,0]]"]),  # a scenario: back along the surface normal there
])
def test_the_retreat_backs_off_the_surface_and_ends_the_run(tmp_path, name, sets):
    from compliant.analysis.log import PHASE_CIRCLE, PHASE_RETREAT, read_log  # noqa: PLC0415 (test-local)
    from compliant.tasks.runner import run_experiment  # noqa: PLC0415 (test-local)

    cfg = load_config(name, overrides=[*sets, "identification.enabled=false", "task.retreat_m=0.03"], seed=0)
    res = run_experiment(cfg, tmp_path / "run", progress=False)
    assert res.metrics["completed"] and not res.metrics["safety_events"]
    log = read_log(tmp_path / "run" / "log")
    ph, p, f = log["phase"], log["p"], log["f_true"][:, :3]
    last_circle = np.flatnonzero(ph == PHASE_CIRCLE)[-1]
    axis = log["f_ref"][last_circle, :3] / np.linalg.norm(log["f_ref"][last_circle, :3])  # the force axis at the end
    back = float((p[last_circle] - p[-1]) @ axis)
    # measured here: 32.3 mm (thesis cell) and 27.2 mm (UR5): the motion law has not settled when the retreat ends
    assert np.any(ph == PHASE_RETREAT) and back == pytest.approx(0.03, abs=0.004)
    assert np.linalg.norm(f[-1]) < 0.5  # off the surface


def test_robot2_turns_about_the_axis_asked_for():
    from compliant.tasks.robot2 import PlateRotation  # noqa: PLC0415 (test-local)

    X0 = np.eye(4)
    X0[:3, 3] = (0.3, 0.1, 0.2)
    pivot = np.array([0.0, 0.0, -0.4])
    thesis = PlateRotation(X0, pivot, 0.05, 12.0, 2.0)
    about_x = PlateRotation(X0, pivot, 0.05, 12.0, 2.0, axis=(2.0, 0.0, 0.0))
    about_z = PlateRotation(X0, pivot, 0.05, 12.0, 2.0, axis=(0.0, 0.0, 1.0))
    for t in (0.7, 3.0, 8.2):
        for a, b in zip(thesis.sample(t), about_x.sample(t)):
            assert np.allclose(a, b, atol=1e-15)
        X, V, A = about_z.sample(t)
        assert np.allclose(V[3:5], 0.0) and X[2, 3] == pytest.approx(0.2)  # a turn about z keeps the height
        h = 1e-6  # the twist is the derivative of the pose
        Xp, Xm = about_z.sample(t + h)[0], about_z.sample(t - h)[0]
        assert np.allclose((Xp[:3, 3] - Xm[:3, 3]) / (2 * h), V[:3], atol=1e-6)
    with pytest.raises(ConfigError, match="robot2.swing_axis"):
        load_config("ur5-ur10-plate-swing", overrides=["robot2.swing_axis=[0,0,0]"])


def _duo(*sets):
    cfg = load_config("ur5-ur10-plate-swing", overrides=list(sets))
    cc = setup.cell_config(cfg)
    q1, q2 = setup.scenario_homes(cfg)
    return cfg, cc, setup.controller_robots(cfg)[1], q2


def test_robot2_follows_a_joint_path_through_its_rows():
    _, _, r2, q2 = _duo()
    rows = [[4.0, *np.degrees(q2 + 0.05)], [9.0, *np.degrees(q2 - 0.03)]]
    cfg, cc, r2, q2 = _duo("robot2.motion=joints", f"robot2.joint_path_deg={json.dumps(rows)}")
    traj = scenario_cell.robot2_motion(cfg, r2, cc.geometry, q2)
    assert np.allclose(traj.sample(0.0)[0], q2) and np.allclose(traj.sample(4.0)[0], q2 + 0.05)
    assert np.allclose(traj.sample(9.0)[0], q2 - 0.03) and np.allclose(traj.sample(9.0)[1], 0.0)
    fast = [[0.05, *np.degrees(q2 + 0.5)]]
    cfg, cc, r2, q2 = _duo("robot2.motion=joints", f"robot2.joint_path_deg={json.dumps(fast)}")
    with pytest.raises(ConfigError, match=r"robot2.joint_path_deg: joint \d would move at up to"):
        scenario_cell.robot2_motion(cfg, r2, cc.geometry, q2)


def test_robot2_moves_the_workpiece_through_a_pose_path():
    rows = [[6.0, 0.0, 0.0, 0.01, 0.0, 0.0, 2.0], [12.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
    cfg, cc, r2, q2 = _duo("robot2.motion=poses", f"robot2.pose_path={json.dumps(rows)}")
    traj = scenario_cell.robot2_motion(cfg, r2, cc.geometry, q2)
    X0 = r2.fkine(q2, "tip")
    X6 = r2.fkine(traj.sample(6.0)[0], "tip")
    X_WP = scenario_cell.X_WP(cfg)
    front = X_WP[:3, 3] + X_WP[:3, :3] @ scenario_cell.workpiece(cfg).front_point_P()
    R = scenario_cell.exp3(np.radians([0.0, 0.0, 2.0]))  # the grip turns with the piece about its front point, lifted 1 cm
    assert np.allclose(X6[:3, :3], R @ X0[:3, :3], atol=1e-6)
    assert np.allclose(X6[:3, 3], front + [0.0, 0.0, 0.01] + R @ (X0[:3, 3] - front), atol=1e-5)
    assert np.allclose(traj.sample(12.0)[0], q2, atol=1e-6)


def test_robot2_motions_other_than_the_swing_need_task2_and_increasing_times():
    with pytest.raises(ConfigError, match="moves the work-piece in task 2 only"):
        load_config("ur5-cylinder-line", overrides=["robot2.motion=poses"])
    with pytest.raises(ConfigError, match=r"robot2.pose_path\[1\] = .*t = 3 s is invalid; valid: after robot2.pose_path\[0\] at 5 s"):
        load_config("ur5-ur10-plate-swing", overrides=["robot2.motion=poses", "robot2.pose_path=[[5,0,0,0,0,0,0],[3,0,0,0,0,0,0]]"])
