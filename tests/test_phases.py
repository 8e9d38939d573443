"""Task state machine (thesis 4.2): approach, bumpless switch, force ramp, circle."""

import math

import numpy as np
import pytest

from compliant.tasks.experiments import load_config
from compliant.tasks.phases import ACCEL_TIME_S, Phase, TaskPhases, approach_offset


def test_approach_profile_is_smooth_and_reaches_constant_speed():
    v = 0.01
    ts = np.linspace(0, 2.0, 2001)
    s = np.array([approach_offset(t, v) for t in ts])
    np.testing.assert_allclose(np.gradient(s[:, 0], ts)[5:-5], s[5:-5, 1], atol=2e-6)
    np.testing.assert_allclose(np.gradient(s[:, 1], ts)[5:-5], s[5:-5, 2], atol=2e-4)
    assert s[0].tolist() == [0.0, 0.0, 0.0]
    assert s[-1, 1] == v and s[-1, 0] == pytest.approx(v * (2.0 - ACCEL_TIME_S / 2))


def _run(cfg, contact_y=0.01, dt=0.004):
    ph = TaskPhases.from_config(cfg)
    p0 = np.array([1.3, 0.5, 1.0])
    ph.begin_approach(0.0, p0, np.eye(3))
    out = []
    t = 0.0
    while ph.phase != Phase.DONE and t < 60:
        # a fake plate at y0 + contact_y with a 5 kN/m spring tool
        p_meas = p0.copy()
        if ph.phase == Phase.APPROACH:
            p_meas[1] = p0[1] + approach_offset(t, ph.approach_speed_mps)[0]
        else:
            p_meas[1] = ph.p_contact[1]
        f_y = max(0.0, (p_meas[1] - (p0[1] + contact_y)) * 5000.0)
        out.append((t, ph.update(t, p_meas, f_y)))
        t += dt
    return ph, out


def test_phases_sequence_and_references():
    cfg = load_config("task1-hybrid")
    ph, out = _run(cfg)
    phases = [r.phase for _, r in out]
    assert phases[0] == Phase.APPROACH and phases[-1] == Phase.DONE
    assert sorted(set(phases)) == [Phase.APPROACH, Phase.SWITCH, Phase.CIRCLE, Phase.DONE]
    assert ph.f_contact > cfg["task.contact_threshold_n"]
    # switch: position reference re-seeded at the contact point, zero velocity
    first_switch = next(r for _, r in out if r.phase == Phase.SWITCH)
    np.testing.assert_allclose(first_switch.p, ph.p_contact)
    assert np.all(first_switch.v == 0)
    # force reference starts at the measured force (no step) and reaches force_n
    assert first_switch.f_d[1] == pytest.approx(ph.f_contact, abs=1e-9)
    circle = [(t, r) for t, r in out if r.phase == Phase.CIRCLE]
    assert all(r.f_d[1] == cfg["task.force_n"] for _, r in circle)
    # the circle: 5 cm radius in the xz-plane through the contact point, 29.45 s
    assert circle[-1][0] - circle[0][0] == pytest.approx(1.875 * 2 * math.pi * 0.05 / 0.02, abs=0.01)
    c = ph.circle.center
    for _, r in circle[::50]:
        assert math.hypot(r.p[0] - c[0], r.p[2] - c[2]) == pytest.approx(0.05, abs=1e-12)
        assert r.p[1] == ph.p_contact[1]
    speeds = [np.linalg.norm(r.v) for _, r in circle]
    assert max(speeds) == pytest.approx(0.02, rel=1e-3)


def test_z3_force_reference_zero_and_preload():
    cfg = load_config("task2-z3")
    ph, out = _run(cfg)
    r = next(r for _, r in out if r.phase == Phase.CIRCLE)
    assert np.all(r.f_d == 0) and r.f_task[1] == cfg["task.force_n"]
    assert r.p[1] == pytest.approx(ph.p_contact[1] + cfg["task.force_n"] / cfg["gains.parallel.k"][1])


def test_plate_rotation_pose_twist_and_travel():
    from compliant.tasks.robot2 import PlateRotation

    m = PlateRotation(np.eye(4), [0.0, 0.0, -0.49], math.radians(3.5), 12.0, 2.0)
    ys = [m.sample(t)[0][1, 3] for t in np.linspace(0, 24, 2401)]
    assert (max(ys) - min(ys)) * 1000 == pytest.approx(2 * 490 * math.sin(math.radians(3.5)), rel=1e-3)
    h = 1e-5
    for t in (1.0, 3.0, 7.7):
        (Xp, vp, _), (Xm, vm, _), (X, v, a) = m.sample(t + h), m.sample(t - h), m.sample(t)
        np.testing.assert_allclose((Xp[:3, 3] - Xm[:3, 3]) / (2 * h), v[:3], atol=1e-9)
        np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-8)
        # the plate turns about x only
        assert abs(X[0, 1]) < 1e-15 and X[0, 0] == 1.0
