"""`viewer.scene.Replay`: a run's logged rows put back into its own MuJoCo cell, checked as physics.

The tip: after `apply(i)` the plant model's tip site must sit where the controller computed its tip
(`p`, from the same encoder angles on the nominal model with the spring length d_e(f)). They differ by
the plant's perturbation (`plant.perturb`: masses and centres of mass only, the kinematics are the
nominal ones) and by the controller's spring model against the slide joint set from it: measured
on task 2 seed 0 at 10 Hz, max 0.10 mm, median 0.02 mm (the encoders' quantization is in both). The
tolerance 0.3 mm is three times that; a row applied to the wrong arm, a spring left at rest under
30 N (its compression there is 2.8 mm) or a row off by one at 0.1 m/s (0.4 mm) would fail it.
The plate: the pad joints are solved so frame P equals the logged pose: equal to rounding.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from compliant.analysis.log import LOG_DIRNAME
from compliant.errors import ConfigError
from compliant.spatial.euler import rot_to_euler
from compliant.tasks.experiments import load_config
from compliant.tasks.runner import run_experiment
from compliant.viewer.scene import Replay

SHORT = ["identification.enabled=false", "circle.peak_speed_mps=0.1"]
TIP_TOL_M = 3e-4


@pytest.fixture(scope="module")
def task2_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("replay") / "task2"
    run_experiment(load_config("task2-parallel", overrides=SHORT, seed=0), d, progress=False, figures=False)
    return d


@pytest.fixture(scope="module")
def replay(task2_run):
    return Replay.from_run(task2_run)


def _logged(rp, i, name):
    part, j = rp._row(i)
    return part[name][j]


def test_apply_puts_the_tip_where_the_controller_had_it(replay):
    rp = replay
    rows = rp.rows(fps=10)
    err = []
    for i in rows:
        rp.apply(i)
        err.append(np.linalg.norm(rp.tip_position() - rp.signals(i)["p"]))
    assert max(err) < TIP_TOL_M
    # the check can fail: the neighbouring row's state at 0.1 m/s is further off than the tolerance in the circle
    circle = [i for i in rows if rp.signals(i)["phase"] == 3]
    assert circle
    moved = []
    for i in circle[:20]:
        rp.apply(i + 25)  # 0.1 s later
        moved.append(np.linalg.norm(rp.tip_position() - rp.signals(i)["p"]))
    assert min(moved) > TIP_TOL_M


def test_spring_compression_follows_the_logged_force(replay):
    rp = replay
    i = next(i for i in rp.rows(fps=10) if rp.signals(i)["phase"] == 3)
    rp.apply(i)
    pressed = rp.tip_position()
    assert np.linalg.norm(pressed - rp.signals(i)["p"]) < TIP_TOL_M
    rp.data.qpos[rp._spring] = 0.0  # the spring at rest: the tip 2.8 mm out
    mujoco.mj_kinematics(rp.model, rp.data)
    assert np.linalg.norm(rp.tip_position() - rp.signals(i)["p"]) > 2e-3


def test_apply_puts_the_plate_at_its_logged_pose(replay):
    rp = replay
    rows = rp.rows(t_from=rp.t[-1] - 3.0, fps=5)  # task 2: robot 2 swings the plate in the circle
    eul = []
    for i in rows:
        rp.apply(i)
        X = rp.plate_pose()
        np.testing.assert_allclose(X[:3, 3], _logged(rp, i, "plate_p"), atol=1e-9)
        np.testing.assert_allclose(rot_to_euler(X[:3, :3], "XYZ"), _logged(rp, i, "plate_euler"), atol=1e-9)
        eul.append(_logged(rp, i, "plate_euler"))
    assert np.ptp(np.array(eul), axis=0).max() > 1e-3  # the plate did move over these rows


def test_rows_at_a_rate_and_bad_ranges(replay):
    rp = replay
    r = rp.rows(t_from=1.0, t_to=2.0, fps=10)
    assert len(r) == 11
    np.testing.assert_allclose(rp.t[r], np.linspace(1.0, 2.0, 11), atol=0.0021)
    assert len(rp.rows()) == len(rp.t)
    for kw, word in ((dict(t_from=-1.0), "--from -1"), (dict(t_to=1e4), "--to 10000"),
                     (dict(t_from=3.0, t_to=2.0), "before"), (dict(fps=0), "--fps 0"), (dict(t_from="x"), "'x'")):
        with pytest.raises(ConfigError, match=word):
            rp.rows(**kw)


def test_signals_of_a_row(replay):
    s = replay.signals(len(replay.t) // 2)
    assert set(s) >= {"t", "phase", "phase_name", "f_e", "e_pos", "e_f"}
    assert s["f_e"].shape == (6,) and isinstance(s["phase_name"], str)
    assert "task2-parallel" in replay.label and "seed 0" in replay.label


def test_a_run_without_a_log_or_with_another_log_is_refused(task2_run, tmp_path):
    with pytest.raises(ConfigError, match="not a run directory"):
        Replay.from_run(tmp_path)
    d = tmp_path / "nolog"
    d.mkdir()
    (d / "config.toml").write_text((task2_run / "config.toml").read_text())
    with pytest.raises(ConfigError, match="has no log"):
        Replay.from_run(d)
    # a log whose schema is not this version's (robot 2's columns missing)
    from compliant.analysis.log import LogWriter
    with LogWriter(d / LOG_DIRNAME, {"t": "float64", "phase": "int8", "q": 6}) as w:
        w.append({"t": 0.0, "phase": 0, "q": np.zeros(6)})
    with pytest.raises(ConfigError, match="not a log of this version.*'q2'"):
        Replay.from_run(d)


def test_a_row_without_q2_shows_robot_2_at_its_home(replay):
    """A log whose q2 is NaN (a plant that did not report robot 2) draws robot 2 where the cell starts
    it, holding the work-piece at its grasp, not stretched out at zero angles."""
    from compliant.tasks.setup import build_cell

    home = build_cell(replay.cfg, int(replay.cfg["seed"])).home_q2
    assert np.linalg.norm(home) > 0.1  # the home is not the zero pose the model's qpos0 holds
    part, j = replay._row(len(replay.t) // 2)
    row = {k: part[k][j] for k in ("q", "q2", "plate_p", "plate_euler", "f_e")}
    replay.apply_row(dict(row, q2=np.full(replay.n2, np.nan), plate_p=np.full(3, np.nan)))
    np.testing.assert_array_equal(replay.data.qpos[replay._q2], home)
