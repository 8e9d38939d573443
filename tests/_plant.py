"""A compact simulated plant for the controller tests (not the MuJoCo cell of `compliant.sim`).

Robot 1 as a rigid-body chain (Pinocchio forward dynamics, `pin.aba`) at
1 kHz with semi-implicit Euler, friction and balancer as given, quantised
encoders, and a plate the spring-loaded tool can press: the ball on the tool
axis is pushed back by the tool spring (the corrected eq. 2.27 law of
`robots.tools.spring_force`, ~5.5 kN/m at 30 N) and, past the spring's
travel, by a stiff plate (1e6 N/m). The wrench `f_e` the tip exerts on the
plate is returned at the tip in W, as the compensated F/T reading would be
(plus optional noise and the ATI's 1/8 N quantisation). The controller's
torque is held over the control period (zero-order hold).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from compliant.robots.tools import SPRING_CLAMP_FORCE, SPRING_FREE_LENGTH, spring_force, spring_length

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
TRAVEL = SPRING_FREE_LENGTH - spring_length(SPRING_CLAMP_FORCE)  # ~22 mm


class Plate:
    """A plane through `p0` with unit normal `n` pointing out of the plate (toward the robot)."""

    def __init__(self, p0, n, k_plate: float = 1e6, c_spring: float = 0.0):
        self.p0 = np.asarray(p0, float)
        n = np.asarray(n, float)
        self.n = n / np.linalg.norm(n)
        self.k_plate = k_plate
        self.c_spring = c_spring  # N s/m along the tool axis [test parameter]


class Plant:
    def __init__(self, robot, q0, qd0=None, dt: float = 0.001, friction=None, balancer: bool = True,
                 plate: Plate | None = None, quantize: bool = True, wrench_noise_std: float = 0.0,
                 wrench_quantum: float = 0.0, seed: int = 0, sensed_mass: float = 0.0):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        robot.set_tool_length(SPRING_FREE_LENGTH)  # the plant's "tip" frame is the free (uncompressed) tip
        self.fid = robot.frame_ids["tip"]
        self.q = np.array(q0, float)
        self.qd = np.zeros(robot.n) if qd0 is None else np.array(qd0, float)
        self.dt = dt
        self.t = 0.0
        self.friction = friction
        self.balancer = robot.balancer if balancer else None
        self.plate = plate
        self.quantize = quantize
        self.res = np.asarray(robot.limits.encoder_res, float)
        self.rng = np.random.default_rng(seed)
        self.wrench_noise_std = wrench_noise_std
        self.wrench_quantum = wrench_quantum
        # [test parameter] tool mass beyond the F/T gauges: the reading carries its inertial force
        # m a_tip (a_tip: the tip's acceleration over the last physics step), as the cell's F/T sensor does
        self.sensed_mass = float(sensed_mass)
        self.a_tip = np.zeros(3)
        self.f_e = np.zeros(6)
        self.p_ball = None
        self.compression = 0.0
        self._contact()

    # ------------------------------------------------------------------ contact
    def _contact(self):
        """f_e (6,) exerted by the ball on the plate, at the ball, in W; and -J^T f_e on the joints."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, self.q, self.qd)
        oMf = pin.updateFramePlacement(model, data, self.fid)
        p_free, z = oMf.translation.copy(), oMf.rotation[:, 2].copy()
        self.p_ball = p_free
        self.f_e = np.zeros(6)
        self.compression = 0.0
        pl = self.plate
        if pl is None:
            return np.zeros(self.robot.n)
        cos = -float(z @ pl.n)  # tool axis against the normal
        depth = float((pl.p0 - p_free) @ pl.n)  # > 0: the free tip is behind the surface
        if depth <= 0.0 or cos <= 0.05:
            return np.zeros(self.robot.n)
        c = depth / cos  # spring compression along the tool axis
        J = pin.computeFrameJacobian(model, data, self.q, self.fid, LWA)
        v = J[:3] @ self.qd
        c_dot = -float(v @ pl.n) / cos
        F_ax = spring_force(min(c, TRAVEL)) + pl.k_plate * max(0.0, c - TRAVEL) + pl.c_spring * c_dot
        F_ax = max(F_ax, 0.0)
        F_n = F_ax / cos
        f = -F_n * pl.n  # exerted by the ball on the plate
        self.compression = c
        self.p_ball = p_free - c * z
        self.f_e[:3] = f
        # wrench on the robot is -f at the ball; moved to the free tip (the frame whose J we have)
        r = self.p_ball - p_free
        m = -np.array([r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]])
        return J.T @ np.concatenate([-f, m])

    # ------------------------------------------------------------------ integration
    def run(self, tau, steps: int) -> None:
        """Apply `tau` (held) for `steps` physics steps."""
        for _ in range(steps):
            tau_ext = self._contact()
            tau_net = tau + tau_ext
            if self.friction is not None:
                tau_net = tau_net - self.friction(self.qd)
            if self.balancer is not None:
                tau_net = tau_net - self.balancer(self.q)
            qdd = pin.aba(self.model, self.data, self.q, self.qd, tau_net)
            if self.sensed_mass:
                self.a_tip = self._tip_acceleration(qdd)
            self.qd = self.qd + self.dt * qdd
            self.q = self.q + self.dt * self.qd
            self.t += self.dt
        self._contact()

    def _tip_acceleration(self, qdd) -> np.ndarray:
        """Linear acceleration of the tip frame (W axes) for joint accelerations qdd at the current state."""
        pin.forwardKinematics(self.model, self.data, self.q, self.qd, qdd)
        return pin.getFrameClassicalAcceleration(self.model, self.data, self.fid, LWA).linear.copy()

    def encoders(self) -> np.ndarray:
        if not self.quantize:
            return self.q.copy()
        return np.round(self.q / self.res) * self.res

    def wrench(self) -> np.ndarray:
        """The compensated F/T reading: f_e at the ball (= the controller's tip), in W, plus the
        inertial force of `sensed_mass` (gravity-compensated only, as the controller's F/T compensation)."""
        f = self.f_e.copy()
        f[:3] += self.sensed_mass * self.a_tip
        if self.wrench_noise_std > 0:
            f += self.rng.normal(0.0, self.wrench_noise_std, 6)
        if self.wrench_quantum > 0:
            f = np.round(f / self.wrench_quantum) * self.wrench_quantum
        return f


def viscous(coeffs):
    c = np.asarray(coeffs, float)
    return lambda qd: c * qd


def run_loop(plant, controller, reference, t_end, velocity_filter, wrench_filter=None, period=0.004,
             supervisor=None, on_cycle=None, contact_normal=None):
    """Close the loop for t_end seconds; `reference(t, m)` -> Reference. Returns a dict of logged arrays."""
    from compliant.control import Measurement  # noqa: PLC0415

    steps = int(round(period / plant.dt))
    assert abs(steps * plant.dt - period) < 1e-12, "the control period must be a whole number of physics steps"
    q_enc = plant.encoders()
    velocity_filter.reset(q_enc)
    m = Measurement(plant.t, q_enc, np.zeros(plant.robot.n), plant.wrench())
    if wrench_filter is not None:
        wrench_filter.reset(m.f_e.copy())
    log = {k: [] for k in ("t", "q", "qd", "tau", "f_e", "p_ball", "qd_hat")}
    n_cycles = int(round(t_end / period))
    for _ in range(n_cycles):
        m.t = plant.t
        m.q[:] = plant.encoders()
        m.qd[:] = velocity_filter.step(m.q)
        f = plant.wrench()
        m.f_e[:] = wrench_filter.step(f) if wrench_filter is not None else f
        r = reference(m.t, m)
        if supervisor is not None:
            cn = contact_normal(m.t) if callable(contact_normal) else contact_normal
            tau = supervisor.step(m, controller, r, cn)
        else:
            tau = controller.step(m, r)
        if on_cycle is not None:
            tau = on_cycle(m, r, tau)
        log["t"].append(m.t)
        log["q"].append(plant.q.copy())
        log["qd"].append(plant.qd.copy())
        log["qd_hat"].append(m.qd.copy())
        log["tau"].append(np.array(tau, float))
        log["f_e"].append(plant.f_e.copy())
        log["p_ball"].append(plant.p_ball.copy())
        plant.run(np.asarray(tau, float), steps)
    return {k: np.array(v) for k, v in log.items()}


def dls_ik(robot, X, q0, iters: int = 200, tol: float = 1e-26):
    """A small numerical IK (damped least squares on the pose error) for the tests' IK-driven control."""
    q = np.array(q0, float)
    data = robot.model.createData()
    fid = robot.frame_ids["tip"]
    for _ in range(iters):
        pin.framesForwardKinematics(robot.model, data, q)
        oMf = data.oMf[fid]
        e = np.concatenate([X[:3, 3] - oMf.translation, pin.log3(X[:3, :3] @ oMf.rotation.T)])
        if e @ e < tol:
            break
        J = pin.computeFrameJacobian(robot.model, data, q, fid, LWA)
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-8 * np.eye(6), e)
    return q


def contact_pose_q(robot, p_tip, q_near):
    """Joint angles with the tool axis along +y_W and the (free) tip at p_tip."""
    X = np.eye(4)
    X[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # Rx(-90 deg): z_E = +y_W
    X[:3, 3] = p_tip
    return robot.ikine(X, q_near), X


Q_NEAR = np.array([1.5, 0.3, 1.5, 0.0, 0.5, 0.0])
