"""Everything a run needs, built from one validated configuration.

The plant (MuJoCo cell, with perturbed robots when `plant.perturb`) and the
controllers' models (the nominal `rx160()` / `rx160l()`) are separate
objects: the controllers never see the plant's parameters.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, replace

import numpy as np

from ..control.approach import ApproachControl
from ..control.base import Measurement, Reference
from ..control.compensation import Compensation
from ..control.computed_torque import JointComputedTorque
from ..control.gains import per_joint
from ..control.hybrid import HybridControl
from ..control.impedance import ImpedanceControl
from ..control.nullspace import NullSpacePosture
from ..control.parallel import ParallelControl
from ..control.safety import SafetyLimits, SafetySupervisor
from ..control.switching import BumplessSwitch
from ..control.tuning import impedance_axes, pd_axes
from ..errors import ConfigError, UnreachableError
from ..model import perturbed, rx160, rx160l
from ..model.friction import FrictionModel
from ..sensors.filters import DifferenceVelocity, KalmanVelocity, KalmanWrench, LowPass
from ..sim.cell import Cell
from ..sim.config import CellConfig
from ..sim.geometry import CellGeometry
from ..sim.sensors import FTSensorConfig
from ..sim.tool import SpringToolModel
from . import identify, scenario_cell
from .phases import APPROACH_AXIS, TaskPhases, force_profile

_AX = 1  # the approach axis (APPROACH_AXIS, +y of W) in the gain vectors of the compliance frame (C has W's axes)


def cell_config(cfg: dict) -> CellConfig:
    """The simulated cell of the configuration (thesis 4.1, our layout in `sim.geometry`)."""
    geom = CellGeometry(
        incline_deg=cfg["plate.incline_deg"],
        pivot_distance_m=cfg["robot2.pivot_distance_m"],
        swing_amplitude_deg=cfg["robot2.amplitude_deg"],
        standoff_m=cfg["task.start_distance_m"],
        circle_radius_m=cfg["circle.radius_m"],
    )
    ft = FTSensorConfig(
        bias=cfg["sensor.bias"],
        noise_counts=cfg["sensor.noise_counts"],
        latency_samples=cfg["sensor.latency_samples"],
        wago=cfg["sensor.wago"],
    )
    base = CellConfig(
        timestep_s=cfg["control.physics_dt_s"],
        control_period_s=cfg["control.period_s"],
        plate="held",
        robot2=True,
        hold_kp=cfg["robot2.kp"],
        hold_kd=cfg["robot2.kd"],
        geometry=geom,
        tool=SpringToolModel(damping_nspm=cfg["plant.tool_damping_nspm"], body_mass_scale=cfg["plant.tool_body_mass_scale"]),
        ft=ft,
    )
    return scenario_cell.cell_config(cfg, base) if scenario_cell.is_scenario(cfg) else base


def controller_robots(cfg: dict):
    """The controllers' own (nominal) models of robot 1 and robot 2 (None: a scenario without robot 2)."""
    if scenario_cell.is_scenario(cfg):
        return scenario_cell.arm(cfg, 1), scenario_cell.arm(cfg, 2)
    return rx160(), rx160l()


def plant_robots(cfg: dict, seed: int):
    """Robot objects the cell is built from: perturbed copies of the nominal arms, or the nominal ones."""
    if scenario_cell.is_scenario(cfg):
        return scenario_cell.plant_arm(cfg, 1, seed), scenario_cell.plant_arm(cfg, 2, seed)
    if not cfg["plant.perturb"]:
        return rx160(), rx160l()
    kw = dict(
        mass_spread=cfg["plant.mass_spread"],
        com_shift_m=cfg["plant.com_shift_m"],
        friction_scale=cfg["plant.friction_scale"],
        friction_spread=cfg["plant.friction_spread"],
    )
    return perturbed(rx160, seed=seed, **kw), perturbed(rx160l, seed=seed + 1, **kw)


def friction_compensation(cfg: dict, robot):
    """The friction term of h_hat: the robot's model scaled by `compensation.friction_fraction`, or False (off)."""
    if not cfg["compensation.friction"] or robot.friction is None:
        return False
    k = cfg["compensation.friction_fraction"]
    p = robot.friction.params
    scaled = replace(p, coulomb=k * p.coulomb, static=k * p.static, viscous=k * p.viscous)
    return FrictionModel(scaled, smooth=True)


def compensation(cfg: dict, robot, contact: bool | None = None) -> Compensation:
    return Compensation(
        robot,
        gravity=cfg["compensation.gravity"],
        coriolis=cfg["compensation.coriolis"],
        contact=cfg["compensation.contact"] if contact is None else contact,
        friction=friction_compensation(cfg, robot),
        balancer=None if cfg["compensation.balancer"] else False,
    )


def hybrid_gains(cfg: dict) -> dict:
    g = "gains.hybrid."
    return {k: list(cfg[g + k]) for k in ("kp", "kd", "kfp", "kfi", "kfd")}


def parallel_gains(cfg: dict, force: bool = True) -> dict:
    g = "gains.parallel."
    out = {"Lambda": list(cfg[g + "lam"]), "K": list(cfg[g + "k"]), "B": list(cfg[g + "b"])}
    for k in ("kfp", "kfi", "kfd"):
        out[k] = list(cfg[g + k]) if force else [0.0] * 6
    return out


def impedance_gains(cfg: dict) -> dict:
    """The impedance scheme's target impedance (eq. 3.9): gains.impedance.*."""
    g = "gains.impedance."
    return {"Lambda": list(cfg[g + "lam"]), "K": list(cfg[g + "k"]), "B": list(cfg[g + "b"])}


def approach_law_gains(cfg: dict) -> dict:
    """The scheme's motion-law gains for phase 1, with `gains.approach.kp` / `kd` on the approach axis.

    Hybrid: K_P y and K_D y of Table 4.1 replaced (S = I in free motion). Parallel: no force loop, and
    K_y = Lambda_y kp, B_y = Lambda_y kd (the same acceleration gains; Table 4.2's K_y = 1000 N/m with
    Lambda_y = 7 kg is a contact stiffness, w_n 12 rad/s and zeta 0.12, that stick-slips in free motion).
    With these the two schemes' approach laws coincide (their other motion gains are equal). Ours.
    """
    kp, kd = cfg["gains.approach.kp"], cfg["gains.approach.kd"]
    if cfg["experiment.scheme"] == "hybrid":
        g = hybrid_gains(cfg)
        g["kp"][_AX], g["kd"][_AX] = kp, kd
        return g
    g = parallel_gains(cfg, force=False)
    if cfg["experiment.scheme"] == "impedance":  # the impedance's own Lambda, K, B off the approach axis
        g.update(impedance_gains(cfg))
    lam = g["Lambda"][_AX]
    g["K"][_AX], g["B"][_AX] = lam * kp, lam * kd
    return g


@dataclass
class Robot1Control:
    """Robot 1's controllers: the free-motion equivalent (phase 1) and the compliance scheme (phases 2-3)."""

    approach: object
    contact: object
    switch: BumplessSwitch
    joint: JointComputedTorque
    selection_contact: np.ndarray  # S of the contact phase, in C (= W axes)


def robot1_control(cfg: dict, robot, axis=APPROACH_AXIS, q_home=None) -> Robot1Control:
    """The scheme's motion-control equivalent for the approach, and the scheme itself (thesis 4.2).

    The approach is the scheme's motion law with the approach-axis gains of `approach_law_gains`, inside
    `ApproachControl` (friction feed-forward on J^-1 v_d and an approach-axis integral, phase 1 only; ours).
    The contact law is the thesis's, untouched.
    """
    posture = {}
    if robot.n > 6 and q_home is not None:  # one posture for every phase: the home (control.nullspace defaults)
        posture = dict(posture=NullSpacePosture.make(robot.n, q0=q_home))

    def kw():
        return dict(**posture, compensation=compensation(cfg, robot),
                    orientation="euler" if cfg["control.orientation"] == "euler_xyz" else "rotvec",
                    period_s=cfg["control.period_s"], backend=cfg["control.backend"])

    if cfg["experiment.scheme"] == "hybrid":
        # in free motion S = I (every axis motion controlled), after contact S of Table 4.1
        law = HybridControl(robot, approach_law_gains(cfg), **kw())
        contact = HybridControl(robot, hybrid_gains(cfg), **kw())
        S = np.array(cfg["gains.hybrid.selection"], dtype=float)
    elif cfg["experiment.scheme"] == "impedance":
        # the approach as parallel's (impedance without its f_e term: motion control), then eq. 3.11
        law = ParallelControl(robot, approach_law_gains(cfg), **kw())
        contact = ImpedanceControl(robot, impedance_gains(cfg), **kw())
        S = np.ones(6)
    else:
        # parallel control without its force loop is impedance without force feedback: motion control
        law = ParallelControl(robot, approach_law_gains(cfg), **kw())
        contact = ParallelControl(robot, parallel_gains(cfg), **kw())
        S = np.ones(6)
    approach = ApproachControl(law, axis, cfg["gains.approach.ki"], cfg["gains.approach.accel_max"],
                               friction_ff=cfg["compensation.approach_friction_ff"])
    joint_comp = compensation(cfg, robot, contact=False)
    joint = JointComputedTorque(robot, {"kp": list(per_joint(cfg["gains.joint.kp"], robot.n, "gains.joint.kp")),
                                        "kd": list(per_joint(cfg["gains.joint.kd"], robot.n, "gains.joint.kd"))},
                                compensation=joint_comp, period_s=cfg["control.period_s"],
                                backend=cfg["control.backend"])
    switch = BumplessSwitch(approach, cfg["safety.max_torque_step_nm"], n=robot.n)
    return Robot1Control(approach, contact, switch, joint, S)


def with_payload(robot, body) -> None:
    """Add a payload (a `sim.inertia.Body` in the flange frame) to the controller's model of `robot`."""
    robot.add_payload(body.mass, body.com, body.I)


def robot2_control(cfg: dict, robot2, payload) -> JointComputedTorque:
    """Robot 2's joint computed-torque controller; its model carries the held plate (the payload it knows)."""
    with_payload(robot2, payload)
    comp = compensation(cfg, robot2, contact=False)
    return JointComputedTorque(robot2, {"kp": list(cfg["robot2.kp"]), "kd": list(cfg["robot2.kd"])}, compensation=comp,
                               period_s=cfg["control.period_s"], backend=cfg["control.backend"])


def velocity_estimator(cfg: dict, robot):
    T = cfg["control.period_s"]
    if cfg["estimation.velocity"] == "kalman":
        b = cfg["control.backend"]
        return KalmanVelocity.for_bandwidth(T, robot.limits.encoder_res, cfg["estimation.velocity_bandwidth_hz"], robot.n,
                                            compiled=None if b == "auto" else b == "compiled")
    return DifferenceVelocity(T, robot.n)


def wrench_filter(cfg: dict):
    T, kind, fc = cfg["control.period_s"], cfg["estimation.wrench"], cfg["estimation.wrench_cutoff_hz"]
    if kind == "kalman":
        return KalmanWrench.for_cutoff(T, fc)
    if kind == "lowpass":
        return LowPass(T, fc, 6)
    return None


def safety(cfg: dict, robot, clock=None) -> SafetySupervisor:
    lim = SafetyLimits(
        wrench_limit_n=cfg["safety.wrench_limit_n"],
        force_rate_limit_nps=cfg["safety.force_rate_limit_nps"],
        contact_loss_n=cfg["safety.contact_loss_n"],
        contact_loss_s=cfg["safety.contact_loss_s"],
        stale_s=cfg["safety.stale_s"],
        watchdog_s=cfg["safety.watchdog_s"],
        speed_margin=cfg["safety.speed_margin"],
    )
    return SafetySupervisor(robot, lim, period_s=cfg["control.period_s"], clock=clock)


def blank_measurement(n: int = 6) -> Measurement:
    """One Measurement reused every cycle (arrays overwritten in place, see control.base)."""
    return Measurement(0.0, np.zeros(n), np.zeros(n), np.zeros(6))


def blank_reference(n: int = 6, joint: bool = False) -> Reference:
    return Reference(q=np.zeros(n)) if joint else Reference()


def build_cell(cfg: dict, seed: int) -> Cell:
    r1, r2 = plant_robots(cfg, seed)
    cc = cell_config(cfg)
    if not scenario_cell.is_scenario(cfg):
        return Cell(cc, robot1=r1, robot2=r2, seed=seed)
    q1, q2 = scenario_homes(cfg, cc)
    return Cell(cc, robot1=r1, robot2=r2, seed=seed, home_q1=q1, home_q2=q2)


_HOMES: dict[str, tuple] = {}  # scenario homes by configuration: checked before a run (commands), used by its cell
_MOTIONS: dict[str, object] = {}  # robot 2's task-2 joint reference of a scenario, likewise


def _scenario_key(cfg: dict) -> str:
    return repr(sorted((k, v) for k, v in cfg.items() if k != "seed"))


def check_scenario(cfg: dict) -> None:
    """What a scenario cell's run would meet first, before anything is written: ConfigError naming it.

    The homes and every path point in reach (`scenario_homes`), the identification poses, the cell
    itself (its pad, its joints), robot 2's task-2 motion.
    """
    cell = build_cell(cfg, int(cfg.get("seed", 0)))
    r1, r2 = controller_robots(cfg)
    if cfg["identification.enabled"]:
        try:
            identify.identification_targets(r1, cell.home_q1)
        except ConfigError as e:
            raise ConfigError(f"identification at robot 1's home: {e}; valid: a home whose tool axis is horizontal "
                              "(a surface normal at the path's start in the horizontal plane), or "
                              "identification.enabled = false (the nominal tool model is used)") from None
    if r2 is not None:
        scenario_robot2_motion(cfg, r2, cell.config.geometry, cell.home_q2)


def scenario_robot2_motion(cfg: dict, robot2, geometry, q_home2):
    """Robot 2's joint reference in a scenario's task 2 (`scenario_cell.robot2_motion`), or None; ConfigError if it cannot follow."""
    key = _scenario_key(cfg)
    if key not in _MOTIONS:
        try:
            motion = scenario_cell.robot2_motion(cfg, robot2, geometry, q_home2)
        except (UnreachableError, ConfigError) as e:
            raise ConfigError(f"robot 2 cannot turn the work-piece as robot2.amplitude_deg / pivot_distance_m / period_s ask: {e}") from None
        _MOTIONS.clear()
        _MOTIONS[key] = motion
    return _MOTIONS[key]


def scenario_homes(cfg: dict, cc: CellConfig | None = None):
    """A scenario's homes (`scenario_cell.home_q1` / `home_q2`), from the nominal arms (their kinematics are the plant's).

    A path point out of reach is a configuration error (ConfigError naming the point and the margin).
    """
    key = _scenario_key(cfg)
    if key not in _HOMES:
        cc = cell_config(cfg) if cc is None else cc
        r1, r2 = controller_robots(cfg)
        try:
            q1 = scenario_cell.home_q1(cfg, r1, scenario_cell.trajectory(cfg, cc.geometry))
            q2 = scenario_cell.home_q2(cfg, r2, cc.geometry) if r2 is not None else None
        except UnreachableError as e:
            raise ConfigError(f"the scenario's cell cannot be laid out: {e}") from None
        _HOMES.clear()  # one scenario at a time
        _HOMES[key] = (q1, q2)
    q1, q2 = _HOMES[key]
    return q1.copy(), None if q2 is None else q2.copy()


def task_phases(cfg: dict) -> TaskPhases:
    """The phase logic of the run: the thesis circle, or a scenario's path on its work-piece (phases.py)."""
    ph = TaskPhases.from_config(cfg)
    if scenario_cell.is_scenario(cfg):
        ph.path = scenario_cell.trajectory(cfg, cell_config(cfg).geometry)
        ph.R_WC0 = ph.path.sample_frame(0.0).R
        ph.force_profile = force_profile(cfg, ph.path.duration)
    return ph


def expected_duration_s(cfg: dict) -> float:
    """Rough simulated length of a run (for the progress bar)."""
    ident = 4 * (cfg["identification.move_s"] + cfg["identification.average_s"]) if cfg["identification.enabled"] else 0.0
    approach = cfg["task.start_distance_m"] / cfg["task.approach_speed_mps"] + 0.5
    circle = 1.875 * 2 * math.pi * cfg["circle.radius_m"] / cfg["circle.peak_speed_mps"]
    if scenario_cell.is_scenario(cfg) and cfg["path.kind"] != "circle":
        pts = np.array(cfg["path.points_uv_m"])
        circle = 1.875 * float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) / cfg["path.peak_speed_mps"]  # roughly
    retreat = 1.875 * cfg["task.retreat_m"] / cfg["task.approach_speed_mps"]
    return ident + approach + cfg["task.force_ramp_s"] + circle + retreat


def tuning_report(cfg: dict) -> dict:
    """Per-axis w_n, zeta and what the sampled loop keeps of them for the run's motion gains (issue 6 item 10)."""
    T = cfg["control.period_s"]
    if cfg["experiment.scheme"] == "hybrid":
        axes = pd_axes(cfg["gains.hybrid.kp"], cfg["gains.hybrid.kd"], T, warn=False)
        S = cfg["gains.hybrid.selection"]
        axes = [a for a, s in zip(axes, S) if s > 0]  # the force-controlled axes have no position loop
    else:
        g = impedance_gains(cfg) if cfg["experiment.scheme"] == "impedance" else parallel_gains(cfg)
        axes = impedance_axes({"Lambda": g["Lambda"], "B": g["B"], "K": g["K"]}, T, warn=False)
    return {a.axis: {"wn_rad_s": a.wn, "zeta": a.zeta, "zeta_sampled": a.zeta_sampled, "stable": a.stable,
                     "warning": a.warning} for a in axes}


def cell_fingerprint(cfg: dict) -> int:
    """64-bit digest of everything that builds the cell (cell config, plant keys, seed).

    Server and controller compute it from their configurations; the
    controller refuses a server whose cell differs from the one it models.
    """
    plant = sorted((k, repr(v)) for k, v in cfg.items() if k.startswith("plant."))
    text = f"{cell_config(cfg)!r}|{plant!r}|seed={int(cfg.get('seed', 0))}"
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big")
