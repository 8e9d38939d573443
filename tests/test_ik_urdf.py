"""Closed-form IK for a URDF arm with a spherical wrist: the DH table read off its joint axes (model.dh_axes)
serves the DH solver; arms without that shape (the UR arms, a forearm offset, 7 joints) keep the numeric IK."""

from __future__ import annotations

import numpy as np
import pytest

from compliant.errors import ConfigError
from compliant.model import ik, reach_check, robot_from_source, robot_from_urdf, rx160, spring_ball_tool
from compliant.model.dh import DHRow, dh_transform
from compliant.model.kinematics import singularities
from compliant.model.rx160 import dh_table, limits
from compliant.model.urdf import rx160_urdf
from compliant.spatial import euler_to_rot
from example_robots import needs_example_robots

TOL = 1e-9


def _rpy(R):
    """URDF rpy (fixed x, y, z) of R = Rz(y) Ry(p) Rx(r)."""
    return np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(np.clip(R[2, 0], -1, 1)), np.arctan2(R[1, 0], R[0, 0])


def dh_urdf(rows, rng, flip=(), lim=None) -> str:
    """URDF of a 6R arm with DH table `rows`, each link frame turned by a random rotation (so no joint axis is a
    coordinate axis of its frame), the joints in `flip` turning the other way (their axes negated)."""
    lim = limits() if lim is None else lim
    Rs = [np.eye(4)] + [np.eye(4) for _ in rows]
    for T in Rs[1:]:
        T[:3, :3] = euler_to_rot(rng.uniform(-np.pi, np.pi, 3), "ZYX")
    out = ['<?xml version="1.0"?>\n<robot name="dh-arm">', '  <link name="base_link"/>']
    for i in range(1, len(rows) + 1):
        out.append(f'  <link name="link_{i}"><inertial><mass value="2.0"/><origin xyz="0.01 0.02 0.03" rpy="0 0 0"/>'
                   '<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial></link>')
    for i, row in enumerate(rows, start=1):
        T = np.linalg.inv(Rs[i - 1]) @ dh_transform(row, 0.0) @ Rs[i]  # link i-1 -> link i at q = 0
        axis = Rs[i][:3, :3].T @ np.array([0.0, 0.0, -1.0 if i in flip else 1.0])
        lo, hi = float(lim.lower[i - 1]), float(lim.upper[i - 1])
        if i in flip:
            lo, hi = -hi, -lo
        xyz, rpy = " ".join(repr(float(x)) for x in T[:3, 3]), " ".join(repr(float(x)) for x in _rpy(T[:3, :3]))
        out.append(f'  <joint name="joint_{i}" type="revolute"><origin xyz="{xyz}" rpy="{rpy}"/>'
                   f'<parent link="{"base_link" if i == 1 else f"link_{i - 1}"}"/><child link="link_{i}"/>'
                   f'<axis xyz="{" ".join(repr(float(a)) for a in axis)}"/>'
                   f'<limit lower="{lo!r}" upper="{hi!r}" effort="100" velocity="2"/></joint>')
    return "\n".join(out + ["</robot>\n"])


def _base():
    X = np.eye(4)
    X[:3, :3] = euler_to_rot([0.3, -0.2, 0.5], "ZYX")
    X[:3, 3] = [0.4, -0.3, 0.2]
    return X


@pytest.fixture(scope="module")
def urdf_rx160(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "rx160.urdf"
    path.write_text(rx160_urdf("rx160"))
    X_WB = _base()
    return robot_from_urdf(path, "base_link", "link_6", X_WB=X_WB, tool=spring_ball_tool(), visuals=False), \
        rx160(X_WB=X_WB)


def _sorted(sols):
    return sorted(sols, key=lambda s: (s[1].shoulder.value, s[1].elbow.value, s[1].wrist.value))


def test_urdf_rx160_solutions_equal_the_dh_arms(urdf_rx160):
    arm, dh = urdf_rx160
    assert arm.dh is None and ik.has_closed_form(arm)
    rng = np.random.default_rng(3)
    n_sol = 0
    for q in rng.uniform(dh.limits.lower * 0.9, dh.limits.upper * 0.9, size=(40, 6)):
        X = dh.fkine(q)
        A, B = _sorted(dh.ikine_all(X, include_flags=True)), _sorted(arm.ikine_all(X, include_flags=True))
        assert [f for _, f in A] == [f for _, f in B]  # the same branches, flag for flag
        for (qa, _), (qb, _) in zip(A, B):
            assert np.max(np.abs(qa - qb)) < TOL
            Y = arm.fkine(qb)  # Pinocchio FK of the URDF arm
            assert np.max(np.abs(Y - X)) < TOL
        n_sol += len(B)
        assert np.max(np.abs(arm.ikine(X, q_near=q) - q)) < TOL
    assert n_sol > 80  # most poses have several branches in range


def test_urdf_rx160_singularities_equal_the_dh_arms(urdf_rx160):
    arm, dh = urdf_rx160
    for q in ([0.2, -0.3, 1.0, 0.4, 0.3, 0.1], [0.2, -0.3, 0.0, 0.4, 0.8, 0.1], [0.3, 0.4, -0.6, 0.5, 0.001, -0.2]):
        a, b = singularities(arm, np.array(q)), singularities(dh, np.array(q))
        assert a.names == b.names
        assert abs(a.wrist_measure - b.wrist_measure) < TOL and abs(a.elbow_measure - b.elbow_measure) < TOL
        assert abs(a.shoulder_distance - b.shoulder_distance) < TOL


@pytest.mark.parametrize("flip", [(), (2, 5), (1, 3, 4, 6)])
def test_turned_frames_and_flipped_axes_random_poses(tmp_path, flip):
    """200 random configurations of an RX160 whose URDF frames are turned at random and some axes reversed:
    every closed-form solution reproduces the pose (Pinocchio FK) and one of them is q."""
    rng = np.random.default_rng(len(flip))
    path = tmp_path / "arm.urdf"
    path.write_text(dh_urdf(dh_table(0.625), rng, flip))
    arm = robot_from_urdf(path, "base_link", "link_6", X_WB=_base(), visuals=False)
    assert ik.has_closed_form(arm)
    g = ik.geometry(arm)
    assert (g.a2, g.a3, g.d4) == pytest.approx((0.15, 0.825, 0.625), abs=TOL)
    lo, hi = arm.limits.lower, arm.limits.upper
    for q in rng.uniform(lo + 0.05, hi - 0.05, size=(200, 6)):
        X = arm.fkine(q)
        sols = arm.ikine_all(X)
        assert sols, q
        for s in sols:
            assert arm.in_range(s, 1e-9)
            assert np.max(np.abs(arm.fkine(s) - X)) < TOL
        wrap = lambda a: np.remainder(a + np.pi, 2 * np.pi) - np.pi  # noqa: E731
        assert min(np.max(np.abs(wrap(s - q))) for s in sols) < 1e-7  # q itself, up to 2 pi (q4, q6 span 540 deg)


@pytest.mark.parametrize("flip", [(), (1,), (2,), (3,), (4,), (5,), (6,), (4, 6), (1, 5)])
def test_flags_are_read_in_the_arms_own_joints(tmp_path, flip):
    """The same configuration of the RX160 as a DH arm and as a URDF arm with frames turned and axes reversed
    (q_urdf = -q_dh on a reversed joint) carries the DH arm's flags, whichever table dh_axes found (a reversed
    axis 1 or 4 and 6 come out as pi offsets elsewhere): shoulder always, elbow unless joint 3 is reversed and
    wrist unless joint 5 is (its own q3 - q3* or q5 - q5* changes sign with it)."""
    path = tmp_path / "arm.urdf"
    path.write_text(dh_urdf(dh_table(0.625), np.random.default_rng(5), flip))
    dh, arm = rx160(X_WB=_base()), robot_from_urdf(path, "base_link", "link_6", X_WB=_base(), visuals=False)
    sg = np.array([-1.0 if i + 1 in flip else 1.0 for i in range(6)])
    other = {ik.Elbow.POSITIVE: ik.Elbow.NEGATIVE, ik.Elbow.NEGATIVE: ik.Elbow.POSITIVE,
             ik.Wrist.POSITIVE: ik.Wrist.NEGATIVE, ik.Wrist.NEGATIVE: ik.Wrist.POSITIVE}
    wrap = lambda a: np.remainder(a + np.pi, 2 * np.pi) - np.pi  # noqa: E731
    rng = np.random.default_rng(1)
    for q in rng.uniform(dh.limits.lower * 0.8, dh.limits.upper * 0.8, size=(10, 6)):
        A = dh.ikine_all(dh.fkine(q), include_flags=True, limits=False)
        B = arm.ikine_all(arm.fkine(sg * q), include_flags=True, limits=False)
        assert len(A) == len(B) >= 4
        for qa, fa in A:
            fb = next(f for qb, f in B if np.max(np.abs(wrap(qa - sg * qb))) < 1e-7)
            assert fb.shoulder == fa.shoulder
            assert fb.elbow == (other[fa.elbow] if 3 in flip else fa.elbow), (q, qa)
            assert fb.wrist == (other[fa.wrist] if 5 in flip else fa.wrist), (q, qa)


def test_a_forearm_offset_or_an_offset_wrist_keeps_the_numeric_ik(tmp_path):
    rng = np.random.default_rng(7)
    for i, row, words in ((3, DHRow(0.05, np.pi / 2, 0.625, 0.0), "row 4"), (4, DHRow(0.0, -np.pi / 2, 0.04, 0.0), "no spherical wrist")):
        rows = list(dh_table(0.625))
        rows[i] = row
        path = tmp_path / f"arm{i}.urdf"
        path.write_text(dh_urdf(rows, rng))
        arm = robot_from_urdf(path, "base_link", "link_6", visuals=False)
        assert not ik.has_closed_form(arm)
        with pytest.raises(ConfigError, match=f"{words}.*use ikine_numeric"):
            arm.ikine_all(np.eye(4))
        q = np.array([0.1, -0.2, 0.3, 0.4, 0.5, 0.6])
        X = arm.fkine(q)
        got = arm.ikine(X, q_near=q + 0.05)  # the numeric IK, from near q
        assert np.max(np.abs(arm.fkine(got) - X)) < TOL


@needs_example_robots
def test_ur5_keeps_the_numeric_ik(monkeypatch):
    ur5 = robot_from_source("ur5", visuals=False)
    assert not ik.has_closed_form(ur5)
    with pytest.raises(ConfigError, match=r"do not meet in one point .* no spherical wrist.*ikine_numeric"):
        ur5.ikine_all(np.eye(4))
    calls = []
    real = ik.ikine_near
    monkeypatch.setattr(ik, "ikine_near", lambda *a, **k: calls.append(1) or real(*a, **k))
    q = np.deg2rad([10.0, -70.0, 90.0, -110.0, -80.0, 20.0])
    X = ur5.fkine(q)
    assert np.max(np.abs(ur5.ikine(X, q_near=q) - q)) < 1e-8 and calls
    calls.clear()
    reach_check(ur5, [X], ["p"], q)
    assert calls


@needs_example_robots
def test_panda_has_no_closed_form():
    panda = robot_from_source("panda", visuals=False)
    assert not ik.has_closed_form(panda)
    with pytest.raises(ConfigError, match="7 joints; the closed form takes 6"):
        ik.geometry(panda)
