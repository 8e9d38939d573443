"""Work-pieces of the cell (issue 16): the thesis plate, a cylinder and a sphere, fixed or held on the soft pad.

Physics, at rest with gravity off (so only the contact loads the tool and
the pad): the force of the work-piece on robot 1's ball is along the
surface normal at the contact point; pressed along the normal it equals
the tool spring's force F(x) (the spring and the stiff contact are in
series); held by robot 2, the pad deflects along its normal by F / k_n,
k_n = E A / t of `PadModel`.
"""

import numpy as np
import pytest

from compliant.errors import ConfigError
from compliant.model.rx160 import rx160, rx160l
from compliant.sim import Cell, CellConfig, CellGeometry, build_scene
from compliant.sim.geometry import Q1_SEED, flange_target, home_q1, home_q2, solve_ik
from compliant.sim.workpiece import WorkpieceModel

R_TOOL_TO_P = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # R_EP: y_P along the tool axis z_E


def test_workpiece_model_checks_its_values():
    with pytest.raises(ConfigError, match="shape = 'cube'.*plate.*cylinder.*sphere"):
        WorkpieceModel("cube")
    with pytest.raises(ConfigError, match="radius_m = -0.1 is invalid"):
        WorkpieceModel("sphere", radius_m=-0.1)
    with pytest.raises(ConfigError, match="X_WP .* is invalid; valid: None or a .4, 4. rigid transform"):
        WorkpieceModel("sphere", X_WP=2 * np.eye(4))
    with pytest.raises(ConfigError, match="CellConfig.workpiece must be a WorkpieceModel"):
        CellConfig(workpiece="sphere")


def test_curved_inertials_and_frames():
    plate = CellGeometry().plate
    cyl = WorkpieceModel("cylinder", radius_m=0.12, length_m=0.4)
    b = cyl.body_from_back(plate)
    m = 200.0 * np.pi * 0.12**2 * 0.4
    assert b.mass == pytest.approx(m) and b.mass == pytest.approx(3.62, abs=0.01)
    np.testing.assert_allclose(b.com, [0.0, -0.12, 0.0])  # the axis, R in front of the back point (the pad)
    np.testing.assert_allclose(np.diag(b.I), [m * (3 * 0.0144 + 0.16) / 12] * 2 + [0.5 * m * 0.0144])
    sph = WorkpieceModel("sphere", radius_m=0.15)
    np.testing.assert_allclose(sph.body_from_back(plate).I, np.eye(3) * 0.4 * sph.mass_kg * 0.15**2)
    assert sph.back_y(plate) == 0.15 and WorkpieceModel().back_y(plate) == plate.thickness_m
    np.testing.assert_array_equal(sph.X_P_pad(plate)[:3, 3], [0.0, 0.15, 0.0])
    np.testing.assert_array_equal(cyl.front_point_P(), [0.0, -0.12, 0.0])
    # outward normals in W: a sphere's radial, a cylinder's radial and normal to its axis
    X = np.eye(4)
    X[:3, 3] = (1.0, 0.0, 0.0)  # P: the sphere's centre, the cylinder's axis point
    n = sph.normal_W(X, [1.1, 0.0, 0.0], plate)
    np.testing.assert_allclose(n, [1.0, 0.0, 0.0], atol=1e-15)
    n = cyl.normal_W(X, [1.0, -0.12, 0.3], plate)  # on the front line, 0.3 up the axis
    np.testing.assert_allclose(n, [0.0, -1.0, 0.0], atol=1e-15)


def test_a_plate_workpiece_builds_the_plate_cell():
    geom = CellGeometry()
    a = build_scene(CellConfig(plate="fixed"), rx160(), rx160l()).model
    b = build_scene(CellConfig(plate="fixed", workpiece=WorkpieceModel("plate", X_WP=geom.X_WP())), rx160(), rx160l()).model
    for f in ("body_pos", "body_quat", "body_ipos", "body_mass", "body_inertia", "geom_size", "geom_type", "site_pos"):
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f), err_msg=f)


def _hold_and_settle(cell, q1, periods: int):
    hold = cell.joint_hold(1, q1)
    for _ in range(periods):
        cell.write(hold(cell.read().q1))
        cell.step()
    return cell.truth()


def _ball_contact(cell):
    m, d = cell.model, cell.data
    gb, gp = m.geom("r1/ball").id, m.geom("plate").id
    hits = [d.contact[i] for i in range(d.ncon) if {int(d.contact[i].geom[0]), int(d.contact[i].geom[1])} == {gb, gp}]
    assert len(hits) == 1
    c = hits[0]
    n_from_ball = c.frame[:3] if int(c.geom[0]) == gb else -c.frame[:3]  # MuJoCo's normal: geom[0] to geom[1]
    return np.array(c.pos), -n_from_ball  # outward normal of the work-piece


def _fixed_cell(shape: str, offset_P=(0.0, 0.0, 0.0), depth=0.005):
    """Robot 1 (RX160, spring tool) at its home, the work-piece fixed with its front point `depth` inside the tip.

    offset_P moves the piece in P from there; P is the centre (axis point), R = 0.1 m behind the front point.
    """
    geom = CellGeometry()
    q1 = home_q1(geom, rx160())
    X_WE = rx160().fkine(q1, "tip")
    X_WP = np.eye(4)
    X_WP[:3, :3] = X_WE[:3, :3] @ R_TOOL_TO_P
    X_WP[:3, 3] = X_WE[:3, 3] - depth * X_WE[:3, 2] + X_WP[:3, :3] @ (np.array([0.0, 0.1, 0.0]) + offset_P)
    wp = WorkpieceModel(shape, radius_m=0.1, length_m=0.3, X_WP=X_WP)
    cfg = CellConfig(plate="fixed", robot2=False, gravity=False, workpiece=wp)
    return Cell(cfg, home_q1=q1), wp, X_WP


@pytest.mark.parametrize("shape", ["cylinder", "sphere"])
def test_ball_pressed_along_the_normal_feels_the_spring_force_along_the_normal(shape):
    cell, wp, X_WP = _fixed_cell(shape)
    t = _hold_and_settle(cell, cell.home_q1, 500)
    assert t.in_contact and t.deflection > 0.003  # most of the 5 mm goes into the spring
    p, n = _ball_contact(cell)
    n_model = wp.normal_W(X_WP, p, cell.config.geometry.plate)
    np.testing.assert_allclose(n, n_model, atol=1e-9)
    # at the front point, -y_P, to what robot 1's joint hold yields sideways under the load (0.4 mrad measured)
    np.testing.assert_allclose(n, -X_WP[:3, 1], atol=1e-3)
    f = t.contact_force_W
    # static: the spring pushes through the contact, along the tool axis (the slide carries the rest)
    assert -f @ t.X_WE[:3, 2] == pytest.approx(t.spring_force, rel=1e-4)
    # the hold's yield tilts the tool about 1 mrad off the normal: friction carries that little tangential part
    assert np.linalg.norm(f - (f @ n) * n) < 3e-3 * np.linalg.norm(f)
    assert f @ n == pytest.approx(t.spring_force, rel=1e-4)
    np.testing.assert_allclose(cell.plate_pose(), X_WP, atol=1e-12)  # a fixed piece stays at its pose


@pytest.mark.parametrize("shape, offset", [("sphere", (0.03, 0.0, 0.02)), ("cylinder", (0.03, 0.0, 0.05))])
def test_off_centre_contact_normal_is_the_surface_normal_there(shape, offset):
    cell, wp, X_WP = _fixed_cell(shape, offset_P=offset, depth=0.008)
    t = _hold_and_settle(cell, cell.home_q1, 300)
    assert t.in_contact
    p, n = _ball_contact(cell)
    n_model = wp.normal_W(X_WP, p, cell.config.geometry.plate)
    np.testing.assert_allclose(n, n_model, atol=1e-9)
    tilt = np.degrees(np.arccos(np.clip(-n @ X_WP[:3, 1], -1, 1)))
    assert tilt > 10.0  # the normal is not the tool axis: the surface's own
    if shape == "cylinder":
        assert abs(n @ X_WP[:3, 2]) < 1e-9  # normal to the axis, whatever the offset along it
    assert t.contact_force_W @ n > 0  # the piece pushes the ball out


@pytest.mark.parametrize("shape", ["cylinder", "sphere"])
def test_held_curved_piece_deflects_its_pad_by_force_over_stiffness(shape):
    geom = CellGeometry()
    wp = WorkpieceModel(shape, radius_m=0.08, length_m=0.3, density_kgpm3=1400.0)  # [est] solid POM: 3.0 / 8.4 kg
    depth = 0.005
    # at rest (no pad deflection; gravity off): the pad where the plate's is, the piece in front of it
    X_WP = geom.X_WP() @ geom.X_P_pad() @ np.linalg.inv(wp.X_P_pad(geom.plate))
    X_W_front = X_WP.copy()
    X_W_front[:3, 3] = X_WP[:3, :3] @ wp.front_point_P() + X_WP[:3, 3]
    X_WE = np.eye(4)
    X_WE[:3, :3] = X_W_front[:3, :3] @ R_TOOL_TO_P.T
    X_WE[:3, 3] = X_W_front[:3, 3] + depth * X_W_front[:3, 1]
    r1 = rx160()
    q1 = solve_ik(r1, flange_target(r1, X_WE), Q1_SEED)
    cell = Cell(CellConfig(plate="held", gravity=False, workpiece=wp), home_q1=q1)
    np.testing.assert_allclose(cell.plate_pose(), X_WP, atol=1e-6)
    cell.hold_robot2()
    t = _hold_and_settle(cell, q1, 500)
    assert t.in_contact and t.deflection > 0.002
    p, n = _ball_contact(cell)
    np.testing.assert_allclose(n, wp.normal_W(t.X_WP, p, geom.plate), atol=1e-9)
    F_piece = -t.contact_force_W  # the ball's force on the piece
    y_P = t.X_WP[:3, 1]
    k_n = geom.pad.stiffness()[1]
    m, d = cell.model, cell.data
    y_pad = d.qpos[m.joint("plate_y").qposadr[0]]
    assert F_piece @ y_P > 20.0
    assert y_pad == pytest.approx(F_piece @ y_P / k_n, rel=2e-3)
    assert not cell.warnings()


def test_a_held_piece_too_light_for_the_timestep_is_refused():
    light = WorkpieceModel("sphere", radius_m=0.06)  # 0.18 kg: its pad modes near 1400 rad/s
    with pytest.raises(ConfigError, match="rings on its pad at up to .* rad/s, too fast for timestep_s = 0.001"):
        build_scene(CellConfig(workpiece=light), rx160(), rx160l())
    build_scene(CellConfig(timestep_s=0.0002, control_period_s=0.004, workpiece=light), rx160(), rx160l())


def test_given_homes_carry_the_held_plate_as_the_layout_homes_do():
    geom = CellGeometry()
    ref = Cell(CellConfig())
    cell = Cell(CellConfig(), home_q1=home_q1(geom, rx160()), home_q2=home_q2(geom, rx160l()))
    a, b = ref.plate_load_F(), cell.plate_load_F()
    assert a.mass == b.mass
    np.testing.assert_allclose(b.com, a.com, atol=1e-7)  # the IK's residual (1e-8 tolerance) apart
    np.testing.assert_allclose(b.I, a.I, atol=1e-7)
    np.testing.assert_array_equal(cell.home_q2, ref.home_q2)


@pytest.mark.parametrize("shape", ["cylinder", "sphere"])
def test_default_fixed_piece_puts_its_front_point_at_the_work_point(shape):
    wp = WorkpieceModel(shape)
    cell = Cell(CellConfig(plate="fixed", robot2=False, workpiece=wp))  # the layout's home, 3 cm standoff
    X = cell.plate_pose()
    geom = cell.config.geometry
    np.testing.assert_allclose(X[:3, :3] @ wp.front_point_P() + X[:3, 3], geom.p_work, atol=1e-12)
    np.testing.assert_allclose(X[:3, :3], geom.X_WP()[:3, :3], atol=1e-12)
    assert not cell.truth().in_contact
