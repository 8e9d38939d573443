"""The simulated work cell behind the interface a real robot pair has (thesis 4.1).

    cell = Cell(CellConfig(), robot1=rx160(), robot2=rx160l(), seed=0)
    r = cell.reset()              # home poses, tool out of contact
    cell.hold_robot2()            # robot 2 holds its home (joint computed torque)
    while ...:
        r = cell.read()           # t, encoder q1 / q2, raw F_S_S of robot 1's transducer
        cell.write(tau1)          # joint torques [N m], clipped to the limits, held (ZOH)
        cell.step()               # one control period: n physics steps
    cell.truth()                  # ground truth for tests and metrics only

Controllers see only `read()`: quantized encoder positions (no velocity)
and the transducer's counts as SI. `truth()` holds what a real cell would
not tell: true states, contact force on the ball, tip pose, spring
deflection, plate pose. The plant is built from the Robot objects it is
given, so `Cell(robot1=perturbed(rx160(), ...))` runs a plant that differs
from the controller's model.

Timing: the state, the encoder reading and the F/T sample all refer to the
control instant t = k * control_period_s (MuJoCo's sensors are recomputed
there with `mj_forward`); the F/T sample then goes through its configured
latency.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .._check import vec
from ..control.gains import per_joint
from ..errors import ConfigError
from ..model.robot import Robot
from ..model.rx160 import rx160, rx160l
from ..plant.contract import Reading
from .config import CellConfig
from .forces import FrictionCorrection, PlantForces, SpringForce
from .geometry import home_q1, home_q2, transform
from .hold import JointHold
from .inertia import Body
from .scene import PLATE_JOINTS, build_scene
from .sensors import FT_RANGE, FT_RESOLUTION, Encoders, FTSample, FTSensor
from .substeps import compiled_substeps


@dataclass(frozen=True)
class Truth:
    """Ground truth at the control instant (never for controllers), W frame, SI.

    contact_force_W: (3,) force of the plate on the ball [N] (= -f_e at the
    contact); contact_point_W (3,) or None; X_WE: tip pose (the ball's far
    point on the tool axis); tool_length [m] = d_e, flange to tip;
    deflection [m] of the spring; spring_force [N] along the tool axis;
    F_S_S (6,) the transducer's true wrench (no bias, noise, quantization);
    X_WP: plate frame (front-face centre) or None.
    """

    t: float
    q1: np.ndarray
    qd1: np.ndarray
    q2: np.ndarray | None
    qd2: np.ndarray | None
    contact_force_W: np.ndarray
    contact_point_W: np.ndarray | None
    in_contact: bool
    X_WE: np.ndarray
    tool_length: float
    deflection: float
    spring_force: float
    F_S_S: np.ndarray
    X_WP: np.ndarray | None


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class Cell:
    """The two-arm cell: `reset`, `read`, `write`, `step`, `truth` (see the module doc)."""

    def __init__(self, config: CellConfig | None = None, robot1: Robot | None = None, robot2: Robot | None = None, seed: int = 0,
                 home_q1=None, home_q2=None):
        """home_q1, home_q2 [rad]: the arms' homes (`reset`'s defaults); None derives them from
        `config.geometry` by IK (the thesis layout, `geometry.home_q1` / `home_q2`)."""
        self.config = config = CellConfig() if config is None else config
        if not isinstance(config, CellConfig):
            raise ConfigError(f"Cell needs a CellConfig, got {type(config).__name__}")
        self.robot1 = rx160() if robot1 is None else robot1
        self.robot2 = (rx160l() if robot2 is None else robot2) if config.robot2 else None
        tool1 = self.robot1.tool
        if tool1 is None or not (tool1.spring or tool1.sensor_height > 0):
            raise ConfigError(f"robot1 needs a tool with the F/T sensor (the spring tool, or a rigid tool with its transducer), "
                              f"got tool {getattr(tool1, 'name', None)!r}")
        self.scene = build_scene(config, self.robot1, self.robot2)
        self.model = m = self.scene.model
        self.data = mujoco.MjData(m)
        self.n_substeps = config.substeps
        self.period_s = config.control_period_s
        self._index(m)
        arms = []
        if config.friction:
            for robot, dofs in ((self.robot1, self._v1), (self.robot2, self._v2)):
                if robot is not None and robot.friction is not None:
                    arms.append((dofs, robot.friction.params))
        # the plant's applied forces of every substep: `forces.friction` (Stribeck correction, None
        # without friction), `forces.spring` (the tool spring), `forces.apply`; read-only to others
        self.forces = PlantForces(FrictionCorrection(arms, m.nv) if arms else None,
                                  SpringForce(self._q_spring, self._v_spring) if self._q_spring is not None else None)
        seeds = np.random.SeedSequence(int(seed)).spawn(1)
        self.ft = FTSensor(config.ft, np.random.default_rng(seeds[0]))
        self.enc1 = Encoders(self.robot1.limits.encoder_res, config.encoder)
        self.enc2 = Encoders(self.robot2.limits.encoder_res, config.encoder) if self.robot2 is not None else None
        self.n1 = self.robot1.n
        self.n2 = self.robot2.n if self.robot2 is not None else 0
        self._tau_max1 = np.array(self.robot1.limits.tau_max)
        self._tau_max2 = np.array(self.robot2.limits.tau_max) if self.robot2 is not None else None
        self._views()
        self._substeps = compiled_substeps(self, config.backend)  # None: the Python loop of `step`
        # the compiled encoders and transducer (the counts path; the WAGO path is Python's)
        self._fast_sample = self._substeps is not None and not config.ft.wago
        if self._fast_sample:
            e1, e2 = self.enc1, self.enc2
            self._substeps.set_sensors(
                [int(i) for i in self._q1], e1.resolution.tolist(), [int(i) for i in self._q2] if e2 else [],
                e2.resolution.tolist() if e2 else [], e1.quantize, self._s_force, self.ft.bias.tolist(),
                self.ft.noise_std.tolist(), FT_RANGE.tolist(), FT_RESOLUTION.tolist())
        self._hold: JointHold | None = None
        self._holds: dict = {}
        self._tau2_written = False
        self._homes_given = home_q2 is not None
        self.home_q1 = self._home(1, home_q1)
        self.home_q2 = self._home(2, home_q2) if self.robot2 is not None else None
        if home_q2 is not None and self.robot2 is None:
            raise ConfigError("Cell(home_q2=...) given but the cell has no robot 2 (CellConfig.robot2 = False)")
        self.reset()

    def _home(self, which: int, q) -> np.ndarray:
        robot = self.robot1 if which == 1 else self.robot2
        if q is not None:
            q = robot.check_q(q, f"home_q{which}").copy()
            if not robot.in_range(q):
                raise ConfigError(f"Cell: home_q{which} = {np.round(q, 4).tolist()} rad is outside {robot.name}'s joint ranges")
            q.setflags(write=False)
            return q
        if robot.n != 6 or robot.dh is None:
            raise ConfigError(f"Cell: {robot.name} is not a thesis arm (n = {robot.n}, no DH table): give home_q{which} "
                              "(the layout's IK seeds are the RX160's)")
        return (home_q1 if which == 1 else home_q2)(self.config.geometry, robot)

    # ------------------------------------------------------------------ indices
    def _index(self, m) -> None:
        def q(name):
            return int(m.joint(name).qposadr[0])

        def v(name):
            return int(m.joint(name).dofadr[0])

        n1, n2 = self.robot1.n, (self.robot2.n if self.robot2 is not None else 0)
        self._q1 = np.array([q(f"r1/j{i}") for i in range(1, n1 + 1)])
        self._v1 = np.array([v(f"r1/j{i}") for i in range(1, n1 + 1)])
        self._a1 = np.array([m.actuator(f"r1/m{i}").id for i in range(1, n1 + 1)])
        spring = self.robot1.tool.spring  # a rigid tool has no slide joint
        self._q_spring, self._v_spring = (q("r1/spring"), v("r1/spring")) if spring else (None, None)
        if self.config.robot2:
            self._q2 = np.array([q(f"r2/j{i}") for i in range(1, n2 + 1)])
            self._v2 = np.array([v(f"r2/j{i}") for i in range(1, n2 + 1)])
            self._a2 = np.array([m.actuator(f"r2/m{i}").id for i in range(1, n2 + 1)])
        else:
            self._q2 = self._v2 = self._a2 = None
        self._plate_q = np.array([q(f"plate_{n}") for n in PLATE_JOINTS]) if self.config.plate == "held" else None
        self._plate_v = np.array([v(f"plate_{n}") for n in PLATE_JOINTS]) if self.config.plate == "held" else None
        self._s_force = int(m.sensor("r1/ft_force").adr[0])
        if int(m.sensor("r1/ft_torque").adr[0]) != self._s_force + 3:
            raise ConfigError("internal: the F/T force and torque sensors must be adjacent in sensordata")
        self._site_tip = m.site("r1/tip").id
        self._site_flange = m.site("r1/flange").id
        self._site_plate = m.site("plate_front").id if self.config.plate != "none" else None
        self._g_ball = m.geom("r1/ball").id
        self._g_plate = m.geom("plate").id if self.config.plate != "none" else None
        self._tool_L0 = self.robot1.tool.length(0.0)
        self._f6 = np.zeros(6)

    def _views(self) -> None:
        """Hot-path views into MjData (its arrays are allocated once, so views stay valid across steps and resets).

        Index arrays that are one ascending run become slices: a slice reads a view and
        writes in place, where a fancy index copies (same values either way).
        """
        d = self.data

        def run(ix):
            if ix is None:
                return None
            ix = [int(i) for i in ix]
            return slice(ix[0], ix[-1] + 1) if ix == list(range(ix[0], ix[-1] + 1)) else np.array(ix)

        self._qpos, self._qvel, self._qfrc = d.qpos, d.qvel, d.qfrc_applied
        self._ctrl, self._sensordata = d.ctrl, d.sensordata
        self._site_xpos, self._site_xmat = d.site_xpos, d.site_xmat
        self._s_q1, self._s_q2 = run(self._q1), run(self._q2)
        self._s_a1, self._s_a2 = run(self._a1), run(self._a2)
        self._s_ft = slice(self._s_force, self._s_force + 6)
        self._tau_max1_l = self._tau_max1.tolist()
        self._tau_max2_l = self._tau_max2.tolist() if self._tau_max2 is not None else None
        self._ball_plate = (self._g_ball, self._g_plate)
        # sensors are read only at the control instant (the mj_forward after the substeps); skipping
        # them inside the substeps changes no state the dynamics use (MuJoCo's sensor stage only
        # writes sensordata and the post-constraint body accelerations/forces sensors need)
        self._nosensor = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self._skip_stage = int(mujoco.mjtStage.mjSTAGE_VEL)
        integrators = {int(mujoco.mjtIntegrator.mjINT_EULER): mujoco.mj_Euler,
                       int(mujoco.mjtIntegrator.mjINT_IMPLICIT): mujoco.mj_implicit,
                       int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): mujoco.mj_implicit}
        # RK4 re-evaluates the dynamics itself: no stage to reuse, so such a model always takes mj_step
        self._integrate = integrators.get(int(self.model.opt.integrator))
        self._fwd_time = None  # d.time of the last mj_forward whose stages the next substep may reuse

    # ------------------------------------------------------------------ reset
    def reset(self, q1=None, q2=None, seed: int | None = None) -> Reading:
        """Rest at q1, q2 [rad] (default: the homes of `config.geometry`), zero velocity, plate pad at equilibrium."""
        m, d = self.model, self.data
        q1 = self.home_q1 if q1 is None else self.robot1.check_q(q1, "q1")
        if self._substeps is not None and self._substeps.pending:  # a step interrupted before its end
            self._substeps.finish()  # (a signal inside its finally): let the period end, then reset
        mujoco.mj_resetData(m, d)
        d.qpos[self._q1] = q1
        if self.robot2 is not None:
            q2 = self.home_q2 if q2 is None else self.robot2.check_q(q2, "q2")
            d.qpos[self._q2] = q2
        elif q2 is not None:
            raise ConfigError("reset(q2=...) given but the cell has no robot 2 (CellConfig.robot2 = False)")
        if self._plate_q is not None:
            k = m.jnt_stiffness[[m.joint(f"plate_{n}").id for n in PLATE_JOINTS]]
            for _ in range(6):  # static equilibrium of the pad under the plate's weight
                mujoco.mj_forward(m, d)
                d.qpos[self._plate_q] = -d.qfrc_bias[self._plate_v] / k
        # The drives start out holding the arms with the plant model's static torques.
        d.ctrl[self._a1] = self.static_torque(1, q1)
        if self.robot2 is not None:
            d.ctrl[self._a2] = self.static_torque(2, q2)
        mujoco.mj_forward(m, d)
        self._fwd_time = d.time
        if seed is not None:
            self.ft.rng = np.random.default_rng(np.random.SeedSequence(int(seed)).spawn(1)[0])
        self.ft.reset()
        self._seq = 0
        self._tau2_written = False
        self.counters = {
            "physics_steps": 0,
            "control_steps": 0,
            "contact_steps": 0,
            "ft_saturated": 0,
            "tau1_saturated": np.zeros(self.n1, dtype=np.int64),
            "tau2_saturated": np.zeros(self.n2 or 6, dtype=np.int64),  # 6 without robot 2, as always
        }
        self._warn0 = self._warning_counts()
        if self._substeps is not None:  # the compiled write clips into these counters
            r2 = self.robot2 is not None
            self._substeps.set_actuators(
                [int(a) for a in self._a1], self._tau_max1_l, [int(a) for a in self._a2] if r2 else [],
                self._tau_max2_l if r2 else [], bool(self.config.torque_limits), self.counters["tau1_saturated"],
                self.counters["tau2_saturated"] if r2 else np.zeros(0, dtype=np.int64))
        if self._hold is not None:
            self._hold.reset(self.home_q2 if q2 is None else q2)
        self._reading = self._sample()
        return self._reading

    # ------------------------------------------------------------------ interface
    @property
    def t(self) -> float:
        return float(self.data.time)

    def read(self) -> Reading:
        """The newest reading (taken at the end of the last `step` or at `reset`)."""
        return self._reading

    def write(self, tau1, tau2=None) -> None:
        """Joint torques [N m] for the next control period (zero-order hold), clipped to +-tau_max.

        None leaves that robot's torques as they are (robot 2: its hold, if on).
        """
        if self._substeps is not None and self._substeps.write(tau1, tau2):  # the lines below, in C, for
            if tau2 is not None:  # finite float64 arrays (anything else: here, with its errors)
                self._tau2_written = True
            return
        if tau1 is not None:
            tau1 = vec(tau1, self.n1, "tau1")
            self._ctrl[self._s_a1] = self._clip(tau1, self._tau_max1, self._tau_max1_l, "tau1_saturated")
        if tau2 is not None:
            if self.robot2 is None:
                raise ConfigError("write(tau2=...) given but the cell has no robot 2 (CellConfig.robot2 = False)")
            tau2 = vec(tau2, self.n2, "tau2")
            self._ctrl[self._s_a2] = self._clip(tau2, self._tau_max2, self._tau_max2_l, "tau2_saturated")
            self._tau2_written = True

    def _clip(self, tau, tau_max, tau_max_l, key):
        """min(max(tau, -tau_max), tau_max), counting the clipped joints; tau itself when nothing clips.

        The check runs on Python floats (n comparisons are cheaper than three NumPy calls);
        |tau| > tau_max is exactly where the clip changes a (finite, `vec`-checked) value.
        """
        if not self.config.torque_limits:
            return tau
        for v, lim in zip(tau.tolist(), tau_max_l):
            if v > lim or v < -lim:
                break
        else:
            return tau
        c = np.minimum(np.maximum(tau, -tau_max), tau_max)
        self.counters[key] += c != tau
        return c

    def hold_robot2(self, q_ref=None, on: bool = True) -> None:
        """Let robot 2 hold q_ref [rad] (default its home) whenever no tau2 is written (`JointHold`)."""
        if self.robot2 is None:
            raise ConfigError("hold_robot2: the cell has no robot 2 (CellConfig.robot2 = False)")
        self._hold = None
        if on:
            self._hold = self.joint_hold(2, self.home_q2 if q_ref is None else q_ref)

    def static_torque(self, which: int, q) -> np.ndarray:
        """g(q) + tau_spr(q) [N m] of robot `which` (1 or 2) from the plant's Robot objects, robot 2 with the held plate's load."""
        if which not in (1, 2) or (which == 2 and self.robot2 is None):
            raise ConfigError(f"static_torque: robot must be 1{' or 2' if self.robot2 is not None else ''}, got {which!r}")
        return self._static_model(which).static_torque(q)

    def joint_hold(self, which: int, q_ref) -> JointHold:
        """A new JointHold of robot 1 or 2 with the config's gains and effects; robot 2 carries the held plate."""
        c = self.config
        robot = self.robot1 if which == 1 else self.robot2
        load = self.plate_load_F() if which == 2 and c.plate == "held" else None
        kp, kd = per_joint(c.hold_kp, robot.n, "CellConfig.hold_kp"), per_joint(c.hold_kd, robot.n, "CellConfig.hold_kd")
        return JointHold(robot, q_ref, kp, kd, c.control_period_s, load, gravity=c.gravity, balancer=c.balancer)

    def _static_model(self, which: int) -> JointHold:
        if which not in self._holds:
            self._holds[which] = self.joint_hold(which, self.home_q1 if which == 1 else self.home_q2)
        return self._holds[which]

    def plate_load_F(self) -> Body:
        """The held work-piece's inertial in robot 2's flange frame at the designed grip (no pad deflection).

        With the layout's homes: through the designed grip pose at home (as it always was); with given
        homes: the scene's own mounting, the pad at tool length then X_pad_G^-1 from the flange (the same
        transform when home_q2 solves the grip IK exactly).
        """
        g, wp = self.config.geometry, self.config.workpiece
        if self._homes_given:
            L = self.robot2.tool.length(0.0) if self.robot2.tool is not None else 0.0
            X_F_pad = transform(p=(0.0, 0.0, L)) @ np.linalg.inv(g.X_pad_G())
        else:
            X_F_pad = np.linalg.inv(self.robot2.fkine(self.home_q2, "flange")) @ g.X_WG2() @ np.linalg.inv(g.X_pad_G())
        return wp.body_from_back(g.plate).moved(X_F_pad)

    def step(self, during=None) -> Reading:
        """Advance one control period (n physics steps, torques held); return the new reading.

        during: a callable with no arguments, called once while the period's physics runs: with the
        compiled substeps they run on a second core (`_plant.Substeps.start`), so the caller's own
        work of the period (the runner's log row) costs no wall time beside them. It must not touch
        this cell (its MjData is being stepped): read what it needs before the call. Without the
        compiled substeps it is called first, then the physics runs. The new reading is the same
        either way (bit for bit). If `during` raises, the period still runs to its end and the cell
        takes its reading (with either backend); then the exception propagates.
        """
        m, d = self.model, self.data
        sub = self._substeps
        if self._hold is not None and not self._tau2_written:
            tau2 = self._hold(self._reading.q2)
            self._ctrl[self._s_a2] = self._clip(tau2, self._tau_max2, self._tau_max2_l, "tau2_saturated")
        # the state the last mj_forward saw: its position and velocity stages still hold for the
        # first substep (only ctrl and qfrc_applied are new since)
        reuse = self._fwd_time == d.time and self._integrate is not None
        try:
            if during is not None:
                if sub is not None:
                    sub.start(reuse)  # the loop below, in C, on the physics thread
                during()
        finally:  # inside the try a signal may land anywhere: the period ends here whatever happened
            if sub is None:
                contacts = self._python_substeps(m, d, reuse)
            elif sub.pending:
                contacts = sub.finish()  # raises what run would (mujoco.FatalError, ValueError)
            else:
                contacts = sub.run(reuse)  # the loop below, in C (sim/substeps.py)
            self._after_period(contacts)
        return self._reading

    def _after_period(self, contacts: int) -> None:
        """Cell.step's bookkeeping once the period's physics has run: counters and the new reading."""
        d = self.data
        self._fwd_time = d.time
        cnt = self.counters
        cnt["physics_steps"] += self.n_substeps
        cnt["control_steps"] += 1
        cnt["contact_steps"] += contacts
        self._tau2_written = False
        self._seq += 1
        self._reading = r = self._sample()
        if r.status:
            cnt["ft_saturated"] += 1

    def _python_substeps(self, m, d, reuse: bool) -> int:
        """The n physics substeps of a control period and the control instant's mj_forward; substeps in contact."""
        apply, step = self.forces.apply, mujoco.mj_step
        qpos, qvel, qfrc = self._qpos, self._qvel, self._qfrc  # views into MjData, valid across steps
        contacts = 0
        opt = m.opt
        flags = opt.disableflags
        opt.disableflags = flags | self._nosensor  # no sensor stage inside the substeps (see _views)
        try:
            apply(qpos, qvel, qfrc)  # friction correction, then the tool spring
            if reuse:
                self._step_after_forward(m, d)
            else:
                step(m, d)
            contacts += d.ncon > 0
            for _ in range(self.n_substeps - 1):
                apply(qpos, qvel, qfrc)
                step(m, d)
                contacts += d.ncon > 0
        finally:
            opt.disableflags = flags
        mujoco.mj_forward(m, d)  # sensors and contacts at the control instant
        return contacts

    def _step_after_forward(self, m, d) -> None:
        """mj_step without re-running the position and velocity stages the control instant's mj_forward left.

        mj_step is checkPos, checkVel, mj_forward, checkAcc, then the integrator
        (engine_forward.c). Between that mj_forward and this step only `ctrl` and
        `qfrc_applied` changed, and they enter at the actuation / acceleration
        stages, so mj_forwardSkip(mjSTAGE_VEL) computes exactly what a full
        forward would (tested bit for bit: tests/test_sim_cell.py); it saves
        the kinematics, inertia, collision and constraint set-up of one of the
        five forward passes per control period.
        """
        mujoco.mj_checkPos(m, d)
        mujoco.mj_checkVel(m, d)
        mujoco.mj_forwardSkip(m, d, self._skip_stage, 1)  # sensors are off in the substeps (see _views)
        mujoco.mj_checkAcc(m, d)
        self._integrate(m, d)

    def _sample(self) -> Reading:
        if self._fast_sample:  # the lines below in C (native/plant.cpp), the latency line here
            ft = self.ft
            q1, q2, w, raw, status = self._substeps.sample(ft.noise_row() if ft._noisy else None)
            s = ft.delay(FTSample(w, raw, status))
            return Reading(self.data.time, q1, q2, s.wrench, s.raw, s.status, self._seq, self._seq)
        qpos = self._qpos
        q1 = self.enc1.read(qpos[self._s_q1])  # read() returns a new array (never the view)
        q2 = self.enc2.read(qpos[self._s_q2]) if self.enc2 is not None else None
        s = self.ft.sample(-self._sensordata[self._s_ft])  # = _F_S_S()
        q1.setflags(write=False)
        if q2 is not None:
            q2.setflags(write=False)
        return Reading(self.data.time, q1, q2, s.wrench, s.raw, s.status, self._seq, self._seq)

    def _F_S_S(self) -> np.ndarray:
        """The wrench the tool exerts on the transducer, in S (ATI convention).

        MuJoCo's force/torque sensors give the wrench the parent (link 6 side)
        exerts on the sensor body's subtree (the tool), at the site, in the
        site frame; the tool exerts the opposite on the transducer.
        """
        a = self._s_force
        return -self.data.sensordata[a : a + 6]  # force and torque sensors are adjacent (checked in _index)

    # ------------------------------------------------------------------ ground truth
    def contact(self) -> tuple[np.ndarray, np.ndarray | None, bool]:
        """Ground truth: force of the plate on the ball (3,) in W [N], contact point (or None), touching."""
        m, d = self.model, self.data
        self._idle("contact")
        f_W, p_W, touching = np.zeros(3), None, False
        n = d.ncon
        if n == 0:
            return f_W, p_W, touching
        if self._substeps is not None and self._g_plate is not None:  # the loop below in C (native/plant.cpp)
            p_W = np.empty(3)
            touching = self._substeps.contact(*self._ball_plate, f_W, p_W)
            return f_W, (p_W if touching else None), touching
        f6 = self._f6
        gb, gp = self._ball_plate
        geom = d.contact.geom  # (ncon, 2) for every contact at once: one struct access instead of one per contact
        for i in range(n):
            g1, g2 = int(geom[i, 0]), int(geom[i, 1])
            if not ((g1 == gb and g2 == gp) or (g1 == gp and g2 == gb)):
                continue
            c = d.contact[i]
            mujoco.mj_contactForce(m, d, i, f6)
            f = c.frame.reshape(3, 3).T @ f6[:3]  # on geom2, from geom1
            f_W += f if g2 == gb else -f
            p_W, touching = np.array(c.pos), True
        return f_W, p_W, touching

    def plate_pose(self) -> np.ndarray | None:
        """Ground truth: (4, 4) plate frame (front-face centre) in W, or None without a plate."""
        i = self._site_plate
        if i is None:
            return None
        self._idle("plate_pose")
        X_WP = np.empty((4, 4))
        X_WP[:3, :3] = self._site_xmat[i].reshape(3, 3)
        X_WP[:3, 3] = self._site_xpos[i]
        X_WP[3] = (0.0, 0.0, 0.0, 1.0)
        return X_WP

    def _idle(self, what: str) -> None:
        """Refuse to read MjData while a period runs on the physics thread (`step(during=...)`)."""
        if self._substeps is not None and self._substeps.pending:
            raise RuntimeError(f"Cell.{what}: a period is in flight on the physics thread; "
                               f"read the cell before step(during=...), not inside `during`")

    def truth(self) -> Truth:
        d = self.data
        f_W, p_W, touching = self.contact()  # refuses first while a period is in flight (_idle)
        x = float(d.qpos[self._q_spring]) if self._q_spring is not None else 0.0
        X_WE = np.eye(4)
        X_WE[:3, :3] = d.site_xmat[self._site_tip].reshape(3, 3)
        X_WE[:3, 3] = d.site_xpos[self._site_tip]
        X_WP = self.plate_pose()
        r2 = self.robot2 is not None
        return Truth(
            t=float(d.time),
            q1=_frozen(d.qpos[self._q1]),
            qd1=_frozen(d.qvel[self._v1]),
            q2=_frozen(d.qpos[self._q2]) if r2 else None,
            qd2=_frozen(d.qvel[self._v2]) if r2 else None,
            contact_force_W=_frozen(f_W),
            contact_point_W=None if p_W is None else _frozen(p_W),
            in_contact=touching,
            X_WE=_frozen(X_WE),
            tool_length=self._tool_L0 - x,
            deflection=x,
            spring_force=self.forces.spring.force(x) if self.forces.spring is not None else 0.0,
            F_S_S=_frozen(self._F_S_S()),
            X_WP=None if X_WP is None else _frozen(X_WP),
        )

    # ------------------------------------------------------------------ diagnostics
    def _warning_counts(self) -> np.ndarray:
        return np.array([w.number for w in self.data.warning])

    def finish(self) -> None:
        """The run is over (the Plant contract): nothing to end in process; counters and warnings are final."""

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised since the last reset, by name (empty: none)."""
        n = self._warning_counts() - self._warn0
        names = [mujoco.mjtWarning(i).name for i in range(len(n))]
        return {name: int(k) for name, k in zip(names, n) if k}
