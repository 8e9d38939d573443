"""`compliant sweep` and `compliant tune`: grid validation, the runner's watch hook, pruning, and both
studies on the local pool and on a Ray cluster (COMPLIANT_RAY_ADDRESS, started by .ci/run), with the same rows."""

import os
import sys

import pyarrow.parquet as pq
import pytest

from compliant.cli import main
from compliant.config import load_toml
from compliant.errors import ConfigError
from compliant.studies.grid import combinations, parse_grid
from compliant.studies.jobs import run_job
from compliant.tasks.experiments import load_config
from compliant.tasks.runner import run_experiment

# a short run: no identification, a small fast circle, a short settle (about 3.6 s simulated)
TINY = ["identification.enabled=false", "circle.peak_speed_mps=0.1", "circle.radius_m=0.02", "task.settle_s=0.5",
        "task.approach_speed_mps=0.03", "task.force_ramp_s=0.3"]
SETS = [a for s in TINY for a in ("--set", s)]
METRIC_COLUMNS = ("completed", "position_error_mean_mm", "position_error_max_mm", "force_error_mean_n", "force_error_max_n",
                  "contact_lost_s", "safety_events", "sim_time_s", "peak_force_n", "min_zeta_sampled")


def ray_address() -> str:
    """The test cluster's address; without one the test skips, except under CI, where it fails."""
    address = os.environ.get("COMPLIANT_RAY_ADDRESS")
    if not address:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but COMPLIANT_RAY_ADDRESS is not set: .ci/run starts a local Ray cluster and exports it")
        pytest.skip("no Ray cluster: start one (ray start --head) and set COMPLIANT_RAY_ADDRESS=HOST:PORT, as .ci/run does")
    return address


def test_grid_ranges_include_stop_lists_and_vector_values():
    g = parse_grid(["task.force_n=10:50:5", "circle.peak_speed_mps=0.01,0.02,0.04",
                    "gains.hybrid.kfp=[10,10,10,10,10,10];[14,14,14,14,14,14]"])
    assert g[0] == ("task.force_n", ["10.0", "15.0", "20.0", "25.0", "30.0", "35.0", "40.0", "45.0", "50.0"])
    assert g[1][1] == ["0.01", "0.02", "0.04"]
    assert len(g[2][1]) == 2
    combos = combinations(g)
    assert len(combos) == 9 * 3 * 2 and combos[1] == {"task.force_n": "10.0", "circle.peak_speed_mps": "0.01",
                                                      "gains.hybrid.kfp": "[14,14,14,14,14,14]"}
    assert parse_grid(["sensor.latency_samples=1:3:1"])[0][1] == ["1", "2", "3"]  # an integer key's range stays integer
    with pytest.raises(ConfigError, match="STEP > 0"):
        parse_grid(["task.force_n=10:50:0"])


@pytest.mark.parametrize("args, message", [
    (["sweep", "task1-parallel", "--grid", "task.force_n=10:50:0"], "STEP > 0"),
    (["sweep", "task1-parallel", "--grid", "task.forc=10,20"], "unknown key 'task.forc'"),
    (["sweep", "task1-parallel", "--grid", "task.force_n=1,20"], "task.force_n = '1' is invalid"),
    (["sweep", "task1-parallel", "--grid", "task.force_n=20", "--grid", "task.force_n=30"], "given twice"),
    (["sweep", "task1-parallel", "--grid", "task.force_n=20,30", "--set", "task.force_n=25"], "both swept"),
    (["sweep", "task1", "--grid", "task.force_n=20"], "is a pair"),
    (["tune", "task1-parallel", "--set", "task.forc=1"], "unknown configuration key 'task.forc'"),
    (["tune", "task1-parallel", "--weights", "1"], "two numbers"),
    (["tune", "task1-parallel", "--sampler", "cmaes", "--objective", "pareto"], "single-objective"),
])
def test_bad_study_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    try:
        status = main([*args, "--out", str(out)])
    except SystemExit as e:  # argparse's own usage errors
        status = e.code
    assert status == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_cluster_without_ray_says_what_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    out = tmp_path / "out"
    assert main(["sweep", "task1-parallel", "--grid", "task.force_n=20", "--cluster", "auto", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pip install 'compliant[cluster]'" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("address, message", [("127.0.0.1:1", "nothing answers there"), ("localhost", "is invalid"),
                                              ("ray://127.0.0.1:x", "is invalid")])
def test_a_cluster_address_where_nothing_answers_fails_fast(tmp_path, capsys, address, message):
    pytest.importorskip("ray")
    out = tmp_path / "out"
    assert main(["sweep", "task1-parallel", "--grid", "task.force_n=20", "--cluster", address, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def _dies_first(job, report=None):
    """A job whose worker dies (os._exit) on its first attempts, counted in job["dir"]."""
    from pathlib import Path

    marks = Path(job["dir"]) / f"{job['seeds'][0]}-{os.getpid()}"
    marks.touch()
    tries = len(list(Path(job["dir"]).glob(f"{job['seeds'][0]}-*")))
    if tries <= job["deaths"]:
        os._exit(1)
    return [{"seed": job["seeds"][0], "completed": True, "tries": tries}]


@pytest.mark.parametrize("deaths, completed", [(1, True), (2, False)])
def test_a_local_worker_that_dies_loses_its_job_retried_once(tmp_path, deaths, completed):
    from compliant.studies.pool import LocalPool

    pool = LocalPool(1, fn=_dies_first)
    try:
        pool.submit("a", {"dir": str(tmp_path), "seeds": [7], "deaths": deaths})
        got = []
        while pool.pending:
            got += pool.wait(1.0)
    finally:
        pool.close()
    assert [k for k, _ in got] == ["a"]
    assert got[0][1][0]["completed"] is completed
    if not completed:
        assert "worker died twice" in got[0][1][0]["error"]


def test_watch_hook_reads_without_changing_the_run_and_can_stop_it(tmp_path):
    cfg = load_config("task1-hybrid", None, TINY, 0)
    plain = run_experiment(cfg, tmp_path / "plain", progress=False, figures=False).metrics
    seen = []
    watched = run_experiment(cfg, tmp_path / "watched", progress=False, figures=False,
                             watch=lambda ex, t, phase, e_pos, e_f: seen.append(t) and False).metrics
    assert len(seen) > 500
    for k in ("position_error_mm", "force_error_n", "contact_lost_s", "sim_time_s", "completed"):
        assert watched[k] == plain[k], k
    assert "stopped_at_s" not in watched
    stopped = run_experiment(cfg, tmp_path / "stopped", progress=False, figures=False,
                             watch=lambda ex, t, phase, e_pos, e_f: t >= 2.0).metrics
    assert not stopped["completed"] and stopped["safety_events"] == []
    assert 2.0 <= stopped["stopped_at_s"] < 2.01 and stopped["sim_time_s"] < plain["sim_time_s"] - 1.0


class _Prune:
    """A driver that prunes at the first question (records it)."""

    def __init__(self):
        self.asked = []

    def ask(self, step, value):
        self.asked.append((step, value))
        return True


def test_a_pruned_run_stops_at_half_the_path_and_its_later_seeds_do_not_run(tmp_path):
    rep = _Prune()
    rows = run_job({"name": "task1-hybrid", "sets": TINY, "seeds": [0, 1], "out": str(tmp_path), "weights": (1.0, 2.0)}, rep)
    assert len(rows) == 1 and rows[0]["pruned"] and not rows[0]["completed"] and not rows[0]["error"]
    step, value = rep.asked[0]
    assert step == 0 and value > 0
    # half of the circle: t_circle + 0.5 * 1.875 * 2 pi r / v, after the settle
    assert rows[0]["stopped_at_s"] < rows[0]["sim_time_s"] + 0.01


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "local"
    assert main(["sweep", "task1-parallel", *SETS, "--grid", "task.force_n=20,30", "--workers", "2", "--quiet",
                 "--out", str(out)]) == 0
    return out


def test_sweep_on_the_local_pool_writes_the_table_and_figures_with_a_run_s_metrics(local_sweep, tmp_path):
    t = pq.read_table(local_sweep / "sweep.parquet").to_pylist()
    assert [(r["task.force_n"], r["seed"]) for r in t] == [("20", 0), ("30", 0)]
    assert (local_sweep / "sweep.csv").read_text().count("\n") == 3
    assert (local_sweep / "sweep_task.force_n.png").stat().st_size > 10_000
    assert not (local_sweep / "runs").exists()  # no --keep-logs
    m = run_experiment(load_config("task1-parallel", None, TINY + ["task.force_n=30"], 0), tmp_path / "r",
                       progress=False, figures=False).metrics
    assert t[1]["completed"] and t[1]["position_error_mean_mm"] == m["position_error_mm"]["mean"]
    assert t[1]["force_error_mean_n"] == m["force_error_n"]["mean"]


def test_sweep_on_ray_gives_the_local_pool_s_rows(local_sweep):
    address = ray_address()
    out = local_sweep.parent / "ray"
    assert main(["sweep", "task1-parallel", *SETS, "--grid", "task.force_n=20,30", "--cluster", address, "--quiet",
                 "--out", str(out)]) == 0
    a = pq.read_table(local_sweep / "sweep.parquet").to_pylist()
    b = pq.read_table(out / "sweep.parquet").to_pylist()
    assert [{k: r[k] for k in METRIC_COLUMNS} for r in a] == [{k: r[k] for k in METRIC_COLUMNS} for r in b]


def _tune(out, *extra):
    return main(["tune", "task1-parallel", *SETS, "--seeds", "1", "--eval-seeds", "1", "--quiet", "--out", str(out), *extra])


def _check_tuning(out, trials):
    import optuna

    study = optuna.load_study(study_name="tune-task1-parallel-weighted", storage=f"sqlite:///{out / 'study.db'}")
    assert len(study.trials) == trials
    assert study.trials[0].params == {"k_xz": 1.0, "b_xz": 1.0, "kfp_y": 1.0, "kfi_y": 1.0, "kfd_y": 1.0}  # the thesis's
    best = load_toml(out / "best.toml")
    assert set(best) <= {f"gains.parallel.{k}" for k in ("k", "b", "kfp", "kfi", "kfd")}
    cfg = load_config("task1-parallel", str(out / "best.toml"), TINY)  # what `compliant run --config` loads
    assert all(list(cfg[k]) == list(v) for k, v in best.items())
    report = (out / "report.md").read_text()
    assert "## On unseen seeds [1000]" in report and "| mean force error [N] |" in report
    for f in ("convergence.png", "pareto.png"):
        assert (out / f).stat().st_size > 10_000
    return study


def test_tune_on_the_local_pool_writes_best_toml_and_report_and_resumes(tmp_path):
    out = tmp_path / "tune"
    assert _tune(out, "--trials", "2", "--workers", "2") == 0
    _check_tuning(out, 2)
    assert _tune(out, "--trials", "3", "--workers", "2") == 0  # the same command, one more trial: resumed
    _check_tuning(out, 3)


def test_tune_on_ray(tmp_path):
    address = ray_address()
    out = tmp_path / "tune"
    assert _tune(out, "--trials", "4", "--cluster", address) == 0
    _check_tuning(out, 4)
