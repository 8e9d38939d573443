"""A URDF arm is parsed once per process (model.sources' cache); every Robot handed out is its own."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from compliant.model import perturbed, robot_from_source, robot_from_urdf, sources
from compliant.model.urdf import rx160_urdf
from compliant.tasks import setup
from compliant.tasks.experiments import load_config
from example_robots import needs_example_robots


@pytest.fixture
def parses(monkeypatch):
    """The URDF parses from here on (the cache emptied first)."""
    monkeypatch.setattr(sources, "_PARSED", {}, raising=False)
    calls = []
    real = pin.buildModelFromUrdf
    monkeypatch.setattr(pin, "buildModelFromUrdf", lambda path, *a: calls.append(str(path)) or real(path, *a))
    return calls


@needs_example_robots
def test_a_scenario_run_parses_its_urdf_once(parses, monkeypatch):
    monkeypatch.setattr(setup, "_HOMES", {})
    cfg = load_config("ur5-cylinder-line")
    cfg["seed"] = 0
    # what `compliant run` sets up before the first period: the pre-flight, then the run's cell and controllers
    setup.check_scenario(cfg)
    setup.build_cell(cfg, 0)
    setup.controller_robots(cfg)
    assert len(parses) == 1 and parses[0].endswith("ur5_robot.urdf")


def test_robots_from_one_parse_share_nothing_they_write(parses, tmp_path):
    path = tmp_path / "rx160.urdf"
    path.write_text(rx160_urdf("rx160"))
    a, b = (robot_from_urdf(path, "base_link", "link_6") for _ in range(2))
    assert len(parses) == 1
    assert a.model is not b.model and a.data is not b.data
    q = np.array([0.1, -0.4, 1.2, 0.3, 0.7, -0.5])
    M, X = b.inertia(q), b.fkine(q)
    a.add_payload(5.0, [0.0, 0.0, 0.1], 0.01 * np.eye(3))
    a.set_tool_length(0.3)
    a.model.jointPlacements[2] = pin.SE3(np.eye(3), np.array([1.0, 2.0, 3.0]))
    assert not np.allclose(a.inertia(q), M)
    assert np.array_equal(b.inertia(q), M) and np.array_equal(b.fkine(q), X)
    c = robot_from_urdf(path, "base_link", "link_6")  # a third one, after the first was changed
    assert len(parses) == 1 and np.array_equal(c.inertia(q), M) and np.array_equal(c.fkine(q), X)
    p = perturbed(c, mass_spread=0.2, seed=1)  # the plant's copy: its own masses, the nominal's untouched
    assert not np.allclose(p.inertia(q), M) and np.array_equal(c.inertia(q), M)
    # another base pose: the same parse, the arm placed elsewhere
    X_WB = np.eye(4)
    X_WB[:3, 3] = [1.0, 0.0, 0.0]
    d = robot_from_urdf(path, "base_link", "link_6", X_WB=X_WB)
    assert len(parses) == 1 and np.allclose(d.fkine(q)[:3, 3], X[:3, 3] + [1.0, 0.0, 0.0])


def test_an_edited_file_is_parsed_again(parses, tmp_path):
    path = tmp_path / "rx160.urdf"
    path.write_text(rx160_urdf("rx160"))
    L0 = robot_from_urdf(path, "base_link", "link_6").fkine(np.zeros(6))[2, 3]
    path.write_text(rx160_urdf("rx160").replace('xyz="0 0 0.55"', 'xyz="0 0 0.65"'))
    L1 = robot_from_urdf(path, "base_link", "link_6").fkine(np.zeros(6))[2, 3]
    assert len(parses) == 2 and L1 == pytest.approx(L0 + 0.1)


@needs_example_robots
def test_shared_visuals_are_read_only(parses):
    a, b = robot_from_source("ur5"), robot_from_source("ur5")
    assert len(parses) == 1 and a.visuals and a.visuals[0][1] is b.visuals[0][1]  # shared: so never written
    with pytest.raises(ValueError):
        a.visuals[0][1][0, 3] = 1.0
