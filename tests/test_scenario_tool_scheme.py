"""A scenario's rigid tool on robot 1 (robot1.tool = "rigid") and the impedance scheme (experiment.scheme = "impedance")."""

from __future__ import annotations

import numpy as np
import pytest

from compliant.app.cli import main
from compliant.errors import ConfigError
from compliant.sensors.ft import ToolGravityModel
from compliant.tasks import setup
from compliant.tasks.experiments import load_config

RIGID = "rx160-rigid-line"


@pytest.mark.parametrize("name, sets, message", [
    ("ur5-cylinder-line", ["robot1.tool_mass_kg=2"], "robot1.tool_mass_kg = 2.0 is read only with robot1.tool = 'rigid'"),
    ("ur5-cylinder-line", ["robot1.tool_length_m=0.25"], "robot1.tool_length_m = 0.25 is read only with robot1.tool = 'rigid'"),
    (RIGID, ["plant.tool_body_mass_scale=0.5"], "plant.tool_body_mass_scale = 0.5 is read only with robot1.tool = 'spring-ball'"),
    (RIGID, ["plant.tool_damping_nspm=0"], "plant.tool_damping_nspm = 0.0 is read only with robot1.tool = 'spring-ball'"),
    (RIGID, ["robot1.tool_length_m=0"], "robot1.tool_length_m = '0' is invalid; valid: a number in [0.05, 1] m"),
    (RIGID, ["robot1.tool_length_m=-0.2"], "robot1.tool_length_m = '-0.2' is invalid"),
    (RIGID, ["robot1.tool_mass_kg=0.5"], "robot1.tool_mass_kg = '0.5' is invalid; valid: a number in [1, 20] kg"),
    (RIGID, ["robot1.tool_length_m=0.05", "robot1.tool_tip_radius_m=0.03"], "valid: below 0.0167 m (half the tool's length"),
    (RIGID, ["robot1.tool_length_m=0.05", "robot1.tool_tip_radius_m=0.02"], "valid: below 0.0167 m (half the tool's length"),
    ("ur5-cylinder-line", ["experiment.scheme=impedance", "gains.impedance.k=[5500,0,5750,4700,4500,5000]"],
     "gains.impedance.k[1] = 0 is invalid with experiment.scheme = 'impedance'; valid: > 0 N/m"),
    ("task1-parallel", ["robot1.tool=rigid"], "robot1.tool = 'rigid' applies to a scenario cell only"),
    ("task2-hybrid", ["robot1.tool_length_m=0.3"], "robot1.tool_length_m = 0.3 applies to a scenario cell only"),
    ("task1-parallel", ["experiment.scheme=impedance"], "experiment.scheme = 'impedance' is offered in scenario cells only"),
    ("task1-parallel", ["gains.impedance.k=[1,1,1,1,1,1]"], "gains.impedance.k = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0) applies to a scenario cell only"),
    ("ur5-cylinder-line", ["experiment.scheme=task_pid"], "valid: one of 'hybrid', 'parallel', 'impedance'"),
    ("ur5-cylinder-line", ["experiment.scheme=impedance", "task.impedance_preload=true"], "does not apply to experiment.scheme = 'impedance'"),
])
def test_bad_tool_and_scheme_keys_are_one_line_errors(name, sets, message):
    with pytest.raises(ConfigError) as e:
        load_config(name, overrides=sets)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_the_cli_refuses_a_rigid_tool_key_with_the_spring_tool_with_status_2(capsys, tmp_path):
    out = tmp_path / "run"
    code = main(["run", "ur5-cylinder-line", "--quiet", "--out", str(out), "--set", "robot1.tool_length_m=0.3"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "robot1.tool = 'rigid'" in err and "Traceback" not in err
    assert not out.exists()


def test_the_rigid_tool_reaches_the_controllers_model_with_a_constant_length():
    r1, _ = setup.controller_robots(load_config(RIGID))
    tool = r1.tool
    assert tool.name == "rigid" and not tool.spring
    assert tool.length(0.0) == tool.length(15.0) == tool.length(100.0) == 0.2  # no d_e(f)
    assert r1.tool_length == 0.2
    ctl = setup.robot1_control(load_config(RIGID), r1)
    assert not ctl.contact.terms.spring_tool  # the kinematics keep the constant length (control.terms)
    default, _ = setup.controller_robots(load_config("ur5-cylinder-line"))
    assert default.tool.name == "spring-ball" and default.tool.spring  # the default stays the thesis's tool


def test_the_plant_mounts_the_rigid_tool_without_a_slide_joint_and_as_the_model_weighs_it():
    """The plant's tool (flange part on link 6 + the body on the gauges) is the controller's tool inertial, and the
    gauges carry what the F/T gravity compensation assumes (mass and centre of mass of `ToolGravityModel.from_tool`)."""
    import mujoco  # noqa: PLC0415 (test-local)

    cfg = load_config(RIGID)
    cell = setup.build_cell(cfg, 0)
    m = cell.model
    names = [m.joint(i).name for i in range(m.njnt)]
    assert "r1/spring" not in names and "r1/ball" in [m.geom(i).name for i in range(m.ngeom)]
    assert cell.forces.spring is None
    tool = cell.robot1.tool
    ft = m.body("r1/ft")
    assert m.body_subtreemass[ft.id] == pytest.approx(tool.mass - tool.sensor_mass, rel=1e-9)
    # at rest out of contact the transducer reads its bias plus the weight of what hangs on the gauges
    d = cell.data
    mujoco.mj_forward(m, d)
    X_WS = np.eye(4)
    X_WS[:3, :3] = d.site_xmat[m.site("r1/ft").id].reshape(3, 3)
    X_FS = np.linalg.inv(cell.robot1.fkine(cell.home_q1, "flange")) @ np.r_[np.c_[X_WS[:3, :3], d.site_xpos[m.site("r1/ft").id]], [[0, 0, 0, 1]]]
    model = ToolGravityModel.from_tool(tool, X_FS)
    assert np.allclose(cell.truth().F_S_S, model.wrench_S(X_WS[:3, :3]), atol=2e-3)
    tr = cell.truth()
    assert tr.deflection == 0.0 and tr.spring_force == 0.0 and tr.tool_length == 0.2
    for _ in range(3):  # the Python substeps run without a spring dof
        cell.write(cell.static_torque(1, cell.home_q1), cell.static_torque(2, cell.home_q2))
        cell.step()
    assert np.all(np.isfinite(cell.read().wrench))


def test_the_rigid_tool_presses_along_its_line_end_to_end(tmp_path):
    """The built-in rigid-tool scenario, shortened: completes without a trip, force error within its budget."""
    from compliant.tasks.runner import run_experiment  # noqa: PLC0415 (test-local)

    cfg = load_config(RIGID, overrides=["identification.enabled=false", "path.points_uv_m=[[0,0],[0.04,0]]",
                                        "task.settle_s=0.5"], seed=0)
    res = run_experiment(cfg, tmp_path / "run", progress=False)
    m = res.metrics
    assert m["completed"] and not m["safety_events"], m
    assert m["force_error_n"]["mean"] < 3.0 and m["position_error_mm"]["mean"] < 2.0, m


def test_impedance_presses_with_k_times_the_references_offset(tmp_path):
    """Eq. 3.9 at rest: K_y (x_d - x) = f_e along the force axis, the reference f_task / K_y into the surface.

    On an exact plant (no friction, nominal inertials): the UR5's joint friction holds the force
    off what the impedance asks by several newtons (measured, seed 0, this path: 6.3 N mean force
    error), a property of a law without force feedback, not of its equation. B_y = 200 N s/m:
    Z3's 15 rings against the spring tool (contact w_n ~ 95 rad/s, zeta 0.03)."""
    from compliant.analysis.log import PHASE_CIRCLE, read_log  # noqa: PLC0415 (test-local)
    from compliant.tasks.runner import run_experiment  # noqa: PLC0415 (test-local)

    cfg = load_config("ur5-cylinder-line", overrides=[
        "experiment.scheme=impedance", "identification.enabled=false", "path.points_uv_m=[[-0.03,0],[0.03,0]]",
        "path.peak_speed_mps=0.04", "task.settle_s=0.5", "gains.impedance.b=[24,200,26,16,16,17.5]",
        "plant.mass_spread=0", "plant.com_shift_m=0", "plant.friction_scale=0", "plant.friction_spread=0",
        "compensation.friction=false"], seed=0)
    res = run_experiment(cfg, tmp_path / "run", progress=False)
    assert res.metrics["completed"] and not res.metrics["safety_events"], res.metrics
    log = read_log(tmp_path / "run" / "log")
    t, ph = log["t"], log["phase"]
    win = (ph == PHASE_CIRCLE) & (t > t[ph == PHASE_CIRCLE][0] + 0.5)
    y = log["f_ref"][win][:, :3] / np.linalg.norm(log["f_ref"][win][:, :3], axis=1, keepdims=True)  # y_C(t)
    f = np.einsum("ij,ij->i", log["f_e"][win][:, :3], y)
    offset = np.einsum("ij,ij->i", log["p_ref"][win] - log["p"][win], y)
    K = cfg["gains.impedance.k"][1]
    assert f.mean() == pytest.approx(K * offset.mean(), rel=0.01)  # the law: f = K (x_d - x); measured 0.05 %
    assert f.mean() == pytest.approx(cfg["task.force_n"], abs=0.5)  # the offset is f_task / K_y (a rigid cylinder)
