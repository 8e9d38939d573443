"""Robots from a URDF (any serial arm) or from example-robot-data by name: the model is the URDF's.

The re-expressed model (last joint frame = tip link frame, base link at X_WB,
side joints locked) is held equal to Pinocchio's full URDF model: FK of the tip
link, M(q) and g(q) at random q; the Jacobian against finite differences of FK.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from compliant.errors import ConfigError
from compliant.model import (
    EXAMPLE_ROBOTS,
    NOMINAL_FRICTION,
    estimated_friction,
    example_robot_urdf,
    parameter_summary,
    perturbed,
    robot_from_source,
    robot_from_urdf,
    rx160,
    spring_ball_tool,
)
from compliant.model.rx160 import limits as rx160_limits
from compliant.spatial import log3
from example_robots import needs_example_robots

NATIVE_JOINTS = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
                 "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


def _X(rpy=(0.3, -0.2, 1.1), xyz=(0.4, -0.7, 0.25)):
    X = np.eye(4)
    X[:3, :3] = pin.rpy.rpyToMatrix(np.array(rpy, float))
    X[:3, 3] = xyz
    return X


@pytest.fixture(scope="module")
def ur5():
    return robot_from_source("ur5")


@pytest.fixture(scope="module")
def panda():
    return robot_from_source("panda")


# ------------------------------------------------------------------ a small URDF writer for the error cases
_INERTIAL = ('<inertial><mass value="{m}"/><origin xyz="0.01 0.02 0.05" rpy="0 0 0"/>'
             '<inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0.002" izz="0.01"/></inertial>')
_AXES = ("0 0 1", "0 1 0", "0 1 0", "0 0 1", "0 1 0", "0 0 1", "0 1 0", "1 0 0")


def _link(name, m=1.0):
    return f'<link name="{name}">{_INERTIAL.format(m=m)}</link>'


def _joint(name, parent, child, kind="revolute", xyz="0 0 0.2", rpy="0 0 0", axis="0 0 1",
           limit='<limit lower="-2.5" upper="2.5" effort="50" velocity="2"/>'):
    ax = f'<axis xyz="{axis}"/>' if kind not in ("fixed", "floating") else ""
    lim = limit if kind in ("revolute", "prismatic") else '<limit effort="40" velocity="3"/>' if kind == "continuous" else ""
    return (f'<joint name="{name}" type="{kind}"><origin xyz="{xyz}" rpy="{rpy}"/><parent link="{parent}"/>'
            f'<child link="{child}"/>{ax}{lim}</joint>')


def chain_urdf(n=6, kinds=None, extra="", tip_xyz=None, tip_rpy="0.4 0 0"):
    """n joints base -> l1 .. ln, then a fixed 'flange' link 0.1 m out on ln's axis (or at tip_xyz)."""
    if tip_xyz is None:
        tip_xyz = " ".join(str(0.1 * float(c)) for c in _AXES[(n - 1) % 8].split())
    kinds = kinds or ["revolute"] * n
    parts = ['<?xml version="1.0"?><robot name="arm">', _link("base", 5.0)]
    for i in range(1, n + 1):
        parts.append(_link(f"l{i}", 3.0 - 0.3 * i))
        parts.append(_joint(f"j{i}", "base" if i == 1 else f"l{i - 1}", f"l{i}", kinds[i - 1],
                            xyz=f"0.05 {0.02 * i} 0.2", rpy=f"0 {0.3 * (i % 2)} 0.1", axis=_AXES[(i - 1) % 8]))
    parts.append(_link("flange", 0.2))
    # on the last joint's axis (axis of joint n in l_n's frame), rotated: the re-expression is not trivial
    parts.append(_joint("flange_fix", f"l{n}", "flange", "fixed", xyz=tip_xyz, rpy=tip_rpy))
    parts.append(extra)
    parts.append("</robot>")
    return "\n".join(parts)


def _write(tmp_path, text, name="arm.urdf") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# ------------------------------------------------------------------ example-robot-data
@needs_example_robots
def test_ur5_and_panda_load_as_6_and_7_joint_arms(ur5, panda):
    assert (ur5.n, panda.n) == (6, 7)
    for r in (ur5, panda):
        assert r.dh is None and len(r.links) == r.n
        assert {r.model.joints[j].shortname() for j in range(1, r.n + 1)} <= NATIVE_JOINTS
        assert r.friction is not None and r.friction.params.coupling56 == 0.0
        assert np.all(r.limits.tau_max > 0) and np.all(r.limits.v_max > 0)
        # meshes MuJoCo can read, each an existing file, every joint carrying one
        assert r.visuals and all(Path(v[2]).is_file() and v[2].lower().endswith((".stl", ".obj")) for v in r.visuals)
        assert {v[0] for v in r.visuals} == set(range(r.n + 1))
        assert all(v[1].shape == (4, 4) and v[3].shape == (3,) for v in r.visuals)
    # the URDFs' own limits: the Panda's joint 4 range, the UR5's wrist torques
    np.testing.assert_allclose(panda.limits.upper[3], -0.0698)
    np.testing.assert_allclose(ur5.limits.tau_max, [150, 150, 150, 28, 28, 28])
    assert rx160().visuals == ()


@needs_example_robots
def test_example_robot_files_are_in_the_package():
    for name, (rel, base, tip) in EXAMPLE_ROBOTS.items():
        p = example_robot_urdf(name)
        assert p.is_file() and p.as_posix().endswith(rel)
        text = p.read_text()
        assert f'link name="{base}"' in text and f'link name="{tip}"' in text


def _full(name):
    path = example_robot_urdf(name)
    full = pin.buildModelFromUrdf(str(path))
    return full, full.createData()


def _check_equal_to_full(robot, full, fdata, base, tip, X_WB, chain_q, rng, k=5):
    """FK of the tip link, M and g of the robot equal those of the full URDF model (side joints at their lock)."""
    fb, ft = full.getFrameId(base), full.getFrameId(tip)
    R_WB = X_WB[:3, :3]
    g_full = full.gravity.linear.copy()
    for _ in range(k):
        q = rng.uniform(np.maximum(robot.limits.lower, -np.pi), np.minimum(robot.limits.upper, np.pi))
        qf = chain_q(q)
        pin.framesForwardKinematics(full, fdata, qf)
        X_BT = (fdata.oMf[fb].inverse() * fdata.oMf[ft]).homogeneous
        np.testing.assert_allclose(robot.fkine(q, "flange"), X_WB @ X_BT, atol=1e-10)
        M = pin.crba(full, fdata, qf)
        M = np.triu(M) + np.triu(M, 1).T
        idx = [full.idx_vs[full.getJointId(robot.model.names[j])] for j in range(1, robot.n + 1)]
        np.testing.assert_allclose(robot.inertia(q), M[np.ix_(idx, idx)], atol=1e-10)
        # gravity is -9.81 z in W; the base is rotated by R_WB, so the full model sees R_WB^T g
        full.gravity.linear = R_WB.T @ robot.model.gravity.linear
        try:
            g = pin.computeGeneralizedGravity(full, fdata, qf)[idx]
        finally:
            full.gravity.linear = g_full
        np.testing.assert_allclose(robot.gravload(q), g, atol=1e-10)


@needs_example_robots
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_re_expressed_model_equals_the_urdf_model(name):
    X_WB = _X()
    robot = robot_from_source(name, X_WB=X_WB, visuals=False)
    full, fdata = _full(name)
    _, base, tip = EXAMPLE_ROBOTS[name]

    def chain_q(q):
        qf = pin.neutral(full)  # the Panda's fingers at 0, as locked
        qf[: robot.n] = q
        return qf

    _check_equal_to_full(robot, full, fdata, base, tip, X_WB, chain_q, np.random.default_rng(3))
    np.testing.assert_allclose(robot.fkine(np.zeros(robot.n), "base"), X_WB)


@needs_example_robots
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_tip_jacobian_is_the_derivative_of_fk(name):
    robot = robot_from_source(name, tool=spring_ball_tool(), visuals=False)
    rng = np.random.default_rng(5)
    h = 1e-6
    for _ in range(3):
        q = rng.uniform(np.maximum(robot.limits.lower, -np.pi) + h, np.minimum(robot.limits.upper, np.pi) - h)
        J = robot.jacob0(q)
        X = robot.fkine(q)
        Jfd = np.empty_like(J)
        for i in range(robot.n):
            dq = np.zeros(robot.n)
            dq[i] = h
            Xp, Xm = robot.fkine(q + dq), robot.fkine(q - dq)
            Jfd[:3, i] = (Xp[:3, 3] - Xm[:3, 3]) / (2 * h)
            Jfd[3:, i] = (log3(Xp[:3, :3] @ X[:3, :3].T) - log3(Xm[:3, :3] @ X[:3, :3].T)) / (2 * h)
        np.testing.assert_allclose(J, Jfd, atol=1e-7)
    # the tool hangs along the tip link's z: the tip is tool-length out along the flange z axis
    Xf, Xe = robot.fkine(q, "flange"), robot.fkine(q, "tip")
    np.testing.assert_allclose(Xe[:3, 3], Xf[:3, 3] + robot.tool_length * Xf[:3, 2], atol=1e-12)


@needs_example_robots
def test_visuals_follow_the_re_expressed_frames(panda):
    """A mesh placed on joint j moves as the full model's link: world pose equal at random q."""
    path = example_robot_urdf("panda")
    full = pin.buildModelFromUrdf(str(path))
    geom = pin.buildGeomFromUrdf(full, str(path), pin.GeometryType.COLLISION, package_dirs=[str(path.parents[4])])
    fdata, gdata = full.createData(), pin.GeometryData(geom)
    q = np.array([0.3, -0.4, 0.2, -1.9, 0.5, 1.7, -0.6])
    qf = pin.neutral(full)
    qf[:7] = q
    pin.updateGeometryPlacements(full, fdata, geom, gdata, qf)
    pin.forwardKinematics(panda.model, panda.data, q)
    want = {Path(g.meshPath).name: gdata.oMg[i].homogeneous for i, g in enumerate(geom.geometryObjects)}
    for j, X_JG, mesh, _ in panda.visuals:
        X_WJ = np.eye(4) if j == 0 else panda.data.oMi[j].homogeneous
        np.testing.assert_allclose(X_WJ @ X_JG, want[Path(mesh).name], atol=1e-10)


# ------------------------------------------------------------------ a URDF of your own
def test_own_urdf_with_locked_side_joints_and_a_continuous_joint(tmp_path):
    """A rail above the base and a finger below the tip are locked; a continuous joint is a revolute one."""
    extra = "\n".join([
        _link("rail_base", 1.0),
        _joint("rail", "rail_base", "base", "prismatic", xyz="0.1 0 0", axis="1 0 0",
               limit='<limit lower="0.2" upper="0.8" effort="100" velocity="1"/>'),  # locked mid-range: 0.5
        _link("finger", 0.3),
        _joint("finger_j", "flange", "finger", "prismatic", xyz="0 0.02 0.03", axis="0 1 0",
               limit='<limit lower="0" upper="0.04" effort="10" velocity="0.1"/>'),  # locked at 0
    ])
    kinds = ["revolute", "revolute", "continuous", "revolute", "revolute", "revolute"]
    path = _write(tmp_path, chain_urdf(6, kinds=kinds, extra=extra))
    X_WB = _X()
    robot = robot_from_urdf(path, "base", "flange", X_WB=X_WB, visuals=False)
    assert robot.n == 6 and robot.model.joints[3].shortname() == "JointModelRY"
    np.testing.assert_allclose([robot.limits.lower[2], robot.limits.upper[2]], [-2 * np.pi, 2 * np.pi])
    full = pin.buildModelFromUrdf(str(path))
    fdata = full.createData()

    def chain_q(q):
        qf = pin.neutral(full)
        qf[full.idx_qs[full.getJointId("rail")]] = 0.5
        for j in range(1, 7):
            jf = full.getJointId(f"j{j}")
            if full.nqs[jf] == 2:
                qf[full.idx_qs[jf]: full.idx_qs[jf] + 2] = np.cos(q[j - 1]), np.sin(q[j - 1])
            else:
                qf[full.idx_qs[jf]] = q[j - 1]
        return qf

    _check_equal_to_full(robot, full, fdata, "base", "flange", X_WB, chain_q, np.random.default_rng(8))


@pytest.mark.parametrize("n", [6, 7])
def test_own_urdf_6_and_7_joints(tmp_path, n):
    robot = robot_from_urdf(_write(tmp_path, chain_urdf(n)), "base", "flange", visuals=False)
    assert robot.n == n and robot.name == "arm"
    # the tip link frame was rotated off the last joint frame: the last joint is re-expressed, not aligned
    assert robot.model.joints[n].shortname() == "JointModelRevoluteUnaligned"


@pytest.mark.parametrize(
    "n, kinds, match",
    [
        (5, None, r"arm\.urdf: the chain from 'base' to 'flange' has 5 joints; the task-space laws need 6 or 7"),
        (8, None, r"has 8 joints; the task-space laws need 6 or 7"),
        (6, ["revolute", "revolute", "floating", "revolute", "revolute", "revolute"],
         r"joint 'j3' on the chain from 'base' to 'flange' is a JointModelFreeFlyer; valid: 1-DoF revolute"),
        (6, ["revolute", "planar", "revolute", "revolute", "revolute", "revolute"], r"joint 'j2' .* JointModelPlanar"),
    ],
)
def test_chain_errors(tmp_path, n, kinds, match):
    path = _write(tmp_path, chain_urdf(n, kinds=kinds))
    with pytest.raises(ConfigError, match=match) as e:
        robot_from_urdf(path, "base", "flange", visuals=False)
    assert "\n" not in str(e.value)


def test_tip_not_below_the_base(tmp_path):
    """A tree: 'side' hangs off l2 on a joint of its own; from base 'side' the tip 'flange' is not below."""
    extra = _link("side", 0.5) + _joint("side_j", "l2", "side", axis="1 0 0")
    path = _write(tmp_path, chain_urdf(6, extra=extra))
    with pytest.raises(ConfigError, match=r"not a serial chain from base 'side' to tip 'flange'"):
        robot_from_urdf(path, "side", "flange", visuals=False)
    with pytest.raises(ConfigError, match=r"not a serial chain from base 'flange' to tip 'base'"):
        robot_from_urdf(path, "flange", "base", visuals=False)


@pytest.mark.parametrize("tip", [None, ""])
def test_tip_link_must_be_named(tmp_path, tip):
    path = _write(tmp_path, chain_urdf(6))
    with pytest.raises(ConfigError, match=r"a URDF arm needs its tip link named \(tip_link = \.\.\.\)"):
        robot_from_urdf(path, "base", tip, visuals=False)
    with pytest.raises(ConfigError, match=r"needs the URDF file"):
        robot_from_source("urdf", tip_link="flange")


def test_unknown_links_and_unreadable_files(tmp_path):
    path = _write(tmp_path, chain_urdf(6))
    with pytest.raises(ConfigError, match=r"tip link 'hand' is not in arm\.urdf; its links: base, l1, l2"):
        robot_from_urdf(path, "base", "hand", visuals=False)
    with pytest.raises(ConfigError, match=r"base link 'bse' is not in arm\.urdf"):
        robot_from_urdf(path, "bse", "flange", visuals=False)
    with pytest.raises(ConfigError, match=r"cannot read URDF .*nope\.urdf.*: no such file"):
        robot_from_urdf(tmp_path / "nope.urdf", "base", "flange")
    bad = _write(tmp_path, "<robot name='x'><link name='a'></robot", "bad.urdf")
    with pytest.raises(ConfigError, match=r"cannot read URDF .*bad\.urdf") as e:
        robot_from_urdf(bad, "a", "a")
    assert "\n" not in str(e.value)


def test_tip_off_the_last_axis_and_missing_limits(tmp_path):
    path = _write(tmp_path, chain_urdf(6, tip_xyz="0.03 0 0.1"))  # joint 6 turns about z: 30 mm off
    with pytest.raises(ConfigError, match=r"tip link 'flange' lies 30 mm off the axis of the last joint 'j6'"):
        robot_from_urdf(path, "base", "flange", visuals=False)
    text = chain_urdf(6).replace('effort="50"', 'effort="0"', 1)
    with pytest.raises(ConfigError, match=r"joint 'j1' has no effort limit"):
        robot_from_urdf(_write(tmp_path, text, "noeffort.urdf"), "base", "flange", visuals=False)


def test_missing_extra_and_unknown_names(monkeypatch):
    with pytest.raises(ConfigError, match=r"unknown robot source 'kuka'; valid: rx160, rx160l, urdf, panda, ur10"):
        robot_from_source("kuka")
    with pytest.raises(ConfigError, match=r"unknown example robot 'ur7'; valid: panda, ur10, ur3, ur5"):
        example_robot_urdf("ur7")

    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "distribution", missing)
    with pytest.raises(ConfigError) as e:
        robot_from_source("ur5")
    assert str(e.value) == "robot 'ur5' needs the example-robot-data package: pip install 'compliant[robots]'"


def test_built_ins_are_the_thesis_arms():
    a, b = robot_from_source("rx160"), rx160()
    q = np.deg2rad([10, 20, 80, 0, 60, 0])
    assert a.name == b.name and a.dh == b.dh
    assert np.array_equal(a.fkine(q), b.fkine(q)) and np.array_equal(a.inertia(q), b.inertia(q))


# ------------------------------------------------------------------ friction [est]
def test_estimated_friction_is_the_rx160s_per_newton_metre():
    ref = rx160_limits().tau_max
    p = estimated_friction(ref)  # the RX160's own limits give back its nominal friction
    np.testing.assert_allclose(p.coulomb, NOMINAL_FRICTION.coulomb, rtol=1e-12)
    np.testing.assert_allclose(p.viscous, NOMINAL_FRICTION.viscous, rtol=1e-12)
    assert p.coupling56 == 0.0
    p7 = estimated_friction(np.full(7, 100.0))  # ends of a 7-joint chain: RX160 joints 1 and 6
    np.testing.assert_allclose(p7.coulomb[[0, 6]], 100.0 * NOMINAL_FRICTION.coulomb[[0, 5]] / ref[[0, 5]])
    assert np.all(p7.static >= p7.coulomb)


# ------------------------------------------------------------------ perturbed plant
@needs_example_robots
def test_perturbed_urdf_robot(ur5):
    same = perturbed(ur5)
    q = np.array([0.3, -1.2, 1.5, -0.8, 1.4, 0.2])
    np.testing.assert_allclose(same.inertia(q), ur5.inertia(q), atol=1e-12)
    np.testing.assert_allclose(same.gravload(q), ur5.gravload(q), atol=1e-12)
    np.testing.assert_array_equal(same.fkine(q), ur5.fkine(q))
    assert same.visuals is ur5.visuals and same.limits is ur5.limits

    kw = dict(mass_spread=0.1, com_shift_m=0.01, friction_spread=0.2, seed=11)
    a, rep = perturbed(ur5, return_report=True, **kw)
    b = perturbed(ur5, **kw)
    c = perturbed(ur5, **{**kw, "seed": 12})
    m0 = np.array([L.mass for L in ur5.links])
    ma = np.array([L.mass for L in a.links])
    ratio = ma / m0
    assert np.all(np.abs(ratio - 1.0) <= 0.1) and np.ptp(ratio) > 0.02
    np.testing.assert_allclose(ratio, rep.mass_factor)
    shift = np.array([La.com - L0.com for La, L0 in zip(a.links, ur5.links)])
    np.testing.assert_allclose(np.linalg.norm(shift, axis=1), 0.01)
    np.testing.assert_array_equal(a.inertia(q), b.inertia(q))  # reproducible by seed
    assert not np.allclose(a.inertia(q), c.inertia(q))
    assert not np.allclose(a.gravload(q), ur5.gravload(q))
    np.testing.assert_array_equal(a.fkine(q), ur5.fkine(q))  # kinematics kept
    np.testing.assert_allclose(a.friction.params.coulomb, ur5.friction.params.coulomb * rep.friction_factor)
    summary = parameter_summary(ur5)  # logs say where a URDF arm's numbers come from
    assert summary["links_source"].startswith("the URDF's") and "[est]" in summary["friction"]["source"]


@needs_example_robots
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_compiled_twin_takes_the_urdf_arms(name):
    """The re-expressed joints (RY, RZ, unaligned) are ones the compiled cycle holds: same terms as Python."""
    from compliant.control import native
    from compliant.control.terms import ModelTerms

    if native.WHY_NOT:
        pytest.skip(native.WHY_NOT)
    ra, rb = (robot_from_source(name, tool=spring_ball_tool(), visuals=False) for _ in range(2))
    A, B = ModelTerms(ra, spring_tool=False), native.NativeModelTerms(rb, spring_tool=False)
    rng = np.random.default_rng(4)
    for _ in range(3):
        q, qd, f_e = rng.uniform(-1, 1, ra.n), rng.normal(size=ra.n), rng.normal(size=6)
        A.update(q, qd, f_e)
        B.update(q, qd, f_e)
        np.testing.assert_allclose(np.triu(B.M), np.triu(A.M), atol=1e-12)
        for k in ("h", "g", "J", "Jdqd", "p", "R"):
            np.testing.assert_allclose(getattr(B, k), getattr(A, k), atol=1e-11)
