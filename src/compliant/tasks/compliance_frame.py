"""`compliance.frame`: the compliance frame C of robot 1's contact phases, fixed or following the work-piece.

* ``fixed`` (the default, the thesis): C as the task makes it (W's axes; a scenario's path frame).
* ``work-piece``: C rides on the work-piece, from robot 2's measured joint state shared with robot 1's
  controller (`control.frame_sources.WorkpieceFrame`, `compliance.share_latency_samples` cycles late)
  through robot 2's kinematics and the nominal grasp of the layout. C starts at the switch with the
  fixed frame's axes (W's) and turns with the work-piece from there; it does not start on the plate's own
  axes, so on an inclined plate (`plate.incline_deg`) y_C stays that incline off the plate normal (a
  simplification; task 2 has no incline).
* ``estimated``: C follows the surface normal robot 1 estimates from its own force and motion
  (`control.frame_sources.EstimatedFrame`); the reference's normal coordinate is the tip's own plus the
  preload (robot 1 does not know where the surface is along its normal), with no normal feed-forward.

From the contact switch on, `FrameFollower.apply` carries the task's references (made in the still frame
at the switch) with the frame: position, velocity and acceleration with the moving-frame terms, the
orientation reference, the force reference and the circle's centre, and hands the laws C's angular
velocity and acceleration (`Reference.w_C`, `wd_C`). Served in the thesis cell; a scenario cell is refused.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..control.frame_sources import EstimatedFrame, WorkpieceFrame, carry, turn
from ..errors import ConfigError
from .phases import Phase, preload_m

FRAMES = ("fixed", "work-piece", "estimated")


def check(cfg: dict) -> None:
    """Refuse, in one line, a frame source the run's cell cannot serve."""
    kind = cfg["compliance.frame"]
    if kind == "fixed":
        return
    if cfg["experiment.cell"] == "scenario":
        why = ("no robot 2 holds the work-piece (robot2.arm = 'none')" if kind == "work-piece" and cfg["robot2.arm"] == "none"
               else "scenario cells turn C with their path's surface frame")
        raise ConfigError(f"compliance.frame = {kind!r} cannot be served here: {why}; valid: compliance.frame = 'fixed', "
                          f"or experiment.cell = 'thesis'")
    if kind == "estimated":  # EstimatedFrame's own bound, named by the keys before anything is written
        bw, T = cfg["compliance.estimate_bandwidth_hz"], cfg["control.period_s"]
        if not (0.0 < bw < 0.1 / T):
            raise ConfigError(f"compliance.estimate_bandwidth_hz = {bw!r} Hz is invalid for control.period_s = {T:g} s; "
                              f"valid: in (0, {0.1 / T:g}) Hz (a tenth of the control rate)")


def build(cfg: dict, robot2, geometry) -> FrameFollower | None:
    """The run's follower (None: the fixed frame). `robot2`: the controller's model; `geometry`: the cell layout."""
    check(cfg)
    kind, T = cfg["compliance.frame"], cfg["control.period_s"]
    if kind == "fixed":
        return None
    if kind == "work-piece":
        X_GP = np.linalg.inv(geometry.X_WG2(0.0)) @ geometry.X_WP(0.0)  # the grasp of the layout, nominal
        src = WorkpieceFrame(robot2, X_GP, T, cfg["compliance.share_latency_samples"])
    else:
        src = EstimatedFrame(T, cfg["compliance.estimate_bandwidth_hz"], cfg["compliance.estimate_min_force_n"])
    return FrameFollower(kind, src, preload_m(cfg))


class FrameFollower:
    """Carries the task's references with a moving frame from the contact switch on (module doc)."""

    def __init__(self, kind: str, source, preload_m: float = 0.0):
        self.kind = kind
        self.source = source
        self.preload_m = float(preload_m)
        self.F0 = None  # the frame at the switch
        self.F = None  # the frame this cycle
        self.R_WC0 = np.eye(3)
        self._p_tip = np.zeros(3)

    def update(self, phase: Phase, m2=None, f_e=None, p_tip=None, v_tip=None) -> None:
        """Once per cycle, before `apply`: robot 2's shared measurement `m2` (work-piece), or robot 1's
        force f_e (3,) and tip position and velocity (estimated)."""
        if self.kind == "work-piece":
            F = self.source.update(m2.q, m2.qd)  # every cycle: the latency queue and the derivative stay warm
            if phase >= Phase.SWITCH:
                if self.F0 is None:
                    self.F0 = F.copy()
                self.F = F
            return
        if phase < Phase.SWITCH:
            return
        self._p_tip = np.array(p_tip, float)
        if self.F0 is None:
            self.F0 = self.source.start(self.R_WC0, p_tip)
            self.F = self.F0.copy()
            return
        self.F = self.source.update(f_e, v_tip)

    @property
    def held(self) -> bool:
        return self.F is not None and self.F.held

    def apply(self, tr):
        """`tr` (a `phases.TaskReference` in the still frame) carried with the frame; `tr` itself before the switch."""
        if self.F0 is None or tr.phase < Phase.SWITCH:
            return tr
        F0, F = self.F0, self.F
        p, v, a = carry(F0, F, tr.p, tr.v, tr.a)
        R_WC = turn(F0, F, self.R_WC0 if tr.R_WC is None else tr.R_WC)
        R_D = F.R @ F0.R.T
        if self.kind == "estimated":  # along the normal: the tip's own position plus the preload, no feed-forward
            y = R_WC[:, 1]
            p = p + ((self._p_tip - p) @ y + self.preload_m) * y
            v = v - (v @ y) * y
            a = a - (a @ y) * y
        f_d, f_task = tr.f_d.copy(), tr.f_task.copy()
        f_d[:3], f_task[:3] = R_D @ tr.f_d[:3], R_D @ tr.f_task[:3]
        center = None if tr.center is None else carry(F0, F, tr.center, np.zeros(3), np.zeros(3))[0]
        return replace(tr, p=p, v=v, a=a, R=turn(F0, F, tr.R), f_d=f_d, f_task=f_task, center=center, R_WC=R_WC,
                       w=F.w.copy(), wd=F.wd.copy(), w_C=F.w.copy(), wd_C=F.wd.copy())

    def frame_in_use(self, tr) -> tuple[np.ndarray, np.ndarray]:
        """(R_WC, w_C) of C this cycle, for the log: W's axes and 0 before the switch."""
        if tr is None or tr.R_WC is None:
            return np.eye(3), np.zeros(3)
        return tr.R_WC, (np.zeros(3) if tr.w_C is None else tr.w_C)
