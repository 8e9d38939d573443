"""The `Robot`: a constant Pinocchio model of one arm with its tool, limits and base.

Model apart from state (design principle 1): `Robot.model` is built once;
`Robot.data` is the per-cycle scratch space Pinocchio fills. Pinocchio joint i
frame is DH frame i (see `dh.py`), the universe frame is the world W, so every
pose and Jacobian comes out in W with the robot's base placement included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._check import vec
from ..errors import ConfigError, ShapeError
from . import forward, ik, rigid, task_space
from .dh import DHRow, JointLimits, dh_transform
from .tools import Tool

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class LinkInertial:
    """Mass [kg], centre of mass [m] and inertia about it [kg m^2], in DH frame i."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def to_pin(self) -> pin.Inertia:
        return pin.Inertia(float(self.mass), np.asarray(self.com, float), np.asarray(self.inertia, float))


def _se3(T) -> pin.SE3:
    T = np.asarray(T, dtype=float)
    return pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())


def _frames_for(model: pin.Model, n: int, tool: Tool | None, sensor_mount_rad: float) -> dict:
    """Add flange / sensor / tip / wrist frames on the last joint; return their ids."""
    last = n
    ids = {}

    def add(name, joint, T):
        ids[name] = model.addFrame(pin.Frame(name, joint, _se3(T), pin.FrameType.OP_FRAME), False)

    add("flange", last, np.eye(4))
    c, s = np.cos(sensor_mount_rad), np.sin(sensor_mount_rad)
    T_FS = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, tool.sensor_height if tool else 0.0], [0, 0, 0, 1]])
    add("sensor", last, T_FS)
    T_FE = np.eye(4)
    T_FE[2, 3] = tool.length(0.0) if tool else 0.0
    add("tip", last, T_FE)
    if n >= 5:
        add("wrist", 5, np.eye(4))  # spherical-wrist centre = origin of DH frames 4 and 5
    for i in range(1, n + 1):
        add(f"link{i}", i, np.eye(4))
    return ids


def _append_tool(model: pin.Model, joint: int, tool: Tool | None) -> None:
    """Carry the tool's inertia on the last joint (the flange frame is that joint's frame)."""
    if tool is not None and tool.mass > 0:
        model.appendBodyToJoint(joint, pin.Inertia(tool.mass, tool.com_F, tool.inertia_com), pin.SE3.Identity())


class Robot:
    """One serial arm: Pinocchio model, DH table (if any), limits, tool and base.

    Build with `Robot.from_dh(...)`, `Robot.from_urdf(...)`, or the thesis
    arms `compliant.robots.rx160()` / `rx160l()`; any URDF arm or a model of
    example-robot-data by name: `compliant.model.sources`.
    """

    #: Meshes to draw: (joint 0..n, X_JG (4, 4) in that joint's frame, mesh file, scale (3,)); DH arms have none.
    visuals: tuple = ()

    def __init__(
        self,
        name: str,
        model: pin.Model,
        limits: JointLimits,
        X_WB: np.ndarray,
        tool: Tool | None,
        sensor_mount_rad: float = 0.0,
        dh: tuple[DHRow, ...] | None = None,
        links: tuple[LinkInertial, ...] | None = None,
        armature: np.ndarray | None = None,
    ):
        self.name = name
        self.model = model
        self.n = model.nv
        if model.nq != model.nv:
            raise ConfigError(f"{name}: only revolute/prismatic 1-DoF joints are supported (nq={model.nq}, nv={model.nv})")
        self.limits = limits
        self.X_WB = np.array(X_WB, dtype=float)
        self.tool = tool
        self.sensor_mount_rad = float(sensor_mount_rad)
        self.dh = dh
        self.links = links
        self.armature = np.zeros(self.n) if armature is None else vec(armature, self.n, "armature")
        self.model.armature = self.armature.copy()
        self.frame_ids = _frames_for(self.model, self.n, tool, self.sensor_mount_rad)
        self.data = self.model.createData()
        self._tril = np.tril_indices(self.n, -1)
        self._tip_translation = self.model.frames[self.frame_ids["tip"]].placement.translation
        # Extensions set by compliant.dynamics (friction, balancer); None means absent.
        self.friction = None
        self.balancer = None
        self._tool_length = tool.length(0.0) if tool else 0.0

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_dh(
        cls,
        name: str,
        dh: tuple[DHRow, ...] | list[DHRow],
        links: tuple[LinkInertial, ...] | list[LinkInertial],
        limits: JointLimits | None = None,
        X_WB=None,
        tool: Tool | None = None,
        sensor_mount_rad: float = 0.0,
        armature=None,
    ) -> Robot:
        """Build a revolute arm from a modified-DH table and link inertials (in DH frames)."""
        dh = tuple(dh)
        links = tuple(links)
        n = len(dh)
        if len(links) != n:
            raise ConfigError(f"{name}: {n} DH rows but {len(links)} link inertials; give one per joint")
        limits = limits or JointLimits.unbounded(n)
        X_WB = np.eye(4) if X_WB is None else np.asarray(X_WB, dtype=float)
        if X_WB.shape != (4, 4):
            raise ShapeError(f"X_WB must be a (4, 4) homogeneous transform, got {X_WB.shape}")
        model = pin.Model()
        model.name = name
        parent = 0
        for i, (row, link) in enumerate(zip(dh, links), start=1):
            T = dh_transform(row, 0.0)
            if i == 1:
                T = X_WB @ T
            jid = model.addJoint(
                parent,
                pin.JointModelRZ(),
                _se3(T),
                f"joint{i}",
                np.array([limits.tau_max[i - 1]]),
                np.array([limits.v_max[i - 1]]),
                np.array([limits.lower[i - 1]]),
                np.array([limits.upper[i - 1]]),
            )
            model.appendBodyToJoint(jid, link.to_pin(), pin.SE3.Identity())
            parent = jid
        _append_tool(model, n, tool)
        return cls(name, model, limits, X_WB, tool, sensor_mount_rad, dh, links, armature)

    @classmethod
    def from_urdf(
        cls,
        path: str,
        name: str | None = None,
        limits: JointLimits | None = None,
        X_WB=None,
        tool: Tool | None = None,
        sensor_mount_rad: float = 0.0,
        armature=None,
    ) -> Robot:
        """Build an arm from a URDF of a serial chain of 1-DoF joints.

        The last joint's frame plays the role of the flange; the tool is
        mounted along its z axis. Limits default to the URDF's own.
        Closed-form IK where its joint axes have the spherical-wrist shape (`ik`), numeric IK otherwise.
        """
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as e:
            raise ConfigError(f"cannot read URDF {path!r}: {e}") from e
        if X_WB is not None:
            X = _se3(X_WB)
            for j in range(1, model.njoints):
                if model.parents[j] == 0:
                    model.jointPlacements[j] = X * model.jointPlacements[j]
        if limits is None:
            n = model.nv
            limits = JointLimits(
                np.array(model.lowerPositionLimit, float),
                np.array(model.upperPositionLimit, float),
                np.array(model.velocityLimit, float),
                np.array(model.velocityLimit, float),
                np.array(model.effortLimit, float),
                np.full(n, 1e-5),
            )
        # the URDF's own link inertials, in each joint's frame, before the tool is added to the last one
        links = tuple(LinkInertial(float(I.mass), np.array(I.lever, float), np.array(I.inertia, float))
                      for I in list(model.inertias)[1:])
        _append_tool(model, model.njoints - 1, tool)
        return cls(name or model.name, model, limits, np.eye(4) if X_WB is None else X_WB, tool, sensor_mount_rad, None, links, armature)

    @classmethod
    def from_chain(
        cls,
        name: str,
        chain: pin.Model,
        links: tuple[LinkInertial, ...] | list[LinkInertial],
        limits: JointLimits,
        X_WB=None,
        tool: Tool | None = None,
        sensor_mount_rad: float = 0.0,
        armature=None,
    ) -> Robot:
        """Build an arm on the joints of `chain` (joint models, placements, names) with `links` as its bodies.

        The bodies of `chain` are ignored: link i's inertial is `links[i - 1]`,
        in joint i's frame. The base placement is already part of joint 1's
        placement; `X_WB` (default identity) records it. Used by URDF arms
        (`compliant.model.sources`) and by `perturbed` to rebuild one.
        """
        links = tuple(links)
        n = chain.njoints - 1
        if len(links) != n:
            raise ConfigError(f"{name}: {n} joints but {len(links)} link inertials; give one per joint")
        model = pin.Model()
        model.name = name
        for j in range(1, n + 1):
            jid = model.addJoint(
                chain.parents[j],
                chain.joints[j],
                chain.jointPlacements[j],
                chain.names[j],
                np.array([limits.tau_max[j - 1]]),
                np.array([limits.v_max[j - 1]]),
                np.array([limits.lower[j - 1]]),
                np.array([limits.upper[j - 1]]),
            )
            model.appendBodyToJoint(jid, links[j - 1].to_pin(), pin.SE3.Identity())
        _append_tool(model, n, tool)
        return cls(name, model, limits, np.eye(4) if X_WB is None else X_WB, tool, sensor_mount_rad, None, links, armature)

    def add_payload(self, mass: float, com_F, inertia_com) -> None:
        """Add a payload rigidly held by the last link (mass [kg], COM [m] and inertia about it in the flange frame)."""
        self.model.appendBodyToJoint(self.n, pin.Inertia(float(mass), vec(com_F, 3, "com_F"), np.asarray(inertia_com, float)),
                                     pin.SE3.Identity())
        self.data = self.model.createData()

    # ------------------------------------------------------------------ checks
    def check_q(self, q, name: str = "q") -> np.ndarray:
        """q as a finite (n,) float array, or ShapeError."""
        return vec(q, self.n, name)

    def in_range(self, q, tol: float = 0.0) -> bool:
        q = self.check_q(q)
        return bool(np.all(q >= self.limits.lower - tol) and np.all(q <= self.limits.upper + tol))

    def _fid(self, frame: str) -> int:
        try:
            return self.frame_ids[frame]
        except KeyError:
            raise ConfigError(f"unknown frame {frame!r}; valid frames: {sorted(self.frame_ids) + ['base']}") from None

    # ------------------------------------------------------------------ tool
    @property
    def tool_length(self) -> float:
        return self._tool_length

    def set_tool_length(self, length: float) -> None:
        """Move the tip frame to `length` [m] along flange z (spring tool: d_e(f_z), eq. 2.26)."""
        length = float(length)
        if not (math.isfinite(length) and length >= 0.0):
            raise ShapeError(f"tool length must be a finite non-negative number of metres, got {length}")
        self._tool_length = length
        # in place: a reference into the model's frame vector (no frames are added after construction)
        self._tip_translation[2] = length

    def set_tool_force(self, f_z: float) -> float:
        """Set the tip from the axial force on the tool (eq. 2.27); return the length."""
        if self.tool is None:
            return 0.0
        self.set_tool_length(self.tool.length(f_z))
        return self._tool_length

    # ------------------------------------------------------------------ kinematics
    def fkine(self, q, frame: str = "tip") -> np.ndarray:
        """(4, 4) pose X_W<frame> of a named frame (eq. 2.24)."""
        q = self.check_q(q)
        if frame == "base":
            return self.X_WB.copy()
        fid = self._fid(frame)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous

    def jacob0(self, q, frame: str = "tip") -> np.ndarray:
        """(6, n) geometric Jacobian of a frame origin, linear rows first, in W (eqs. 2.32-2.34)."""
        q = self.check_q(q)
        return pin.computeFrameJacobian(self.model, self.data, q, self._fid(frame), LWA).copy()

    def jacobian_point(self, q, link: int, p_link) -> np.ndarray:
        """(6, n) Jacobian of a point fixed on link `link` (1..n), given in that link's frame.

        Columns of joints after `link` are zero (eq. 2.33-2.34 with i <= k).
        """
        q = self.check_q(q)
        if not (1 <= int(link) <= self.n):
            raise ConfigError(f"link must be in 1..{self.n}, got {link}")
        p_link = vec(p_link, 3, "p_link")
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.getJointJacobian(self.model, self.data, int(link), LWA).copy()
        oMi = self.data.oMi[int(link)]
        r = oMi.rotation @ p_link  # from joint origin to the point, in W
        # v_P = v_O + w x r  ->  J_P = J_O - [r]x J_w
        Jw = J[3:]
        J[:3] += np.cross(Jw.T, r).T
        return J

    def jdot_qd(self, q, qd, frame: str = "tip") -> np.ndarray:
        """(6,) J_dot(q, qd) qd of a frame origin: classical acceleration at qdd = 0, in W (eq. 2.38)."""
        q = self.check_q(q)
        qd = self.check_q(qd, "qd")
        fid = self._fid(frame)
        pin.forwardKinematics(self.model, self.data, q, qd, np.zeros(self.n))
        a = pin.getFrameClassicalAcceleration(self.model, self.data, fid, LWA)
        return np.concatenate([a.linear, a.angular])

    # ------------------------------------------------------------------ rigid-body dynamics (Pinocchio)
    def inertia(self, q) -> np.ndarray:
        """M(q) [kg m^2], symmetric, including armature (eq. 2.44)."""
        q = self.check_q(q)
        M = pin.crba(self.model, self.data, q).copy()  # crba fills the upper triangle only
        M[self._tril] = M.T[self._tril]
        return M

    def gravload(self, q) -> np.ndarray:
        """g(q) [N m]: joint torques that hold the arm against gravity (eq. 2.45)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.check_q(q)).copy()

    def coriolis(self, q, qd) -> np.ndarray:
        """C(q, qd) with b = C qd and M_dot - 2C skew-symmetric (Pinocchio's choice)."""
        return pin.computeCoriolisMatrix(self.model, self.data, self.check_q(q), self.check_q(qd, "qd")).copy()

    def nle(self, q, qd) -> np.ndarray:
        """C(q, qd) qd + g(q) [N m]."""
        return pin.nonLinearEffects(self.model, self.data, self.check_q(q), self.check_q(qd, "qd")).copy()

    # ------------------------------------------------------------------ delegations
    # The algorithms live in their own modules; these keep the Robotics-Toolbox
    # style `robot.method(...)` interface of the issues.
    def ikine_all(self, X, **kw):
        """Every closed-form IK solution inside the joint ranges: see `compliant.model.ik`."""
        return ik.ikine_all(self, X, **kw)

    def ikine(self, X, q_near=None, **kw):
        """The IK solution nearest `q_near`: closed form where the arm has it (`ik.ikine`; a DH table or URDF axes of
        the spherical-wrist shape, `ik.has_closed_form`), else numeric (`ik.ikine_near`)."""
        if not ik.has_closed_form(self):
            return ik.ikine_near(self, X, np.zeros(self.n) if q_near is None else q_near, frame=kw.get("frame", "tip"))
        return ik.ikine(self, X, q_near=q_near, **kw)

    def rne(self, q, qd, qdd, f_e=None, gravity=True, friction=True, balancer=True):
        """Newton-Euler inverse dynamics of eq. 2.67 plus friction and balancer: `compliant.model`."""
        return rigid.rne(self, q, qd, qdd, f_e=f_e, gravity=gravity, friction=friction, balancer=balancer)

    def accel(self, q, qd, tau, f_e=None):
        """Forward dynamics, eq. 2.73: `compliant.model`."""
        return forward.accel(self, q, qd, tau, f_e=f_e)

    def task_inertia(self, q, frame: str = "tip"):
        """Lambda of eq. 2.46: `compliant.model`."""
        return task_space.task_inertia(self, q, frame=frame)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, tool={self.tool.name if self.tool else None!r})"
