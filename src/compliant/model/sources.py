"""Where an arm comes from: a built-in (`rx160`, `rx160l`), a URDF file, or an example-robot-data model by name.

`robot_from_urdf(path, base_link, tip_link)` turns the serial chain from the
base link to the tip link of a URDF into a `Robot`:

- the chain must be 6 or 7 one-DoF joints (revolute, continuous or
  prismatic); every other joint (fingers, joints above the base link) is
  locked [simplification] at 0, or at the middle of its range when 0 lies
  outside it, and what it carries becomes part of the link it is fixed to;
- the base link frame is placed at `X_WB` (default identity): whatever lies
  upstream of it is folded into the first joint's placement;
- the last joint is re-expressed so that its frame IS the tip link's frame
  (the Robot's flange, sensor and tip frames hang on the last joint's frame,
  the tool along its z axis). This needs the tip link's origin on the last
  joint's axis [simplification: true of a flange, which the tip link should
  be]; the kinematics and dynamics are those of the URDF (tests hold FK of the
  tip link, M(q) and g(q) equal to the full URDF model's).

What a URDF does not say, and what this module puts there:

- friction [est]: `estimated_friction(tau_max)`, the RX160's nominal friction
  as fractions of its torque limits, applied to this arm's torque limits;
- armature [est]: 0 unless given. A URDF has no rotor inertia, and no scaling
  from the RX160's reflected inertias (gear ratio squared) to another arm is
  more than a guess; the rigid-body inertia alone is the URDF's own model;
- encoder resolution [est]: 1e-5 rad per joint (the URDF has none);
- continuous joints become revolute ones with the range [-2 pi, 2 pi]
  [simplification: the UR convention].

`EXAMPLE_ROBOTS` names models of example-robot-data (the Pinocchio project's
URDF package, `pip install 'compliant[robots]'`) with their base and tip links.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from .dh import JointLimits
from .friction import NOMINAL_FRICTION, FrictionModel, FrictionParams
from .robot import LinkInertial, Robot
from .rx160 import limits as rx160_limits
from .rx160 import rx160, rx160l
from .tools import Tool

D2R = np.pi / 180.0
BUILT_IN = ("rx160", "rx160l")

#: name -> (URDF path inside example-robot-data's `robots` folder, base link, tip link)
EXAMPLE_ROBOTS = {
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "base_link", "tool0"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "base_link", "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_link8"),  # with its hand, fingers locked
}

MIN_JOINTS, MAX_JOINTS = 6, 7
#: An axis within this of a coordinate axis is that axis (URDFs write pi/2 as 1.57079632679, 5e-12 short).
AXIS_TOL = 1e-9
#: The tip link's origin may lie at most this far [m] from the last joint's axis.
ON_AXIS_TOL = 1e-9
ENCODER_RES_EST = 1e-5  # rad [est]
CONTINUOUS_RANGE = 2.0 * np.pi  # rad, a continuous joint's range either side of 0 [simplification]
MESH_SUFFIXES = (".stl", ".obj")  # what MuJoCo reads (and .msh, which URDFs do not use)

_REVOLUTE = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1),
             "JointModelRUBX": (1, 0, 0), "JointModelRUBY": (0, 1, 0), "JointModelRUBZ": (0, 0, 1)}
_PRISMATIC = {"JointModelPX": (1, 0, 0), "JointModelPY": (0, 1, 0), "JointModelPZ": (0, 0, 1)}
_CONTINUOUS = ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")
_ALIGNED = {("R", 0): pin.JointModelRX, ("R", 1): pin.JointModelRY, ("R", 2): pin.JointModelRZ,
            ("P", 0): pin.JointModelPX, ("P", 1): pin.JointModelPY, ("P", 2): pin.JointModelPZ}


# ------------------------------------------------------------------ example-robot-data
def _example_robot_files(name: str) -> tuple[Path, Path]:
    """(URDF file, package dir for `package://` URIs) of an example-robot-data model."""
    if name not in EXAMPLE_ROBOTS:
        raise ConfigError(f"unknown example robot {name!r}; valid: {', '.join(sorted(EXAMPLE_ROBOTS))}")
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise ConfigError(f"robot {name!r} needs the example-robot-data package: pip install 'compliant[robots]'") from None
    rel = "example-robot-data/robots/" + EXAMPLE_ROBOTS[name][0]
    for f in dist.files or ():
        if f.as_posix().endswith("/" + rel):
            path = Path(dist.locate_file(f))
            # package://example-robot-data/robots/... resolves against the folder that holds example-robot-data
            return path, path.parents[rel.count("/")]
    raise ConfigError(f"robot {name!r}: example-robot-data {dist.version} has no {EXAMPLE_ROBOTS[name][0]}; "
                      f"reinstall it (pip install 'compliant[robots]')")


def example_robot_urdf(name: str) -> Path:
    """The URDF file of example-robot-data's model `name` (a key of EXAMPLE_ROBOTS), or ConfigError."""
    return _example_robot_files(name)[0]


# ------------------------------------------------------------------ friction [est]
def estimated_friction(tau_max) -> FrictionParams:
    """[est] Friction for an arm with torque limits `tau_max` (n,) [N m] that states none.

    Coulomb, static and viscous terms of the RX160's nominal friction
    (`NOMINAL_FRICTION`) divided by the RX160's torque limits give fractions
    per joint (Coulomb 0.076-0.10 of tau_max, viscous 0.080-0.14 s/rad); an
    n-joint arm takes them interpolated along its chain (joint 1 -> RX160
    joint 1, joint n -> RX160 joint 6; n = 6 takes them as they are), times
    its own torque limits. Stribeck velocity and exponent are the RX160's;
    the wrist coupling is 0 (joints independent).
    """
    tau_max = np.asarray(tau_max, dtype=float)
    n = tau_max.size
    ref = rx160_limits().tau_max
    s = np.linspace(0.0, ref.size - 1.0, n)
    k = np.arange(ref.size)

    def scaled(x):
        return np.interp(s, k, np.asarray(x) / ref) * tau_max

    p = NOMINAL_FRICTION
    return FrictionParams(
        coulomb=scaled(p.coulomb),
        static=scaled(p.static),
        stribeck_velocity=np.interp(s, k, p.stribeck_velocity),
        stribeck_exponent=np.interp(s, k, p.stribeck_exponent),
        viscous=scaled(p.viscous),
        coupling56=0.0,
    )


# ------------------------------------------------------------------ URDF
def _axis_of(joint) -> tuple[str, np.ndarray] | None:
    """('R' or 'P', unit axis in the joint frame) of a 1-DoF joint model, or None."""
    kind = joint.shortname()
    if kind in _REVOLUTE:
        return "R", np.array(_REVOLUTE[kind], float)
    if kind in _PRISMATIC:
        return "P", np.array(_PRISMATIC[kind], float)
    if kind in ("JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned", "JointModelPrismaticUnaligned"):
        a = np.array(joint.extract().axis, float)
        return ("P" if "Prismatic" in kind else "R"), a / np.linalg.norm(a)
    return None


def _joint_model(kind: str, axis: np.ndarray):
    """RX/RY/RZ (PX/PY/PZ) when `axis` is +x/+y/+z within AXIS_TOL, else the unaligned joint."""
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1.0
        if np.max(np.abs(axis - e)) <= AXIS_TOL:
            return _ALIGNED[kind, i]()
    return pin.JointModelRevoluteUnaligned(axis) if kind == "R" else pin.JointModelPrismaticUnaligned(axis)


def _list(names, k: int = 8) -> str:
    names = list(names)
    return ", ".join(names[:k]) + (f", ... ({len(names)} in all)" if len(names) > k else "")


def _chain(full: pin.Model, fname: str, base_link: str, tip_link: str) -> list[int]:
    """Joint ids of the full model from the base link down to the tip link, checked."""
    links = [f.name for f in full.frames if f.type == pin.FrameType.BODY]
    for what, link in (("base", base_link), ("tip", tip_link)):
        if link not in links:
            raise ConfigError(f"{what} link {link!r} is not in {fname}; its links: {_list(links)}")
    jb = full.frames[full.getFrameId(base_link, pin.FrameType.BODY)].parentJoint
    jt = full.frames[full.getFrameId(tip_link, pin.FrameType.BODY)].parentJoint
    support = list(full.supports[jt])
    if jb not in support:
        raise ConfigError(f"{fname}: not a serial chain from base {base_link!r} to tip {tip_link!r}: "
                          f"the tip is not below the base (joint {full.names[jb]!r} is not above it)")
    chain = support[support.index(jb) + 1:]
    for j in chain:
        if _axis_of(full.joints[j]) is None:
            raise ConfigError(f"{fname}: joint {full.names[j]!r} on the chain from {base_link!r} to {tip_link!r} "
                              f"is a {full.joints[j].shortname()}; valid: 1-DoF revolute, continuous or prismatic")
    if not MIN_JOINTS <= len(chain) <= MAX_JOINTS:
        raise ConfigError(f"{fname}: the chain from {base_link!r} to {tip_link!r} has {len(chain)} joints; "
                          f"the task-space laws need {MIN_JOINTS} or {MAX_JOINTS}")
    return chain


def _lock_config(full: pin.Model, locked: list[int]) -> np.ndarray:
    """q of the full model with each locked 1-DoF joint at 0, or mid-range when 0 lies outside its range."""
    q = pin.neutral(full)
    for j in locked:
        iq = full.idx_qs[j]
        if full.nqs[j] == 1:
            lo, hi = full.lowerPositionLimit[iq], full.upperPositionLimit[iq]
            if np.isfinite(lo) and np.isfinite(hi) and not lo <= 0.0 <= hi:
                q[iq] = 0.5 * (lo + hi)
    return q


def _limits(red: pin.Model, fname: str) -> JointLimits:
    n = red.njoints - 1
    lo, hi, v, tau = (np.empty(n) for _ in range(4))
    for j in range(1, n + 1):
        name, iq, iv = red.names[j], red.idx_qs[j], red.idx_vs[j]
        if red.joints[j].shortname() in _CONTINUOUS:
            lo[j - 1], hi[j - 1] = -CONTINUOUS_RANGE, CONTINUOUS_RANGE
        else:
            lo[j - 1], hi[j - 1] = red.lowerPositionLimit[iq], red.upperPositionLimit[iq]
            if not (abs(lo[j - 1]) < 1e100 and abs(hi[j - 1]) < 1e100 and lo[j - 1] < hi[j - 1]):
                raise ConfigError(f"{fname}: joint {name!r} has the range [{lo[j - 1]:.6g}, {hi[j - 1]:.6g}]; "
                                  f"give it <limit lower=... upper=...> with lower < upper")
        v[j - 1], tau[j - 1] = red.velocityLimit[iv], red.effortLimit[iv]
        for what, x in (("velocity", v[j - 1]), ("effort", tau[j - 1])):
            if not 0.0 < x < 1e100:
                raise ConfigError(f"{fname}: joint {name!r} has no {what} limit ({x:.6g}); give it <limit {what}=...> > 0")
    return JointLimits(lo, hi, v.copy(), v, tau, np.full(n, ENCODER_RES_EST))


def _visuals(vis: pin.GeometryModel, col: pin.GeometryModel, re_express: dict) -> tuple:
    """(joint, X_JG, mesh file, scale) per mesh: a link's visual meshes, or its collision meshes when a visual
    is not STL/OBJ. Primitive shapes (boxes, cylinders) are left out [simplification]."""

    def is_mesh(g):
        return g.meshPath.lower().endswith(MESH_SUFFIXES)

    by_link: dict[int, list] = {}
    for g in vis.geometryObjects:
        by_link.setdefault(g.parentFrame, []).append(g)
    out = []
    for frame, objs in by_link.items():
        if not all(is_mesh(g) for g in objs):
            objs = [g for g in col.geometryObjects if g.parentFrame == frame]
        for g in objs:
            if is_mesh(g):
                X = re_express.get(g.parentJoint, pin.SE3.Identity()) * g.placement
                out.append((int(g.parentJoint), X.homogeneous.copy(), str(Path(g.meshPath).resolve()),
                            np.array(g.meshScale, float)))
    return tuple(out)


def robot_from_urdf(
    path,
    base_link: str | None,
    tip_link: str | None,
    *,
    name: str | None = None,
    X_WB=None,
    tool: Tool | None = None,
    sensor_mount_rad: float = 0.0,
    package_dirs=None,
    armature=None,
    visuals: bool = True,
) -> Robot:
    """The Robot of the serial chain from `base_link` to `tip_link` of a URDF (module docstring).

    base_link None: the URDF's root link. The tip link's frame becomes the
    flange (the tool along its z axis); the base link's frame sits at X_WB.
    Limits come from the URDF; friction, armature and encoder resolution are
    [est] (module docstring). visuals: fill `robot.visuals` from the URDF's
    meshes (`package_dirs` resolves `package://` URIs). ConfigError, one line,
    for a file, link, chain or joint that does not fit.
    """
    path = Path(path)
    fname = path.name
    if not tip_link:
        raise ConfigError(f"{fname}: a URDF arm needs its tip link named (tip_link = ...), got {tip_link!r}")
    if not path.is_file():
        raise ConfigError(f"cannot read URDF {str(path)!r}: no such file")
    parsed = _parsed(path, base_link, tip_link, tuple(str(d) for d in (package_dirs or [])), bool(visuals))
    full_name, red, n, base, X_JT, limits, meshes = parsed
    X_WB = np.eye(4) if X_WB is None else np.asarray(X_WB, dtype=float)
    if X_WB.shape != (4, 4):
        raise ConfigError(f"X_WB must be a (4, 4) homogeneous transform, got shape {X_WB.shape}")
    X_WU = pin.SE3(X_WB[:3, :3].copy(), X_WB[:3, 3].copy()) * base.inverse()  # W from the URDF root
    skeleton = pin.Model()
    bodies = []
    for j in range(1, n + 1):
        kind, a = _axis_of(red.joints[j])
        P, I = red.jointPlacements[j], red.inertias[j]
        if j == 1:
            P = X_WU * P
        if j == n:
            P = P * X_JT
            a = X_JT.rotation.T @ a
            I = I.se3Action(X_JT.inverse())
        skeleton.addJoint(j - 1, _joint_model(kind, a), P, red.names[j])
        bodies.append(LinkInertial(float(I.mass), np.array(I.lever, float), np.array(I.inertia, float)))
    robot = Robot.from_chain(name or full_name, skeleton, bodies, limits, X_WB=X_WB, tool=tool,
                             sensor_mount_rad=sensor_mount_rad, armature=armature)
    robot.friction = FrictionModel(estimated_friction(robot.limits.tau_max))
    robot.visuals = meshes
    return robot


#: URDF files parsed in this process: (file, its mtime and size, base link, tip link, package dirs, visuals) ->
#: what `robot_from_urdf` builds every Robot from. A run asks for its arms several times (the controller's,
#: the plant's, the reach check, the homes); the file and its meshes are read once. Each Robot gets its own
#: Pinocchio model and data (`Robot.from_chain`); what is shared is never written (read-only arrays, SE3 copies).
_PARSED: dict = {}
_PARSED_MAX = 8  # files kept [our choice]; the oldest goes first


def _parsed(path: Path, base_link, tip_link, package_dirs: tuple, visuals: bool):
    """(URDF name, reduced model, n, base link placement, tip in the last joint, limits, visuals) of the chain, cached."""
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size, base_link, tip_link, package_dirs, visuals)
    hit = _PARSED.get(key)
    if hit is None:
        hit = _parse(path, base_link, tip_link, package_dirs, visuals)
        while len(_PARSED) >= _PARSED_MAX:
            _PARSED.pop(next(iter(_PARSED)))
        _PARSED[key] = hit
    return hit


def _parse(path: Path, base_link, tip_link, package_dirs: tuple, visuals: bool):
    fname = path.name
    try:
        full = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as e:
        raise ConfigError(f"cannot read URDF {str(path)!r}: {str(e).strip().splitlines()[0] if str(e).strip() else e!r}") from e
    if not base_link:
        base_link = next(f.name for f in full.frames if f.type == pin.FrameType.BODY)
    chain = _chain(full, fname, base_link, tip_link)
    n = len(chain)
    locked = [j for j in range(1, full.njoints) if j not in chain]
    geoms = []
    if visuals:
        try:
            geoms = [pin.buildGeomFromUrdf(full, str(path), t, package_dirs=list(package_dirs))
                     for t in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION)]
        except (RuntimeError, ValueError, OSError) as e:
            raise ConfigError(f"{fname}: cannot load its meshes ({str(e).strip().splitlines()[0]}); "
                              f"give package_dirs or visuals=False") from e
    q_lock = _lock_config(full, locked)
    if geoms:
        red, geoms = pin.buildReducedModel(full, geoms, locked, q_lock)
    else:
        red = pin.buildReducedModel(full, locked, q_lock) if locked else full
    assert red.njoints == n + 1 and all(red.parents[j] == j - 1 for j in range(1, n + 1))

    base = pin.SE3(red.frames[red.getFrameId(base_link, pin.FrameType.BODY)].placement)
    X_JT = pin.SE3(red.frames[red.getFrameId(tip_link, pin.FrameType.BODY)].placement)  # tip link in the last joint (q = 0)
    kind, a = _axis_of(red.joints[n])
    p = X_JT.translation
    off = float(np.linalg.norm(p - np.dot(p, a) * a))
    if kind == "R" and off > ON_AXIS_TOL:
        raise ConfigError(f"{fname}: tip link {tip_link!r} lies {off * 1e3:.6g} mm off the axis of the last joint "
                          f"{red.names[n]!r}; choose a tip link whose origin is on that axis (the flange)")
    meshes = ()
    if geoms:
        # joint 0's geometry in the base frame B (the scene's base body sits at X_WB): U -> B is base.placement^-1
        meshes = _visuals(*geoms, {0: base.inverse(), n: X_JT.inverse()})
        for _, X, _, scale in meshes:
            X.setflags(write=False)
            scale.setflags(write=False)
    return full.name, red, n, base, X_JT, _limits(red, fname), meshes


# ------------------------------------------------------------------ one entry point
def source_names() -> tuple[str, ...]:
    """Every valid `source` of `robot_from_source`."""
    return (*BUILT_IN, "urdf", *sorted(EXAMPLE_ROBOTS))


def robot_from_source(
    source: str,
    *,
    urdf=None,
    base_link: str | None = None,
    tip_link: str | None = None,
    X_WB=None,
    tool: Tool | None | str = "default",
    sensor_mount_deg: float = 0.0,
    armature=None,
    package_dirs=None,
    visuals: bool = True,
) -> Robot:
    """A Robot from a source name: "rx160", "rx160l", "urdf" (with urdf, tip_link and base_link), or an
    EXAMPLE_ROBOTS name ("ur5", "panda", ...; base and tip links may be overridden).

    tool "default": the built-in arm's own tool (spring ball tool on the RX160,
    gripper on the RX160L), none on any other arm; or a Tool, or None.
    X_WB None: each built-in arm's own base (the RX160L's at eq. 2.25), identity otherwise.
    """
    source = str(source).strip().lower()
    if source in BUILT_IN:
        make = rx160 if source == "rx160" else rx160l
        return make(tool=tool, X_WB=X_WB, sensor_mount_deg=sensor_mount_deg, armature=armature)
    tool = None if isinstance(tool, str) and tool == "default" else tool
    if isinstance(tool, str):
        raise ConfigError(f"tool must be a Tool, None or 'default', got {tool!r}")
    kw = dict(X_WB=X_WB, tool=tool, sensor_mount_rad=sensor_mount_deg * D2R, armature=armature, visuals=visuals)
    if source == "urdf":
        if urdf is None:
            raise ConfigError("robot source 'urdf' needs the URDF file (urdf = ...) and its tip link (tip_link = ...)")
        return robot_from_urdf(urdf, base_link, tip_link, package_dirs=package_dirs, **kw)
    if source in EXAMPLE_ROBOTS:
        path, pkg = _example_robot_files(source)
        _, base, tip = EXAMPLE_ROBOTS[source]
        return robot_from_urdf(path, base_link or base, tip_link or tip, name=source,
                               package_dirs=[pkg, *(package_dirs or [])], **kw)
    raise ConfigError(f"unknown robot source {source!r}; valid: {', '.join(source_names())}")
