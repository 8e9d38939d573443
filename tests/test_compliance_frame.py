"""`compliance.frame` in a run: the sources it builds, what it refuses, what it logs and measures (tasks.compliance_frame)."""

import numpy as np
import pytest

from compliant.analysis.log import EXPERIMENT_COLUMNS, FRAME_COLUMNS, experiment_columns
from compliant.analysis.metrics import compute_metrics
from compliant.app.cli import main
from compliant.errors import ConfigError
from compliant.model import rx160l
from compliant.sim.geometry import CellGeometry, home_q2
from compliant.spatial import rot_to_euler, rotx
from compliant.tasks import compliance_frame
from compliant.tasks.experiments import load_config
from compliant.tasks.phases import Phase, TaskReference


@pytest.mark.parametrize("name, kind", [("task2-hybrid-follow", "work-piece"), ("task2-parallel-follow", "work-piece"),
                                        ("task2-hybrid-estimated", "estimated"), ("task2-parallel-estimated", "estimated")])
def test_the_following_experiments_are_their_thesis_run_with_the_frame(name, kind):
    cfg, base = load_config(name), load_config(name.rsplit("-", 1)[0])
    assert cfg["compliance.frame"] == kind and base["compliance.frame"] == "fixed"
    assert {k for k in cfg if cfg[k] != base[k]} == {"experiment.name", "experiment.description", "compliance.frame"}


def test_a_frame_the_cell_cannot_serve_is_refused_in_one_line(capsys, tmp_path):
    with pytest.raises(ConfigError, match=r"compliance.frame = 'work-piece' cannot be served here: no robot 2"):
        load_config("ur5-cylinder-line", overrides=["compliance.frame=work-piece"])
    out = tmp_path / "run"
    code = main(["run", "ur5-cylinder-line", "--out", str(out), "--set", "compliance.frame=work-piece"])
    err = capsys.readouterr().err
    assert code == 2 and not out.exists() and err.count("\n") == 1 and "Traceback" not in err
    with pytest.raises(ConfigError, match="scenario cells turn C with their path's surface frame"):
        load_config("ur5-ur10-plate-swing", overrides=["compliance.frame=estimated"])
    with pytest.raises(ConfigError, match="compliance.frame"):
        load_config("task2-hybrid", overrides=["compliance.frame=plate"])


def test_an_estimate_bandwidth_too_high_for_the_control_period_is_refused_before_anything_is_written(capsys, tmp_path):
    out = tmp_path / "run"
    code = main(["run", "task2-hybrid-estimated", "--quiet", "--out", str(out), "--set", "control.period_s=0.008",
                 "--set", "compliance.estimate_bandwidth_hz=15"])
    err = capsys.readouterr().err
    assert code == 2 and not out.exists() and err.count("\n") == 1 and "Traceback" not in err
    assert "compliance.estimate_bandwidth_hz = 15" in err and "control.period_s = 0.008" in err
    load_config("task2-hybrid-estimated", overrides=["compliance.estimate_bandwidth_hz=15"])  # at 4 ms: up to 25 Hz


def test_the_work_piece_frame_is_robot_2s_kinematics_and_the_grasp_with_its_latency():
    geom = CellGeometry(incline_deg=0.0)
    cfg = load_config("task2-hybrid-follow", overrides=["compliance.share_latency_samples=3"])
    r2 = rx160l()
    follow = compliance_frame.build(cfg, r2, geom)
    swings = (0.0, 0.01, 0.02, 0.03)
    for k, s in enumerate(swings):
        m2 = type("M", (), {"q": home_q2(geom, r2, s), "qd": np.zeros(6)})()
        follow.update(Phase.CIRCLE if k else Phase.SWITCH, m2)
        X = geom.X_WP(swings[max(k - 2, 0)])  # 3 cycles late: the state pushed two updates before this one
        assert np.allclose(follow.F.R, X[:3, :3], atol=1e-9) and np.allclose(follow.F.p, X[:3, 3], atol=1e-9)


def test_the_follower_turns_the_references_with_the_frame():
    cfg = load_config("task2-hybrid-estimated")
    follow = compliance_frame.build(cfg, None, None)
    z = np.zeros(3)
    f = np.zeros(6)
    f[1] = 30.0
    tr = TaskReference(np.array([1.3, 0.6, 1.0]), z, z, np.eye(3), f, f.copy(), Phase.SWITCH, center=np.array([1.25, 0.6, 1.0]))
    follow.update(Phase.APPROACH, f_e=f[:3], p_tip=tr.p, v_tip=z)
    assert follow.apply(tr) is tr  # before the switch: untouched
    follow.update(Phase.SWITCH, f_e=f[:3], p_tip=tr.p, v_tip=z)
    n = rotx(np.radians(4.0))[:, 1]
    for _ in range(2000):
        follow.update(Phase.CIRCLE, f_e=30.0 * n, p_tip=tr.p, v_tip=z)
    out = follow.apply(tr)
    assert np.allclose(out.R_WC[:, 1], n, atol=1e-6)
    assert np.allclose(out.f_d[:3], 30.0 * n, atol=1e-4) and np.allclose(out.f_task[:3], 30.0 * n, atol=1e-4)
    assert np.allclose(out.R, out.R_WC, atol=1e-9)  # the orientation reference turned with C
    assert out.w_C is not None and out.wd_C is not None
    assert np.linalg.norm(out.center - tr.p) == pytest.approx(0.05)  # the circle turned about the contact point
    # the estimate holds below the force threshold, and says so
    follow.update(Phase.CIRCLE, f_e=np.array([0.0, 1.0, 0.0]), p_tip=tr.p, v_tip=z)
    assert follow.held and np.allclose(follow.apply(tr).R_WC, out.R_WC)


def test_frame_columns_only_with_a_moving_frame():
    assert experiment_columns(6, 6) == EXPERIMENT_COLUMNS
    assert experiment_columns(6, 6, frame=True) == EXPERIMENT_COLUMNS + FRAME_COLUMNS


def _log(tilt_deg, frame):
    N = 200
    th = np.radians(tilt_deg)
    t = np.arange(N) * 0.004
    n = rotx(th)[:, 1]  # the plate's inward normal y_P
    f_true = np.zeros((N, 6))
    f_true[:, :3] = 31.0 * n + [0.4, 0.0, 0.0]  # 31 N along the normal, 0.4 N friction along x
    f_ref = np.zeros((N, 6))
    f_ref[:, 1] = 30.0
    log = {"t": t, "phase": np.full(N, 3), "e_pos": np.zeros(N), "e_f": np.zeros(N), "p": np.zeros((N, 3)),
           "euler_ref": np.zeros((N, 3)), "euler": np.zeros((N, 3)), "f_true": f_true, "f_ref": f_ref,
           "plate_euler": np.tile(rot_to_euler(rotx(th), "XYZ"), (N, 1))}
    if frame:
        log["frame_euler"] = log["plate_euler"].copy()
    return log


def test_normal_force_error_and_tangential_leak_from_the_plants_truth():
    m = compute_metrics(_log(5.0, frame=False), settle_s=0.0, plate_normal=True)
    assert m["normal_force_error_n"]["mean"] == pytest.approx(1.0)  # 31 N along the true normal, 30 N asked
    leak = np.hypot(0.4, 31.0 * np.sin(np.radians(5.0)))  # friction and the tilt's share on x_W, z_W
    assert m["tangential_leak_n"]["max"] == pytest.approx(leak)
    log = _log(5.0, frame=True)
    log["frame_held"] = (np.arange(200) >= 150).astype(np.int8)  # the estimate held for the last 50 cycles
    m = compute_metrics(log, settle_s=0.0, plate_normal=True, estimated_frame=True)
    assert m["tangential_leak_n"]["max"] == pytest.approx(0.4)  # C on the plate: friction only
    assert m["frame_held_s"] == pytest.approx(50 * 0.004)
    log["frame_held"][:] = 0  # a work-piece frame logs frame_held too, always 0: no frame_held_s for it
    assert "frame_held_s" not in compute_metrics(log, settle_s=0.0, plate_normal=True)
    assert "frame_held_s" not in compute_metrics(_log(5.0, frame=False), settle_s=0.0)
    m = compute_metrics(_log(5.0, frame=False), settle_s=0.0, normal_axis=[0.0, 1.0, 0.0])
    assert m["normal_force_error_n"] is None and m["tangential_leak_n"] is None  # a scenario path: C not logged
