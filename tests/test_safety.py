"""Safety supervisor: every trip exercised on the test plant; safe state reached, reason logged, torques limited."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from _plant import Q_NEAR, Plant, contact_pose_q, viscous
from compliant.control import (
    Compensation,
    ImpedanceControl,
    Measurement,
    Reference,
    SafetyLimits,
    SafetySupervisor,
    TripReason,
)
from compliant.errors import ConfigError, SingularityError
from compliant.robots import rx160
from compliant.sensors.filters import KalmanVelocity

CR, PR = rx160(), rx160()
FRIC = viscous(CR.friction.params.viscous)
Q0, X0 = contact_pose_q(CR, [0.3, 1.05, 1.0], Q_NEAR)
GAINS = {"Lambda": 5.0, "B": 200.0, "K": 4000.0}
TAU_MAX = CR.limits.tau_max


class Raising:
    n = 6

    def step(self, m, r):
        raise SingularityError("J is singular here")


class Returns:
    n = 6

    def __init__(self, tau):
        self.tau = np.asarray(tau, float)

    def step(self, m, r):
        return self.tau.copy()


def run(fault=None, controller=None, limits=None, t_end=1.5, clock=None, contact_normal=None, ref=None,
        plant_kw=None, t_fault=0.2):
    """Hold the pose under impedance control; from t_fault on, `fault(m, k)` corrupts the measurement."""
    plant = Plant(PR, Q0, friction=FRIC, **(plant_kw or {}))
    ctrl = controller or ImpedanceControl(CR, GAINS, compensation=Compensation(CR, friction=FRIC))
    sup = SafetySupervisor(CR, limits or SafetyLimits(), clock=clock)
    kv = KalmanVelocity.for_robot(CR)
    kv.reset(plant.encoders())
    m = Measurement(0.0, plant.encoders(), np.zeros(6), plant.wrench())
    r = ref or Reference(p=X0[:3, 3], R=X0[:3, :3])
    taus, qs, qds, ts = [], [], [], []
    for k in range(int(round(t_end / 0.004))):
        m.t = plant.t
        m.q[:] = plant.encoders()
        m.qd[:] = kv.step(m.q)
        m.f_e[:] = plant.wrench()
        if fault is not None and plant.t >= t_fault - 1e-9:
            fault(m, k)
        tau = sup.step(m, ctrl, r, contact_normal)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= TAU_MAX + 1e-9)  # never without a command
        if sup.tripped:  # once tripped, the command is the safe state's
            np.testing.assert_allclose(tau, sup.safe_torque(m), atol=1e-12)
        taus.append(tau)
        qs.append(plant.q.copy())
        qds.append(plant.qd.copy())
        ts.append(plant.t)
        plant.run(tau, 4)
    return sup, np.array(ts), np.array(qs), np.array(qds), np.array(taus)


def check_trip(sup, reason, t_min=0.0):
    assert sup.tripped and sup.code == int(reason)
    ev = sup.trip_event
    assert ev.reason is reason and ev.trip and ev.t >= t_min - 1e-9 and ev.message
    return ev


def test_healthy_run_never_trips():
    sup, t, q, qd, tau = run()
    assert not sup.tripped and sup.code == 0 and not [e for e in sup.events if e.trip]
    assert np.abs(qd[t > 0.5]).max() < 1e-2


def nan_q(m, k):
    m.q[2] = np.nan


def nan_f(m, k):
    m.f_e[1] = np.inf


@pytest.mark.parametrize("fault", [nan_q, nan_f], ids=["nan-q", "inf-f_e"])
def test_non_finite_measurement_trips_to_damped_gravity_compensation(fault):
    sup, t, q, qd, tau = run(fault)
    check_trip(sup, TripReason.NON_FINITE, 0.2)
    # safe state: gravity + balancer compensation with joint damping -> the arm comes to rest
    assert np.abs(qd[t > 0.8]).max() < 1e-2
    assert np.abs(q[-1] - q[t >= 0.2][0]).max() < 0.02


def test_stale_time_stamps_trip():
    def frozen(m, k):
        m.t = 0.2  # the sample clock stops

    sup, t, *_ = run(frozen, limits=SafetyLimits(stale_s=0.02))
    ev = check_trip(sup, TripReason.STALE, 0.2)
    assert ev.value > ev.limit == 0.02


def test_watchdog_on_the_loop_period():
    clock_t = [0.0]
    state = {"k": 0}

    def clock():
        state["k"] += 1
        clock_t[0] += 0.004 if state["k"] != 60 else 0.015  # one cycle arrives 15 ms late
        return clock_t[0]

    sup, *_ = run(clock=clock)
    ev = check_trip(sup, TripReason.WATCHDOG)
    assert ev.value == pytest.approx(0.015) and ev.limit == pytest.approx(0.01)
    # without a clock the same check runs on the measurement time stamps
    def gap(m, k):
        m.t += 0.012

    sup, *_ = run(gap)
    check_trip(sup, TripReason.WATCHDOG, 0.2)


def test_joint_range_trip_holds_position():
    lim = SafetyLimits(range_margin_rad=0.0, safe_mode="hold")
    ref = Reference(p=X0[:3, 3] + [0.0, 0.0, 0.05], R=X0[:3, :3])  # a 5 cm move, which the range forbids
    cr = rx160()
    cr.limits = replace(cr.limits, upper=Q0 + 0.01)  # every joint may move just 10 mrad up from Q0
    sup = SafetySupervisor(cr, lim)
    plant = Plant(PR, Q0, friction=FRIC)
    ctrl = ImpedanceControl(CR, GAINS, compensation=Compensation(CR, friction=FRIC))
    m = Measurement(0.0, plant.encoders(), np.zeros(6), plant.wrench())
    kv = KalmanVelocity.for_robot(CR)
    kv.reset(m.q)
    qs = []
    for _ in range(500):
        m.t = plant.t
        m.q[:] = plant.encoders()
        m.qd[:] = kv.step(m.q)
        tau = sup.step(m, ctrl, ref)
        assert np.all(np.abs(tau) <= TAU_MAX + 1e-9)
        plant.run(tau, 4)
        qs.append(plant.q.copy())
    ev = check_trip(sup, TripReason.JOINT_RANGE)
    assert ev.value > ev.limit
    q_hold = sup._q_hold
    assert np.abs(np.array(qs[-50:]) - q_hold).max() < 0.01  # holds where it tripped


def test_joint_speed_trip():
    lim = SafetyLimits(speed_margin=0.05)  # 5 % of v_max: 0.24 rad/s on joint 1
    ref = Reference(p=X0[:3, 3] + [0.15, 0.0, 0.0], R=X0[:3, :3])  # a fast 15 cm step
    sup, t, q, qd, tau = run(limits=lim, ref=ref)
    ev = check_trip(sup, TripReason.JOINT_SPEED)
    assert ev.value > ev.limit
    assert np.abs(qd[-1]).max() < 0.05


def test_wrench_and_moment_limits():
    def push(m, k):
        m.f_e[1] = 160.0

    sup, *_ = run(push)
    ev = check_trip(sup, TripReason.WRENCH, 0.2)
    assert ev.value == pytest.approx(160.0) and ev.limit == 150.0

    def twist(m, k):
        m.f_e[5] = 31.0

    sup, *_ = run(twist)
    assert check_trip(sup, TripReason.WRENCH, 0.2).value == pytest.approx(31.0)


def test_force_rate_limit():
    def jump(m, k):
        m.f_e[0] = 40.0  # 0 -> 40 N within one 4 ms cycle: 10 kN/s

    sup, *_ = run(jump, limits=SafetyLimits(force_rate_limit_nps=5000.0))
    ev = check_trip(sup, TripReason.FORCE_RATE, 0.2)
    assert ev.value == pytest.approx(10000.0, rel=1e-6)


def test_contact_loss_while_force_control_is_active():
    def touching(m, k):
        m.f_e[1] = 20.0 if m.t < 0.6 else 0.3  # contact lost at 0.6 s

    lim = SafetyLimits(contact_loss_n=1.0, contact_loss_s=0.5)
    sup, *_ = run(touching, limits=lim, contact_normal=np.array([0, 1.0, 0]), t_end=1.5, t_fault=0.0)
    ev = check_trip(sup, TripReason.CONTACT_LOST)
    assert 1.1 <= ev.t <= 1.12 and ev.value == pytest.approx(0.3)
    # the same signal without force control does not trip
    sup, *_ = run(touching, limits=lim, contact_normal=None, t_end=1.5, t_fault=0.0)
    assert not sup.tripped


def test_controller_error_and_non_finite_command_trip():
    sup, *_ = run(controller=Raising(), t_end=0.3)
    assert "SingularityError" in check_trip(sup, TripReason.CONTROLLER_ERROR).message
    sup, *_ = run(controller=Returns(np.full(6, np.nan)), t_end=0.3)
    check_trip(sup, TripReason.COMMAND_NON_FINITE)


def test_torque_saturation_is_recorded_not_tripped():
    sup = SafetySupervisor(CR)
    m = Measurement(0.0, Q0, np.zeros(6))
    tau = sup.output(m, 2.0 * TAU_MAX)
    np.testing.assert_allclose(tau, TAU_MAX)
    sup.output(m, 2.0 * TAU_MAX)
    sat = [e for e in sup.events if e.reason is TripReason.TORQUE_SATURATED]
    assert len(sat) == 1 and not sat[0].trip and not sup.tripped  # once per episode
    sup.output(m, np.zeros(6))
    sup.output(m, -3.0 * TAU_MAX)
    assert len([e for e in sup.events if e.reason is TripReason.TORQUE_SATURATED]) == 2


def test_external_trip_reset_and_nan_q_uses_last_good_pose():
    sup = SafetySupervisor(CR)
    m = Measurement(0.0, Q0, np.zeros(6))
    sup.check(m, np.zeros(6))
    sup.trip(TripReason.EXTERNAL, 0.0, message="operator stop")
    m.q[:] = np.nan
    m.qd[:] = np.nan
    tau = sup.output(m, np.zeros(6))
    expected = np.clip(CR.gravload(Q0) + CR.balancer(Q0), -TAU_MAX, TAU_MAX)
    np.testing.assert_allclose(tau, expected, atol=1e-9)  # gravity at the last finite q, no velocity
    sup.reset()
    assert not sup.tripped and sup.code == 0 and len(sup.events) == 1


@pytest.mark.parametrize("kw, match", [({"wrench_limit_n": -1.0}, "wrench_limit_n must be > 0"),
                                       ({"safe_mode": "freeze"}, "valid: damp, hold"),
                                       ({"speed_margin": 1.5}, r"speed_margin must be in \(0, 1\]"),
                                       ({"stale_s": math.nan}, "finite")])
def test_bad_limits_refused(kw, match):
    with pytest.raises(ConfigError, match=match):
        SafetyLimits(**kw)
    with pytest.raises(ConfigError, match="unknown key"):
        SafetyLimits.from_dict({"wrench_limit": 3})


# ---- a trip in a whole run: the safe tail and the figures (issue 14) --------------------------------

def _run_with_trip(tmp_path, sets, fault):
    from compliant.analysis.log import LOG_DIRNAME, read_log
    from compliant.tasks.experiments import load_config
    from compliant.tasks.runner import SAFE_TAIL_S, run_experiment

    res = run_experiment(load_config("task1-parallel", None, sets, 0), tmp_path, progress=False, faults=[fault])
    log = read_log(tmp_path / LOG_DIRNAME)
    trip = next(e for e in res.metrics["safety_events"] if e["trip"])
    i0 = int(np.argmax(log["safety"] != 0))
    assert log["t"][i0] == pytest.approx(trip["t"])
    return res, log, trip, i0, SAFE_TAIL_S


def test_a_trip_during_identification_logs_the_same_safe_tail_as_one_in_the_task(tmp_path):
    """docs/hardware.md: the runner logs SAFE_TAIL_S of the safe state after a trip, identification included."""
    res, log, trip, i0, tail = _run_with_trip(
        tmp_path, ["identification.move_s=0.5", "identification.average_s=0.1"], "ft-nan@1s")
    t, phase = log["t"], log["phase"]
    assert trip["reason"] == "non_finite" and (phase[:i0] == 0).all()  # in the identification (phase 0)
    assert t[-1] - t[i0] == pytest.approx(tail, abs=1e-9)  # was 0: the log ended at the trip row
    assert (phase[i0:] == 4).all() and (log["safety"][i0:] == log["safety"][i0]).all()
    assert np.abs(log["qd_hat"][-1]).max() < np.abs(log["qd_hat"][i0:]).max()  # the safe state damps the arm
    m = res.metrics
    assert not m["completed"] and m["sim_time_s"] == pytest.approx(len(t) * 0.004)
    assert json.loads((tmp_path / "identification.json").read_text()) == {"enabled": True, "completed": False}
    assert (tmp_path / "overview.png").is_file()  # the whole-run figure, marked
    assert not (tmp_path / "position_error.png").exists()  # no circle, no phase-3 plots


def test_a_trip_in_phase_3_still_writes_every_figure(tmp_path):
    _, log, _, i0, tail = _run_with_trip(
        tmp_path, ["identification.enabled=false", "circle.peak_speed_mps=0.1"], "ft-nan@5s")
    assert log["phase"][i0 - 1] == 3 and log["t"][-1] - log["t"][i0] == pytest.approx(tail, abs=1e-9)
    for f in ("overview.png", "torques.png", "position_error.png", "force_y.png", "travel_y.png",
              "orientation_error.png", "path.png"):
        assert (tmp_path / f).stat().st_size > 10000, f
    from matplotlib.image import imread

    img = imread(tmp_path / "position_error.png")[..., :3]  # one run in C0, the settle line grey: red is the trip
    assert (np.abs(img - np.array([0xd6, 0x27, 0x28]) / 255).max(axis=-1) < 0.05).sum() > 200
