"""Robot models: DH table, base placement, tools, URDF equivalence (thesis 2.1.4, 2.2.1)."""

import numpy as np
import pytest

from compliant.errors import ConfigError, ShapeError
from compliant.robots import Robot, dh_fkine, rx160, rx160l, spring_force, spring_length
from compliant.robots.urdf import rx160_urdf

RNG = np.random.default_rng(7)


def random_q(robot, k):
    lo, hi = robot.limits.lower, robot.limits.upper
    return RNG.uniform(lo, hi, size=(k, robot.n))


def test_q0_places_frame6_at_thesis_position():
    r = rx160()
    np.testing.assert_allclose(r.fkine(np.zeros(6), "flange")[:3, 3], [0.15, 0.0, 2.11], atol=1e-12)
    # tool along flange z: free length 0.216 m
    np.testing.assert_allclose(r.fkine(np.zeros(6), "tip")[:3, 3], [0.15, 0.0, 2.326], atol=1e-12)


def test_rx160l_base_and_forearm():
    r2 = rx160l()
    np.testing.assert_allclose(r2.fkine(np.zeros(6), "flange")[:3, 3], [2.43 + 0.15, -0.28, 2.41], atol=1e-12)
    np.testing.assert_allclose(r2.fkine(np.zeros(6), "tip")[:3, 3], [2.58, -0.28, 2.41 + 0.195], atol=1e-12)


@pytest.mark.parametrize("make", [rx160, rx160l])
def test_fk_matches_independent_dh_product(make):
    r = make()
    for q in random_q(r, 50):
        T_dh = dh_fkine(r.dh, q, r.X_WB)
        for i in range(6):
            np.testing.assert_allclose(r.fkine(q, f"link{i + 1}"), T_dh[i], atol=1e-12)


@pytest.mark.parametrize("kind", ["rx160", "rx160l"])
def test_urdf_build_equals_dh_build(tmp_path, kind):
    """The CAD inertials converted to DH frames give the same dynamics as the URDF frames."""
    path = tmp_path / f"{kind}.urdf"
    path.write_text(rx160_urdf(kind))
    u = Robot.from_urdf(str(path))
    make = rx160 if kind == "rx160" else rx160l
    r = make(tool=None, X_WB=np.eye(4), armature=np.zeros(6))
    for q in random_q(r, 20):
        qd = RNG.normal(size=6)
        np.testing.assert_allclose(r.inertia(q), u.inertia(q), atol=1e-10)
        np.testing.assert_allclose(r.nle(q, qd), u.nle(q, qd), atol=1e-9)
        np.testing.assert_allclose(r.fkine(q, "flange"), u.fkine(q, "flange"), atol=1e-12)


def test_spring_tool_length_corrected_eq_2_27():
    # thesis-errata.md: corrected values
    assert spring_length(0.0) == pytest.approx(0.216)
    assert spring_length(-5.0) == pytest.approx(0.216)
    assert spring_length(30.0) == pytest.approx(0.2135, abs=1e-4)
    assert spring_length(60.0) == pytest.approx(0.2054, abs=1e-4)
    assert spring_length(90.0) == pytest.approx(0.1972, abs=1e-4)
    assert spring_length(110.0) == pytest.approx(0.1941, abs=1e-4)
    assert spring_length(500.0) == pytest.approx(spring_length(110.0))
    fs = np.linspace(0.0, 107.0, 500)
    assert np.all(np.diff([spring_length(f) for f in fs]) < 0), "d_e must decrease up to the clamp"
    for f in (5.0, 30.0, 77.0):
        assert spring_force(0.216 - spring_length(f)) == pytest.approx(f, abs=1e-6)


def test_tip_follows_tool_force():
    r = rx160()
    q = np.array([0.3, -0.2, 1.2, 0.1, 0.4, -0.3])
    p_free = r.fkine(q)[:3, 3]
    r.set_tool_force(30.0)
    p30 = r.fkine(q)[:3, 3]
    z = r.fkine(q, "flange")[:3, 2]
    np.testing.assert_allclose(p_free - p30, (0.216 - spring_length(30.0)) * z, atol=1e-12)


def test_sensor_frame_mount_angle():
    r = rx160(sensor_mount_deg=30.0)
    q = np.zeros(6)
    R_FS = np.linalg.inv(r.fkine(q, "flange")) @ r.fkine(q, "sensor")
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    np.testing.assert_allclose(R_FS[:3, :3], [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-12)
    assert R_FS[2, 3] == pytest.approx(0.0333)


def test_bad_input_messages():
    r = rx160()
    with pytest.raises(ShapeError, match=r"shape \(6,\)"):
        r.fkine(np.zeros(5))
    with pytest.raises(ShapeError, match="finite"):
        r.fkine([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ConfigError, match="valid frames"):
        r.fkine(np.zeros(6), "elbow")
    with pytest.raises(ConfigError, match="cannot read URDF"):
        Robot.from_urdf("/nonexistent.urdf")
