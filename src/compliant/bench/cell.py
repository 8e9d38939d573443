"""Wall time of one simulated second of the two-arm cell beside bare `mj_step` (issue 4 "Speed").

The cell is the one `task2-parallel` runs in (`tasks.setup.build_cell`:
both arms, the plate held by robot 2 on its pad, the ball tool), at rest at
the homes (no contact). Rows, each per simulated second:

* ``physics only``: a bare ``mujoco.mj_step`` loop on the cell's own model
  and data at the configured timestep -- the floor;
* ``plant interface``: ``read()`` / ``write(tau1, tau2)`` / ``step()`` at the
  control rate with constant static torques: adds exactly what the plant
  adds (per-physics-step friction correction and tool spring, the
  per-period ``mj_forward``, encoders, F/T model, counters);
* ``plant + ground truth as logged``: the same plus the ground-truth reads
  the runner's log takes every period (``contact()`` and ``plate_pose()``);
* ``plant, robot 2 on its hold``: robot 2 driven by the cell's own joint
  hold (`Cell.hold_robot2`: Pinocchio M(q) and g(q) every period) instead of
  written torques.

Best and median of `wall_repeats` runs are reported; ratios use the best.

``build`` (issue 16): the wall time of building the cell from a URDF arm
with its STL meshes -- the UR5 of example-robot-data as both robots, the
plate fixed: reading the URDF into both `Robot` objects and their mesh
list, then `Cell(...)` (MjSpec generation, mesh loading, MuJoCo compile,
indices, reset at given homes) -- beside building today's DH cell of the
RX160 pair, `Cell(CellConfig(plate="fixed"))` (the floor; it also solves
the homes' IK). Ratio = URDF build / DH build. None without
example-robot-data.
"""

from __future__ import annotations

import time
from importlib.metadata import PackageNotFoundError, distribution

import mujoco
import numpy as np
import pinocchio as pin

from ..model.robot import Robot
from ..model.tools import gripper_tool, spring_ball_tool
from ..sim import Cell, CellConfig
from ..tasks import setup
from ..tasks.experiments import load_config
from .timing import QUICK, Settings, time_wall


def _cell(experiment: str = "task2-parallel", overrides=()):
    cfg = load_config(experiment, overrides=list(overrides), seed=0)
    return setup.build_cell(cfg, 0), cfg


def erd_robots_dir():
    """example-robot-data's robots/ directory (its URDFs and meshes), or None when it is not installed."""
    try:
        d = distribution("example-robot-data").locate_file("cmeel.prefix/share/example-robot-data/robots")
    except PackageNotFoundError:
        return None
    return d if d.is_dir() else None


def urdf_mesh_visuals(path, package_dir) -> tuple:
    """`Robot.visuals` from a URDF's collision meshes (STL; MuJoCo does not read the visual DAE files).

    (joint index 0..n, X_JG (4, 4), absolute mesh path, scale (3,)) per mesh, primitives left out.
    A stand-in until the URDF loader fills `Robot.visuals` itself.
    """
    model = pin.buildModelFromUrdf(str(path))
    geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION, package_dirs=[str(package_dir)])
    out = []
    for o in geom.geometryObjects:
        if not str(o.meshPath).lower().endswith(".stl"):
            continue
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = o.placement.rotation, o.placement.translation
        out.append((int(o.parentJoint), X, str(o.meshPath), np.array(o.meshScale, float)))
    return tuple(out)


def ur5_pair():
    """The UR5 of example-robot-data twice, with its meshes: robot 1 with the spring tool, robot 2 the gripper."""
    robots = erd_robots_dir()
    if robots is None:
        return None
    path = robots / "ur_description" / "urdf" / "ur5_robot.urdf"
    visuals = urdf_mesh_visuals(path, robots.parent.parent)
    X_WB2 = np.eye(4)
    X_WB2[:3, 3] = (1.2, 0.0, 0.0)
    r1 = Robot.from_urdf(path, name="ur5", tool=spring_ball_tool())
    r2 = Robot.from_urdf(path, name="ur5", X_WB=X_WB2, tool=gripper_tool())
    for r in (r1, r2):
        r.visuals = visuals
    return r1, r2


UR5_HOME = (0.0, -1.2, 1.6, -0.4, 1.57, 0.0)  # a configuration inside the ranges (the build resets there)


def build_times(repeats: int) -> dict | None:
    """Best wall time [s] of building the UR5-with-meshes cell and of the DH cell of the RX160 pair."""
    if erd_robots_dir() is None:
        return None
    cfg = CellConfig(plate="fixed")
    models = []

    def urdf_cell():  # from the URDF file on: the two Robot objects, their meshes, the cell
        r1, r2 = ur5_pair()
        models.append(Cell(cfg, robot1=r1, robot2=r2, home_q1=UR5_HOME, home_q2=UR5_HOME).model)

    def best(fn):
        t = []
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            fn()
            t.append(time.perf_counter() - t0)
        return min(t), float(np.median(t))

    dh_best, dh_med = best(lambda: Cell(cfg))
    ur_best, ur_med = best(urdf_cell)
    n_mesh = int(models[-1].nmesh)
    return {"name": "cell from a URDF arm with meshes (UR5 pair, example-robot-data)", "urdf_s": ur_best,
            "urdf_s_median": ur_med, "dh_s": dh_best, "dh_s_median": dh_med,
            "x_floor": ur_best / dh_best if dh_best > 0 else None, "meshes": n_mesh, "target_s": 2.0}


def run(settings: Settings = QUICK, experiment: str = "task2-parallel", overrides=(), progress=None) -> dict:
    """Rows per simulated second; `overrides` are `--set` items (e.g. control.physics_dt_s=0.0005)."""
    cell, cfg = _cell(experiment, overrides)
    m, d = cell.model, cell.data
    dt, T = cfg["control.physics_dt_s"], cfg["control.period_s"]
    seconds = settings.sim_seconds
    n_phys = max(1, int(round(seconds / dt)))
    n_ctrl = max(1, int(round(seconds / T)))
    tau1 = cell.static_torque(1, cell.home_q1)
    tau2 = cell.static_torque(2, cell.home_q2)

    def physics():
        cell.reset()
        step = mujoco.mj_step
        for _ in range(n_phys):
            step(m, d)

    def plant():
        cell.reset()
        for _ in range(n_ctrl):
            cell.read()
            cell.write(tau1, tau2)
            cell.step()

    def plant_truth():
        cell.reset()
        direct = hasattr(cell, "contact") and hasattr(cell, "plate_pose")
        for _ in range(n_ctrl):
            cell.read()
            cell.write(tau1, tau2)
            cell.step()
            if direct:  # what the runner's log reads
                cell.contact()
                cell.plate_pose()
            else:
                cell.truth()

    def plant_hold():
        cell.reset()
        cell.hold_robot2()
        try:
            for _ in range(n_ctrl):
                cell.read()
                cell.write(tau1)
                cell.step()
        finally:
            cell.hold_robot2(on=False)

    rows = []
    for name, fn in (("physics only (bare mj_step)", physics), ("plant interface (read/write/step)", plant),
                     ("plant interface + ground truth as logged", plant_truth),
                     ("plant interface, robot 2 on its joint hold", plant_hold)):
        if progress is not None:
            progress(name)
        w = time_wall(fn, settings.wall_repeats)
        rows.append({"name": name, "ms_per_sim_s": 1e3 * w["best_s"] / seconds,
                     "ms_per_sim_s_median": 1e3 * w["median_s"] / seconds, "repeats": len(w["runs_s"])})
    floor = rows[0]["ms_per_sim_s"]
    for r in rows:
        r["x_floor"] = r["ms_per_sim_s"] / floor if floor > 0 else None
        r["real_time_factor"] = 1e3 / r["ms_per_sim_s"] if r["ms_per_sim_s"] > 0 else None
    if progress is not None:
        progress("cell build from a URDF arm with meshes")
    build = build_times(settings.wall_repeats)
    return {
        "build": build,
        "experiment_cell": experiment,
        "sim_seconds": seconds,
        "physics_dt_s": dt,
        "control_period_s": T,
        "substeps": int(round(T / dt)),
        "nq": int(m.nq), "nv": int(m.nv), "nbody": int(m.nbody), "ngeom": int(m.ngeom),
        "mj_step_us": 1e3 * floor * dt,
        "rows": rows,
    }
