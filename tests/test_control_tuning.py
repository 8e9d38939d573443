"""Tuning aid: eq. 3.10 per axis, Table 4.3, and the sampled-loop analysis checked against a simulation."""

import math
import warnings

import numpy as np
import pytest

from compliant.control import TABLE_4_1, TuningWarning, contact_axis, impedance_axes, pd_axes, table_4_3
from compliant.control.gains import IMPEDANCES
from compliant.control.tuning import axis_inertia, sampled_pd
from compliant.errors import ConfigError
from compliant.robots import rx160


def test_table_4_3_is_reproduced():
    t = table_4_3()
    for name, wn, zeta in (("Z1", 11.95, 0.12), ("Z2", 37.8, 0.04), ("Z3", 24.5, 0.12)):
        assert t[name].axis == "y"
        assert t[name].wn == pytest.approx(wn, abs=0.05)
        assert t[name].zeta == pytest.approx(zeta, abs=0.005)


def test_pd_axes_of_table_4_1():
    axes = pd_axes(TABLE_4_1["kp"], TABLE_4_1["kd"], warn=False)
    assert axes[0].wn == pytest.approx(math.sqrt(5500)) and axes[0].zeta == pytest.approx(24 / (2 * math.sqrt(5500)))
    assert all(a.stable for a in axes)


def simulate_decay(kp, kd, T, delay, steps=400):
    """Discrete ZOH double integrator under u = -kp x - kd v (delayed); return the per-step decay ratio."""
    x, v = 1.0, 0.0
    buf = [0.0] * delay
    amps = []
    for _ in range(steps):
        u = -kp * x - kd * v
        buf.append(u)
        u_applied = buf.pop(0)
        x, v = x + T * v + 0.5 * T * T * u_applied, v + T * u_applied
        amps.append(math.hypot(x, v / math.sqrt(kp)))
    a = np.array(amps)
    return math.exp(np.polyfit(np.arange(100, steps), np.log(a[100:]), 1)[0])


@pytest.mark.parametrize("wn, zeta, delay", [(74.0, 0.16, 0), (30.0, 0.3, 1), (60.0, 0.5, 2)])
def test_sampled_pole_radius_matches_a_direct_simulation(wn, zeta, delay):
    T = 0.004
    _, r, stable = sampled_pd(wn * wn, 2 * zeta * wn, T, delay)
    assert simulate_decay(wn * wn, 2 * zeta * wn, T, delay) == pytest.approx(r, abs=2e-3)


def test_sampled_damping_follows_the_derived_rule():
    T = 0.004
    for wn, zeta in ((20.0, 0.5), (40.0, 0.3), (74.0, 0.16)):
        _, r, _ = sampled_pd(wn * wn, 2 * zeta * wn, T)
        decay = -math.log(r) / T  # continuous: zeta w_n; sampled: ~ (zeta - w_n T / 4) w_n
        assert decay == pytest.approx((zeta - wn * T / 4) * wn, rel=0.05)
    # stability boundary a = 4 zeta: just inside is stable, just outside is not
    wn = 50.0
    assert sampled_pd(wn * wn, 2 * (wn * T / 4 * 1.02) * wn, T)[2]
    assert not sampled_pd(wn * wn, 2 * (wn * T / 4 * 0.98) * wn, T)[2]


def test_warnings_flag_gains_near_what_250_Hz_sustains():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        axes = pd_axes(TABLE_4_1["kp"], TABLE_4_1["kd"])
    flagged = {a.axis for a in axes if a.warning}
    assert flagged == {"rx", "ry", "rz"}  # w_n T > 2 zeta on the rotations
    assert len([x for x in w if issubclass(x.category, TuningWarning)]) == 3
    z2 = {k: IMPEDANCES["Z2"][k] for k in ("Lambda", "B", "K")}
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        y = impedance_axes(z2)[1]
    assert any("y: unstable" in str(x.message) for x in w)
    # Z2 sits on the boundary K T / 2 = B: the sampled poles are on the unit circle
    assert y.pole_radius == pytest.approx(1.0, abs=1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pd_axes([400] * 6, [28] * 6)  # w_n = 20, zeta = 0.7: nothing to say


def test_contact_axis_agrees_with_routh_and_warns():
    # continuous Routh-Hurwitz for Lambda s^3 + a2 s^2 + a1 s + a0: a2 a1 > Lambda a0
    for kfi in (1.0, 5.0, 20.0, 60.0):
        a = contact_axis(7, 20, 1000, 1.0, kfi, 193.0, 5500, period_s=1e-5, warn=False)
        assert a.stable == ((20 + 193) * (1000 + 5500) > 7 * kfi * 5500)
    with pytest.warns(TuningWarning, match="unstable"):
        contact_axis(7, 20, 1000, 9, 13, 4, 5500)  # Table 4.2 on the tool spring


def test_contact_axis_with_the_sensed_tool_inertia_and_the_wrench_filter():
    bare = contact_axis(7, 20, 1000, 9, 13, 4, 5500, warn=False)
    # the second formulation (5 states) without tool inertia and an all-pass filter is the first one
    same = contact_axis(7, 20, 1000, 9, 13, 4, 5500, warn=False, wrench_cutoff_hz=1e9)
    assert same.pole_radius == pytest.approx(bare.pole_radius, abs=1e-9)
    assert same.wd_sampled == pytest.approx(bare.wd_sampled, rel=1e-9)
    assert (same.wn, same.zeta) == pytest.approx((bare.wn, bare.zeta))
    # continuous: the tool's inertia through K_fP and h_hat's J^T f_e adds kfp m - Lambda m / Lambda_arm of inertia
    m, lam_arm = 0.97, 26.4
    a = contact_axis(7, 20, 1000, 9, 13, 4, 5500, warn=False, sensed_mass=m, arm_inertia=lam_arm, wrench_cutoff_hz=30.0)
    lam_e = 7 + 9 * m - 7 * m / lam_arm
    r = np.roots([lam_e, 20 + 4 + 13 * m, 1000 + 9 * 5500, 13 * 5500])
    dom = max((x for x in r if abs(x.imag) > 1e-9), key=lambda x: x.real)
    assert a.wn == pytest.approx(abs(dom))
    # sampled: slower (9.1 Hz against 13.4 Hz) and closer to neutral, still unstable; unfiltered it rings at Nyquist
    assert 1.0 < a.pole_radius < bare.pole_radius and a.wd_sampled < 0.7 * bare.wd_sampled
    raw = contact_axis(7, 20, 1000, 9, 13, 4, 5500, warn=False, sensed_mass=m, arm_inertia=lam_arm)
    assert raw.pole_radius > 1.15 and raw.wd_sampled == pytest.approx(math.pi / 0.004)
    for bad in (dict(sensed_mass=m), dict(sensed_mass=m, arm_inertia=0.0), dict(sensed_mass=-1.0, arm_inertia=lam_arm),
                dict(wrench_cutoff_hz=0.0), dict(wrench_cutoff_hz=30.0, delay_steps=1)):
        with pytest.raises(ConfigError):
            contact_axis(7, 20, 1000, 9, 13, 4, 5500, warn=False, **bad)


def test_axis_inertia_is_the_task_inertia_diagonal_along_the_axis():
    r = rx160()
    q = np.array([1.2, 0.2, 1.9, -0.6, -0.7, -1.1])
    J = r.jacob0(q)
    Lam = np.linalg.inv(J @ np.linalg.solve(r.inertia(q), J.T))
    n = np.array([0.0, 1.0, 0.0])
    assert axis_inertia(r, q, n) == pytest.approx(1.0 / np.linalg.inv(Lam)[1, 1])


def test_tuning_input_errors():
    with pytest.raises(ConfigError):
        sampled_pd(-1.0, 1.0, 0.004)
    with pytest.raises(ConfigError):
        pd_axes([1, 2], [1, 2, 3])
    with pytest.raises(ConfigError):
        contact_axis(0.0, 1, 1, 1, 1, 1, 5500)
