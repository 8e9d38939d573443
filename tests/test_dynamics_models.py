"""Friction (coupled wrist), joint-2 balancer and perturbed parameter sets (thesis 2.3.1.3)."""

import numpy as np
import pinocchio as pin
import pytest

from compliant.dynamics import (
    NOMINAL_BALANCER,
    NOMINAL_FRICTION,
    Balancer,
    BalancerParams,
    FrictionModel,
    FrictionParams,
    attach_nominal,
    carried_fraction,
    coupling_matrix,
    perturbed,
    size_balancer,
)
from compliant.errors import ConfigError, ShapeError
from compliant.robots import rx160, rx160l


@pytest.fixture(scope="module")
def robot():
    return rx160()


# ------------------------------------------------------------------ friction
def test_friction_matches_eq_2_45_on_one_joint():
    p = NOMINAL_FRICTION
    f = FrictionModel(p)
    for v in (0.01, 0.1, 1.0, -0.05):
        qd = np.zeros(6)
        qd[1] = v
        tau = f(qd)
        expected = np.sign(v) * (p.coulomb[1] + (p.static[1] - p.coulomb[1]) * np.exp(-abs(v / p.stribeck_velocity[1]) ** p.stribeck_exponent[1])) + p.viscous[1] * v
        assert tau[1] == pytest.approx(expected, rel=1e-12)
        assert np.count_nonzero(tau) == 1
    assert np.all(f(np.zeros(6)) == 0)
    # breakaway: just above zero speed the torque is the static level, far above it Coulomb + viscous
    assert f(np.array([1e-6, 0, 0, 0, 0, 0]))[0] == pytest.approx(p.static[0], rel=1e-4)
    assert f(np.array([2.0, 0, 0, 0, 0, 0]))[0] == pytest.approx(p.coulomb[0] + 2.0 * p.viscous[0], rel=1e-9)


def test_friction_coupling_is_power_consistent_and_dissipative():
    f = FrictionModel(NOMINAL_FRICTION)
    K = coupling_matrix(6, NOMINAL_FRICTION.coupling56)
    assert K[5, 4] == NOMINAL_FRICTION.coupling56 != 0
    rng = np.random.default_rng(2)
    for _ in range(50):
        qd = rng.normal(0, 0.3, 6)
        w = K @ qd
        np.testing.assert_allclose(f.motor_velocity(qd), w, atol=1e-15)
        tau = f(qd)
        np.testing.assert_allclose(tau, K.T @ f.phi(w), atol=1e-12)
        assert np.dot(qd, tau) == pytest.approx(np.dot(w, f.phi(w)), rel=1e-12)
        assert f.power(qd) >= 0
        np.testing.assert_allclose(f.coulomb(qd) + f.viscous(qd) + f.stribeck_excess(qd), tau, atol=1e-12)
    # joint 5 alone moving drags the sixth drive train: torque on 5 includes coupling * phi6
    qd = np.array([0, 0, 0, 0, 0.5, 0])
    tau = f(qd)
    phi = f.phi(K @ qd)
    assert tau[4] == pytest.approx(phi[4] + NOMINAL_FRICTION.coupling56 * phi[5])
    assert tau[5] == pytest.approx(phi[5]) and tau[5] != 0


def test_uncoupled_friction_is_per_joint():
    p = FrictionParams(NOMINAL_FRICTION.coulomb, NOMINAL_FRICTION.static, NOMINAL_FRICTION.stribeck_velocity, NOMINAL_FRICTION.stribeck_exponent, NOMINAL_FRICTION.viscous, 0.0)
    tau = FrictionModel(p)(np.array([0, 0, 0, 0, 0.5, 0]))
    assert tau[5] == 0 and tau[4] > 0


def test_smooth_friction_is_continuous_and_tends_to_the_sharp_one():
    sharp = FrictionModel(NOMINAL_FRICTION)
    smooth = sharp.smoothed(0.01)
    assert np.all(smooth(np.zeros(6)) == 0)
    small = np.full(6, 1e-7)
    assert np.all(np.abs(smooth(small)) < 1e-3 * np.abs(sharp(small)))  # no jump at 0
    big = np.array([0.5, -0.4, 0.6, 1.0, -0.8, 0.7])
    np.testing.assert_allclose(smooth(big), sharp(big), rtol=1e-6)


def test_friction_bad_input():
    p = NOMINAL_FRICTION
    with pytest.raises(ConfigError, match="static must be >= coulomb"):
        FrictionParams(p.coulomb, 0.5 * p.coulomb, p.stribeck_velocity, p.stribeck_exponent, p.viscous, 1.0)
    with pytest.raises(ConfigError, match="stribeck"):
        FrictionParams(p.coulomb, p.static, 0 * p.stribeck_velocity, p.stribeck_exponent, p.viscous)
    with pytest.raises(ShapeError, match="static"):
        FrictionParams(p.coulomb, p.static[:5], p.stribeck_velocity, p.stribeck_exponent, p.viscous)
    with pytest.raises(ShapeError, match="qd"):
        FrictionModel(p)(np.zeros(5))
    with pytest.raises(ShapeError, match="finite"):
        FrictionModel(p)(np.array([0, 0, np.nan, 0, 0, 0]))
    with pytest.raises(ConfigError, match="smooth_velocity"):
        FrictionModel(p, smooth=True, smooth_velocity=0.0)


# ------------------------------------------------------------------ balancer
def test_balancer_torque_is_the_derivative_of_the_spring_energy(robot):
    b = robot.balancer
    eps = 1e-6
    for q2 in np.linspace(-2.3, 2.3, 17):
        dU = (b.energy(q2 + eps) - b.energy(q2 - eps)) / (2 * eps)
        assert b.torque2(q2) == pytest.approx(dU, rel=1e-6, abs=1e-6)
        dL = (b.length(q2 + eps) - b.length(q2 - eps)) / (2 * eps)
        assert b.length_rate(q2) == pytest.approx(dL, rel=1e-6, abs=1e-9)
    tau = b(np.array([0.1, 0.7, -0.2, 0, 0, 0]))
    assert tau[1] == b.torque2(0.7) and np.count_nonzero(tau) == 1


@pytest.mark.parametrize("factory", [rx160, rx160l])
def test_anchor_points_realise_the_geometry_and_the_tendon_force(factory):
    r = factory()
    b = r.balancer
    p_A1, p_B2 = b.anchor_points(r.dh[1])
    rng = np.random.default_rng(4)
    for _ in range(8):
        q = rng.uniform(r.limits.lower, r.limits.upper)
        X1, X2 = r.fkine(q, "link1"), r.fkine(q, "link2")
        A = X1[:3, :3] @ p_A1 + X1[:3, 3]
        B = X2[:3, :3] @ p_B2 + X2[:3, 3]
        L = np.linalg.norm(A - B)
        assert L == pytest.approx(b.length(q[1]), rel=1e-10)
        # a tendon of stiffness k and free length L0 - F0/k between A and B: the generalized force
        # on the joints, (J_B - J_A)^T (-k (L - L0') u), u = (B - A)/L, is minus tau_spr
        u = (B - A) / L
        F_tendon = -b.params.k * (L - b.params.free_length)
        JA = r.jacobian_point(q, 1, p_A1)[:3]
        JB = r.jacobian_point(q, 2, p_B2)[:3]
        Q = (JB - JA).T @ (F_tendon * u)
        np.testing.assert_allclose(Q, -b(q), atol=1e-8 * b.params.k)


def test_balancer_carries_most_of_the_joint2_gravity(robot):
    g2 = lambda q2, q3: robot.gravload([0, q2, q3, 0, 0, 0])[1]  # noqa: E731
    fr = carried_fraction(robot.balancer, g2)
    lo, med, hi = np.percentile(fr, [10, 50, 90])
    assert 0.6 <= lo and hi <= 0.9 and 0.7 <= med <= 0.8, (lo, med, hi)
    # the nominal numbers are what the sizing gives (rounded)
    p = size_balancer(g2)
    nom = NOMINAL_BALANCER["rx160"]
    assert p.k == pytest.approx(nom.k, rel=1e-3) and p.F0 == pytest.approx(nom.F0, rel=1e-3)
    assert p.theta0 == pytest.approx(nom.theta0, abs=np.radians(0.11))
    assert robot.balancer.params == nom and nom.free_length == pytest.approx(0.0, abs=1e-3)


def test_rx160l_balancer_reproduces_its_sizing():
    r = rx160l()
    g2 = lambda q2, q3: r.gravload([0, q2, q3, 0, 0, 0])[1]  # noqa: E731
    p = size_balancer(g2)
    nom = NOMINAL_BALANCER["rx160l"]
    assert p.k == pytest.approx(nom.k, rel=1e-3) and p.theta0 == pytest.approx(nom.theta0, abs=np.radians(0.11))
    assert 0.65 <= np.median(carried_fraction(r.balancer, g2)) <= 0.8


def test_balancer_bad_input():
    with pytest.raises(ConfigError, match="a == b"):
        BalancerParams(a=0.2, b=0.2, theta0=0, k=1e4, F0=0, L0=0)
    with pytest.raises(ConfigError, match="must be > 0"):
        BalancerParams(a=-0.2, b=0.1, theta0=0, k=1e4, F0=0, L0=0)
    with pytest.raises(ConfigError, match="finite"):
        BalancerParams(a=0.3, b=0.1, theta0=np.nan, k=1e4, F0=0, L0=0)
    with pytest.raises(ShapeError):
        Balancer(NOMINAL_BALANCER["rx160"])(np.zeros(4))


# ------------------------------------------------------------------ parameters
def test_attach_nominal_only_on_the_rx160_family(robot):
    assert isinstance(robot.friction, FrictionModel) and isinstance(robot.balancer, Balancer)
    from compliant.robots import Robot

    other = Robot.from_dh("myarm", robot.dh, robot.links)
    attach_nominal(other)
    assert other.friction is None and other.balancer is None
    q = np.full(6, 0.2)
    np.testing.assert_allclose(other.rne(q, q, q), other.inertia(q) @ q + other.nle(q, q), atol=1e-9)


def test_perturbed_copy_changes_dynamics_not_kinematics(robot):
    p1, rep = perturbed(robot, mass_scale=1.1, mass_spread=0.05, com_shift_m=0.01, friction_scale=1.2, friction_spread=0.1, armature_scale=0.9, balancer_scale=0.95, seed=7, return_report=True)
    p2 = perturbed(rx160, mass_scale=1.1, mass_spread=0.05, com_shift_m=0.01, friction_scale=1.2, friction_spread=0.1, armature_scale=0.9, balancer_scale=0.95, seed=7)
    p3 = perturbed(robot, mass_scale=1.1, mass_spread=0.05, com_shift_m=0.01, seed=8)
    q = np.array([0.1, 0.5, 0.8, -0.3, 0.9, 0.2])
    qd = np.array([0.2, -0.1, 0.3, 0.5, -0.4, 0.6])
    np.testing.assert_allclose(p1.fkine(q), robot.fkine(q), atol=1e-12)
    np.testing.assert_allclose(p1.limits.tau_max, robot.limits.tau_max)
    assert p1.tool is robot.tool and p1.tool_length == robot.tool_length
    np.testing.assert_array_equal(p1.inertia(q), p2.inertia(q))  # reproducible by seed
    assert np.abs(p1.inertia(q) - p3.inertia(q)).max() > 1e-3  # another seed differs
    assert np.abs(p1.gravload(q) - robot.gravload(q)).max() > 1.0
    # link masses and COM shifts as reported
    for L0, L1, f, s in zip(robot.links, p1.links, rep.mass_factor, rep.com_shift):
        assert L1.mass == pytest.approx(L0.mass * f)
        assert 1.1 * 0.95 - 1e-12 <= f <= 1.1 * 1.05 + 1e-12
        np.testing.assert_allclose(L1.com - L0.com, s)
        assert np.linalg.norm(s) == pytest.approx(0.01)
    m0 = pin.computeTotalMass(robot.model)
    m1 = pin.computeTotalMass(p1.model)
    assert m1 - robot.tool.mass == pytest.approx(sum(L.mass for L in p1.links))
    assert 1.04 < (m1 - robot.tool.mass) / (m0 - robot.tool.mass) < 1.16
    np.testing.assert_allclose(p1.friction.params.coulomb, robot.friction.params.coulomb * rep.friction_factor)
    assert p1.friction.params.coupling56 == robot.friction.params.coupling56
    np.testing.assert_allclose(p1.armature, 0.9 * robot.armature)
    assert p1.balancer.params.k == pytest.approx(0.95 * robot.balancer.params.k)
    # the original is untouched and an identity perturbation reproduces it
    same = perturbed(robot)
    np.testing.assert_allclose(same.rne(q, qd, q), robot.rne(q, qd, q), atol=1e-9)


def test_perturbed_bad_input(robot):
    with pytest.raises(ConfigError, match="mass_spread"):
        perturbed(robot, mass_spread=1.5)
    with pytest.raises(ConfigError, match="mass_scale"):
        perturbed(robot, mass_scale=np.ones(4))
    with pytest.raises(ConfigError, match="com_shift_m"):
        perturbed(robot, com_shift_m=np.zeros((6, 2)))
    with pytest.raises(ConfigError, match="Robot"):
        perturbed(lambda: "not a robot")


def test_parameter_summary_is_plain_data(robot):
    import json

    from compliant.dynamics import parameter_summary

    s = parameter_summary(robot)
    json.dumps(s)  # serialisable
    assert s["balancer"]["k_N_m"] == robot.balancer.params.k
    assert "[est]" in s["friction"]["source"] and len(s["links"]) == 6


def test_mujoco_tendon_between_the_anchors_reproduces_the_balancer(robot):
    # The MuJoCo plant's recipe: a spatial tendon between sites at the anchors, stiffness k,
    # springlength L0 - F0/k. Its passive joint force must be -tau_spr (the spring's own torque).
    mujoco = pytest.importorskip("mujoco")
    from compliant.robots.dh import dh_transform
    from compliant.spatial import rot_to_quat

    b = robot.balancer
    pA, pB = b.anchor_points(robot.dh[1])
    T = dh_transform(robot.dh[1], 0.0)  # frame 2 in frame 1 at q2 = 0; the world plays frame 1
    qw = rot_to_quat(T[:3, :3])
    fmt = lambda v: " ".join(f"{x:.17g}" for x in v)  # noqa: E731
    xml = f"""<mujoco><option gravity="0 0 0"/><worldbody><site name="A" pos="{fmt(pA)}"/>
      <body pos="{fmt(T[:3, 3])}" quat="{fmt(qw)}"><joint name="j2" type="hinge" axis="0 0 1"/>
      <geom type="sphere" size="0.01" mass="1"/><site name="B" pos="{fmt(pB)}"/></body></worldbody>
      <tendon><spatial stiffness="{b.params.k!r}" springlength="{max(b.params.free_length, 0.0)!r}">
      <site site="A"/><site site="B"/></spatial></tendon></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    for q2 in np.linspace(-2.3, 2.3, 9):
        d.qpos[0] = q2
        mujoco.mj_forward(m, d)
        assert d.ten_length[0] == pytest.approx(b.length(q2), rel=1e-12)
        assert d.qfrc_passive[0] == pytest.approx(-b.torque2(q2), rel=1e-9, abs=1e-9)


def test_joint_wise_residual_completes_per_joint_damping_and_dry_friction():
    rng = np.random.default_rng(9)
    p = NOMINAL_FRICTION
    coupled = FrictionModel(p)
    uncoupled = FrictionModel(FrictionParams(p.coulomb, p.static, p.stribeck_velocity, p.stribeck_exponent, p.viscous, 0.0))
    for _ in range(10):
        qd = rng.normal(0, 0.2, 6)
        joint_wise = p.viscous * qd + np.sign(qd) * p.coulomb
        np.testing.assert_allclose(joint_wise + coupled.joint_wise_residual(qd), coupled(qd), atol=1e-12)
        np.testing.assert_allclose(uncoupled.joint_wise_residual(qd), uncoupled.stribeck_excess(qd), atol=1e-12)
        assert np.abs(coupled.joint_wise_residual(qd) - coupled.stribeck_excess(qd))[4] > 1e-3  # coupling terms
