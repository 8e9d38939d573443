"""The MuJoCo cell built from any serial arm (issue 16): URDF arms of 6 and 7 joints against their Pinocchio model.

The plant and the controller's model come from the same `Robot`; built from
a URDF (no DH table) the scene takes the Pinocchio model's joint placements
and axes. So the cell's joint-space mass matrix, bias forces and flange pose
must be Pinocchio's (with the tool and the armature) to round-off, for the
UR5 (6 joints) and the Panda (7 joints) of example-robot-data, with a rigid
tool and with the spring tool. The DH path of the thesis pair stays exactly
as it was (a digest of the compiled model).
"""

import hashlib

import mujoco
import numpy as np
import pytest

from compliant.bench.cell import erd_robots_dir, urdf_mesh_visuals
from compliant.errors import ConfigError
from compliant.model.friction import FrictionModel, FrictionParams
from compliant.model.robot import Robot
from compliant.model.rx160 import rx160, rx160l
from compliant.model.tools import gripper_tool, spring_ball_tool
from compliant.sim import Cell, CellConfig, build_scene
from compliant.sim import substeps as sub
from compliant.sim.workpiece import WorkpieceModel

ROBOTS = erd_robots_dir()
needs_erd = pytest.mark.skipif(ROBOTS is None, reason="example-robot-data is not installed")
needs_plant = pytest.mark.skipif(bool(sub.WHY_NOT), reason=sub.WHY_NOT or "compiled plant not built")

# ------------------------------------------------------------------ the DH path is unchanged
FIELDS = ("body_parentid", "body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_inertia",
          "jnt_type", "jnt_axis", "jnt_pos", "jnt_range", "jnt_stiffness", "jnt_solref", "dof_armature", "dof_damping",
          "dof_frictionloss", "dof_solref", "dof_solimp", "actuator_ctrlrange", "actuator_gear", "tendon_stiffness",
          "tendon_damping", "tendon_frictionloss", "tendon_lengthspring", "wrap_prm", "geom_type", "geom_size", "geom_pos",
          "geom_quat", "geom_contype", "geom_conaffinity", "pair_geom1", "pair_geom2", "pair_solref", "pair_friction",
          "site_pos", "site_quat", "opt.timestep", "opt.gravity")


def digest(m) -> str:
    """sha256 of the compiled model's physics arrays (as float64 bytes) and its names."""
    h = hashlib.sha256()
    for f in FIELDS:
        obj = m
        for part in f.split("."):
            obj = getattr(obj, part)
        h.update(f.encode())
        h.update(np.ascontiguousarray(np.asarray(obj, dtype=float)).tobytes())
    h.update(" ".join(m.names.decode().split("\x00")).encode())
    return h.hexdigest()[:16]


# Computed with `digest` above on the scene code before issue 16 (commit c3a3b87, the DH-only
# arm_spec and the plate-only _add_plate) with this MuJoCo (4.1.0) and NumPy: the thesis cell's
# compiled model must not change by a bit. Another MuJoCo may compile other bits: then re-derive
# these from that commit (and check the thesis runs) rather than edit them to pass.
DH_DIGESTS = {
    "held": ({}, "8f75f34684a15820"),
    "fixed": ({"plate": "fixed"}, "de7cd978b3c4d22f"),
    "fixed-no-robot2": ({"plate": "fixed", "robot2": False}, "7771b0095368813d"),
    "none-no-friction": ({"plate": "none", "robot2": False, "friction": False}, "ff15c45fb8ba1498"),
}


@pytest.mark.skipif(mujoco.__version__ != "4.1.0", reason="digests derived with MuJoCo 4.1.0")
@pytest.mark.parametrize("case", list(DH_DIGESTS))
def test_dh_cell_compiles_to_the_model_it_always_did(case):
    cfg, want = DH_DIGESTS[case]
    assert digest(build_scene(CellConfig(**cfg), rx160(), rx160l()).model) == want


def test_joint_path_builds_the_dh_arm_as_the_dh_path_does():
    """The same RX160 through the Pinocchio-placement path (its DH table hidden) gives the same bodies."""
    cfg = CellConfig(plate="none", robot2=False, balancer=False)
    a = build_scene(cfg, rx160()).model
    r = rx160()
    r.dh = None
    b = build_scene(cfg, r).model
    for f in ("body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_inertia", "jnt_axis",
              "jnt_range", "dof_armature", "dof_damping", "dof_frictionloss", "actuator_ctrlrange", "site_pos"):
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=0, atol=1e-12, err_msg=f)


# ------------------------------------------------------------------ URDF arms against Pinocchio
def _urdf(name: str, tmp_path) -> str:
    if name == "ur5":
        return str(ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf")
    # the Panda's two finger slides made fixed: a 7-joint arm whose hand and fingers ride on joint 7
    text = (ROBOTS / "panda_description" / "urdf" / "panda.urdf").read_text()
    text = text.replace('name="panda_finger_joint1" type="prismatic"', 'name="panda_finger_joint1" type="fixed"')
    text = text.replace('name="panda_finger_joint2" type="prismatic"', 'name="panda_finger_joint2" type="fixed"')
    text = text.replace('<mimic joint="panda_finger_joint1"/>', "")
    text = text.replace("package://example-robot-data/robots/", str(ROBOTS) + "/")
    p = tmp_path / "panda_arm.urdf"
    p.write_text(text)
    return str(p)


def _base():
    c, s = np.cos(0.4), np.sin(0.4)
    X = np.eye(4)
    X[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    X[:3, 3] = (0.3, -0.2, 0.1)
    return X


def urdf_robot(name: str, tmp_path, tool, meshes: bool = True) -> Robot:
    path = _urdf(name, tmp_path)
    r0 = Robot.from_urdf(path)
    arm = np.linspace(0.05, 0.4, r0.n)  # [kg m^2] reflected rotor inertia, so the armature is tested
    r = Robot.from_urdf(path, name=name, X_WB=_base(), tool=tool, armature=arm)
    if meshes:
        r.visuals = urdf_mesh_visuals(path, ROBOTS.parent.parent)
    return r


def _random_q(robot: Robot, rng) -> np.ndarray:
    lo, hi = robot.limits.lower, robot.limits.upper
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    return lo + (hi - lo) * rng.uniform(0.1, 0.9, robot.n)


def _dofs(m, n):
    return (np.array([m.joint(f"r1/j{i}").qposadr[0] for i in range(1, n + 1)]),
            np.array([m.joint(f"r1/j{i}").dofadr[0] for i in range(1, n + 1)]))


@needs_erd
@pytest.mark.parametrize("tool", ["rigid", "spring"])
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_urdf_arm_cell_has_the_pinocchio_dynamics_and_flange(name, tool, tmp_path):
    robot = urdf_robot(name, tmp_path, gripper_tool() if tool == "rigid" else spring_ball_tool())
    assert robot.n == (6 if name == "ur5" else 7)
    m = build_scene(CellConfig(plate="none", robot2=False, friction=False), robot).model
    assert m.nmesh == len(robot.visuals) > 0
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)  # meshes are visual only
    d = mujoco.MjData(m)
    qa, va = _dofs(m, robot.n)
    flange = m.site("r1/flange").id
    tip = m.site("r1/tip").id
    rng = np.random.default_rng(16)
    M = np.zeros((m.nv, m.nv))
    for k in range(4):
        q = _random_q(robot, rng)
        qd = np.zeros(robot.n) if k == 0 else rng.normal(0.0, 1.0, robot.n)
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[qa], d.qvel[va] = q, qd
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)  # MuJoCo 4: (m, d, dst)
        M_pin = robot.inertia(q)
        np.testing.assert_allclose(M[np.ix_(va, va)], M_pin, rtol=1e-8, atol=1e-8 * np.abs(M_pin).max())
        h_pin = robot.nle(q, qd)  # g(q) at k = 0, C qd + g after
        np.testing.assert_allclose(d.qfrc_bias[va], h_pin, rtol=1e-8, atol=1e-8 * np.abs(h_pin).max())
        for site, frame in ((flange, "flange"), (tip, "tip")):
            X = robot.fkine(q, frame)
            np.testing.assert_allclose(d.site_xpos[site], X[:3, 3], rtol=0, atol=1e-10)
            np.testing.assert_allclose(d.site_xmat[site].reshape(3, 3), X[:3, :3], rtol=0, atol=1e-10)


@needs_erd
def test_cell_runs_a_7_joint_arm_and_checks_its_sizes(tmp_path):
    robot = urdf_robot("panda", tmp_path, spring_ball_tool(), meshes=False)
    q0 = np.array([0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.7])
    cell = Cell(CellConfig(plate="none", robot2=False), robot1=robot, home_q1=q0)
    r = cell.reset()
    assert r.q1.shape == (7,) and cell.counters["tau1_saturated"].shape == (7,)
    np.testing.assert_allclose(r.q1, q0, atol=1e-4)  # encoder quantum
    with pytest.raises(Exception, match="tau1"):
        cell.write(np.zeros(6))
    cell.write(np.full(7, 1e4))  # far beyond the Panda's 87 / 12 N m
    assert np.all(cell.counters["tau1_saturated"] == 1)
    with pytest.raises(ConfigError, match="give home_q1"):
        Cell(CellConfig(plate="none", robot2=False), robot1=robot)
    with pytest.raises(ConfigError, match="outside"):
        Cell(CellConfig(plate="none", robot2=False), robot1=robot, home_q1=np.full(7, 3.0))


def _panda_friction(n: int) -> FrictionModel:
    c = np.linspace(1.0, 0.3, n)
    return FrictionModel(FrictionParams(coulomb=c, static=1.3 * c, stribeck_velocity=np.full(n, 0.03),
                                        stribeck_exponent=np.full(n, 1.5), viscous=0.5 * c))


def _pressing_panda(backend: str, tmp_path, cycles: int = 200):
    """A Panda with estimated friction pushes its spring ball into a fixed sphere while its wrist swings."""
    robot = urdf_robot("panda", tmp_path, spring_ball_tool(), meshes=False)
    robot.friction = _panda_friction(robot.n)
    q0 = np.array([0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.7])
    X_WE = robot.fkine(q0, "tip")
    X_WP = np.eye(4)
    X_WP[:3, :3] = X_WE[:3, :3] @ np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # y_P along the tool axis
    X_WP[:3, 3] = X_WE[:3, 3] + 0.096 * X_WE[:3, 2]  # the centre: the undeflected tip 4 mm inside the sphere
    cfg = CellConfig(plate="fixed", robot2=False, backend=backend,
                     workpiece=WorkpieceModel("sphere", radius_m=0.1, X_WP=X_WP))
    cell = Cell(cfg, robot1=robot, home_q1=q0, seed=3)
    out = []
    for k in range(cycles):
        q1 = cell.read().q1
        cell.write(cell.static_torque(1, q1) + 0.5 * np.sin(0.05 * k + np.arange(7)))
        r = cell.step()
        d = cell.data
        out.append(np.r_[d.qpos, d.qvel, d.qfrc_applied, d.sensordata, r.wrench, d.ncon, d.time])
    return np.array(out), cell


@needs_erd
@needs_plant
def test_compiled_substeps_give_the_python_loops_states_for_a_7_joint_arm(tmp_path):
    fast, cell = _pressing_panda("compiled", tmp_path)
    slow, ref = _pressing_panda("python", tmp_path)
    assert cell._substeps is not None and ref._substeps is None
    assert cell.forces.friction is not None and cell.forces.friction.K.shape[0] == 7
    assert fast[:, -2].max() > 0  # in contact
    assert all(np.array_equal(cell.counters[k], ref.counters[k]) for k in ref.counters)
    assert np.array_equal(fast, slow), np.abs(fast - slow).max()


@needs_erd
def test_two_7_joint_arms_hold_their_homes(tmp_path):
    """Robot 2 a Panda too: its joint hold (6 default gains spread over 7 joints) keeps it at home."""
    r1 = urdf_robot("panda", tmp_path, spring_ball_tool(), meshes=False)
    path = _urdf("panda", tmp_path)
    X_WB2 = np.eye(4)
    X_WB2[:3, 3] = (1.0, 0.0, 0.0)
    r2 = Robot.from_urdf(path, name="panda2", X_WB=X_WB2, tool=gripper_tool())
    q0 = np.array([0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.7])
    cell = Cell(CellConfig(plate="none"), robot1=r1, robot2=r2, home_q1=q0, home_q2=q0)
    assert cell.read().q2.shape == (7,) and cell.counters["tau2_saturated"].shape == (7,)
    cell.hold_robot2()
    hold1 = cell.joint_hold(1, q0)
    for _ in range(100):
        cell.write(hold1(cell.read().q1))
        cell.step()
    t = cell.truth()
    assert np.abs(t.q2 - q0).max() < 2e-3 and np.abs(t.q1 - q0).max() < 2e-3
    assert not cell.warnings()
