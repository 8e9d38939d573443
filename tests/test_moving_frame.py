"""A moving compliance frame (control.frame_sources, control.frames.moving_frame_terms) on an exact model.

The kinematics first (the carried reference against finite differences, the C-frame error's rates
against finite differences), then closed loops on the perfect-model test plant (tests/_plant.py):
a reference fixed in a turning frame is tracked at the encoder level with the carried feed-forward
(v_d, a_d) and not with it switched off, the laws' loops act on the C-frame error as their gains predict
only with the law terms (also for a frame whose rate changes), and the force-axis damping acts on the
velocity relative to the turning frame.
"""

import numpy as np
import pytest

from _plant import Q_NEAR, Plant, contact_pose_q, run_loop, viscous
from compliant.control import Compensation, HybridControl, ParallelControl, Reference
from compliant.control.frame_sources import EstimatedFrame, MovingFrame, carry, turn
from compliant.control.frames import moving_frame_terms
from compliant.robots import rx160
from compliant.sensors.filters import KalmanVelocity
from compliant.spatial import exp3

P_TOUCH = np.array([0.3, 1.1, 1.0])  # as tests/test_control_closed_loop.py: a pose the RX160 reaches well
AXIS = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])


def frame_at(t, w0=0.8, alpha=0.3, p0=(1.0, 0.5, 0.9), vp=(0.02, -0.01, 0.03)):
    """A frame turning about AXIS at w0 + alpha t, its origin moving at constant velocity vp."""
    th = w0 * t + 0.5 * alpha * t * t
    R = exp3(th * AXIS)
    return MovingFrame(R, np.asarray(p0) + t * np.asarray(vp), np.asarray(vp, float), np.zeros(3),
                       (w0 + alpha * t) * AXIS, alpha * AXIS)


def test_carry_is_the_derivative_of_the_carried_point():
    F0 = frame_at(0.0)
    path = lambda t: np.array([0.05 * np.cos(t), 0.02 * t * t, 0.03 * np.sin(2 * t)]) + F0.p  # noqa: E731
    vel = lambda t: np.array([-0.05 * np.sin(t), 0.04 * t, 0.06 * np.cos(2 * t)])  # noqa: E731
    acc = lambda t: np.array([-0.05 * np.cos(t), 0.04, -0.12 * np.sin(2 * t)])  # noqa: E731
    x = lambda t: carry(F0, frame_at(t), path(t), vel(t), acc(t))  # noqa: E731
    h = 1e-4
    for t in (0.3, 1.1, 2.0):
        p, v, a = x(t)
        assert np.allclose(v, (x(t + h)[0] - x(t - h)[0]) / (2 * h), atol=1e-7)
        assert np.allclose(a, (x(t + h)[1] - x(t - h)[1]) / (2 * h), atol=1e-6)
        assert np.allclose(a, (x(t + h)[0] - 2 * p + x(t - h)[0]) / h ** 2, atol=1e-5)
    # at the start the carried reference is the still one
    assert np.allclose(x(0.0)[0], path(0.0))
    R0 = np.diag([1.0, -1.0, -1.0])
    assert np.allclose(turn(F0, F0, R0), R0)


def test_moving_frame_terms_are_the_rates_of_the_C_frame_error():
    """eps = R^T e: eps_dot = R^T e_dot - w_C x eps and eps_ddot = R^T e_ddot + c (frames.moving_frame_terms)."""
    e = lambda t: np.array([0.01 * np.sin(3 * t), 0.02 * t, -0.005 * t ** 3, 0.1 * np.cos(t), 0.02, -0.03 * t])  # noqa: E731
    eps = lambda t: np.concatenate([frame_at(t).R.T @ e(t)[:3], frame_at(t).R.T @ e(t)[3:]])  # noqa: E731
    h = 1e-4
    for t in (0.2, 0.9, 1.7):
        F = frame_at(t)
        ed = (e(t + h) - e(t - h)) / (2 * h)
        edd = (e(t + h) - 2 * e(t) + e(t - h)) / h ** 2
        rot = lambda v, R=F.R: np.concatenate([R.T @ v[:3], R.T @ v[3:]])  # noqa: E731
        eps_dot, c = moving_frame_terms(F.R, F.w, F.wd, eps(t), rot(ed))
        assert np.allclose(eps_dot, (eps(t + h) - eps(t - h)) / (2 * h), atol=1e-7)
        assert np.allclose(rot(edd) + c, (eps(t + h) - 2 * eps(t) + eps(t - h)) / h ** 2, atol=1e-5)


def perfect_pair():
    cr, pr = rx160(), rx160()
    fric = viscous(cr.friction.params.viscous)
    return cr, pr, fric, Compensation(cr, friction=fric)


W_TURN = 0.6  # rad/s, the frame's rate about AXIS


def _turning_run(ctrl, feedforward=True, law_terms=True, offset_C=(0.0, 0.0, 0.0), t_end=2.0, S=(1.0,) * 6, w_turn=W_TURN,
                 alpha=0.0):
    """The law tracks a point 5 cm from the origin of a frame turning at W_TURN + alpha t (orientation turning with it).

    feedforward=False: the still-frame reference (v_d, a_d of the point in C only, here 0);
    law_terms=False: the law is not told the frame turns (Reference.w_C None). Returns t, eps (N, 3)
    (the tip's position error x - x_d in C) and the frames."""
    cr = ctrl.robot
    q0, X0 = contact_pose_q(cr, P_TOUCH - [0, 0.05, 0], Q_NEAR)
    F0 = MovingFrame(np.eye(3), X0[:3, 3] - [0.05, 0, 0], np.zeros(3), np.zeros(3), w_turn * AXIS, alpha * AXIS)

    def F(t):
        return MovingFrame(exp3((w_turn * t + 0.5 * alpha * t * t) * AXIS), F0.p, np.zeros(3), np.zeros(3),
                           (w_turn + alpha * t) * AXIS, alpha * AXIS)

    z = np.zeros(3)

    def ref(t, m):
        Ft = F(t)
        p, v, a = carry(F0, Ft, X0[:3, 3], z, z) if feedforward else (carry(F0, Ft, X0[:3, 3], z, z)[0], z, z)
        w = Ft.w if feedforward else z
        kw = dict(w_C=Ft.w, wd_C=Ft.wd) if law_terms else {}
        return Reference(p=p, R=turn(F0, Ft, X0[:3, :3]), v=np.r_[v, w], a=np.r_[a, Ft.wd if feedforward else z], S=S, R_WC=Ft.R, **kw)

    x0 = X0.copy()
    x0[:3, 3] += np.asarray(offset_C)
    q_start = cr.ikine(x0, q0)
    twist0 = np.r_[np.cross(w_turn * AXIS, x0[:3, 3] - F0.p), w_turn * AXIS]  # the start point moves with the frame
    qd0 = np.linalg.solve(cr.jacob0(q_start, "tip"), twist0)
    pr = rx160()
    plant = Plant(pr, q_start, qd0=qd0, friction=viscous(cr.friction.params.viscous))
    kv = KalmanVelocity.for_robot(cr)
    reset = kv.reset
    # the estimate starts at the plant's velocity, one period before run_loop's first sample (it resets to q only)
    kv.reset = lambda q: reset(q - 0.004 * qd0, qd0)
    log = run_loop(plant, ctrl, ref, t_end, kv)
    t = log["t"]
    eps = np.array([F(tt).R.T @ (pb - ref(tt, None).p) for tt, pb in zip(t, log["p_ball"])])
    return t, eps


IMP = {"Lambda": [2.0, 2.0, 2.0, 0.2, 0.2, 0.2], "K": [2.0 * 15 ** 2, 2.0 * 40 ** 2, 2.0 * 25 ** 2, 600, 600, 600],
       "B": [2 * 0.5 * 15 * 2.0, 2 * 0.7 * 40 * 2.0, 2 * 0.6 * 25 * 2.0, 20, 20, 20],
       "kfp": [0.0] * 6, "kfi": [0.0] * 6, "kfd": [0.0] * 6}


def _parallel():
    cr, _, fric, comp = perfect_pair()
    return ParallelControl(cr, IMP, compensation=comp, backend="python")


def test_a_reference_fixed_in_a_turning_frame_is_tracked_only_with_the_carried_feed_forward():
    t, eps = _turning_run(_parallel())
    assert np.max(np.abs(eps[t > 0.2])) < 1e-4  # encoder / estimator level
    _, eps_still = _turning_run(_parallel(), feedforward=False)
    assert np.max(np.abs(eps_still[t > 0.2])) > 5e-4  # the still-frame reference lags by about a millimetre


def second_order(t, e0, wn, zeta):
    wd = wn * np.sqrt(1 - zeta ** 2)
    return e0 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))


def test_the_impedance_acts_on_the_C_frame_error_with_the_law_terms():
    """A 5 mm offset along x_C (frame turning at 0.6 rad/s) decays as x_C's own (w_n 15 rad/s, zeta 0.5) and stays
    off y_C and z_C only when the law is told C turns (Reference.w_C). Measured: 7e-6 / 1.3e-5 m on y_C / z_C with
    the terms, 6e-5 / 9e-6 m without; a faster turn is no better test: the 250 Hz sampling's own error grows too."""
    e0 = 0.005
    t, eps = _turning_run(_parallel(), offset_C=(e0, 0, 0), t_end=1.0)
    pred = second_order(t, e0, 15.0, 0.5)
    assert np.max(np.abs(eps[:, 0] - pred)) < 0.03 * e0  # the sampled loop's own deviation is ~0.02 e0
    with_terms = np.max(np.abs(eps[:, 1:]))
    _, eps_w = _turning_run(_parallel(), offset_C=(e0, 0, 0), law_terms=False, t_end=1.0)
    without = np.max(np.abs(eps_w[:, 1:]))
    assert with_terms < 2e-5
    assert without > 3 * with_terms and without > 4e-5


def test_the_hybrid_motion_axes_do_not_feel_the_force_axis_error_with_the_law_terms():
    """Free motion, y_C a force axis (f_d = 0, damping only): the tip starts 4 cm off the reference along y_C.

    With the terms the motion axes' C-frame error stays at the encoder level; without them the turning
    frame couples the force-axis offset into them."""
    cr, _, fric, comp = perfect_pair()
    gains = {"kp": [225.0, 1600.0, 625.0, 400.0, 400.0, 400.0], "kd": [15.0, 56.0, 30.0, 40.0, 40.0, 40.0],
             "kfp": [0.0] * 6, "kfi": [0.0] * 6, "kfd": [0.0] * 6}  # F = 0: nothing leaks through Lambda^-1

    def hybrid():
        return HybridControl(cr, gains, compensation=comp, backend="python")

    S = (1.0, 0.0, 1.0, 1.0, 1.0, 1.0)
    t, eps = _turning_run(hybrid(), offset_C=(0, 0.04, 0), t_end=1.5, S=S)
    _, eps_w = _turning_run(hybrid(), offset_C=(0, 0.04, 0), law_terms=False, t_end=1.5, S=S)
    with_terms = np.max(np.abs(eps[:, [0, 2]]))
    without = np.max(np.abs(eps_w[:, [0, 2]]))
    # measured: 2.0e-5 m with the terms, 1.15e-4 m with eps_dot but without c (the law's ``+ c``)
    assert with_terms < 4.5e-5
    assert without > 5 * with_terms and without > 5e-4
    # a frame whose rate changes (wd = 1 rad/s^2): measured 1.6e-5 m with the terms, 9.3e-5 m without c's
    # - wd_C x eps part, 9.6e-4 m without c
    t, eps = _turning_run(hybrid(), offset_C=(0, 0.02, 0), t_end=1.5, S=S, alpha=1.0)
    assert np.max(np.abs(eps[:, [0, 2]])) < 4e-5


def test_the_force_axis_damping_acts_on_the_velocity_relative_to_a_turning_frame():
    """kfd > 0 on y_C, f_d = 0, the tip on the reference and riding with the turning frame: the damping
    (- K_fD eps_dot) commands nothing; the still-frame damping (- K_fD R^T V) would push with
    kfd (w x r)_y, here 1.41 N. One step of each law on the exact model."""
    from compliant.control import Measurement

    cr, _, fric, comp = perfect_pair()
    q0, X0 = contact_pose_q(cr, P_TOUCH - [0, 0.05, 0], Q_NEAR)
    R = exp3(0.3 * AXIS)
    w = W_TURN * AXIS
    r_C = R @ np.array([0.05, 0.0, 0.0])  # the tip from the frame's origin
    V = np.r_[np.cross(w, r_C), w]
    m = Measurement(0.0, q0, np.linalg.solve(cr.jacob0(q0, "tip"), V), np.zeros(6))
    S = (1.0, 0.0, 1.0, 1.0, 1.0, 1.0)
    a = np.r_[np.cross(w, np.cross(w, r_C)), np.zeros(3)]
    moving = Reference(p=X0[:3, 3], R=X0[:3, :3], v=V, a=a, S=S, R_WC=R, w_C=w, wd_C=np.zeros(3))
    still = Reference(p=X0[:3, 3], R=X0[:3, :3], v=V, a=a, S=S, R_WC=R)
    kfd, v_y = 50.0, (R.T @ V[:3])[1]
    assert abs(kfd * v_y) > 1.0
    J = cr.jacob0(q0, "tip")
    hyb = {"kp": [225.0, 1600.0, 625.0, 400.0, 400.0, 400.0], "kd": [15.0, 56.0, 30.0, 40.0, 40.0, 40.0],
           "kfp": [0.0] * 6, "kfi": [0.0] * 6}
    par = {k: v for k, v in IMP.items() if k != "kfd"}
    for law, g in ((HybridControl, hyb), (ParallelControl, par)):
        def tau(r, d, law=law, g=g):
            return law(cr, {**g, "kfd": [0.0, d, 0.0, 0.0, 0.0, 0.0]}, compensation=comp, backend="python").step(m, r)

        assert np.allclose(tau(moving, kfd), tau(moving, 0.0), rtol=0, atol=1e-9)
        d_still = tau(still, kfd) - tau(still, 0.0)
        assert np.linalg.norm(d_still) > 0.1
        if law is HybridControl:  # tau_f = J^T R6 (I - S) (- K_fD R^T V)
            assert np.allclose(d_still, J.T @ np.r_[R @ [0.0, -kfd * v_y, 0.0], np.zeros(3)], rtol=1e-9, atol=1e-9)


def test_the_compiled_path_declines_a_moving_frame_and_the_python_law_takes_it():
    cr = rx160()
    comp = Compensation(cr)  # the model's own friction: a compensation the compiled kernel holds
    ctrl = {b: ParallelControl(cr, IMP, compensation=comp, backend=b) for b in ("auto", "python")}
    if ctrl["auto"]._kernel is None:
        pytest.skip("the compiled extension is not built")
    q0, X0 = contact_pose_q(cr, P_TOUCH - [0, 0.05, 0], Q_NEAR)
    from compliant.control import Measurement

    m = Measurement(0.0, q0, np.full(6, 0.05), np.zeros(6))
    F = frame_at(0.7)
    r = Reference(p=X0[:3, 3] + 0.002, R=X0[:3, :3], v=np.full(6, 0.01), R_WC=F.R, w_C=F.w, wd_C=F.wd)
    assert np.allclose(ctrl["auto"].step(m, r), ctrl["python"].step(m, r), rtol=1e-9, atol=1e-9)
    still = Reference(p=r.p, R=r.R, v=r.v, R_WC=F.R)
    assert not np.allclose(ctrl["python"].step(m, r), ctrl["python"].step(m, still), rtol=1e-6, atol=1e-6)


def test_reference_refuses_a_turn_rate_without_its_frame():
    from compliant.errors import ConfigError

    with pytest.raises(ConfigError, match="R_WC, w_C and wd_C together"):
        Reference(w_C=np.zeros(3), wd_C=np.zeros(3))


def test_estimated_frame_finds_a_tilted_normal_and_removes_friction_along_the_sliding_direction():
    T = 0.004
    est = EstimatedFrame(T, bandwidth_hz=1.0, min_force_n=5.0)
    est.start(np.eye(3), np.zeros(3))
    n = exp3(np.radians(6.0) * np.array([1.0, 0.0, 0.0])) @ np.array([0.0, 1.0, 0.0])  # the true normal
    slide = np.cross(n, [0.0, 0.0, 1.0])
    slide /= np.linalg.norm(slide)
    v_plate = 0.015 * n  # the surface moves along its normal as well
    f = 30.0 * n + 0.3 * 30.0 * slide  # friction (mu 0.3) along the sliding direction
    for _ in range(int(3.0 / T)):
        F = est.update(f, 0.02 * slide + v_plate)
    # within 0.5 deg (about 0.24 here): the tilt toward the sliding direction picked up while the estimate
    # settled is not observable (frame_sources), the rest is removed
    assert np.degrees(np.arccos(np.clip(F.R[:, 1] @ n, -1, 1))) < 0.5
    assert np.allclose(F.R.T @ F.R, np.eye(3), atol=1e-12)
    raw = est.normal_measurement(f, np.zeros(3), n)  # not sliding: friction left in
    assert np.degrees(np.arccos(raw @ n)) > 10.0
    held = est.update(np.array([0.0, 2.0, 0.0]), np.zeros(3))  # below min_force_n: the last valid frame, still
    assert held.held and np.allclose(held.R, F.R) and not held.w.any()
