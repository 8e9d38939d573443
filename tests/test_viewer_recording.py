"""`compliant view RUN --save FILE` and `compliant run ... --view`: Rerun recordings read back with Rerun's reader.

One short task-1 run (the circle at 0.1 m/s, no identification), streamed while it runs (`--view`
on a machine without a display: into RUN/view.rrd), then replayed over a window (`view --save`).
Both files are opened with `rerun.chunk.RrdReader`: the entities are there, the time range is the
window asked for, and a body's transform at a time is MuJoCo's pose of that body after
`Replay.apply` of that row (float32 in the file: 1e-5 m, 1e-5 on the quaternion).
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from compliant.analysis.log import LogWriter  # noqa: E402
from compliant.app import cli, view_command  # noqa: E402
from compliant.viewer import recording  # noqa: E402
from compliant.viewer.recording import body_entities, geom_archetype  # noqa: E402
from compliant.viewer.scene import Replay  # noqa: E402

SHORT = ["--set", "identification.enabled=false", "--set", "circle.peak_speed_mps=0.1"]
T_FROM, T_TO, FPS = 2.0, 5.0, 20.0


def _main(argv) -> int:
    """cli.main's status, also for argparse's own errors (which exit)."""
    try:
        return cli.main(argv)
    except SystemExit as e:
        return e.code


def _read(path):
    """entity path -> {"times": (n,) s, column -> list of values} over every chunk of the file (time order)."""
    out: dict = {}
    for c in RrdReader(str(path)).stream().to_chunks():
        b = c.to_record_batch()
        e = out.setdefault(c.entity_path, {"times": [], "static": c.is_static})
        if "time" in b.schema.names:
            e["times"] += [v * 1e-9 for v in b.column("time").cast("int64").to_pylist()]
        for name in b.schema.names:
            if ":" in name:
                e.setdefault(name, []).extend(b.column(name).to_pylist())
    for e in out.values():
        order = np.argsort(e["times"], kind="stable") if e["times"] else []
        for k, v in e.items():
            if isinstance(v, list) and len(v) == len(order) and len(order):
                e[k] = [v[i] for i in order]
        e["times"] = np.array(e["times"])
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("view") / "task1"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(view_command, "has_display", lambda: False)
        rc = cli.main(["run", "task1-parallel", *SHORT, "--out", str(d), "--view", "--quiet"])
    assert rc == 0
    return d


@pytest.fixture(scope="module")
def saved(run_dir):
    f = run_dir.parent / "window.rrd"
    rc = cli.main(["view", str(run_dir), "--save", str(f), "--from", str(T_FROM), "--to", str(T_TO), "--fps", str(FPS)])
    assert rc == 0
    return f, _read(f)


@pytest.fixture(scope="module")
def replay(run_dir):
    return Replay.from_run(run_dir)


def _pose_check(rp, ents, times, body="r1/link3"):
    """Each frame's transform of `body` equals the body's pose after `apply` of its row."""
    e = ents[f"/world/cell/{body}"]
    assert len(e["times"]) == len(times)
    b = rp.model.body(body).id
    for k in np.linspace(0, len(times) - 1, 5).astype(int):
        i = int(np.argmin(np.abs(rp.t - e["times"][k])))
        assert abs(rp.t[i] - e["times"][k]) < 1e-6
        rp.apply(i)
        np.testing.assert_allclose(e["Transform3D:translation"][k][0], rp.data.xpos[b], atol=1e-5)
        w, x, y, z = rp.data.xquat[b]
        np.testing.assert_allclose(e["Transform3D:quaternion"][k][0], [x, y, z, w], atol=1e-5)


def test_saved_recording_holds_the_cell_paths_force_and_signals(saved, replay):
    _, ents = saved
    bodies = ["/" + p for p in body_entities(replay.model)[1:]]
    for p in bodies + ["/world/cell/r1/plunger/geom0", "/world/cell/plate/geom0", "/world/f_e", "/world/C",
                       "/signals/force_n", "/signals/e_pos_mm", "/signals/e_f_n", "/signals/e_rot_deg",
                       "/signals/phase", "/events/phase"]:
        assert p in ents, p
    assert any(p.startswith("/world/paths/tip/") for p in ents)
    assert any(p.startswith("/world/paths/ref/") for p in ents)
    assert ents["/world/cell/plate/geom0"]["static"]
    assert "Boxes3D:half_sizes" in ents["/world/cell/plate/geom0"]  # the plate is a box in the model
    # the force arrow is f_e at the tip, 1 cm per newton: about 30 N along y in the circle
    vec = np.array([v[0] for v in ents["/world/f_e"]["Arrows3D:vectors"]])
    assert np.max(vec[:, 1]) / recording.FORCE_SCALE_M_PER_N == pytest.approx(30.0, abs=6.0)


def test_saved_recording_has_one_recording_and_the_layout(saved, run_dir):
    for f in (saved[0], run_dir / view_command.VIEW_FILE):
        reader = RrdReader(str(f))
        assert len(reader.recordings()) == 1
        assert len(reader.blueprints()) == 1  # 3D cell beside the signals (recording.blueprint)


def test_saved_recording_spans_the_window(saved, replay):
    _, ents = saved
    rows = np.unique(replay.rows(T_FROM, T_TO, FPS))
    for p in ("/world/cell/r1/link3", "/signals/force_n", "/world/f_e"):
        t = ents[p]["times"]
        assert t[0] == pytest.approx(replay.t[rows[0]], abs=1e-6)
        assert t[-1] == pytest.approx(replay.t[rows[-1]], abs=1e-6)
        assert len(t) == len(rows)
    assert T_FROM - 0.01 <= ents["/world/cell/r1/link3"]["times"][0] < T_FROM + 0.01


def test_saved_body_transforms_are_mujocos_poses(saved, replay):
    _, ents = saved
    times = ents["/world/cell/r1/link3"]["times"]
    _pose_check(replay, ents, times, "r1/link3")
    _pose_check(replay, ents, times, "plate")


def test_streamed_recording_is_the_same_cell_as_it_ran(run_dir, replay):
    f = run_dir / view_command.VIEW_FILE
    assert f.is_file()
    ents = _read(f)
    t = ents["/world/cell/r1/plunger"]["times"]
    assert t[0] == pytest.approx(0.0, abs=1e-9)  # from the first logged row
    assert t[-1] == pytest.approx(replay.t[-1], abs=0.2)  # to the end (every 50th row of 250 Hz)
    assert np.allclose(np.diff(t), 50 * 0.004, atol=1e-6)
    _pose_check(replay, ents, t, "r1/plunger")  # live pose (last_row + apply_row) = replay of the log
    _pose_check(replay, ents, t, "r2/link6")


def test_view_without_display_and_save_says_so(run_dir, monkeypatch, capsys):
    monkeypatch.setattr(view_command, "has_display", lambda: False)
    assert cli.main(["view", str(run_dir)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no display" in err and "--save" in err


@pytest.mark.parametrize("args, says", [
    (["--save", "{d}/x.txt"], ".rrd"),
    (["--save", "{d}/no/such/x.rrd"], "does not exist"),
    (["--save", "{d}/x.rrd", "--from", "50"], "outside the log's time range"),
    (["--save", "{d}/x.rrd", "--from", "4", "--to", "3"], "must be before"),
    (["--save", "{d}/x.rrd", "--fps", "0"], "invalid"),
    (["--save", "{d}/log/x.rrd"], "inside the run's log folder"),  # {d} is the run's own folder here
])
def test_view_bad_input_exits_2_and_writes_nothing(run_dir, tmp_path, capsys, args, says):
    d = run_dir if "{d}/log/" in args[1] else tmp_path
    before = sorted(p.relative_to(d) for p in d.rglob("*"))
    argv = ["view", str(run_dir)] + [a.format(d=d) for a in args]
    assert _main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err
    assert sorted(p.relative_to(d) for p in d.rglob("*")) == before


def test_view_of_a_folder_without_a_log_says_so(tmp_path, capsys):
    (tmp_path / "config.toml").write_text("")
    assert cli.main(["view", str(tmp_path), "--save", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "has no log" in err
    assert not (tmp_path / "x.rrd").exists()


def test_missing_rerun_is_one_line_naming_the_extra(run_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    assert cli.main(["view", str(run_dir), "--save", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'compliant[view]'" in err
    out = tmp_path / "run"
    assert cli.main(["run", "task1-parallel", *SHORT, "--out", str(out), "--view", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'compliant[view]'" in err
    assert not out.exists() and not (tmp_path / "x.rrd").exists()


def test_run_view_refuses_a_networked_plant(tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli.main(["run", "task1-parallel", *SHORT, "--out", str(out), "--view", "--quiet",
                   "--fault", "ft-nan@1s"])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--view" in err
    assert not out.exists()


@pytest.mark.parametrize("background", [False, True])
def test_last_row_is_the_row_just_appended(tmp_path, background):
    with LogWriter(tmp_path / "log", {"t": "float64", "x": 3}, flush_every=3, background=background) as w:
        assert w.last_row() is None
        for k in range(8):  # across flushes (rows 3 and 6 start new parts)
            w.append({"t": 0.1 * k, "x": [k, 2 * k, 3 * k]})
            r = w.last_row()
            assert r["t"] == pytest.approx(0.1 * k)
            assert list(r["x"]) == [k, 2 * k, 3 * k]


def test_every_geom_type_becomes_a_rerun_shape():
    xml = """<mujoco><asset><mesh name="tet" vertex="0 0 0 1 0 0 0 1 0 0 0 1"/></asset><worldbody>
      <geom type="plane" size="1 1 0.1"/><body name="b"><geom type="box" size="0.1 0.2 0.3" rgba="1 0 0 1"/>
      <geom type="sphere" size="0.1"/><geom type="capsule" size="0.05 0.2"/><geom type="cylinder" size="0.05 0.2"/>
      <geom type="ellipsoid" size="0.1 0.2 0.3"/><geom type="mesh" mesh="tet"/></body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    kinds = [type(geom_archetype(rr, m, g)).__name__ for g in range(m.ngeom)]
    assert kinds == ["Boxes3D", "Boxes3D", "Ellipsoids3D", "Capsules3D", "Cylinders3D", "Ellipsoids3D", "Mesh3D"]
    cap = geom_archetype(rr, m, 3)  # MuJoCo's capsule is centred: Rerun's starts at the origin, so it is moved
    assert cap.translations.as_arrow_array().to_pylist()[0] == pytest.approx([0, 0, -0.2])
    assert cap.lengths.as_arrow_array().to_pylist()[0] == pytest.approx(0.4)
    mesh = geom_archetype(rr, m, 6)
    assert len(mesh.triangle_indices.as_arrow_array()) == m.mesh_facenum[0]
    assert geom_archetype(rr, m, 1).colors.as_arrow_array().to_pylist()[0] == 0xFF0000FF



def test_bench_viewer_section_ratios_per_round_and_target(monkeypatch):
    from compliant.bench import report
    from compliant.bench import viewer as bvw

    floor = iter([100.0, 200.0, 100.0])
    view = iter([105.0, 230.0, 101.0])

    def fake(us):
        return {"wall_us_per_cycle": us, "cycles": 10, "sim_time_s": 0.04, "completed": True, "frames": 2,
                "recording_mb": 0.1, "close_s": 0.01, "hook_us_per_cycle": 2.0, "cpu_time_s": us / 100}

    monkeypatch.setattr(bvw, "run_once", lambda name, over: fake(next(floor)))
    monkeypatch.setattr(bvw, "_streamed", lambda over: fake(next(view)))
    sec = bvw.run(rounds=3)
    assert sec["x_floor_rounds"] == pytest.approx([1.05, 1.15, 1.01])
    assert sec["x_floor"] == pytest.approx(1.05)  # the median of the per-round ratios
    assert sec["x_floor_best"] == pytest.approx(1.01)
    assert sec["x_cpu"] == pytest.approx(1.05)
    (t,) = report.targets({"sections": {"viewer": sec}})
    assert t["passed"] and t["limit"] == 1.10
    assert "x floor 1.050" in "\n".join(report._viewer_section(sec))
    from compliant import bench
    from compliant.bench.markdown import to_markdown

    floor, view = iter([100.0]), iter([105.0])
    res = bench.run(quick=True, sections=("viewer",))  # the section in the bench's result, table and Markdown
    assert not res["errors"]
    assert "x floor 1.050" in report.format_report(res) and "x floor 1.050" in to_markdown(res)
    assert [t["subject"] for t in res["targets"]] == ["task1-parallel --view"]
    monkeypatch.setattr(bvw, "_rerun_installed", lambda: False)
    assert bvw.run(rounds=1)["skipped"]
    assert report.targets({"sections": {"viewer": bvw.run(rounds=1)}}) == []


def test_a_logged_compliance_frame_turns_C_and_the_force_axis(replay, tmp_path):
    from compliant.spatial import euler_to_rot

    f = tmp_path / "frame.rrd"
    rec = rr.RecordingStream("compliant-test")
    rec.save(f)
    R = recording.Recorder(rec, replay.model)
    eul = np.array([0.3, -0.2, 0.1])
    row = {"t": 1.0, "phase": 3, "p": np.array([1.0, 2.0, 0.5]), "p_ref": np.array([1.0, 2.0, 0.5]),
           "euler": np.zeros(3), "euler_ref": np.zeros(3), "f_e": np.array([1.0, 30.0, -2.0, 0, 0, 0]),
           "f_ref": np.array([0.0, 30.0, 0.0, 0, 0, 0]), "e_pos": 0.0, "e_f": 0.0, "frame_euler": eul}
    R.add(row, replay.data)
    # no frame logged: C with W's axes, the force along the reference's direction (here z)
    R.add(dict(row, t=1.1, frame_euler=np.full(3, np.nan), f_ref=np.array([0.0, 0.0, 30.0, 0, 0, 0])), replay.data)
    R.close()
    rec.disconnect()
    ents = _read(f)
    R_WC = euler_to_rot(eul, "XYZ")
    def mat(k):  # given row by row, Rerun stores a 3x3 matrix column-major
        return np.reshape(ents["/world/C"]["Transform3D:mat3x3"][k][0], (3, 3)).T

    np.testing.assert_allclose(mat(0), R_WC, atol=1e-6)
    np.testing.assert_allclose(mat(1), np.eye(3), atol=1e-6)
    force = ents["/signals/force_n"]["Scalars:scalars"]
    assert force[0][0] == pytest.approx(R_WC[:, 1] @ row["f_e"][:3], rel=1e-9)
    assert force[0][1] == pytest.approx(R_WC[:, 1] @ row["f_ref"][:3], rel=1e-9)
    assert force[1] == pytest.approx([-2.0, 30.0])


def test_a_urdf_arms_meshes_become_mesh3d(tmp_path):
    from compliant.bench.cell import erd_robots_dir
    from compliant.tasks.experiments import load_config

    if erd_robots_dir() is None:
        pytest.skip("example-robot-data not installed")
    rp = Replay.from_config(load_config("ur5-cylinder-line"))
    n_mesh = int(np.sum(rp.model.geom_type == mujoco.mjtGeom.mjGEOM_MESH))
    assert n_mesh > 0
    f = tmp_path / "ur5.rrd"
    rec = rr.RecordingStream("compliant-test")
    rec.save(f)
    recording.Recorder(rec, rp.model).static()
    rec.disconnect()
    ents = _read(f)
    meshes = [p for p, e in ents.items() if "Mesh3D:vertex_positions" in e]
    assert len(meshes) == n_mesh


def test_view_with_a_display_streams_to_the_spawned_viewer(run_dir, tmp_path, monkeypatch, capsys):
    got = tmp_path / "viewer.rrd"  # the viewer stands in as a file: what it would have been sent
    monkeypatch.setattr(view_command, "has_display", lambda: True)
    monkeypatch.setattr(view_command, "spawn", lambda rec, rr: rec.save(got))
    assert cli.main(["view", str(run_dir), "--from", "1", "--to", "2", "--fps", "10"]) == 0
    assert "to the viewer" in capsys.readouterr().out
    assert len(_read(got)["/world/cell/r1/link1"]["times"]) == 11


def test_the_viewer_is_started_on_loopback_and_one_that_cannot_start_is_one_line(monkeypatch):
    import rerun._spawn  # noqa: PLC0415

    started, connected = [], []

    class Stream:
        def connect_grpc(self, url, default_blueprint=None):
            connected.append(url)

    monkeypatch.setattr(rerun._spawn, "_spawn_viewer", lambda **kw: started.append(kw))
    recording.spawn(Stream(), rr, port=9999)
    assert started == [{"port": 9999, "extra_args": ["--bind", "127.0.0.1"]}]  # never every interface
    assert connected == ["rerun+http://127.0.0.1:9999/proxy"]

    def cannot(**kw):
        raise RuntimeError("rerun executable not found\non PATH")

    monkeypatch.setattr(rerun._spawn, "_spawn_viewer", cannot)
    with pytest.raises(recording.ConfigError, match="could not be started.*--save") as e:
        recording.spawn(Stream(), rr)
    assert "\n" not in str(e.value)


def test_a_stream_that_fails_mid_run_does_not_stop_the_run(tmp_path, monkeypatch, capsys):
    """The stream is a spectator: a failure in it (here the 5th frame's buffering, at t = 4 x 50 cycles) ends the stream with
    one line, and the run finishes as without --view (completed, metrics and figures written)."""
    monkeypatch.setattr(view_command, "has_display", lambda: False)
    add, calls = recording.Recorder.add, []

    def broken(self, row, data):
        calls.append(row["t"])
        if len(calls) == 5:
            raise RuntimeError("the stream broke\nmid-run")
        return add(self, row, data)

    monkeypatch.setattr(recording.Recorder, "add", broken)
    out = tmp_path / "run"
    assert cli.main(["run", "task1-parallel", *SHORT, "--out", str(out), "--view", "--quiet"]) == 0
    assert len(calls) == 5  # nothing more was tried after the failure
    said = capsys.readouterr().out
    assert "the stream stopped at t = 0.800 s (RuntimeError: the stream broke mid-run)" in said
    import json
    assert json.loads((out / "metrics.json").read_text())["completed"]
    assert (out / "overview.png").is_file()
    assert len(Replay.from_run(out).t) > 2000  # the whole log (9 s at 250 Hz)


def test_run_view_whose_viewer_cannot_start_leaves_the_folder_as_it_was(run_dir, tmp_path, monkeypatch, capsys):
    """With a display, a viewer that cannot start is one line (status 2) before any folder is made or
    emptied: an --overwrite's earlier run is still there, a new folder is not created."""
    import shutil

    from compliant.viewer import live

    def cannot(rec, rr=None):
        raise recording.ConfigError("the native viewer could not be started (test); write the recording "
                                    "with --save FILE.rrd instead")

    monkeypatch.setattr(view_command, "has_display", lambda: True)
    monkeypatch.setattr(view_command, "spawn", cannot)
    monkeypatch.setattr(live, "spawn", cannot)
    old = tmp_path / "old"
    shutil.copytree(run_dir, old)
    before = sorted(p.name for p in old.iterdir())
    for out, extra in ((old, ["--overwrite"]), (tmp_path / "new", [])):
        assert cli.main(["run", "task1-parallel", *SHORT, "--out", str(out), "--view", "--quiet", *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "could not be started" in err
    assert sorted(p.name for p in old.iterdir()) == before
    assert not (tmp_path / "new").exists()
