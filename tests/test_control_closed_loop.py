"""Closed-loop behaviour on the test plant (tests/_plant.py): 1 kHz rigid-body arm, 250 Hz control,
quantised encoders with the Kalman velocity estimate, a spring-tool contact with a plate.

The contact tests use the thesis's motion gains (Table 4.1 for hybrid, Table
4.2 / Z1 for parallel) and re-tuned gains on the contact axis: on a
5.5 kN/m tool spring with a perfect model, Table 4.1's and Table 4.2's force
loops are unstable at 250 Hz (the tuning aid says so and
`test_thesis_force_gains_are_unstable_on_this_plant` shows it), so the
contact axis uses K_fP = 1 and the damping the tuning aid asks for
(zeta ~ 0.3-0.5 in contact, checked in `test_retuned_contact_gains_are_stable`).
The cell's F/T reading also carries the inertial force of the tool beyond the
gauges, which moves that mode to ~9 Hz (`Plant(sensed_mass=...)`, the tests
after the unstable one).
"""

import numpy as np
import pytest
from scipy.optimize import least_squares

from _plant import Q_NEAR, Plant, Plate, contact_pose_q, run_loop, viscous
from compliant.control import (
    TABLE_4_1,
    TABLE_4_2,
    Compensation,
    HybridControl,
    ImpedanceControl,
    JointComputedTorque,
    Measurement,
    ParallelControl,
    Reference,
    SafetyLimits,
    SafetySupervisor,
    TaskComputedTorque,
    TaskToJoint,
    TripReason,
    contact_axis,
)
from compliant.control.tuning import axis_inertia
from compliant.dynamics import perturbed
from compliant.robots import rx160, spring_length
from compliant.sensors.filters import KalmanVelocity, KalmanWrench
from compliant.spatial import rotx, rotz
from compliant.trajectory import Line, Quintic

P_TOUCH = np.array([0.3, 1.1, 1.0])  # contact point on the plate; the plate is the plane y = 1.1 m
K_SPRING = 5500.0  # N/m, local stiffness of the tool spring near 30 N (corrected eq. 2.27)
HYBRID = {**TABLE_4_1, "kfp": 1.0, "kfi": 5.0, "kfd": 378.0}
PARALLEL = {**TABLE_4_2, "kfp": [0.2, 1.0, 0.2, 0.2, 0.2, 0.2], "kfi": [0, 5.0, 0, 0, 0, 0],
            "kfd": [0, 193.0, 0, 0, 0, 0]}


def perfect_pair():
    """Controller model and plant with identical dynamics (viscous friction compensated exactly)."""
    ctrl_robot, plant_robot = rx160(), rx160()
    fric = viscous(ctrl_robot.friction.params.viscous)
    return ctrl_robot, plant_robot, fric, Compensation(ctrl_robot, friction=fric)


def second_order(t, e0, wn, zeta):
    """Free response of e'' + 2 zeta wn e' + wn^2 e = 0 from (e0, 0)."""
    wd = wn * np.sqrt(1 - zeta ** 2)
    return e0 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))


def test_joint_computed_torque_tracks_a_quintic_as_its_gains_predict():
    cr, pr, fric, comp = perfect_pair()
    q0, _ = contact_pose_q(cr, P_TOUCH, Q_NEAR)
    wn, zeta = 20.0, 0.7
    ctrl = JointComputedTorque(cr, {"kp": wn ** 2, "kd": 2 * zeta * wn}, compensation=comp)
    traj = Quintic(q0, q0 + [0.2, -0.15, 0.1, 0.3, -0.2, 0.25], 2.0)
    e0 = 0.004
    plant = Plant(pr, q0 - e0, friction=fric)  # start 4 mrad behind the reference on every joint

    def ref(t, m):
        return Reference.joint(*traj.sample(t))

    log = run_loop(plant, ctrl, ref, 3.0, KalmanVelocity.for_robot(cr))
    t = log["t"]
    e = np.array([traj.sample(tt)[0] for tt in t]) - log["q"]
    pred = second_order(t, e0, wn, zeta)
    # the error follows e'' + K_D e' + K_P e = 0 from its initial value, on every joint, while the arm moves
    assert np.max(np.abs(e - pred[:, None])) < 0.1 * e0
    assert np.max(np.abs(e[t > 1.0])) < 2e-4  # and then stays at the encoder / estimator level


def test_task_computed_torque_tracks_a_line_as_its_gains_predict():
    cr, pr, fric, comp = perfect_pair()
    q0, X0 = contact_pose_q(cr, P_TOUCH - [0, 0.05, 0], Q_NEAR)
    wn, zeta = 25.0, 0.6
    ctrl = TaskComputedTorque(cr, {"kp": wn ** 2, "kd": 2 * zeta * wn}, compensation=comp)
    line = Line(X0[:3, 3] + [0.003, 0, 0], X0[:3, 3] + [0.083, 0.02, -0.04], 2.0)
    plant = Plant(pr, q0, friction=fric)  # the reference starts 3 mm away along x

    def ref(t, m):
        p, v, a = line.sample(t)
        return Reference(p=p, R=X0[:3, :3], v=np.r_[v, 0, 0, 0], a=np.r_[a, 0, 0, 0])

    log = run_loop(plant, ctrl, ref, 3.0, KalmanVelocity.for_robot(cr))
    t = log["t"]
    e = np.array([line.sample(tt)[0] for tt in t]) - log["p_ball"]
    pred = second_order(t, 0.003, wn, zeta)
    assert np.max(np.abs(e[:, 0] - pred)) < 0.1 * 0.003
    assert np.max(np.abs(e[:, 1:])) < 1e-4
    assert np.max(np.abs(e[t > 0.8])) < 5e-5


def test_ik_driven_joint_control_follows_a_task_line():
    cr, pr, fric, comp = perfect_pair()
    q0, X0 = contact_pose_q(cr, P_TOUCH - [0, 0.05, 0], Q_NEAR)
    ctrl = JointComputedTorque(cr, {"kp": 400.0, "kd": 40.0}, compensation=comp)
    conv = TaskToJoint(cr)  # robot.ikine, the closed-form solution nearest the previous one
    line = Line(X0[:3, 3], X0[:3, 3] + [0.06, -0.03, 0.05], 2.0)
    plant = Plant(pr, q0, friction=fric)

    def ref(t, m):
        p, v, a = line.sample(t)
        return conv(Reference(p=p, R=X0[:3, :3], v=np.r_[v, 0, 0, 0], a=np.r_[a, 0, 0, 0]), m.q)

    log = run_loop(plant, ctrl, ref, 2.5, KalmanVelocity.for_robot(cr))
    e = np.array([line.sample(tt)[0] for tt in log["t"]]) - log["p_ball"]
    assert np.max(np.abs(e)) < 1e-4


def test_impedance_step_shows_the_designed_frequency_and_damping():
    cr, pr, fric, comp = perfect_pair()
    q0, X0 = contact_pose_q(cr, P_TOUCH - [0, 0.05, 0], Q_NEAR)
    Lam, wn, zeta = 5.0, 20.0, 0.3
    K, B = Lam * wn ** 2, 2 * zeta * wn * Lam
    gains = {"Lambda": [Lam, 5, 5, 1, 1, 1], "K": [K, 4000, 4000, 2500, 2500, 2500], "B": [B, 200, 200, 70, 70, 70]}
    ctrl = ImpedanceControl(cr, gains, compensation=comp)
    plant = Plant(pr, q0, friction=fric)
    step = 0.005
    r = Reference(p=X0[:3, 3] + [step, 0, 0], R=X0[:3, :3])
    log = run_loop(plant, ctrl, lambda t, m: r, 1.2, KalmanVelocity.for_robot(cr))
    t, e = log["t"], r.p[0] - log["p_ball"][:, 0]
    fit = least_squares(lambda x: second_order(t, step, x[0], x[1]) - e, x0=[15.0, 0.5])
    wn_m, zeta_m = fit.x
    assert wn_m == pytest.approx(wn, rel=0.10)
    assert zeta_m == pytest.approx(zeta, rel=0.10)
    assert np.sqrt(np.mean(fit.fun ** 2)) < 0.02 * step  # it is a clean second-order response


def _contact_run(scheme, gains, t_end=8.0, seed=1):
    """Press the plate with 30 N along +y while x follows a 20 mm line; a plant that differs from the model."""
    cr = rx160()
    pr = perturbed(cr, mass_spread=0.05, com_shift_m=0.005, friction_spread=0.2, seed=seed)
    # plant friction: Coulomb + Stribeck + viscous, sign regularised over 0.02 rad/s; the controller
    # compensates its nominal model smoothed over 0.05 rad/s (it under-compensates near rest)
    comp = Compensation(cr, friction=cr.friction.smoothed(0.05))
    q0, X0 = contact_pose_q(pr, P_TOUCH, Q_NEAR)
    plant = Plant(pr, q0, friction=pr.friction.smoothed(0.02), plate=Plate(P_TOUCH, [0, -1, 0]),
                  wrench_noise_std=0.1, wrench_quantum=0.125, seed=seed)
    S = [1, 0, 1, 1, 1, 1] if scheme is HybridControl else None
    ctrl = scheme(cr, gains, compensation=comp)
    line = Line(P_TOUCH, P_TOUCH + [0.02, 0, 0], 4.0)

    def ref(t, m):
        p, v, a = line.sample(t - 2.0)
        return Reference(p=p, R=X0[:3, :3], v=np.r_[v, 0, 0, 0], a=np.r_[a, 0, 0, 0], f_d=[0, 30, 0, 0, 0, 0], S=S)

    log = run_loop(plant, ctrl, ref, t_end, KalmanVelocity.for_robot(cr), KalmanWrench(0.004))
    p_ref = np.array([line.sample(tt - 2.0)[0] for tt in log["t"]])
    return log, p_ref, X0


@pytest.mark.parametrize("scheme, gains", [(HybridControl, HYBRID), (ParallelControl, PARALLEL)],
                         ids=["hybrid", "parallel"])
def test_contact_force_held_at_30N_while_motion_axes_track(scheme, gains):
    log, p_ref, X0 = _contact_run(scheme, gains)
    t = log["t"]
    sel = (t >= 3.0) & (t < 8.0)  # 5 s after settling, while x moves 20 mm
    f_err = log["f_e"][sel, 1] - 30.0
    assert np.mean(np.abs(f_err)) < 1.0
    pos_err = (log["p_ball"] - p_ref)[sel][:, [0, 2]]
    assert np.max(np.abs(pos_err)) < 1e-3
    assert np.ptp(p_ref[sel, 0]) > 0.015  # the motion axis really moved


def test_retuned_contact_gains_are_stable_and_table_gains_are_not():
    lam_y = axis_inertia(rx160(), contact_pose_q(rx160(), P_TOUCH, Q_NEAR)[0], [0, 1, 0])
    hyb = contact_axis(lam_y, 0, 0, 1.0, 5.0, 378.0, K_SPRING, warn=False)
    par = contact_axis(7, 20, 1000, 1.0, 5.0, 193.0, K_SPRING, warn=False)
    assert hyb.stable and par.stable and hyb.zeta_sampled > 0.25 and par.zeta_sampled > 0.25
    assert not contact_axis(lam_y, 0, 0, 14, 20.2, 6.2, K_SPRING, warn=False).stable  # Table 4.1
    assert not contact_axis(7, 20, 1000, 9, 13, 4, K_SPRING, warn=False).stable  # Table 4.2 / Z1


def test_thesis_force_gains_are_unstable_on_this_plant_and_the_supervisor_stops_them():
    """Table 4.2's contact axis on a perfect-model, 5.5 kN/m plant: the instability the tuning aid predicts.

    The arm starts at rest, pressing with exactly 30 N, the force integral
    seeded at its equilibrium; encoder quantisation alone excites the loop.
    """
    cr, pr, fric, comp = perfect_pair()
    q0, X0 = contact_pose_q(pr, P_TOUCH, Q_NEAR)
    plate_p = P_TOUCH - [0, 0.216 - spring_length(30.0), 0]  # the free tip is 30 N deep into the spring
    plant = Plant(pr, q0, friction=fric, plate=Plate(plate_p, [0, -1, 0]))
    assert plant.f_e[1] == pytest.approx(30.0, abs=1e-6)
    ctrl = ParallelControl(cr, TABLE_4_2, compensation=comp)
    r = Reference(p=plate_p, R=X0[:3, :3], f_d=[0, 30, 0, 0, 0, 0])
    ctrl.seed(Measurement(0.0, q0, np.zeros(6), plant.f_e), r)
    sup = SafetySupervisor(cr, SafetyLimits(wrench_limit_n=40.0))  # trip at 4/3 of the task force
    log = run_loop(plant, ctrl, lambda t, m: r, 3.0, KalmanVelocity.for_robot(cr), supervisor=sup,
                   contact_normal=np.array([0, 1.0, 0]))
    t, f = log["t"], log["f_e"][:, 1] - 30.0
    pred = contact_axis(7, 20, 1000, 9, 13, 4, K_SPRING, warn=False)
    assert not pred.stable
    early, late = np.abs(f[(t > 0.1) & (t < 0.3)]).max(), np.abs(f[(t > 1.3) & (t < 1.5)]).max()
    assert late > 30 * early  # the oscillation grows
    seg = f[(t > 0.9) & (t < 1.5)]
    spec = np.abs(np.fft.rfft(seg * np.hanning(seg.size)))
    w_peak = 2 * np.pi * np.fft.rfftfreq(seg.size, 0.004)[np.argmax(spec)]
    assert w_peak == pytest.approx(pred.wd_sampled, rel=0.15)  # at the predicted frequency
    # the supervisor stops it: over-force trip, safe state, torques within limits, the arm comes to rest
    assert sup.tripped and sup.trip_event.reason is TripReason.WRENCH and sup.code == int(TripReason.WRENCH)
    assert np.all(np.abs(log["tau"]) <= cr.limits.tau_max + 1e-9)
    assert np.abs(log["qd"][t > sup.trip_event.t + 0.5]).max() < 0.05


M_SENSED = 0.97  # kg, the cell's tool beyond the F/T gauges (spring housing, transducer tool side) [est]


def _table_4_2_in_contact(sensed_mass, wrench_filter, t_end, wrench_limit=40.0):
    """The set-up of the test above, the F/T reading carrying `sensed_mass`'s inertial force; (t, f_meas_y - 30, sup)."""
    cr, pr, fric, comp = perfect_pair()
    q0, X0 = contact_pose_q(pr, P_TOUCH, Q_NEAR)
    plate_p = P_TOUCH - [0, 0.216 - spring_length(30.0), 0]
    plant = Plant(pr, q0, friction=fric, plate=Plate(plate_p, [0, -1, 0]), sensed_mass=sensed_mass)
    ctrl = ParallelControl(cr, TABLE_4_2, compensation=comp)
    r = Reference(p=plate_p, R=X0[:3, :3], f_d=[0, 30, 0, 0, 0, 0])
    ctrl.seed(Measurement(0.0, q0, np.zeros(6), plant.f_e), r)
    sup = SafetySupervisor(cr, SafetyLimits(wrench_limit_n=wrench_limit))
    seen = []

    def record(m, r_, tau):
        seen.append(m.f_e[1])
        return tau

    log = run_loop(plant, ctrl, lambda t, m: r, t_end, KalmanVelocity.for_robot(cr), wrench_filter, supervisor=sup,
                   contact_normal=np.array([0, 1.0, 0]), on_cycle=record)
    return log["t"], np.array(seen) - 30.0, sup, axis_inertia(cr, q0, [0, 1, 0])


def test_the_tools_inertia_in_the_ft_reading_slows_the_force_loop_as_the_tuning_aid_predicts():
    """What moves Table 4.2's contact mode in the cell (docs/user-guide.md, what keeps the contact loop stable).

    The F/T reading carries the inertial force of the tool beyond the gauges; K_fP multiplies it into
    apparent inertia (7 kg -> ~16 kg), the mode drops from 12.4 Hz to ~9 Hz (both read through the
    30 Hz wrench filter; 13.4 Hz unfiltered), where the 250 Hz loop loses far less damping: nearly
    neutral (the aid: pole radius 1.006 per period against 1.058 without the tool's inertia). Still not stable on this plant:
    what damps it the rest of the way in the cell is not modelled here (the user guide says so).
    """
    t, f, sup, lam_arm = _table_4_2_in_contact(M_SENSED, KalmanWrench.for_cutoff(0.004, 30.0), 3.0)
    pred = contact_axis(7, 20, 1000, 9, 13, 4, K_SPRING, warn=False, sensed_mass=M_SENSED, arm_inertia=lam_arm,
                        wrench_cutoff_hz=30.0)
    bare = contact_axis(7, 20, 1000, 9, 13, 4, K_SPRING, warn=False)
    assert bare.pole_radius > 1.02 and 1.0 < pred.pole_radius < 1.01
    assert not sup.tripped
    seg = f[t > 1.0]
    spec = np.abs(np.fft.rfft((seg - seg.mean()) * np.hanning(seg.size)))
    w_peak = 2 * np.pi * np.fft.rfftfreq(seg.size, 0.004)[np.argmax(spec)]
    assert w_peak == pytest.approx(pred.wd_sampled, rel=0.05)  # ~9.1 Hz
    assert abs(w_peak - bare.wd_sampled) > 0.25 * bare.wd_sampled  # not the bare loop's 13.4 Hz
    # still growing, slower than the aid's ln(radius) / T = 1.5 /s (the aid is pessimistic here: 0.64 /s
    # measured) and far slower than the bare loop's 6.1 /s
    early, late = np.abs(f[(t > 0.5) & (t < 1.0)]).max(), np.abs(f[(t > 2.5) & (t < 3.0)]).max()
    rate = np.log(late / early) / 2.0
    assert 0.0 < rate < np.log(pred.pole_radius) / 0.004 < 0.3 * np.log(bare.pole_radius) / 0.004


def test_without_the_wrench_filter_the_tools_inertia_rings_at_the_nyquist_rate_and_trips():
    """The same acceleration feedback read unfiltered: the aid's loop rings at 125 Hz, growing 22 % a period."""
    t, f, sup, lam_arm = _table_4_2_in_contact(M_SENSED, None, 1.0)
    pred = contact_axis(7, 20, 1000, 9, 13, 4, K_SPRING, warn=False, sensed_mass=M_SENSED, arm_inertia=lam_arm)
    assert pred.pole_radius > 1.15 and pred.wd_sampled == pytest.approx(np.pi / 0.004, rel=0.01)
    assert sup.tripped and sup.trip_event.reason is TripReason.WRENCH and sup.trip_event.t < 0.5
    k = int(np.argmax(np.abs(f) > 5.0))  # the last periods before the trip alternate in sign
    assert np.all(np.sign(f[k - 6:k]) * np.sign(f[k - 7:k - 1]) < 0)


def test_hybrid_in_a_rotated_compliance_frame():
    """The plate faces 25 deg away from y_W; C is rotated with it: force along y_C, motion along x_C."""
    cr, pr = rx160(), rx160()
    comp = Compensation(cr, friction=cr.friction.smoothed(0.05))
    R_WC = rotz(np.radians(25.0))
    n_out = R_WC @ np.array([0, -1.0, 0])  # plate normal, toward the robot
    X = np.eye(4)
    X[:3, :3] = R_WC @ rotx(-np.pi / 2)  # tool axis z_E = -n_out = y_C
    X[:3, 3] = P_TOUCH
    q0 = pr.ikine(X, Q_NEAR)
    plant = Plant(pr, q0, friction=pr.friction.smoothed(0.02), plate=Plate(P_TOUCH, n_out),
                  wrench_noise_std=0.1, wrench_quantum=0.125)
    ctrl = HybridControl(cr, HYBRID, compensation=comp)
    line = Line(np.zeros(1), np.array([0.02]), 3.0)
    f_d = R_WC @ np.array([0, 30.0, 0])

    def ref(t, m):
        s, v, a = (float(x[0]) for x in line.sample(t - 1.5))
        x_C = R_WC[:, 0]
        return Reference(p=P_TOUCH + s * x_C, R=X[:3, :3], v=np.r_[v * x_C, 0, 0, 0], a=np.r_[a * x_C, 0, 0, 0],
                         f_d=np.r_[f_d, 0, 0, 0], S=[1, 0, 1, 1, 1, 1], R_WC=R_WC)

    log = run_loop(plant, ctrl, ref, 5.5, KalmanVelocity.for_robot(cr), KalmanWrench(0.004))
    t = log["t"]
    sel = t >= 2.5
    f_n = -(log["f_e"][:, :3] @ n_out)  # pushed into the plate along y_C
    assert np.mean(np.abs(f_n[sel] - 30.0)) < 1.0
    p_ref = np.array([ref(tt, None).p for tt in t])
    e_C = (log["p_ball"] - p_ref) @ R_WC  # position error in C
    assert np.max(np.abs(e_C[sel][:, [0, 2]])) < 1e-3
    assert np.ptp(log["p_ball"][sel] @ R_WC[:, 0]) > 0.015  # it moved along x_C
