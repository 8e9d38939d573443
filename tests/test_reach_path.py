"""The reach check along a path: every vertex and via point and at most 5 mm of arc apart
(SurfaceTrajectory.check_times), the joints continuous between samples (reach_check_path)."""

from __future__ import annotations

import math
import re
from importlib import metadata

import numpy as np
import pytest

from compliant.errors import UnreachableError
from compliant.model import reach_check, reach_check_path, rx160
from compliant.model.dh import JointLimits
from compliant.sim.geometry import R_WE1, rot_z, transform
from compliant.tasks import scenario_cell, setup
from compliant.tasks.experiments import load_config
from compliant.trajectory.surface import Cylinder, Plane
from compliant.trajectory.surface_path import SurfacePolyline, SurfaceSpline, SurfaceTrajectory


def _has_example_robots() -> bool:
    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return False
    return True


needs_example_robots = pytest.mark.skipif(not _has_example_robots(), reason="needs pip install 'compliant[robots]'")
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


def _line(robot, q, dx, steps):
    X0 = robot.fkine(q)
    out = []
    for s in np.linspace(0.0, 1.0, steps):
        X = X0.copy()
        X[:3, 3] += s * np.asarray(dx)
        out.append(X)
    return out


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

    def flipping(X, q_near=None, **kw):  # the wrist-flipped branch for the points past y0 + 4.2 cm
        q = real(X, q_near=q0, **kw)
        if X[1, 3] > Xs[0][1, 3] + 0.042:
            q[3] += -math.pi if q[3] > 0 else math.pi
            q[4] = -q[4]
            q[5] += -math.pi if q[5] > 0 else math.pi
        return q

    monkeypatch.setattr(robot, "ikine", flipping)
    reach_check(robot, Xs, None, q0)  # point by point it is fine: every solution reaches its pose
    with pytest.raises(UnreachableError) as e:
        reach_check_path(robot, lambda t: Xs[int(round(t))], np.arange(11.0), lambda t: f"p{t:g}", q0)
    msg = str(e.value)
    assert "\n" not in msg and re.search(r"between 'p4[.\d]*' and 'p[45][.\d]*' joint 4 \(joint4\) jumps 18\d\.\d deg", msg), msg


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
