"""The reach check along a path: every vertex and via point and at most 5 mm of arc apart
(SurfaceTrajectory.check_times), the joints continuous between samples (reach_check_path)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from compliant.errors import UnreachableError
from compliant.model import ik, reach_check, reach_check_path, rx160
from compliant.model.dh import JointLimits
from compliant.model.ik import IKFlags, Wrist
from compliant.sim.geometry import R_WE1, rot_z, transform
from compliant.tasks import scenario_cell, setup
from compliant.tasks.experiments import load_config
from compliant.trajectory.surface import Cylinder, Plane
from compliant.trajectory.surface_path import SurfacePolyline, SurfaceSpline, SurfaceTrajectory
from example_robots import line_poses as _line
from example_robots import needs_example_robots

D2R = math.pi / 180


@pytest.mark.parametrize("make", [
    lambda: SurfaceTrajectory(Plane(), SurfacePolyline([[0, 0], [0.1, 0], [0.1, 0.003], [0.0, 0.05]]), peak_speed=0.02),
    lambda: SurfaceTrajectory(Cylinder(0.1), SurfaceSpline([[0, 0], [0.04, 0.01], [0.05, -0.02], [0.1, 0]]), peak_speed=0.02),
])
def test_check_times_hold_every_vertex_and_step_at_most_the_arc(make):
    traj = make()
    ts = traj.check_times(0.005)
    assert ts[0] == 0.0 and ts[-1] == traj.duration and np.all(np.diff(ts) > 0)
    uv = np.array([traj.sample_frame(t).uv for t in ts])
    for p in traj.path.points:  # a polyline's vertices, a spline's via points
        assert np.min(np.linalg.norm(uv - p, axis=1)) < 1e-9, p
    # the surface arc between neighbours (fine sums of chords) is at most the step
    for a, b in zip(ts[:-1], ts[1:]):
        P = np.array([traj.sample_frame(t).p for t in np.linspace(a, b, 40)])
        assert np.linalg.norm(np.diff(P, axis=0), axis=1).sum() <= 0.005 * (1 + 1e-6)
    assert len(ts) <= traj.length / 0.005 + len(traj.path.points) + 1




def test_a_coarse_step_is_halved_until_the_joints_move_continuously():
    robot = rx160()
    q0 = np.deg2rad([10.0, 20.0, 80.0, 10.0, 60.0, 0.0])
    X0, X1 = _line(robot, q0, (0.0, 0.3, -0.1), 2)

    def pose_at(t):
        X = X0.copy()
        X[:3, 3] = (1 - t) * X0[:3, 3] + t * X1[:3, 3]
        return X

    Q = reach_check_path(robot, pose_at, [0.0, 1.0], lambda t: f"t = {t:.4f}", q0, max_jump_deg=1.0)
    assert Q.shape == (2, 6) and np.degrees(np.abs(Q[1] - Q[0]).max()) > 4.0  # more than 4 halvings of 1 deg
    with pytest.raises(UnreachableError, match=r"joint \d .* jumps [\d.]+ deg \(> 1 deg after 2 halvings"):
        reach_check_path(robot, pose_at, [0.0, 1.0], lambda t: f"t = {t:.4f}", q0, max_jump_deg=1.0, halvings=2)


def test_an_ik_that_changes_branch_is_refused(monkeypatch):
    robot = rx160()
    q0 = np.deg2rad([10.0, 20.0, 80.0, 10.0, 60.0, 0.0])
    Xs = _line(robot, q0, (0.0, 0.1, 0.0), 11)
    real = robot.ikine

    def flipping(X, q_near=None, include_flags=False, **kw):  # the wrist-flipped branch past y0 + 4.2 cm
        q, f = real(X, q_near=q0, include_flags=True, **kw)
        if X[1, 3] > Xs[0][1, 3] + 0.042:
            q[3] += -math.pi if q[3] > 0 else math.pi
            q[4] = -q[4]
            q[5] += -math.pi if q[5] > 0 else math.pi
            f = IKFlags(f.shoulder, f.elbow, Wrist.NEGATIVE if f.wrist == Wrist.POSITIVE else Wrist.POSITIVE)
        return (q, f) if include_flags else q

    monkeypatch.setattr(robot, "ikine", flipping)
    reach_check(robot, Xs, None, q0)  # point by point it is fine: every solution reaches its pose
    with pytest.raises(UnreachableError) as e:
        reach_check_path(robot, lambda t: Xs[int(round(t))], np.arange(11.0), lambda t: f"p{t:g}", q0)
    msg = str(e.value)
    assert "\n" not in msg and re.search(r"between 'p4[.\d]*' and 'p[45][.\d]*' joint 4 \(joint4\) jumps 18\d\.\d deg .* and the IK "
                                  r"branch changes \(front/positive/positive -> front/positive/negative\)", msg), msg


@needs_example_robots
def test_a_short_excursion_between_the_old_24_samples_is_refused():
    """A 5 mm detour at the end of a 30 cm line turns the UR5's joint 5 by 5.6 deg more than anywhere else; with
    joint 5's upper limit 0.5 deg beyond that, the detour is within 2 deg of the limit. The 24 points evenly in
    time the check used to solve all keep 5 deg clear (they straddle the detour); now it is refused."""
    cfg = load_config("ur5-cylinder-line", overrides=[
        "path.kind=polyline", "path.points_uv_m=[[0.0, -0.15], [0.0, 0.15], [0.005, 0.15], [0.0, 0.15]]"])
    robot = scenario_cell.arm(cfg, 1)
    traj = scenario_cell.trajectory(cfg, setup.cell_config(cfg).geometry)
    q_home = scenario_cell.home_q1(cfg, robot, traj)  # fine with the arm's own limits
    R_CE = R_WE1 @ rot_z(math.radians(cfg["robot1.tool_yaw_deg"]))

    def path_q(ts):
        poses = [transform(traj.sample_frame(t).R @ R_CE, traj.sample_frame(t).p) for t in ts]
        L0 = robot.tool_length
        robot.set_tool_length(robot.tool.length(cfg["task.force_n"]))
        try:
            return reach_check(robot, poses, None, q_home)
        finally:
            robot.set_tool_length(L0)

    old = np.linspace(0.0, traj.duration, 24)
    apex = traj._t0[2]  # the detour's far vertex
    assert not np.any((old > traj._t0[1]) & (old < traj.duration))  # no old sample inside the detour
    q_apex = path_q([*traj.check_times(0.005)[:-1], apex])[-1]
    lim = robot.limits
    upper = lim.upper.copy()
    upper[4] = q_apex[4] + 0.5 * D2R
    robot.limits = JointLimits(lim.lower, upper, lim.v_nominal, lim.v_max, lim.tau_max, lim.encoder_res)
    assert np.all(upper[4] - path_q(old)[:, 4] > 2.0 * D2R)  # what the old check saw: every point clear by 2 deg
    with pytest.raises(UnreachableError) as e:
        scenario_cell.home_q1(cfg, robot, traj)
    msg = str(e.value)
    assert "\n" not in msg and "within 2 deg of a joint limit: joint 5" in msg
    t = float(msg.split("t = ")[1].split(" s")[0])
    assert traj._t0[1] < t < traj.duration  # a point of the detour


def _swing(q4, q6):
    """RX160 pose at t in [0, 1]: the wrist 3 deg from its singularity, q4 and q6 swinging 175 deg opposite ways
    (the tip moves 3.4 cm, turns 6 deg); the wrist-flipped branch (q4 -+ 180, -q5, q6 +- 180) is within 6 deg."""
    robot = rx160()
    q_at = lambda t: np.deg2rad([10.0, 20.0, 80.0, q4 + 175.0 * t, 3.0, q6 - 175.0 * t])  # noqa: E731
    return robot, q_at, lambda t: robot.fkine(q_at(t))


def test_a_wrist_flip_near_the_singularity_is_not_taken():
    """Closed form: the flip changes the wrist flag, so the step is halved and the true branch followed (or, where
    it runs past q4's +270 deg, refused) instead of jumping 6 deg onto the other branch."""
    robot, q_at, pose_at = _swing(60.0, 0.0)
    Q = reach_check_path(robot, pose_at, [0.0, 1.0], lambda t: f"t={t:g}", q_at(0))
    assert np.abs(Q[1] - q_at(1)).max() < 1e-9, np.degrees(Q[1])
    robot, q_at, pose_at = _swing(200.0, -100.0)
    with pytest.raises(UnreachableError, match=r"joint 4 \(joint4\) at 26\d\.\d\d deg .* upper limit 270"):
        reach_check_path(robot, pose_at, [0.0, 1.0], lambda t: f"t={t:g}", q_at(0))


def test_a_numeric_ik_that_flips_the_wrist_is_caught_by_the_sigma_bound(monkeypatch):
    """Numeric IK names no branch: a joint may move at most sigma_min / SIGMA_PER_DEG deg per step (2.8 deg here,
    about q5's distance to the singularity), less than the flip's 6 deg in q5. The 'numeric' solver here is the
    closed form's nearest solution, which takes the flip."""
    robot, q_at, pose_at = _swing(60.0, 0.0)
    closed = ik.ikine
    monkeypatch.setattr(ik, "has_closed_form", lambda r: False)
    monkeypatch.setattr(ik, "ikine_near", lambda r, X, q, frame="tip": closed(r, X, q_near=q, frame=frame))
    Q = reach_check_path(robot, pose_at, [0.0, 1.0], lambda t: f"t={t:g}", q_at(0))
    assert np.abs(Q[1] - q_at(1)).max() < 1e-9, np.degrees(Q[1])


def test_a_discarded_branch_near_a_limit_is_not_refused():
    """The far branch solved for a too-long step (joint 4 at -268 deg, 2 deg from its limit) is discarded and the
    step halved; only the kept solutions meet the margins, so two samples pass as five do."""
    robot = rx160()
    q_at = lambda t: np.deg2rad([10.0, 20.0, 80.0, -238.0 + 150.0 * t, 4.0, 60.0 - 150.0 * t])  # noqa: E731
    for ts in ([0.0, 1.0], np.linspace(0.0, 1.0, 5)):
        Q = reach_check_path(robot, lambda t: robot.fkine(q_at(t)), ts, lambda t: f"t={t:g}", q_at(0))
        assert np.abs(Q - np.array([q_at(t) for t in ts])).max() < 1e-9
