"""MuJoCo scene generated from the robot descriptions (design principle 6: one description, placed twice).

`arm_spec(robot, ...)` builds one arm as an `mujoco.MjSpec` from the same
`Robot` object the controller's Pinocchio model is built from: body i frame
= joint i frame (a DH robot: DH placements, hinge about z, the thesis path;
any other serial arm of 6 or 7 revolute joints: the Pinocchio model's joint
placements and axes), link inertials (fullinertia), armature, joint ranges,
torque-limited motors, friction and the joint-2 balancer (DH robots only).
Visuals: the robot's meshes (`robot.visuals`: (joint index 0..n, X_JG, mesh
path, scale), index 0 = the base frame B) where it has them, capsules
otherwise; visual geoms have no mass and no contacts, so they change
nothing in the dynamics. `build_scene(config, robot1, robot2)` attaches the
arm twice with name prefixes ("r1/", "r2/"), at `robot1.X_WB` and
`robot2.X_WB`, and adds the work-piece (`workpiece.py`: the plate, a
cylinder or a sphere).

Friction (thesis 2.3.1.3, `compliant.dynamics.friction`, drive-train
velocities w = K qd with w6 = qd6 + c56 qd5): joints 1-5 carry their own
drive train (joint `damping` = viscous, `frictionloss` = static level Fs);
the sixth drive train is a fixed tendon q6 + c56 q5 with the same two
attributes, so the coupling is exact and implicit. The Stribeck drop from
Fs to the Coulomb level Fc while sliding is the plant's explicit correction
(`forces.py`). The dry-friction constraints use solref time constant
2 * timestep (the stiffest MuJoCo allows) and impedance 0.99, so stiction
holds (creep below 1e-4 rad/s) and sliding friction saturates at Fs
already at low speed. Balancer: a spatial tendon between sites A (link 1) and B
(link 2) from `robot.balancer.anchor_points()`, stiffness k, spring length
L0 - F0/k, so its tension is F0 + k (L - L0) as in `compliant.dynamics.balancer`.

Contacts: only the ball of robot 1 and the work-piece touch (an explicit
contact pair; every geom has contype = conaffinity = 0), with solref time
constant `config.contact_timeconst` (>= 2 timesteps) and MuJoCo's default
solimp: the normal force is a stiff penalty on the penetration, so at rest
it equals what the tool spring (in series) pushes with, F(x) of
`SpringTable` plus the plunger's weight along the normal; the contact normal
is the work-piece's surface normal (sphere-sphere, sphere-cylinder and
sphere-box are MuJoCo's analytic colliders).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from ..model.dh import dh_transform
from ..model.robot import Robot
from ..model.tools import ATI_DELTA_HEIGHT, ATI_DELTA_RADIUS
from .config import CellConfig
from .geometry import transform
from .inertia import Body, combine, full_inertia
from .plate import PlateModel
from .tool import SpringTable, split_rigid_tool, split_tool
from .workpiece import WorkpieceModel

ARM_RGBA = {"r1": (0.85, 0.55, 0.15, 1.0), "r2": (0.25, 0.45, 0.8, 1.0)}
LINK_RADIUS = (0.11, 0.10, 0.08, 0.07, 0.05, 0.04)  # visual capsules [m]
PLATE_JOINTS = ("x", "y", "z", "rx", "ry", "rz")
# Dry-friction constraint impedance: MuJoCo's soft friction lets a joint creep
# under a load below Fs at v ~ (1 - d)/d * a_load / b; d = 0.99 (default 0.9)
# cuts the creep tenfold (about 5e-5 rad/s at joint 1 under 0.9 Fs).
FRICTION_SOLIMP = [0.99, 0.99, 0.001, 0.5, 2.0]
# The pad's six joint springs are integrated explicitly (implicitfast treats damping implicitly,
# stiffness not): a held piece whose fastest pad mode has omega * timestep above this is refused
# (the thesis plate: 250 rad/s, 0.25 at 1 ms; a 0.2 kg sphere: about 1.4, and it diverges).
PAD_MAX_RATE_STEP = 0.5


def _poly(c: float):
    """MuJoCo 4 stiffness / damping attributes are polynomial coefficients (we set the linear one); 3.x takes a float."""
    return [float(c), 0.0, 0.0] if _POLY else float(c)


_POLY = np.ndim(mujoco.MjSpec().worldbody.add_body().add_joint().damping) > 0


def _quat(R) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


def _set_pose(obj, T) -> None:
    obj.pos = np.asarray(T[:3, 3], float)
    obj.quat = _quat(T[:3, :3])


def _set_inertial(body, b: Body) -> None:
    body.explicitinertial = True
    body.mass = float(b.mass)
    body.ipos = np.asarray(b.com, float)
    body.fullinertia = full_inertia(b.I)


def _visual(body, **kw):
    g = body.add_geom(**kw)
    g.contype = 0
    g.conaffinity = 0
    g.group = 1
    g.mass = 0.0
    return g


def _link6_inertial(robot: Robot, extra: Body | None) -> Body:
    """The last link's inertial (link 6 of the RX160), with `extra` (the tool's flange-fixed part) added."""
    L = robot.links[-1]
    b = Body(float(L.mass), np.asarray(L.com, float), np.asarray(L.inertia, float))
    return combine(b, extra) if extra is not None and extra.mass > 0 else b


def arm_spec(robot: Robot, config: CellConfig, tag: str) -> mujoco.MjSpec:
    """One arm with its tool as an MjSpec (names without prefix; `build_scene` adds "r1/" or "r2/").

    tag "r1": the spring tool with the F/T sensor (robot 1), or a rigid tool with it (a scenario's
    robot1.tool = "rigid": no slide joint, its tip ball on the sensor body); "r2": a rigid tool (robot 2's gripper).
    """
    if robot.links is None or len(robot.links) != robot.n:
        raise ConfigError(f"{robot.name}: the simulated cell needs one link inertial per joint (Robot.from_dh or Robot.from_urdf)")
    if robot.n not in (6, 7):
        raise ConfigError(f"{robot.name}: the simulated cell supports arms of 6 or 7 joints, got n = {robot.n}")
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    rgba = ARM_RGBA.get(tag, (0.6, 0.6, 0.6, 1.0))
    base = spec.worldbody.add_body(name="base")
    fr = robot.friction.params if (config.friction and robot.friction is not None) else None
    c56 = fr.coupling56 if fr is not None else 0.0
    if robot.dh is not None and robot.n == 6:
        bodies = _dh_bodies(spec, robot, config, base, rgba, fr, c56)
    else:
        bodies = _joint_bodies(spec, robot, config, base, rgba, fr, c56)
    link6 = bodies[-1]  # the last link (link 6 of the RX160), its frame the flange
    link6.add_site(name="flange")
    if fr is not None and c56 != 0.0:
        t = spec.add_tendon(name="drive6")
        t.wrap_joint("j5", float(c56))
        t.wrap_joint("j6", 1.0)
        t.damping = _poly(fr.viscous[5])
        t.frictionloss = float(fr.static[5])
        t.solref_friction = [2.0 * config.timestep_s, 1.0]
        t.solimp_friction = FRICTION_SOLIMP
    if config.balancer and robot.balancer is not None:
        if robot.dh is None:
            raise ConfigError(f"{robot.name}: the balancer tendon needs a DH robot (its anchors are in DH frames 1 and 2)")
        _add_balancer(spec, robot, bodies)
    if tag == "r1" and robot.tool is not None and robot.tool.spring:
        _add_spring_tool(spec, robot, link6, config)
    elif tag == "r1" and robot.tool is not None and robot.tool.sensor_height > 0:
        _add_rigid_sensed_tool(spec, robot, link6, config)
    else:
        _add_rigid_tool(robot, link6, rgba)
    return spec


def _drive(spec, robot: Robot, config: CellConfig, b, i: int, axis, fr, c56):
    """Joint j(i+1) of body b: hinge, range, armature, friction (its own drive train unless coupled), motor."""
    lim = robot.limits
    j = b.add_joint(name=f"j{i + 1}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis)
    j.range = [float(lim.lower[i]), float(lim.upper[i])]
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.armature = float(robot.armature[i])
    if fr is not None and not (i == 5 and c56 != 0.0):
        j.damping = _poly(fr.viscous[i])
        j.frictionloss = float(fr.static[i])
        j.solref_friction = [2.0 * config.timestep_s, 1.0]
        j.solimp_friction = FRICTION_SOLIMP
    a = spec.add_actuator(name=f"m{i + 1}", target=f"j{i + 1}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    a.set_to_motor()
    if config.torque_limits:
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = [-float(lim.tau_max[i]), float(lim.tau_max[i])]


def _hinge_axis(jm) -> np.ndarray:
    """Unit hinge axis of a Pinocchio revolute joint model (in its joint frame)."""
    kind = jm.shortname()
    fixed = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
    if kind in fixed:
        return np.array(fixed[kind])
    if kind == "JointModelRevoluteUnaligned":
        a = np.array(jm.extract().axis, dtype=float)
        return a / np.linalg.norm(a)
    raise ConfigError(f"joint model {kind} is not supported by the simulated cell; valid: revolute joints "
                      "(JointModelRX, RY, RZ, RevoluteUnaligned)")


def _homogeneous(M: pin.SE3) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = M.rotation
    T[:3, 3] = M.translation
    return T


def _mesh_visuals(spec, robot: Robot) -> dict:
    """{joint index: [(mesh name, X_JG)]} with one MuJoCo mesh asset per visual of `robot.visuals`."""
    out: dict = {}
    for k, (j, X_JG, path, scale) in enumerate(getattr(robot, "visuals", ()) or ()):
        name = f"mesh{k}"
        spec.add_mesh(name=name, file=str(path), scale=np.asarray(scale, float).reshape(3))
        out.setdefault(int(j), []).append((name, np.asarray(X_JG, float)))
    return out


def _add_meshes(body, meshes, rgba) -> None:
    for name, X_JG in meshes:
        g = _visual(body, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, rgba=rgba)
        _set_pose(g, X_JG)


def _joint_bodies(spec, robot: Robot, config: CellConfig, base, rgba, fr, c56) -> list:
    """Bodies link1..linkn of any serial arm from its Pinocchio model: body i at jointPlacements[i], its hinge axis.

    The first placement includes the base placement X_WB (Robot.from_urdf / from_dh fold it in);
    the scene places the base at X_WB, so body 1 sits at X_WB^-1 jointPlacements[1].
    """
    model, n = robot.model, robot.n
    for jid in range(1, n + 1):
        if model.parents[jid] != jid - 1:
            raise ConfigError(f"{robot.name}: the simulated cell needs a serial chain; joint {jid} hangs on joint {model.parents[jid]}")
    meshes = _mesh_visuals(spec, robot)
    if 0 in meshes:
        _add_meshes(base, meshes[0], rgba)
    else:
        _visual(base, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.08, 0.05, 0], pos=[0, 0, 0.05], rgba=rgba)
    X_BW = np.linalg.inv(np.asarray(robot.X_WB, float))
    T = [_homogeneous(model.jointPlacements[jid]) for jid in range(1, n + 1)]
    T[0] = X_BW @ T[0]
    parent, bodies = base, []
    for i in range(n):
        b = parent.add_body(name=f"link{i + 1}")
        _set_pose(b, T[i])
        _drive(spec, robot, config, b, i, _hinge_axis(model.joints[i + 1]), fr, c56)
        if i < n - 1:  # the last link's inertial goes with the tool (_add_rigid_tool, _add_spring_tool)
            L = robot.links[i]
            _set_inertial(b, Body(float(L.mass), np.asarray(L.com, float), np.asarray(L.inertia, float)))
        r = LINK_RADIUS[min(i, len(LINK_RADIUS) - 1)] * 0.6
        if i + 1 in meshes:
            _add_meshes(b, meshes[i + 1], rgba)
        elif i < n - 1 and np.linalg.norm(T[i + 1][:3, 3]) > 1e-6:
            _visual(b, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=np.r_[np.zeros(3), T[i + 1][:3, 3]], size=[r, 0, 0], rgba=rgba)
        else:
            _visual(b, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0], rgba=rgba)
        bodies.append(b)
        parent = b
    return bodies


def _dh_bodies(spec, robot: Robot, config: CellConfig, base, rgba, fr, c56) -> list:
    """Bodies link1..link6 of a 6-axis DH robot (the thesis arms): body i frame = DH frame i, hinge about z."""
    _visual(base, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.2, 0.1, 0], pos=[0, 0, 0.1], rgba=rgba)
    parent = base
    bodies = []
    for i, row in enumerate(robot.dh):
        b = parent.add_body(name=f"link{i + 1}")
        _set_pose(b, dh_transform(row, 0.0))
        _drive(spec, robot, config, b, i, [0, 0, 1], fr, c56)  # the joint and its motor (the same MjModel as before)
        if i < 5:
            L = robot.links[i]
            _set_inertial(b, Body(float(L.mass), np.asarray(L.com, float), np.asarray(L.inertia, float)))
            p_next = dh_transform(robot.dh[i + 1], 0.0)[:3, 3]
            if np.linalg.norm(p_next) > 1e-6:
                _visual(b, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=np.r_[np.zeros(3), p_next], size=[LINK_RADIUS[i], 0, 0], rgba=rgba)
            else:
                _visual(b, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[LINK_RADIUS[i], 0, 0], rgba=rgba)
        bodies.append(b)
        parent = b
    return bodies


def _add_balancer(spec, robot: Robot, bodies) -> None:
    p = robot.balancer.params
    if p.k <= 0:
        raise ConfigError(f"{robot.name}: balancer stiffness k must be > 0 N/m for the MuJoCo tendon, got {p.k}")
    pA, pB = robot.balancer.anchor_points(robot.dh[1])
    bodies[0].add_site(name="bal_A", pos=pA, size=[0.01, 0, 0])
    bodies[1].add_site(name="bal_B", pos=pB, size=[0.01, 0, 0])
    t = spec.add_tendon(name="balancer")
    t.wrap_site("bal_A")
    t.wrap_site("bal_B")
    t.stiffness = _poly(p.k)
    Ls = float(p.free_length)
    t.springlength = [Ls, Ls]
    t.width = 0.01


def _add_rigid_tool(robot: Robot, link6, rgba) -> None:
    tool = robot.tool
    _set_inertial(link6, _link6_inertial(robot, None))
    g = link6.add_body(name="tool")
    if tool is not None and tool.mass > 0:
        _set_inertial(g, Body(tool.mass, np.asarray(tool.com_F, float), np.asarray(tool.inertia_com, float)))
    L = tool.length(0.0) if tool is not None else 0.0
    if L > 0:
        _visual(g, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.04, 0.03, 0.5 * L], pos=[0, 0, 0.5 * L], rgba=rgba)
    g.add_site(name="tip", pos=[0, 0, L])


def _add_sensor(spec, robot: Robot, link6, tool_body: Body):
    """Robot 1's F/T transducer: the body "ft" at the gauges (sensor mount about z_F) with `tool_body` (in F), its site and sensors."""
    tool = robot.tool
    c, s = np.cos(robot.sensor_mount_rad), np.sin(robot.sensor_mount_rad)
    X_FS = transform(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]), (0.0, 0.0, tool.sensor_height))
    X_SF = np.linalg.inv(X_FS)
    ft = link6.add_body(name="ft")
    _set_pose(ft, X_FS)
    _set_inertial(ft, tool_body.moved(X_SF))
    ft.add_site(name="ft", size=[0.01, 0, 0])
    for kind, name in ((mujoco.mjtSensor.mjSENS_FORCE, "ft_force"), (mujoco.mjtSensor.mjSENS_TORQUE, "ft_torque")):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="ft")
    _visual(ft, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[ATI_DELTA_RADIUS, 0.5 * ATI_DELTA_HEIGHT, 0],
            pos=[0, 0, -0.5 * tool.sensor_height], rgba=(0.7, 0.7, 0.7, 1))
    return ft, X_SF


def _tip_ball(body, radius: float, center) -> None:
    ball = body.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0])
    ball.pos = center
    ball.contype = 0
    ball.conaffinity = 0
    ball.mass = 0.0
    ball.rgba = [0.9, 0.9, 0.95, 1]


def _add_rigid_sensed_tool(spec, robot: Robot, link6, config: CellConfig) -> None:
    """A rigid tool on robot 1 (`tool.split_rigid_tool`): the transducer, then one rigid body to the tip ball; no slide joint."""
    tool = robot.tool
    parts = split_rigid_tool(tool, config.tip_radius_m, config.tool.gauge_fraction)
    _set_inertial(link6, _link6_inertial(robot, parts.flange_part if parts.flange_part.mass > 0 else None))
    ft, X_SF = _add_sensor(spec, robot, link6, parts.tool_body)
    L = parts.tip_F[2] - tool.sensor_height
    _visual(ft, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.02, 0.5 * (L - config.tip_radius_m), 0],
            pos=[0, 0, 0.5 * (L - config.tip_radius_m)], rgba=(0.3, 0.3, 0.3, 1))
    _tip_ball(ft, config.tip_radius_m, (X_SF @ np.r_[parts.ball_center_F, 1.0])[:3])
    tip = ft.add_site(name="tip")
    _set_pose(tip, X_SF @ transform(p=parts.tip_F))  # flange-aligned, as the controller's "tip" frame


def _add_spring_tool(spec, robot: Robot, link6, config: CellConfig) -> None:
    tool, model = robot.tool, config.tool
    parts = split_tool(tool, model)
    _set_inertial(link6, _link6_inertial(robot, parts.flange_part))
    c, s = np.cos(robot.sensor_mount_rad), np.sin(robot.sensor_mount_rad)
    X_FS = transform(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]), (0.0, 0.0, tool.sensor_height))
    X_SF = np.linalg.inv(X_FS)
    ft = link6.add_body(name="ft")
    _set_pose(ft, X_FS)
    _set_inertial(ft, parts.tool_body.moved(X_SF))
    ft.add_site(name="ft", size=[0.01, 0, 0])
    grey, dark = (0.7, 0.7, 0.7, 1), (0.3, 0.3, 0.3, 1)
    cyl = mujoco.mjtGeom.mjGEOM_CYLINDER
    _visual(ft, type=cyl, size=[ATI_DELTA_RADIUS, 0.5 * ATI_DELTA_HEIGHT, 0], pos=[0, 0, -0.5 * tool.sensor_height], rgba=grey)
    L0 = parts.tip_F[2] - tool.sensor_height
    _visual(ft, type=cyl, size=[0.03, 0.5 * (L0 - 0.04), 0], pos=[0, 0, 0.5 * (L0 - 0.04)], rgba=dark)
    pl = ft.add_body(name="plunger")
    _set_inertial(pl, parts.plunger.moved(X_SF))
    travel = SpringTable().travel
    j = pl.add_joint(name="spring", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, -1])
    j.range = [0.0, travel]
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.damping = _poly(model.damping_nspm)
    j.solref_limit = [config.contact_timeconst, 1.0]
    ball = pl.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[model.ball_radius_m, 0, 0])
    ball.pos = (X_SF @ np.r_[parts.ball_center_F, 1.0])[:3]
    ball.contype = 0
    ball.conaffinity = 0
    ball.mass = 0.0
    ball.rgba = [0.9, 0.9, 0.95, 1]
    tip = pl.add_site(name="tip")
    _set_pose(tip, X_SF @ transform(p=parts.tip_F))  # flange-aligned, as the controller's "tip" frame
    for kind, name in ((mujoco.mjtSensor.mjSENS_FORCE, "ft_force"), (mujoco.mjtSensor.mjSENS_TORQUE, "ft_torque")):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="ft")


def _add_plate(spec, parent, X_parent_pad, plate: PlateModel, joints, stiffness=None, damping=None,
               workpiece: WorkpieceModel | None = None):
    """The work-piece body (named "plate" whatever its shape), its pad frame at X_parent_pad; joints: the pad's six."""
    wp = WorkpieceModel() if workpiece is None else workpiece
    body = parent.add_body(name="plate")
    _set_pose(body, X_parent_pad)
    inert = wp.body_from_back(plate)
    _set_inertial(body, inert)
    if joints:
        axes = np.eye(3)
        for k, name in enumerate(PLATE_JOINTS):
            kind = mujoco.mjtJoint.mjJNT_SLIDE if k < 3 else mujoco.mjtJoint.mjJNT_HINGE
            j = body.add_joint(name=f"plate_{name}", type=kind, axis=axes[k % 3])
            j.stiffness = _poly(stiffness[k])
            j.damping = _poly(damping[k])
    if wp.shape == "plate":
        g = body.add_geom(name="plate", type=mujoco.mjtGeom.mjGEOM_BOX, size=plate.half_sizes, pos=inert.com)
    elif wp.shape == "cylinder":  # axis along z_P
        g = body.add_geom(name="plate", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[wp.radius_m, 0.5 * wp.length_m, 0], pos=inert.com)
    else:
        g = body.add_geom(name="plate", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[wp.radius_m, 0, 0], pos=inert.com)
    g.contype = 0
    g.conaffinity = 0
    g.mass = 0.0
    g.rgba = [0.75, 0.6, 0.4, 1]
    body.add_site(name="plate_front", pos=[0, -wp.back_y(plate), 0])  # frame P (the plate: its front-face centre)
    body.add_site(name="plate_pad")
    return body


@dataclass(frozen=True)
class SceneSpec:
    """The compiled scene and the spec it came from."""

    spec: mujoco.MjSpec
    model: mujoco.MjModel


def build_scene(config: CellConfig, robot1: Robot, robot2: Robot | None = None) -> SceneSpec:
    """Compile the cell: robot 1 ("r1/"), robot 2 ("r2/") if configured, the plate, the contact pair."""
    spec = mujoco.MjSpec()
    spec.modelname = "compliant_cell"
    spec.compiler.degree = False
    spec.option.timestep = config.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81 if config.gravity else 0.0]
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.worldbody.add_light(pos=[1.2, -1.0, 4.0], dir=[0, 0.2, -1])
    _visual(spec.worldbody, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.05], pos=[1.2, 0.3, 0], rgba=(0.9, 0.9, 0.9, 1))
    arms = [("r1", robot1)]
    if config.robot2:
        if robot2 is None:
            raise ConfigError("CellConfig.robot2 = True needs a robot2 (e.g. compliant.robots.rx160l())")
        arms.append(("r2", robot2))
    for tag, robot in arms:
        frame = spec.worldbody.add_frame()
        _set_pose(frame, robot.X_WB)
        spec.attach(arm_spec(robot, config, tag), prefix=f"{tag}/", frame=frame)
    geom, wp = config.geometry, config.workpiece
    if config.plate == "held":
        stiff = geom.pad.stiffness()
        body = wp.body_from_back(geom.plate)
        damp = geom.pad.damping(body)
        w = geom.pad.mode_rates(body)
        if w.max() * config.timestep_s > PAD_MAX_RATE_STEP:  # the pad's joint springs are explicit in MuJoCo
            raise ConfigError(
                f"the held work-piece ({wp.shape}, {body.mass:.3g} kg) rings on its pad at up to {w.max():.0f} rad/s, "
                f"too fast for timestep_s = {config.timestep_s} s (omega dt = {w.max() * config.timestep_s:.2f} > "
                f"{PAD_MAX_RATE_STEP}); valid: a heavier or larger piece, a softer pad or a smaller timestep_s")
        tool_len = robot2.tool.length(0.0) if robot2.tool is not None else 0.0
        X_tool_pad = transform(p=(0.0, 0.0, tool_len)) @ np.linalg.inv(geom.X_pad_G())
        _add_plate(spec, spec.body("r2/tool"), X_tool_pad, geom.plate, True, stiff, damp, workpiece=wp)
    elif config.plate == "fixed":
        if wp.shape == "plate" and wp.X_WP is None:  # the thesis plate, as it always was
            X_W_pad = geom.X_WP() @ geom.X_P_pad()
        else:
            X_W_pad = wp.fixed_pose(geom.X_WP()) @ wp.X_P_pad(geom.plate)
        _add_plate(spec, spec.worldbody, X_W_pad, geom.plate, False, workpiece=wp)
    if config.plate != "none" and spec.geom("r1/ball") is not None:
        tc, zeta = config.contact_timeconst, config.contact_dampratio
        fs, ft_, fr_ = config.tool.friction
        spec.add_pair(
            name="ball_plate",
            geomname1="r1/ball",
            geomname2="plate",
            condim=3,
            friction=[fs, fs, ft_, fr_, fr_],
            solref=[tc, zeta],
        )
    try:
        model = spec.compile()
    except ValueError as e:  # MuJoCo compile errors
        raise ConfigError(f"the cell's MJCF does not compile: {e}") from e
    return SceneSpec(spec, model)
