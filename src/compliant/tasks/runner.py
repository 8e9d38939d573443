"""Run one experiment in the simulated cell: the control cycle of design.md, logged every 4 ms.

    cell.read()                 -> t, q1 (encoders), raw F_S_S; q2
    velocity Kalman filters     -> qd1_hat, qd2_hat
    model terms (Pinocchio)     -> pose, J, J_dot qd, M, h of robot 1 (controller's model)
    F/T compensation + filter   -> f_e at the tip, in W
    task phases                 -> x_d, v_d, a_d, f_d, S
    controller (bumpless)       -> tau1, through the safety supervisor
    robot 2 joint controller    -> tau2
    cell.write(tau1, tau2); cell.step(during=lambda: log.append(row))   (the row beside the physics)

The run directory gets `config.toml`, `log/` (Parquet parts), `metrics.json`,
`identification.json` and the figures (`figure_info` names the run and gives the
thesis's values): the whole-run timeline `overview.png`, `torques.png` and, in
task 2, `plate_angle.png` always, the phase-3 plots and `path.png` when the run
reached the circle; a run that ended in a safety trip has them too, marked with
the trip's time and reason.

A safety trip, during identification or the task alike, hands the command to
the supervisor's safe state; the runner logs `SAFE_TAIL_S` more of it (rows
with phase 4, DONE) and ends the run.
"""

from __future__ import annotations

import inspect
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.log import (
    EXPERIMENT_COLUMNS,
    LOG_DIRNAME,
    PHASE_NAMES,
    LogWriter,
    experiment_columns,
    looks_like_run,
)
from ..analysis.metrics import compute_metrics, save_metrics
from ..analysis.view import ViewBuilder
from ..config import to_toml
from ..control.backend import make_terms
from ..errors import ConfigError
from ..plant.contract import Plant
from ..sensors.ft import FTCompensator, ToolGravityModel
from ..spatial import rot_to_euler
from . import compliance_frame, scenario_cell, setup
from . import identify as ident_mod
from .experiments import ALL, load_config
from .phases import Phase
from .plant_rig import PlantRig
from .robot2 import joint_reference

SAFE_TAIL_S = 0.5  # s of safe-state control logged after a trip before the run ends
_NAN3 = np.full(3, np.nan)
_ZERO6 = np.zeros(6)
_NAN3.setflags(write=False)
_ZERO6.setflags(write=False)
# the row `Experiment._log` hands to LogWriter.append_values, group by group
_LOG_ORDER = ("t", "phase", "q", "qd_hat", "tau", "p_ref", "p", "euler_ref", "euler", "f_e", "f_true",
              "f_ref", "e_pos", "e_f", "q2", "plate_p", "plate_euler", "safety")
if _LOG_ORDER != tuple(c.name for c in EXPERIMENT_COLUMNS):
    raise ConfigError(f"internal: the runner's log row order {_LOG_ORDER} no longer matches EXPERIMENT_COLUMNS "
                      f"{tuple(c.name for c in EXPERIMENT_COLUMNS)}")
_WATCHED = (Phase.CIRCLE, Phase.DONE)  # phases whose contact loss trips (not the retreat, which leaves it)
_NAN1 = np.full(1, math.nan)  # robot 2's joint columns when there is no robot 2
NORMAL_Y = np.array([0.0, 1.0, 0.0])  # the force axis of the compliance frame (C has W's axes)


@dataclass
class RunResult:
    metrics: dict
    out_dir: Path


class Progress:
    """Progress of one run on `stream` (default: stderr).

    While the stream is a terminal, a bar over the whole run, identification included: 0-99 %
    while it runs and 100 % when it ends (`close`). The run's length is known only as it goes
    (the approach ends at contact): `total_s` is a first estimate, and `expect(t, end)` re-plans the
    rest of the bar from where it stands at t to the newly expected end, so the bar never goes back.
    Terminal or not, `done(line)` writes the run's one final line. `of=(k, n)`: the k-th of n runs
    (`compliant compare`), shown before the name with the share of all n done. `enabled=False`
    writes nothing at all.
    """

    def __init__(self, total_s: float, enabled: bool, name: str, stream=None, of: tuple[int, int] | None = None):
        self.stream = sys.stderr if stream is None else stream
        self.name, self.of = name, of
        self.verbose = bool(enabled)  # the final line
        isatty = getattr(self.stream, "isatty", None)
        self.enabled = self.verbose and bool(isatty and isatty())  # the bar
        self._t0, self._f0, self._end = 0.0, 0.0, max(total_s, 1e-9)
        self._t, self._phase, self._frac, self._last = 0.0, 0, 0.0, -1

    def expect(self, t: float, end_s: float) -> None:
        """From time t on the run is expected to end at `end_s` (s of run time)."""
        self._t0, self._f0, self._end = t, self._frac, max(end_s, t + 1e-9)

    def _label(self) -> str:
        return self.name if self.of is None else f"[{self.of[0]}/{self.of[1]}] {self.name}"

    def _draw(self, pct: int) -> None:
        bar = "#" * (pct // 4) + "-" * (25 - pct // 4)
        line = f"\r{self._label():20s} [{bar}] {pct:3d}%  t = {self._t:6.1f} s  {PHASE_NAMES.get(int(self._phase), self._phase)}"
        if self.of is not None:
            k, n = self.of
            line += f"  (all runs {int(100 * (k - 1 + pct / 100) / n):3d}%)"
        self.stream.write(f"{line:<100s}")
        self.stream.flush()

    def update(self, t: float, phase: int) -> None:
        if not self.enabled:
            return
        self._t, self._phase = t, phase
        f = self._f0 + (1.0 - self._f0) * (t - self._t0) / (self._end - self._t0)
        self._frac = min(max(f, self._frac), 0.99)  # 100 % only when the run has ended (close)
        pct = int(100 * self._frac)
        if pct != self._last:
            self._last = pct
            self._draw(pct)

    def close(self) -> None:
        """The run has ended: the bar at 100 % and its line ended."""
        if self.enabled and self._last != 100:
            self._last = 100
            self._draw(100)
            self.stream.write("\n")
            self.stream.flush()

    def done(self, line: str) -> None:
        """The run's final line (after `close`)."""
        if self.verbose:
            self.close()
            self.stream.write(("" if self.of is None else f"[{self.of[0]}/{self.of[1]}] ") + f"{line}\n")
            self.stream.flush()


def run_line(name: str, metrics: dict) -> str:
    """One line on how a run ended: completed or the trip (time, reason), simulated and wall time."""
    trip = next((e for e in metrics.get("safety_events") or [] if e.get("trip")), None)
    if metrics.get("completed"):
        how = "completed"
    elif trip is not None:
        how = f"safety trip at t = {trip['t']:.2f} s ({trip['reason']})"
    else:
        how = "did not complete (task.max_time_s reached)"
    rtf = metrics.get("real_time_factor")
    return (f"{name}: {how}; {metrics.get('sim_time_s', 0.0):.1f} s simulated in {metrics.get('wall_time_s', 0.0):.1f} s"
            + (f" ({rtf:.0f}x real time)" if rtf else ""))


class Experiment:
    """One run: the cell, both robots' controllers, estimators, phases and the log."""

    def __init__(self, cfg: dict, out_dir: Path, plant: Plant | None = None, *, monitor=None, clock=None, watch=None):
        """`plant`: any `plant.Plant` (None: the in-process cell of `cfg`); `monitor`: a check of each
        reading before the supervisor (`plant.faulty.LinkMonitor`), None for none; `clock`: the safety
        watchdog's clock (None: the plant's reading times), both chosen by the caller (`tasks.plant_rig`).
        `watch(ex, t, phase, e_pos, e_f)`: called with each logged row's errors (None: not called); it
        only reads them, and returning True ends the task there (a tuning's pruned trial, `studies`)."""
        self.cfg = cfg
        self.watch = watch
        self.stopped_at = None  # t at which `watch` ended the run
        self.seed = int(cfg.get("seed", 0))
        self.T = cfg["control.period_s"]  # the control period [s] (model terms are `terms`, never T)
        # the plant: the in-process cell, or another `plant.Plant` (tasks.plant_rig: networked, faulty)
        self.cell = setup.build_cell(cfg, self.seed) if plant is None else plant
        self.monitor = monitor
        # the controllers' own (nominal) models
        self.r1, self.r2 = setup.controller_robots(cfg)  # r2 None: a scenario whose work-piece is fixed
        self.phases = setup.task_phases(cfg)
        self.ctl1 = setup.robot1_control(cfg, self.r1, self.phases.approach_axis, q_home=self.cell.home_q1)
        self.kv1 = setup.velocity_estimator(cfg, self.r1)
        self.wf = setup.wrench_filter(cfg)
        self.safety = setup.safety(cfg, self.r1, clock=clock)
        n1, n2 = self.r1.n, (self.r2.n if self.r2 is not None else 0)
        self.m1 = setup.blank_measurement(n1)
        self.ref1 = setup.blank_reference()
        self.refj1 = setup.blank_reference(n1, joint=True)
        if self.r2 is not None:
            self.ctl2 = setup.robot2_control(cfg, self.r2, self.cell.plate_load_F())
            self.terms2 = make_terms(self.r2, backend=cfg["control.backend"], mode="joint")  # robot 2: M, h, g only
            self.kv2 = setup.velocity_estimator(cfg, self.r2)
            self.m2 = setup.blank_measurement(n2)
            self.ref2 = setup.blank_reference(n2, joint=True)
        self.terms = self.ctl1.contact.terms  # one Pinocchio pass per cycle, shared by the controllers
        # compliance.frame: None (fixed), or the follower of a moving compliance frame (tasks.compliance_frame)
        self.follow = (None if cfg["compliance.frame"] == "fixed" else  # the layout's grasp, also for a networked plant
                       compliance_frame.build(cfg, self.r2, setup.cell_config(cfg).geometry))
        self.comp = None  # FTCompensator after identification
        self.ident = None
        self.q2_traj = None
        self.out_dir = out_dir
        # a plant whose step takes `during` (sim.cell.Cell) runs the log row beside the period's physics
        self._overlap = "during" in inspect.signature(self.cell.step).parameters
        self.log = LogWriter(out_dir / LOG_DIRNAME, experiment_columns(n1, n2, frame=self.follow is not None),
                             flush_every=cfg["log.flush_rows"],
                             background=True)  # parts encoded and written by a second thread (analysis.log)
        self.f_e = np.zeros(6)
        self.tau1 = np.zeros(n1)
        self.completed = False
        self.t_trip = None
        self._t_plant = 0.0  # plant time of the last reading (Reading.t)
        self._periods = 1  # plant periods that reading advanced

    # ------------------------------------------------------------------ pieces of one cycle
    def _robot2(self, reading, t) -> np.ndarray:
        """Robot 2: hold home; in task 2 follow the plate swing from the start of the circle (None: no robot 2)."""
        if self.r2 is None:
            return None
        q2 = reading.q2
        m = self.m2
        m.t = t
        m.q[:] = q2
        if self._periods:
            m.qd[:] = self.kv2.step(q2, self._periods)
        m.terms = self.terms2.update(m.q, m.qd)
        r = self.ref2
        if self.q2_traj is not None and self.phases.t_circle is not None:
            q, qd, qdd = self.q2_traj.sample(t - self.phases.t_circle)
            r.q[:], r.qd[:], r.qdd[:] = q, qd, qdd
        return self.ctl2.step(m, r)

    def measure_robot1(self, reading, t) -> None:
        """Robot 1's measurement `m1` from `reading` at t: encoders, velocity estimate, model terms, wrench.

        The velocity filters advance by the plant periods since the reading they last took (`periods`).
        """
        if self.monitor is not None:  # may trip the supervisor (its safe state applies this cycle) and
            reading = self.monitor(reading, t, self.safety)  # withhold an unusable wrench from the estimators
        m = self.m1
        m.t = t
        m.q[:] = reading.q1
        # plant periods since the reading the velocity filters last took: 1 in process. A networked
        # plant's clock runs while this loop stalls: the newest state can be several periods on (the
        # filters predict over the ones they did not see instead of reading the jump as speed) or
        # the one already taken (0: nothing new to filter, the estimate stands)
        n = round((reading.t - self._t_plant) / self.T)
        self._periods = n if n > 0 else 0
        if n > 0:
            self._t_plant = reading.t
            m.qd[:] = self.kv1.step(reading.q1, n)
        terms = self.terms.update(m.q, m.qd, self.f_e)  # tool length from the last cycle's f_e
        m.terms = terms
        if self.comp is not None:
            X_WS = terms.frame_pose("sensor")
            f = self.comp.f_e_trusted(reading.wrench, X_WS[:3, :3], terms.p - X_WS[:3, 3])
            if self.wf is not None:
                f = self.wf.step(f)
            self.f_e[:] = f
        m.f_e[:] = self.f_e

    @property
    def periods(self) -> int:
        """Plant periods the last reading advanced (by its `t`): 1 in process; 0 or several networked."""
        return self._periods

    # ------------------------------------------------------------------ phase 0
    def identification(self, t: float, progress: Progress | None = None) -> float:
        """Move to the three orientations, average the readings, identify; return the time reached.

        A trip ends it: `SAFE_TAIL_S` of the safe state are logged (`_safe_tail`) and nothing is identified.
        """
        cfg = self.cfg
        q_home = np.array(self.cell.home_q1)
        steps, _ = ident_mod.plan(self.r1, q_home, cfg["identification.move_s"], cfg["identification.average_s"])
        if progress is not None:  # the identification's length is known exactly, the task's only roughly
            ident_s = sum(traj.duration + (ident_mod.SETTLE_S + avg if name else 0.0) for name, traj, avg in steps)
            progress.expect(t, t + ident_s + self._task_estimate_s())
        readings, R_WS = {}, {}
        for name, traj, avg in steps:
            t0 = t
            acc, q_acc, count = np.zeros(6), np.zeros(self.r1.n), 0
            end = traj.duration + (ident_mod.SETTLE_S + avg if name else 0.0)
            while t - t0 < end - 1e-9:
                reading = self.cell.read()
                q, qd, qdd = traj.sample(t - t0)
                self.refj1.q[:], self.refj1.qd[:], self.refj1.qdd[:] = q, qd, qdd
                self.measure_robot1(reading, t)
                tau = self.safety.step(self.m1, self.ctl1.joint, self.refj1)
                if name and t - t0 >= traj.duration + ident_mod.SETTLE_S:
                    acc += reading.wrench
                    q_acc += reading.q1
                    count += 1
                t = self._advance(reading, t, tau, Phase.DONE if self.safety.tripped else Phase.BIAS)
                if progress is not None:
                    progress.update(t, Phase.BIAS)
                if self.safety.tripped:
                    self.t_trip = t
                    if progress is not None:
                        progress.expect(t, t + SAFE_TAIL_S)
                    return self._safe_tail(t, progress)
            if name:
                # the orientation the sensor actually had (joint friction stops the wrist short of the
                # target by a fraction of a degree), so identify()'s orientation check means something
                readings[name] = acc / count
                R_WS[name] = self.r1.fkine(q_acc / count, "sensor")[:3, :3]
        self.ident = ident_mod.identify(readings, R_WS, cfg["identification.method"])
        self.comp = ident_mod.compensator(self.r1, self.ident)
        return t

    def _task_estimate_s(self) -> float:
        """Rough length of phases 1-3 (`setup.expected_duration_s` without the identification)."""
        return setup.expected_duration_s({**self.cfg, "identification.enabled": False})

    def _tail_done(self, t: float) -> bool:
        """The safe-state tail after a trip is over (`SAFE_TAIL_S` logged since `t_trip`)."""
        return t - self.t_trip >= SAFE_TAIL_S - 1e-9

    def _safe_tail(self, t: float, progress: Progress | None) -> float:
        """Log `SAFE_TAIL_S` of the supervisor's safe state after a trip outside the task loop (which logs its own)."""
        while not self._tail_done(t):
            reading = self.cell.read()
            self.measure_robot1(reading, t)
            tau = self.safety.step(self.m1, self.ctl1.joint, self.refj1)  # tripped: the safe state's torque
            t = self._advance(reading, t, tau, Phase.DONE)
            if progress is not None:
                progress.update(t, Phase.DONE)
        return t

    def nominal_compensator(self) -> None:
        """Without identification: the nominal tool model and the configured bias (as if identified perfectly)."""
        q0 = np.zeros(self.r1.n)
        X_FS = np.linalg.inv(self.r1.fkine(q0, "flange")) @ self.r1.fkine(q0, "sensor")
        self.comp = FTCompensator(self.r1, np.array(self.cfg["sensor.bias"]), ToolGravityModel.from_tool(self.r1.tool, X_FS))

    # ------------------------------------------------------------------ one control period
    def _advance(self, reading, t: float, tau1, phase: int, tr=None) -> float:
        tau2 = self._robot2(reading, t)
        self.tau1 = tau1
        self.cell.write(tau1, tau2)
        # the plant's ground truth at t, read before the period's physics moves it
        f_contact = self.cell.contact()[0]
        X_WP = self.cell.plate_pose()  # None where there is no ground truth (hardware): logged as NaN
        if self._overlap:  # the log row is written while the physics runs (on a second core in the cell)
            self.cell.step(during=lambda: self._log(reading, t, phase, tr, f_contact, X_WP))
        else:
            self._log(reading, t, phase, tr, f_contact, X_WP)
            self.cell.step()
        return t + self.T

    def _log(self, reading, t, phase, tr, f_contact, X_WP) -> None:
        """The log row of the cycle at t; f_contact, X_WP: the plant's truth at t (`Cell.contact`, `Cell.plate_pose`)."""
        terms = self.terms
        eul = rot_to_euler(terms.R, "XYZ", check=False)
        if tr is None:
            p_ref, eul_ref, f_ref, center = terms.p, eul, _ZERO6, None
        else:
            p_ref, eul_ref, f_ref, center = tr.p, rot_to_euler(tr.R, "XYZ", check=False), tr.f_task, tr.center
        e_pos = math.nan
        R_WC = None if tr is None else tr.R_WC
        if R_WC is not None and center is not None and self.phases.path is None:  # the circle on a moving C: in its xz-plane
            e = R_WC.T @ (terms.p - center)
            e_pos = math.hypot(e[0], e[2]) - self.phases.radius_m
        elif R_WC is not None:  # a scenario's path: the tip's distance to its reference in the tangent plane
            if tr.phase >= Phase.SWITCH:
                e = R_WC.T @ (terms.p - tr.p)
                e_pos = math.hypot(e[0], e[2])
        elif center is not None:
            e_pos = math.hypot(terms.p[0] - center[0], terms.p[2] - center[2]) - self.phases.radius_m
        f_true = np.zeros(6)
        np.negative(f_contact, out=f_true[:3])  # the tip exerts the opposite of the plate's force on the ball
        plate_p, plate_eul = (X_WP[:3, 3], rot_to_euler(X_WP[:3, :3], "XYZ", check=False)) if X_WP is not None else (_NAN3, _NAN3)
        e_f = self._force_error(R_WC, f_ref)
        row = (  # the order of _LOG_ORDER (= EXPERIMENT_COLUMNS, checked at import)
            t, int(phase), reading.q1, self.m1.qd, self.tau1, p_ref, terms.p, eul_ref, eul, self.f_e, f_true,
            f_ref, e_pos, e_f, _NAN1 if reading.q2 is None else reading.q2, plate_p, plate_eul, self.safety.code,
        )
        if self.follow is not None:  # the moving compliance frame's columns (analysis.log.FRAME_COLUMNS)
            R_C, w_C = self.follow.frame_in_use(tr)
            row += (rot_to_euler(R_C, "XYZ", check=False), w_C, int(self.follow.held))
        self.log.append_values(row)
        if self.watch is not None and self.stopped_at is None and self.watch(self, t, phase, e_pos, e_f):
            self.stopped_at = t

    def _force_error(self, R_WC, f_ref) -> float:
        """Force error along the force axis y_C (the thesis: f_e_y - f_ref_y)."""
        if R_WC is None:
            return self.f_e[1] - f_ref[1]
        y = R_WC[:, 1]
        return float(y @ self.f_e[:3] - y @ f_ref[:3])

    # ------------------------------------------------------------------ phases 1-4
    def task(self, t: float, progress: Progress) -> float:
        cfg = self.cfg
        ph = self.phases
        X_home = self.r1.fkine(self.cell.read().q1, "tip")
        # re-seeded from the measured pose (after identification the wrist may sit a fraction of a degree
        # off the designed home): no torque step at the hand-over from joint to task control
        ph.begin_approach(t, X_home[:3, 3], X_home[:3, :3])
        self.ctl1.approach.reset()
        progress.expect(t, t + self._task_estimate_s())
        t_end = t + cfg["task.max_time_s"]
        S_contact = self.ctl1.selection_contact
        while t < t_end:
            reading = self.cell.read()
            self.measure_robot1(reading, t)
            before = ph.phase
            tr = ph.update(t, self.terms.p, ph.force_along_axis(self.f_e))
            if self.follow is not None:  # a moving compliance frame carries the references (tasks.compliance_frame)
                self.follow.update(tr.phase, self.m2 if self.r2 is not None else None, self.f_e[:3], self.terms.p, self.terms.V[:3])
                tr = self.follow.apply(tr)
            r = self.ref1
            r.p[:], r.R[:] = tr.p, tr.R
            r.v[:3], r.a[:3] = tr.v, tr.a
            r.f_d[:] = tr.f_d
            if tr.R_WC is not None:  # a scenario's path: C turns with the surface (phases.py)
                r.R_WC = tr.R_WC
                r.v[3:] = 0.0 if tr.w is None else tr.w
                r.a[3:] = 0.0 if tr.wd is None else tr.wd
                r.w_C, r.wd_C = tr.w_C, tr.wd_C  # None: a still C (the thesis's laws)
            if tr.phase == Phase.APPROACH:
                r.S[:] = 1.0
            elif before == Phase.APPROACH:  # the switch (phase 2): bumpless hand-over to the compliance scheme
                r.S[:] = S_contact
                ctrl = self.ctl1.contact
                if ctrl is not self.ctl1.approach:
                    ctrl.reset()
                ctrl.seed(self.m1, r)
                self.ctl1.switch.switch(ctrl)
                progress.expect(t, t + ph.force_ramp_s + ph.circle_duration_s + ph.retreat_duration_s)  # from contact on, known
            elif tr.phase == Phase.RETREAT and before == Phase.CIRCLE:  # the path is done: back off under motion control
                r.S[:] = 1.0
                r.f_d[:] = 0.0
                self.ctl1.approach.reset()
                self.ctl1.switch.switch(self.ctl1.approach)
            watch = tr.phase in _WATCHED and cfg["safety.contact_loss_trip"] and not self.safety.tripped
            normal = (NORMAL_Y if tr.R_WC is None else tr.R_WC[:, 1]) if watch else None
            tau = self.safety.step(self.m1, self.ctl1.switch, r, contact_normal=normal)
            phase = Phase.DONE if self.safety.tripped else tr.phase
            t = self._advance(reading, t, tau, phase, tr)
            progress.update(t, int(phase))
            if self.safety.tripped:
                if self.t_trip is None:
                    self.t_trip = t
                    progress.expect(t, t + SAFE_TAIL_S)
                elif self._tail_done(t):
                    break
            elif tr.phase == Phase.DONE:
                self.completed = True
                break
            elif self.stopped_at is not None:  # `watch` asked to stop: not completed, no trip
                break
        return t

    # ------------------------------------------------------------------ the whole run
    def run(self, progress: Progress) -> dict:
        cfg = self.cfg
        self.cell.reset()
        self._t_plant = self.cell.read().t - self.T  # the first reading is one period on
        self.kv1.reset(self.cell.read().q1)
        self.refj1.q[:] = self.cell.home_q1
        if self.r2 is not None:
            self.kv2.reset(self.cell.read().q2)
            self.ref2.q[:] = self.cell.home_q2
        if scenario_cell.is_scenario(cfg):
            if self.r2 is not None:
                self.q2_traj = setup.scenario_robot2_motion(cfg, self.r2, self.cell.config.geometry, self.cell.home_q2)
        elif cfg["experiment.task"] == "task2":
            g = self.cell.config.geometry
            self.q2_traj = joint_reference(self.r2, g.X_WG2(0.0), g.pivot, math.radians(cfg["robot2.amplitude_deg"]),
                                           cfg["robot2.period_s"], cfg["robot2.periods"], self.cell.home_q2)
        wall0 = time.perf_counter()
        t = 0.0
        with self.log:
            if cfg["identification.enabled"]:
                t = self.identification(t, progress)
            else:
                self.nominal_compensator()
            if not self.safety.tripped:
                t = self.task(t, progress)
        wall = time.perf_counter() - wall0
        progress.close()
        axis = None if self.phases.R_WC0 is None else self.phases.R_WC0[:, 1]  # a scenario: along its force axis
        plate = not scenario_cell.is_scenario(cfg) or cfg["workpiece.shape"] == "plate"  # P's +y is the face normal
        # from the log on disk, read back once in bounded chunks (the figures' view in the same pass):
        # a run's memory does not grow with its length
        log_dir = self.out_dir / LOG_DIRNAME
        view = ViewBuilder.of(log_dir, cfg["task.settle_s"])
        metrics = compute_metrics(log_dir, cfg["task.settle_s"], contact_loss_n=cfg["safety.contact_loss_n"],
                                  normal_axis=axis, plate_normal=plate,
                                  estimated_frame=cfg["compliance.frame"] == "estimated", feed=(view,))
        self.view = view.view()  # bounded: a few thousand points a series
        metrics["completed"] = bool(self.completed and not self.safety.tripped)
        metrics["safety_events"] = [
            {"t": e.t, "reason": e.reason.name.lower(), "value": e.value, "limit": e.limit, "message": e.message, "trip": e.trip}
            for e in self.safety.events
        ]
        metrics["sim_time_s"] = float(t)
        metrics["wall_time_s"] = float(wall)
        metrics["real_time_factor"] = float(t / wall) if wall > 0 else None
        self.cell.finish()  # the run is over: a networked cell ends its session and fetches the final counters
        metrics["mujoco_warnings"] = self.cell.warnings()
        metrics["torque_saturations"] = int(self.cell.counters["tau1_saturated"].sum())
        if self.phases.t_switch is not None:
            metrics["contact_at_s"] = float(self.phases.t_switch)
        metrics["tuning"] = setup.tuning_report(cfg)
        metrics["task_changes"] = task_changes(cfg)
        if self.stopped_at is not None:
            metrics["stopped_at_s"] = float(self.stopped_at)
        return metrics


def _identification_json(ex: Experiment) -> dict:
    i = ex.ident
    if i is None:
        if ex.cfg["identification.enabled"]:  # a trip ended it before it identified anything
            return {"enabled": True, "completed": False}
        return {"enabled": False}
    return {"enabled": True, "method": i.method, "bias": i.bias.tolist(), "mass_kg": i.mass, "com_S_m": i.com_S.tolist(),
            "residual_rms_force_n": i.residual_rms_force, "residual_rms_torque_nm": i.residual_rms_torque,
            "true_bias": list(ex.cfg["sensor.bias"]), "completed": True}


def run_experiment(cfg: dict, out_dir, progress: bool = True, plant=None, ft=None, faults=(), label: str | None = None,
                   run_of: tuple[int, int] | None = None, key_file=None, watch=None, figures: bool = True,
                   figure_formats=("png",)) -> RunResult:
    """Run `cfg` and write everything into `out_dir`.

    `progress`: a bar on stderr while it is a terminal and one final line either way (`Progress`),
    named `label` (default `experiment.name`), `run_of=(k, n)` for the k-th of n runs.

    Without `plant` the cell is the in-process simulation. `plant` =
    "udp://HOST:PORT" of `compliant serve-cell` with `ft` = "netft://HOST:PORT"
    or "modbus://HOST:PORT" runs the controllers here, in real time, against
    the cell in that process, over the robot link keyed by `key_file` (None:
    `runtime.robot_link.default_key_path()`); `faults` are `--fault` specs (plant.faults),
    injected in either case (tasks.plant_rig). Bad options raise ConfigError
    before anything is written. `watch`: see `Experiment` (in process only); `figures=False`: no
    figures (a sweep's or a tuning's many runs); `figure_formats`: ("png",) and a vector format ("svg", "pdf"),
    checked (`figures.parse_formats`) before anything is written.
    """
    if figures:  # a format matplotlib cannot write would fail only once the run is over
        from ..analysis.figures import parse_formats  # noqa: PLC0415 (heavy: matplotlib, only when a run is plotted)

        figure_formats = parse_formats(figure_formats)
    rig = None
    if plant is not None or ft is not None or faults:
        rig = PlantRig(cfg, plant, ft, faults, key_file=key_file)
    out_dir = Path(out_dir)
    if out_dir.is_dir() and (looks_like_run(out_dir) or (out_dir / LOG_DIRNAME).exists()):
        # before config.toml is written over the earlier run's (the CLI's --overwrite empties the folder first)
        raise ConfigError(f"{str(out_dir)!r} already holds a run; choose a new folder (the CLI's --overwrite replaces one)")
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "config.toml").write_text(to_toml(cfg))
    label = cfg["experiment.name"] if label is None else label
    progress = Progress(setup.expected_duration_s(cfg), progress, label, of=run_of)
    try:
        if rig is None:
            ex = Experiment(cfg, out_dir, watch=watch)
            metrics = ex.run(progress)
        else:
            ex = Experiment(cfg, out_dir, plant=rig.build(), monitor=rig.monitor, clock=rig.clock)
            metrics = rig.run(ex, progress)
    finally:
        if rig is not None:
            rig.close()
    (out_dir / "identification.json").write_text(json.dumps(_identification_json(ex), indent=2))
    save_metrics(metrics, out_dir / "metrics.json")
    from ..analysis.figures import plot_run  # noqa: PLC0415 (heavy: matplotlib, only when a run is plotted)

    trip = next((e for e in metrics["safety_events"] if e["trip"]), None)
    if figures and ex.log.rows_written:  # the overview always, the phase-3 plots once the circle began; a trip marked
        plot_run(ex.view, out_dir, settle_s=cfg["task.settle_s"],
                 trip=None if trip is None else (trip["t"], trip["reason"]), info=figure_info(cfg, metrics, ex.r1),
                 formats=figure_formats)
    progress.done(run_line(label, metrics))
    return RunResult(metrics, out_dir)


def run_label(cfg: dict) -> str:
    """The run's name in its figures' titles and legends: "task1 parallel (seed 0)", "task2 parallel Z1 (seed 3)",
    "task2 basic impedance Z3 (seed 0)"; another experiment by its name (and scheme where the name lacks it)."""
    name, scheme, seed = cfg["experiment.name"], cfg["experiment.scheme"], cfg.get("seed", 0)
    if name in ALL:
        case = {"task2-parallel": "parallel Z1", "task2-z2": "parallel Z2", "task2-z3": "basic impedance Z3"}
        head = f"{cfg['experiment.task']} {case.get(name, scheme)}"
    else:
        head = name if scheme in name else f"{name} ({scheme})"
    return f"{head} (seed {seed})"


def figure_info(cfg: dict, metrics: dict, robot1):
    """What the run's figures say beyond its log (`figures.RunInfo`): its label, the thesis's result for a
    built-in experiment (noted when the run changed the task), its metrics and safety events, robot 1's
    torque limits, robot 2's swing amplitude in task 2, and whether the tip's path has a plane to draw."""
    from ..analysis.figures import RunInfo  # noqa: PLC0415 (heavy: matplotlib, only when a run is plotted)
    from ..analysis.report import THESIS_RESULTS  # noqa: PLC0415 (imports the figures)

    name, scenario = cfg["experiment.name"], scenario_cell.is_scenario(cfg)
    changed = metrics.get("task_changes") or {}
    note = f"task changed ({', '.join(changed)}): thesis values not like for like" if changed else ""
    skip = ""
    if scenario:
        skip = "a scenario's path: its surface's tangent plane is not in the log"
    elif cfg["compliance.frame"] != "fixed":
        skip = f"compliance.frame = {cfg['compliance.frame']!r}: the circle turns with the frame, not in W's x-z plane"
    task2 = not scenario and cfg["experiment.task"] == "task2"
    return RunInfo(label=run_label(cfg), thesis=THESIS_RESULTS.get(name) if name in ALL else None, thesis_note=note,
                   metrics=metrics, events=metrics.get("safety_events") or (),
                   tau_max=None if robot1 is None else np.asarray(robot1.limits.tau_max, dtype=float),
                   plate_amplitude_deg=float(cfg["robot2.amplitude_deg"]) if task2 else None,
                   path_plane=None if skip else "xz", path_skip=skip, scenario=scenario)


# The keys that define the task the thesis measured (not the controller): when a run changes one
# of them, its numbers and the thesis's are not like for like.
TASK_KEYS = ("experiment.task", "task.force_n", "task.settle_s", "task.force_reference", "task.impedance_preload",
             "circle.radius_m", "circle.peak_speed_mps", "circle.start_angle_deg", "plate.incline_deg",
             "robot2.amplitude_deg", "robot2.period_s", "robot2.periods", "robot2.pivot_distance_m")


def task_changes(cfg: dict) -> dict:
    """{key: {"thesis": built-in value, "run": this run's}} of the `TASK_KEYS` a run changed from its
    built-in experiment (the thesis's task); {} for an unchanged one or a name that is not built in."""
    name = cfg.get("experiment.name")
    if name not in ALL:
        return {}
    base = load_config(name)
    return {k: {"thesis": base[k], "run": cfg[k]} for k in TASK_KEYS if cfg[k] != base[k]}


__all__ = ["run_experiment", "RunResult", "Experiment", "run_label", "figure_info"]
