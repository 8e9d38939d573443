"""The task state machine of thesis 4.2 and the references it produces for robot 1.

Phase 0 (BIAS): F/T bias and tool identification (driven by the runner).
Phase 1 (APPROACH): free motion along the approach axis (+y of W) at constant
speed, reached smoothly from rest (the speed rises along a quintic over
`ACCEL_TIME_S`, so the reference has no velocity step).
Phase 2 (SWITCH): the measured force along the approach exceeds
`task.contact_threshold_n`. References are re-seeded from the measured tip
position (velocity reference 0) and the force reference rises from the
measured force to `task.force_n` along a quintic over `task.force_ramp_s`,
while the tip holds (bumpless switching, issue 6 item 8).
Phase 3 (CIRCLE): the circle of radius `circle.radius_m` in the xz-plane of
the compliance frame, starting at the contact point (which lies on the circle
at `circle.start_angle_deg`), angle along a quintic with peak tangential speed
`circle.peak_speed_mps` (thesis 4.2: 29.45 s for 5 cm at 0.02 m/s).
Phase 4 (DONE): the circle is complete; the tip holds its last reference.

Compliance frame (thesis 4.2): origin at the tip, axes of robot 1's base
frame, which is W. The motion reference along y (the force axis) is the
contact position; with `task.impedance_preload` it is moved force_n / K_y
into the plate so that pure impedance (Z3) nominally presses with force_n.

A scenario's path on its work-piece (`path`, a `trajectory.SurfaceTrajectory`
with the preload as its depth) replaces the circle: the approach runs along
y_C of the compliance frame `R_WC0` at the path's start (the surface's inward
normal there), the path is placed on the measured contact point
(`SurfaceTrajectory.starting_at`), and in phase 3 the compliance frame is the
surface frame under the reference point, R_WC(t) (x_C along the surface's u,
y_C the force axis into it); the orientation reference turns with it,
``R_d = R_WC(t) R_WC0^T R_home``, and the force reference is force_n along
y_C(t). Without `path`, C has W's axes and everything is the thesis's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from ..trajectory.base import quintic_blend
from ..trajectory.circle import CircleArc
from ..trajectory.force import ConstantForce, SmoothForce
from ..trajectory.sequence import Sequence

ACCEL_TIME_S = 0.5  # s, the approach speed rises from 0 along a quintic over this time [our choice]
APPROACH_AXIS = np.array([0.0, 1.0, 0.0])  # +y of W (thesis 4.2)
CIRCLE_AXES = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))  # xz-plane of C


class Phase(IntEnum):
    BIAS = 0
    APPROACH = 1
    SWITCH = 2
    CIRCLE = 3
    DONE = 4
    RETREAT = 5  # after the path, when task.retreat_m > 0 (logged as 5; DONE follows it)


@dataclass
class TaskReference:
    """Robot 1 references at one instant, all in W (= compliance frame axes).

    p, v, a: tip position [m], velocity [m/s], acceleration [m/s^2];
    R: orientation reference; f_d: force reference of the control law (6,);
    f_task: the task's force reference (what the force error is measured
    against, also when f_d = 0 as in Z3); phase; circle centre (or None).
    """

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    R: np.ndarray
    f_d: np.ndarray
    f_task: np.ndarray
    phase: Phase
    center: np.ndarray | None = None
    R_WC: np.ndarray | None = None  # compliance frame (None: W's axes, the thesis)
    w: np.ndarray | None = None  # angular velocity of the orientation reference [rad/s] (None: 0)
    wd: np.ndarray | None = None  # its rate [rad/s^2] (None: 0)
    w_C: np.ndarray | None = None  # angular velocity of a moving compliance frame [rad/s] (None: a still C)
    wd_C: np.ndarray | None = None  # its rate [rad/s^2]


def approach_offset(t: float, speed: float) -> tuple[float, float, float]:
    """Distance [m], speed and acceleration along the approach at time t since it began.

    The speed is `speed * h(t / T)` for t < T = ACCEL_TIME_S (h the rest-to-rest
    quintic), then constant; the distance is its integral, so
    s(T) = speed T / 2 and s(t) = speed (t - T / 2) after.
    """
    T = ACCEL_TIME_S
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t < T:
        x = t / T
        s = speed * T * x**4 * (2.5 - 3.0 * x + x * x)
        v = speed * x**3 * (10.0 - 15.0 * x + 6.0 * x * x)
        a = speed * 30.0 * x * x * (1.0 - x) ** 2 / T
        return s, v, a
    return speed * (t - 0.5 * T), speed, 0.0


@dataclass
class TaskPhases:
    """Phase logic and robot 1 references; see the module docstring.

    `begin_approach(t, p_start, R)` starts phase 1; then call `update(t, p_meas,
    f_y)` once per control cycle.
    """

    force_n: float
    contact_threshold_n: float
    approach_speed_mps: float
    force_ramp_s: float
    radius_m: float
    peak_speed_mps: float
    start_angle_rad: float = 0.0
    force_reference: bool = True
    preload_m: float = 0.0  # shift of the y reference into the plate (impedance_preload)
    path: object | None = None  # a scenario's SurfaceTrajectory (depth = preload_m); None: the thesis circle
    force_profile: object | None = None  # phase-3 force along the force axis (a 6-vector trajectory, y); None: force_n
    R_WC0: np.ndarray | None = None  # compliance frame at the path's start (with `path`)
    retreat_m: float = 0.0  # after the path, back along the force axis this far (0: none, the thesis)
    impedance_k: float | None = None  # the impedance scheme's K_y: the reference sits f_task / K_y into the surface
    t_retreat: float | None = None
    phase: Phase = Phase.BIAS
    t_phase: float = 0.0
    t_switch: float | None = None
    t_circle: float | None = None
    p_contact: np.ndarray | None = None
    f_contact: float = 0.0
    circle: CircleArc | None = None
    _p0: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _R: np.ndarray = field(default_factory=lambda: np.eye(3))
    _ramp: SmoothForce | None = None
    _zero3: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _placed: object | None = None  # `path` placed on the contact point
    _path_now: np.ndarray | None = None  # R_WC of the last reference (with `path`)
    _retreat: tuple | None = None  # (p_end, R_end, R_WC_end, axis, duration) of the retreat

    @classmethod
    def from_config(cls, cfg: dict) -> TaskPhases:
        preload = preload_m(cfg)
        impedance = cfg["experiment.scheme"] == "impedance"
        return cls(
            impedance_k=cfg["gains.impedance.k"][1] if impedance else None,
            force_n=cfg["task.force_n"],
            contact_threshold_n=cfg["task.contact_threshold_n"],
            approach_speed_mps=cfg["task.approach_speed_mps"],
            force_ramp_s=cfg["task.force_ramp_s"],
            radius_m=cfg["circle.radius_m"],
            peak_speed_mps=cfg["circle.peak_speed_mps"],
            start_angle_rad=math.radians(cfg["circle.start_angle_deg"]),
            force_reference=cfg["task.force_reference"],
            preload_m=preload,
            force_profile=force_profile(cfg),
            retreat_m=cfg["task.retreat_m"],
        )

    @property
    def circle_duration_s(self) -> float:
        if self.path is not None:
            return self.path.duration
        return 1.875 * 2.0 * math.pi * self.radius_m / self.peak_speed_mps

    @property
    def approach_axis(self) -> np.ndarray:
        """The approach direction in W: +y of W (thesis), or y_C at the path's start."""
        return APPROACH_AXIS if self.R_WC0 is None else self.R_WC0[:, 1]

    def force_along_axis(self, f_e) -> float:
        """The measured force along the force axis (y of C; the thesis: f_e_y)."""
        if self.R_WC0 is None:
            return f_e[1]
        y = self.R_WC0[:, 1] if self._path_now is None else self._path_now[:, 1]
        return float(y[0] * f_e[0] + y[1] * f_e[1] + y[2] * f_e[2])

    def begin_approach(self, t: float, p_start, R) -> None:
        self.phase = Phase.APPROACH
        self.t_phase = float(t)
        self._p0 = np.array(p_start, dtype=float)
        self._R = np.array(R, dtype=float)

    def _switch(self, t: float, p_meas, f_y: float) -> None:
        self.phase = Phase.SWITCH
        self.t_switch = self.t_phase = float(t)
        self.p_contact = np.array(p_meas, dtype=float)
        self.f_contact = float(f_y)
        f0 = np.zeros(6)
        f0[1] = f_y
        f1 = np.zeros(6)
        f1[1] = self.force_n
        self._ramp = SmoothForce(f0, f1, self.force_ramp_s)
        if self.path is not None:
            self._placed = self.path.starting_at(self.p_contact, self.R_WC0)
            return
        c = math.cos(self.start_angle_rad), math.sin(self.start_angle_rad)
        d = -(c[0] * CIRCLE_AXES[0] + c[1] * CIRCLE_AXES[1])
        self.circle = CircleArc.from_start(self.p_contact, d, self.radius_m, axes=CIRCLE_AXES, peak_speed=self.peak_speed_mps)

    def update(self, t: float, p_meas, f_y: float) -> TaskReference:
        """Advance the phase logic at time t [s] and return robot 1's references."""
        phase = self.phase
        if phase == _APPROACH and f_y > self.contact_threshold_n:
            self._switch(t, p_meas, f_y)
            phase = self.phase
        if phase == _SWITCH and t - self.t_switch >= self.force_ramp_s:
            self.phase = phase = Phase.CIRCLE
            self.t_circle = self.t_phase = self.t_switch + self.force_ramp_s
        if phase == _CIRCLE:
            duration = self.circle.duration if self.path is None else self._placed.duration
            if t - self.t_circle >= duration:
                self.phase = phase = Phase.DONE if self.retreat_m <= 0.0 else Phase.RETREAT
                self.t_phase = self.t_circle + duration
                if phase == Phase.RETREAT:
                    self._begin_retreat(self.t_phase, duration)
        if self._retreat is not None:  # RETREAT, then DONE
            return self._retreat_reference(t)
        if self.impedance_k is not None:
            return self._impedance_reference(self._path_reference(t, phase) if self.path is not None else self._reference(t, phase))
        if self.path is not None:
            return self._path_reference(t, phase)
        return self._reference(t, phase)

    def _impedance_reference(self, tr: TaskReference) -> TaskReference:
        """The impedance scheme (no force input): the position reference pushed f_task / K_y along the force axis.

        At rest the target impedance (eq. 3.9) gives K_y (x_d - x) = f_e, so the tip presses with
        f_task against a rigid surface; against a surface of stiffness k_env the force is
        f_task k_env / (k_env + K_y). At the switch the offset is f_contact / K_y, where the tip already
        is in equilibrium (bumpless). Simplification: the offset's rate (the force ramp's) is left out
        of v_d and a_d (B_y times it is a fraction of a newton for a ramp over task.force_ramp_s).
        """
        tr.p = tr.p + tr.f_task[:3] / self.impedance_k
        return tr

    def _reference(self, t: float, phase: Phase) -> TaskReference:
        """References of the thesis cell's circle (module doc); the phase logic has run."""
        # every returned array is new (the caller may keep or change them)
        center = None
        if phase == _APPROACH:
            s, sd, sdd = approach_offset(t - self.t_phase, self.approach_speed_mps)
            p, v, a = self._p0 + s * APPROACH_AXIS, sd * APPROACH_AXIS, sdd * APPROACH_AXIS
            f_task = np.zeros(6)
        elif phase >= _CIRCLE:  # CIRCLE or DONE
            p, v, a = self.circle.sample(t - self.t_circle)
            f_task = np.zeros(6)
            f_task[1] = self.force_n if self.force_profile is None else self._force_at(t)
            center = self.circle.center
        elif phase == _SWITCH:
            z = self._zero3
            p, v, a = self.p_contact.copy(), z.copy(), z.copy()
            f_task = self._ramp.sample(t - self.t_switch)[0]
            center = self.circle.center
        else:  # BIAS: the runner drives robot 1 in joint space
            z = self._zero3
            p, v, a = self._p0.copy(), z.copy(), z.copy()
            f_task = np.zeros(6)
        if phase >= _SWITCH:
            p[1] = self.p_contact[1] + self.preload_m
        f_d = f_task.copy() if self.force_reference else np.zeros(6)
        return TaskReference(p, v, a, self._R, f_d, f_task, phase, center)


    @property
    def retreat_duration_s(self) -> float:
        return 1.875 * self.retreat_m / self.approach_speed_mps if self.retreat_m > 0.0 else 0.0

    def _begin_retreat(self, t: float, duration: float) -> None:
        """From the path's last reference point, back along the force axis there (y_C; the thesis: -y of W)."""
        self.t_retreat = t
        if self.path is None:
            p_end = self.circle.sample(duration)[0]
            p_end[1] = self.p_contact[1] + self.preload_m
            R_end, R_WC_end, axis = self._R, None, APPROACH_AXIS
        else:
            smp = self._placed.sample_frame(duration)
            p_end, R_WC_end, axis = smp.p, smp.R, smp.R[:, 1]
            R_end = R_WC_end @ self.R_WC0.T @ self._R
        self._retreat = (np.array(p_end, float), R_end, R_WC_end, np.array(axis, float), self.retreat_duration_s)

    def _retreat_reference(self, t: float) -> TaskReference:
        """Rest to rest (quintic) back by retreat_m, force reference 0; DONE when it is over."""
        p_end, R_end, R_WC_end, axis, T = self._retreat
        x = (t - self.t_retreat) / T
        if x >= 1.0 and self.phase == Phase.RETREAT:
            self.phase, self.t_phase = Phase.DONE, self.t_retreat + T
        x = min(max(x, 0.0), 1.0)
        h, dh, ddh = quintic_blend(x)
        d = self.retreat_m
        p, v, a = p_end - d * h * axis, -d * dh / T * axis, -d * ddh / (T * T) * axis
        self._path_now = R_WC_end
        return TaskReference(p, v, a, R_end, np.zeros(6), np.zeros(6), self.phase, None, R_WC_end)

    def _force_at(self, t: float) -> float:
        """The phase-3 force level at t (the profile's y component, from the start of the path)."""
        return float(self.force_profile.sample(t - self.t_circle)[0][1])

    def _path_reference(self, t: float, phase: Phase) -> TaskReference:
        """References along a scenario's path (module doc); the phase logic has run."""
        R0 = self.R_WC0
        z = self._zero3
        f_task = np.zeros(6)
        R_WC, w, wd, center = R0, None, None, None
        if phase == _APPROACH:
            s, sd, sdd = approach_offset(t - self.t_phase, self.approach_speed_mps)
            y = R0[:, 1]
            p, v, a = self._p0 + s * y, sd * y, sdd * y
        elif phase == _SWITCH:
            p, v, a = self.p_contact + self.preload_m * R0[:, 1], z.copy(), z.copy()
            f_task[:3] = R0 @ self._ramp.sample(t - self.t_switch)[0][:3]
        elif phase >= _CIRCLE:
            smp = self._placed.sample_frame(t - self.t_circle)
            p, v, a, R_WC, w, wd = smp.p, smp.v, smp.a, smp.R, smp.w, smp.wd
            f_task[:3] = (self.force_n if self.force_profile is None else self._force_at(t)) * R_WC[:, 1]
            center = self._placed.center
        else:  # BIAS
            p, v, a = self._p0.copy(), z.copy(), z.copy()
        self._path_now = R_WC
        R = self._R if R_WC is R0 else R_WC @ R0.T @ self._R
        f_d = f_task.copy() if self.force_reference else np.zeros(6)
        return TaskReference(p, v, a, R, f_d, f_task, phase, center, R_WC, w, wd)


def preload_m(cfg: dict) -> float:
    """`task.impedance_preload`: the shift of the reference into the surface, force_n / K_y (else 0)."""
    if not cfg["task.impedance_preload"]:
        return 0.0
    k_y = cfg["gains.parallel.k"][1]
    return cfg["task.force_n"] / k_y if k_y > 0 else 0.0


def force_profile(cfg: dict, path_duration_s: float | None = None):
    """Phase 3's force along the force axis as a 6-vector trajectory (y), or None for the constant task.force_n.

    ramp: a quintic from task.force_n to force.end_n over the path (`path_duration_s`; default the
    thesis circle's); sequence: task.force_n, then each [t, F] of force.sequence reached at
    t after the path starts by a quintic of force.blend_s, held in between.
    """
    kind = cfg["force.profile"]
    if kind == "constant":
        return None

    def y(F):
        f = np.zeros(6)
        f[1] = F
        return f

    F0 = cfg["task.force_n"]
    if kind == "ramp":
        T = path_duration_s if path_duration_s is not None else 1.875 * 2.0 * math.pi * cfg["circle.radius_m"] / cfg["circle.peak_speed_mps"]
        return SmoothForce(y(F0), y(cfg["force.end_n"]), T)
    blend, segs, t_end, F = cfg["force.blend_s"], [], 0.0, F0
    for t_i, F_i in cfg["force.sequence"]:
        hold = t_i - blend - t_end
        if hold > 1e-12:
            segs.append(ConstantForce(y(F), hold))
        segs.append(SmoothForce(y(F), y(F_i), blend))
        t_end, F = t_i, F_i
    return Sequence(segs)


_APPROACH, _SWITCH, _CIRCLE = Phase.APPROACH, Phase.SWITCH, Phase.CIRCLE  # plain lookups in update
