"""The cell of a scenario (`experiment.cell = "scenario"`): its arms, work-piece, path and homes.

The thesis cell (`experiment.cell = "thesis"`) is laid out by `sim.geometry`.
A scenario names its arms (`robot1.arm`, `robot2.arm`: built-ins, example-robot-data
models or URDF files, `model.sources`), places them (`robotN.base_xyz_m`,
`_rpy_deg`), and puts a work-piece (`workpiece.shape`: plate, cylinder or
sphere) with its front point (surface coordinates u = v = 0, outward normal
-y_P) at `workpiece.xyz_m`, turned by `workpiece.rpy_deg`. The path of phase 3
(`path.kind`) runs in the surface's (u, v) coordinates (`trajectory.surface_path`)
from its first point, where the tool makes contact.

Homes (computed here, checked before the run):
- robot 1: the tip `task.start_distance_m` in front of the path's first point
  along the surface normal there, the tool z axis along the inward normal y_C
  and x_E = -x_C (the thesis's R_WE1 = R_WC R_CE with C's axes); then every
  path point is checked for reach (`model.reach.reach_check_path` at every vertex
  and via point and at most REACH_STEP_M of arc apart, the joints continuous
  between them: no configuration, or one within 2 deg of a joint limit or near
  a singularity, is refused with one line naming the point), with the tool at
  its length under `task.force_n`.
- robot 2 (when `robot2.arm` is not none, it holds the work-piece through the
  soft pad, gripping its back as in the thesis cell, `CellGeometry.X_pad_G`);
  none: the work-piece is fixed in the world.
Robot 2's motion (`experiment.task = "task2"`) is the thesis's sinusoidal turn
about an axis through a pivot `robot2.pivot_distance_m` below the front point
(along -z_P), parallel to `robot2.swing_axis` (x of W by default, the thesis's),
followed by IK at the reference's knots.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import ConfigError, UnreachableError
from ..model import perturbed, reach_check, reach_check_path, robot_from_source
from ..model.tools import gripper_tool, rigid_probe_tool, rigid_tool, spring_ball_tool
from ..sim.config import CellConfig
from ..sim.geometry import R_WE1, CellGeometry, flange_target, rot_z, transform
from ..sim.workpiece import WorkpieceModel
from ..spatial import euler_to_rot, exp3
from ..trajectory.surface import Cylinder, Plane, Sphere
from ..trajectory.surface_path import SurfaceCircle, SurfaceLine, SurfacePolyline, SurfaceSpline, SurfaceTrajectory
from ..trajectory.task_to_joint import to_joint_space
from ..trajectory.via import SplineTrajectory
from .phases import preload_m
from .robot2 import IK_DT_S, joint_reference

# IK seeds [deg]: a "ready" pose of each arm family with the tool horizontal [our choice]
SEEDS_DEG = {
    "ur3": (0.0, -90.0, 90.0, -90.0, -90.0, 0.0),
    "ur5": (0.0, -90.0, 90.0, -90.0, -90.0, 0.0),
    "ur10": (0.0, -90.0, 90.0, -90.0, -90.0, 0.0),
    "panda": (0.0, -30.0, 0.0, -120.0, 0.0, 90.0, 45.0),
}
REACH_STEP_M = 0.005  # path points checked for reach at most this far apart along the surface [our choice]


def is_scenario(cfg: dict) -> bool:
    return cfg["experiment.cell"] == "scenario"


def pose(xyz, rpy_deg) -> np.ndarray:
    """(4, 4) from a position [m] and roll-pitch-yaw [deg] about the fixed x, y, z axes: R = Rz(y) Ry(p) Rx(r),
    the intrinsic ZYX set of (yaw, pitch, roll)."""
    return transform(euler_to_rot(np.radians(rpy_deg)[::-1], "ZYX"), np.asarray(xyz, float))


def arm(cfg: dict, which: int):
    """The controller's (nominal) model of robot `which`, or None for robot2.arm = none."""
    k = f"robot{which}."
    name = cfg[k + "arm"]
    if name == "none":
        return None
    if which == 1:
        tool = robot1_tool(cfg)
    elif (cfg["robot2.tool_length_m"], cfg["robot2.tool_mass_kg"]) == (0.195, 2.0):
        tool = gripper_tool()  # the thesis's gripper (eq. 2.26)
    else:
        tool = rigid_tool(cfg["robot2.tool_length_m"], cfg["robot2.tool_mass_kg"], "rigid tool")
    urdf = cfg[k + "urdf"] or None
    if name == "urdf" and urdf is None:
        raise ConfigError(f"{k}arm = 'urdf' needs {k}urdf (the URDF file) and {k}tip_link")
    kw = dict(urdf=urdf, base_link=cfg[k + "base_link"] or None, tip_link=cfg[k + "tip_link"] or None,
              X_WB=pose(cfg[k + "base_xyz_m"], cfg[k + "base_rpy_deg"]), tool=tool,
              sensor_mount_deg=cfg["robot1.sensor_mount_deg"] if which == 1 else 0.0)
    if urdf is not None:  # package:// URIs: the folders above the URDF (ROS layout: <dir>/<package>/urdf/arm.urdf)
        kw["package_dirs"] = [str(d) for d in Path(urdf).resolve().parents][:4]
    try:
        robot = robot_from_source(name, **kw)
    except ConfigError as e:
        if "cannot load its meshes" not in str(e):
            raise
        # the meshes are visual only: draw the arm with capsules rather than refuse it
        warnings.warn(f"{k}urdf: {e}; the arm is drawn with capsules", stacklevel=2)
        robot = robot_from_source(name, visuals=False, **kw)
    if which == 2 and robot.n != 6:
        raise ConfigError(f"robot2.arm = {name!r} has {robot.n} joints; robot 2 (joint computed torque with the "
                          "6-vector gains robot2.kp / robot2.kd) takes a 6-joint arm")
    return robot


def robot1_tool(cfg: dict):
    """Robot 1's tool (`robot1.tool`): the thesis's spring-ball tool, or a rigid one of the given length and mass.

    Both carry the ATI transducer at the flange (`model.tools.rigid_probe_tool`: then a rod to the tip
    [est]); the F/T compensation and the identification read their mass and centre of mass.
    """
    if cfg["robot1.tool"] == "rigid":
        return rigid_probe_tool(cfg["robot1.tool_length_m"], cfg["robot1.tool_mass_kg"], "rigid")
    return spring_ball_tool()


def tip_radius(cfg: dict) -> float | None:
    """The rigid tool's tip ball radius [m] (the plant's contact geometry), None for the spring-ball tool."""
    return cfg["robot1.tool_tip_radius_m"] if cfg["robot1.tool"] == "rigid" else None


def plant_arm(cfg: dict, which: int, seed: int):
    """The plant's copy of robot `which`: perturbed (plant.perturb) with the scenario's spreads."""
    nominal = arm(cfg, which)
    if nominal is None or not cfg["plant.perturb"]:
        return nominal
    return perturbed(nominal, seed=seed + which - 1, mass_spread=cfg["plant.mass_spread"], com_shift_m=cfg["plant.com_shift_m"],
                     friction_scale=cfg["plant.friction_scale"], friction_spread=cfg["plant.friction_spread"])


def workpiece(cfg: dict, X_WP=None) -> WorkpieceModel:
    return WorkpieceModel(cfg["workpiece.shape"], radius_m=cfg["workpiece.radius_m"], length_m=cfg["workpiece.length_m"], X_WP=X_WP)


def surface(cfg: dict, geometry: CellGeometry):
    shape = cfg["workpiece.shape"]
    if shape == "plate":
        return Plane((geometry.plate.width_m, geometry.plate.height_m))
    if shape == "cylinder":
        return Cylinder(cfg["workpiece.radius_m"], cfg["workpiece.length_m"])
    return Sphere(cfg["workpiece.radius_m"])


def X_WP(cfg: dict) -> np.ndarray:
    """Pose of the work-piece frame P: the front point at workpiece.xyz_m, P turned by workpiece.rpy_deg."""
    X = pose(cfg["workpiece.xyz_m"], cfg["workpiece.rpy_deg"])
    X[:3, 3] -= X[:3, :3] @ workpiece(cfg).front_point_P()
    return X


def path(cfg: dict):
    """The path of phase 3 in surface coordinates (`path.kind`)."""
    kind, pts = cfg["path.kind"], cfg["path.points_uv_m"]
    if kind == "circle":
        return SurfaceCircle.from_start(pts[0], cfg["circle.radius_m"], math.radians(cfg["circle.start_angle_deg"]))
    need = {"line": 2, "polyline": 2, "spline": 3}[kind]
    if len(pts) < need or (kind == "line" and len(pts) != 2):
        count = "exactly 2" if kind == "line" else f"at least {need}"
        raise ConfigError(f"path.points_uv_m has {len(pts)} point{'s' if len(pts) != 1 else ''}; valid for path.kind = "
                          f"{kind!r}: {count} [u, v] pairs")
    if kind == "line":
        return SurfaceLine(pts[0], pts[1])
    return SurfacePolyline(pts) if kind == "polyline" else SurfaceSpline(pts)


def trajectory(cfg: dict, geometry: CellGeometry) -> SurfaceTrajectory:
    """The path on the work-piece at its nominal pose, timed by its peak speed, with the preload as depth."""
    speed = cfg["circle.peak_speed_mps"] if cfg["path.kind"] == "circle" else cfg["path.peak_speed_mps"]
    return SurfaceTrajectory(surface(cfg, geometry), path(cfg), X_WP(cfg), peak_speed=speed, depth=preload_m(cfg))


def _seed(cfg: dict, which: int, robot) -> np.ndarray:
    s = SEEDS_DEG.get(cfg[f"robot{which}.arm"])
    return np.radians(s) if s is not None and len(s) == robot.n else np.zeros(robot.n)


def home_q1(cfg: dict, robot1, traj: SurfaceTrajectory) -> np.ndarray:
    """Robot 1's home [rad] (module doc), after checking that every path point is reachable with margin."""
    f0 = traj.sample_frame(0.0)
    R_CE = R_WE1 @ rot_z(math.radians(cfg["robot1.tool_yaw_deg"]))  # the thesis's tool axes in C, turned about z_E
    R_WE = f0.R @ R_CE
    p_surface = f0.p - traj.depth * f0.R[:, 1]  # the reference presses `depth` into the surface (the preload)
    X_home = transform(R_WE, p_surface - cfg["task.start_distance_m"] * f0.R[:, 1])
    L0 = robot1.tool_length
    q_home = reach_check(robot1, [X_home], ["robot 1's home (the approach start)"], _seed(cfg, 1, robot1))[0]

    def pose_at(t):
        f = traj.sample_frame(t)
        return transform(f.R @ R_CE, f.p)

    def name_at(t):
        u, v = traj.sample_frame(t).uv
        return f"path point at t = {t:.3f} s (u, v = {u:.4f}, {v:.4f} m)"

    try:
        robot1.set_tool_length(robot1.tool.length(cfg["task.force_n"]))  # the spring as it presses
        reach_check_path(robot1, pose_at, traj.check_times(REACH_STEP_M), name_at, q_home)
    finally:
        robot1.set_tool_length(L0)
    return q_home


def X_WG2(cfg: dict, geometry: CellGeometry, X_WP_: np.ndarray) -> np.ndarray:
    """Robot 2's tool pose that holds the work-piece at X_WP through the pad (the thesis cell's grip)."""
    return X_WP_ @ workpiece(cfg).X_P_pad(geometry.plate) @ geometry.X_pad_G()


def home_q2(cfg: dict, robot2, geometry: CellGeometry) -> np.ndarray:
    X = flange_target(robot2, X_WG2(cfg, geometry, X_WP(cfg)))
    try:
        return reach_check(robot2, [X], ["robot 2's grip of the work-piece"], _seed(cfg, 2, robot2), frame="flange")[0]
    except UnreachableError as e:
        raise UnreachableError(f"{e} (move robot2.base_xyz_m or workpiece.xyz_m)") from None


def pivot(cfg: dict) -> np.ndarray:
    """Robot 2's task-2 pivot: robot2.pivot_distance_m below the front point along -z_P."""
    X = X_WP(cfg)
    return X[:3, :3] @ (workpiece(cfg).front_point_P() + np.array([0.0, 0.0, -cfg["robot2.pivot_distance_m"]])) + X[:3, 3]


def robot2_motion(cfg: dict, robot2, geometry: CellGeometry, q_home2):
    """Robot 2's joint reference for task 2 (`robot2.motion`: the swing, a joint path, a path of work-piece poses), or None."""
    if cfg["experiment.task"] != "task2":
        return None
    if cfg["robot2.motion"] == "joints":
        return joint_path(cfg, robot2, q_home2)
    if cfg["robot2.motion"] == "poses":
        return to_joint_space(WorkpiecePoses(cfg, geometry), robot2, q_home2, IK_DT_S)
    return joint_reference(robot2, X_WG2(cfg, geometry, X_WP(cfg)), pivot(cfg), math.radians(cfg["robot2.amplitude_deg"]),
                           cfg["robot2.period_s"], cfg["robot2.periods"], q_home2,
                           axis=None if tuple(cfg["robot2.swing_axis"]) == (1.0, 0.0, 0.0) else cfg["robot2.swing_axis"])


def joint_path(cfg: dict, robot2, q_home2) -> SplineTrajectory:
    """`robot2.joint_path_deg`: a clamped cubic spline from the home through the rows, checked against ranges and speeds."""
    rows = np.array(cfg["robot2.joint_path_deg"], float)
    times = np.r_[0.0, rows[:, 0]]
    Q = np.vstack([q_home2, np.radians(rows[:, 1:])])
    lim = robot2.limits
    for i, q in enumerate(Q[1:]):
        if not robot2.in_range(q):
            j = int(np.argmax(np.maximum(lim.lower - q, q - lim.upper)))
            raise ConfigError(f"robot2.joint_path_deg[{i}]: joint {j + 1} at {np.degrees(q[j]):.2f} deg is outside its range "
                              f"[{np.degrees(lim.lower[j]):.1f}, {np.degrees(lim.upper[j]):.1f}] deg")
    spline = SplineTrajectory(Q, times, bc_type="clamped")
    over = spline.peak_velocity / lim.v_max
    if np.max(over) > 1.0:
        j = int(np.argmax(over))
        raise ConfigError(f"robot2.joint_path_deg: joint {j + 1} would move at up to {spline.peak_velocity[j]:.3g} rad/s, "
                          f"above its {lim.v_max[j]:.3g} rad/s; valid: rows further apart in time")
    return spline


class WorkpiecePoses:
    """`robot2.pose_path` as the pose trajectory of robot 2's tool (to_joint_space's duck type: sample -> X, twist, accel).

    The offsets (d [m], r [rad] rotation vector) follow a clamped cubic spline from zero at the path's start;
    the work-piece is X_WP(t) = (Exp(r) R_WP0, f + d + Exp(r) (p_WP0 - f)) with f its front point, and the tool
    holds it as at home. The twist is that of the offsets (used for the rest check at the ends; exact there).
    """

    def __init__(self, cfg: dict, geometry: CellGeometry):
        rows = np.array(cfg["robot2.pose_path"], float)
        offsets = np.vstack([np.zeros(6), np.c_[rows[:, 1:4], np.radians(rows[:, 4:7])]])
        self._spline = SplineTrajectory(offsets, np.r_[0.0, rows[:, 0]], bc_type="clamped")
        self.duration = float(rows[-1, 0])
        self._X0 = X_WP(cfg)
        self._front = self._X0[:3, :3] @ workpiece(cfg).front_point_P() + self._X0[:3, 3]
        self._hold = workpiece(cfg).X_P_pad(geometry.plate) @ geometry.X_pad_G()

    def sample(self, t: float):
        x, xd, xdd = self._spline.sample(min(max(t, 0.0), self.duration))
        R = exp3(x[3:])
        X = np.eye(4)
        X[:3, :3] = R @ self._X0[:3, :3]
        X[:3, 3] = self._front + x[:3] + R @ (self._X0[:3, 3] - self._front)
        return X @ self._hold, np.asarray(xd, float), np.asarray(xdd, float)


def cell_config(cfg: dict, base: CellConfig) -> CellConfig:
    """The scenario's CellConfig: the thesis cell's settings (`base`) with the scenario's mounting and work-piece."""
    held = cfg["robot2.arm"] != "none"
    tip = {} if tip_radius(cfg) is None else {"tip_radius_m": tip_radius(cfg)}
    return replace(base, plate="held" if held else "fixed", robot2=held,
                   workpiece=workpiece(cfg, None if held else X_WP(cfg)), **tip)
