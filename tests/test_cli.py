"""The `compliant` command: listing, errors with exit status 2, a short run, export."""

import json
import subprocess
import sys
import traceback
from pathlib import Path

import numpy as np
import pytest

from compliant.analysis.log import EXPERIMENT_COLUMNS, flat_names
from compliant.cli import main
from compliant.tasks.experiments import ALL, SEED_MAX


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "compliant.cli", *args], capture_output=True, text=True, timeout=300)


def test_experiments_lists_all_six_and_the_pairs(capsys):
    assert main(["experiments"]) == 0
    out = capsys.readouterr().out
    for name in ("task1-hybrid", "task1-parallel", "task2-hybrid", "task2-parallel", "task2-z2", "task2-z3", "task1", "task2"):
        assert name in out


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "task3"], "unknown scenario 'task3'"),
        (["run", "task2", "--set", "task.forcen=1"], "unknown configuration key 'task.forcen'"),
        (["run", "task2", "--set", "task.force_n=500"], "task.force_n = '500' is invalid; valid: a number in [5, 80] N"),
        (["run", "task2", "--set", "task.contact_threshold_n=15", "--set", "task.force_n=10"], "must be at least task.contact_threshold_n"),
        (["run", "task2", "--set", "circle.radius_m=-1"], "circle.radius_m"),
        (["run", "task2", "--set", "plate.incline_deg=45"], "plate.incline_deg"),
        (["run", "task2", "--set", "robot2.amplitude_deg=20"], "robot2.amplitude_deg"),
        (["run", "task2", "--set", "oops"], "expected KEY=VALUE"),
        (["run", "task2", "--config", "/nonexistent.toml"], "not found"),
        (["export", "/nonexistent-run", "--format", "csv"], "does not exist"),
        (["export", "x", "--format", "xls"], "invalid choice"),
        (["bogus"], "invalid choice"),
    ],
)
def test_usage_and_configuration_errors_exit_2_without_traceback(args, message):
    p = run_cli(*args)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert message in p.stderr
    assert "Traceback" not in p.stderr


def test_short_run_writes_outputs_and_exports(tmp_path):
    out = tmp_path / "run"
    p = run_cli("run", "task1-parallel", "--out", str(out), "--quiet", "--set", "identification.enabled=false",
                "--set", "circle.peak_speed_mps=0.06", "--set", "task.settle_s=0.5", "--set", "task.force_n=20")
    assert p.returncode == 0, p.stderr
    assert "thesis" in p.stdout and "pos. err mean [mm]" in p.stdout
    for f in ("config.toml", "metrics.json", "force_y.png"):
        assert (out / f).is_file()
    assert "force_n = 20.0" in (out / "config.toml").read_text()
    for fmt, suffix in (("csv", ".csv"), ("mat", ".mat")):
        p = run_cli("export", str(out), "--format", fmt)
        assert p.returncode == 0, p.stderr
        assert p.stdout.strip().endswith(suffix)


# ------------------------------------------------------------------ issue 14: bad input, nothing written
# Short runs (identification off, a small fast circle): seconds instead of a minute each.
SHORT = ("--quiet", "--set", "identification.enabled=false", "--set", "circle.peak_speed_mps=0.06", "--set", "task.settle_s=0.5",
         "--set", "circle.radius_m=0.02", "--set", "task.approach_speed_mps=0.02", "--set", "task.force_n=20")

# {T}: the test's folder, holding a file f.txt, an empty folder d/, a run run/, a folder notes/ that is not a run,
# a run with a foreign file mixed/, a non-UTF-8 latin1.toml, a bad-seed seed.toml. Each case must exit 2 with one
# line on stderr naming the problem, no traceback, and write nothing (no folder or file appears or changes).
BAD_INPUT = [
    (["run", "task1-parallel", "--figure-format", "png,eps", "--out", "{T}/new"], "'eps' is invalid; valid: png, svg, pdf"),
    (["compare", "--figure-format", "jpg", "--out", "{T}/new"], "'jpg' is invalid; valid: png, svg, pdf"),
    (["run", "task1-parallel", "--out", "/proc/x/run"], "--out '/proc/x/run' cannot be created"),
    (["run", "task1-parallel", "--out", "{T}/f.txt"], "is a file, not a folder"),
    (["run", "task1-parallel", "--out", "{T}/f.txt/sub"], "is a file, not a folder"),
    (["run", "task1", "--out", "{T}/f.txt"], "is a file, not a folder"),
    (["run", "task1-parallel", "--out", "{T}/run"], "already holds a run; pass --overwrite"),
    (["run", "task1-parallel", "--out", "{T}/notes"], "not a run"),
    (["run", "task1-parallel", "--out", "{T}/notes", "--overwrite"], "not a run"),
    (["run", "task1-parallel", "--out", "{T}/mixed", "--overwrite"], "entries a run does not write (mine.txt, package.json)"),
    (["run", "task1-parallel", "--out", "{T}/new", "--seed", "-1"], "argument --seed: '-1' is invalid; valid: an integer in [0, 4294967295]"),
    (["run", "task1-parallel", "--out", "{T}/new", "--seed", str(SEED_MAX + 1)], "argument --seed"),
    (["run", "task1-parallel", "--out", "{T}/new", "--config", "{T}/d"], "is a directory"),
    (["run", "task1-parallel", "--out", "{T}/new", "--config", "{T}/latin1.toml"], "is not UTF-8 text"),
    (["run", "task1-parallel", "--out", "{T}/new", "--config", "{T}/seed.toml"], "seed = -3 is invalid"),
    (["run", "task2-hybrid", "--out", "{T}/new", "--config", "{T}/other.toml"],
     "is a configuration of the built-in experiment 'task1-parallel', not of 'task2-hybrid'"),
    (["serve-cell", "task2-hybrid", "--config", "{T}/other.toml"], "not of 'task2-hybrid'"),
    (["run", "task1-parallel", "--out", "{T}/new", "--set", "task.force_n=20", "--set", "task.force_n=30"], "given twice"),
    (["run", "task1-parallel", "--out", "{T}/new", "--set", "task.force_n=500"], "task.force_n = '500' is invalid"),
    (["run", "task1-parallel", "--out", "{T}/new", "--set", "control.period_s=0.0035"], "whole multiple of control.physics_dt_s"),
    (["run", "task1-parallel", "--out", "{T}/new", "--set", "gains.approach.ki=100000"], "gains.approach.ki = 100000"),
    (["run", "task1-parallel", "--out", "{T}/new", "--set", "sensor.latency_samples=1" + "0" * 400], "sensor.latency_samples"),
    (["run", "task1-parallel", "--out", "{T}/new", "--fault", "bogus"], "bogus"),
    (["run", "task1-parallel", "--out", "{T}/new", "--plant", "udp://127.0.0.1:9"], "needs --ft"),
    (["run", "task1-parallel", "--out", "{T}/new", "--key", "{T}/f.txt"], "--key '{T}/f.txt' needs --plant"),
    (["run", "task1-parallel", "--set", "task.force_n=500"], "task.force_n"),  # default out (runs/...) not created
    (["serve-cell", "--ft-port", "70000"], "argument --ft-port: '70000' is invalid; valid: an integer in [0, 65535]"),
    (["serve-cell", "--ft-port", "-1"], "argument --ft-port"),
    (["serve-cell", "--host", "999.1.1.1"], "argument --host: '999.1.1.1' is invalid; valid: an IPv4 address"),
    (["serve-cell", "--host", "::1"], "argument --host"),
    (["serve-cell", "--port", "70000"], "argument --port"),
    (["serve-cell", "--duration-s", "-1"], "argument --duration-s: '-1' is invalid; valid: a number > 0 s"),
    (["serve-cell", "--duration-s", "inf"], "argument --duration-s"),
    (["serve-cell", "--sessions", "-1"], "argument --sessions"),
    (["serve-cell", "--command-timeout-s", "nan"], "argument --command-timeout-s: 'nan' is invalid; valid: a number >= 0 s"),
    (["serve-cell", "--seed", "-1"], "argument --seed"),
    (["serve-cell", "--config", "{T}/d"], "is a directory"),
    (["compare", "--out", "{T}/f.txt"], "is a file, not a folder"),
    (["compare", "--out", "{T}/f.txt/sub"], "is a file, not a folder"),
    (["compare", "--out", "{T}/new", "--seed", "-1"], "argument --seed"),
    (["compare", "--out", "{T}/new", "--seed", str(SEED_MAX), "--seeds", "3"],
     f"--seed {SEED_MAX} with --seeds 3 runs seeds up to {SEED_MAX + 2}; valid: --seed + --seeds - 1 <= {SEED_MAX}"),
    (["compare", "--out", "{T}/notes"], "--out '{T}/notes' holds entries a comparison does not write (notes.txt)"),
    (["compare", "--out", "{T}/cmp", "--seeds", "1"], "already holds the runs of seed 0 (task1-hybrid/seed-0"),
    (["export", "{T}/d", "--format", "csv"], "holds neither"),
    (["export", "{T}/f.txt", "--format", "csv"], "is a file; valid: a run folder"),
    (["export", "{T}/run", "--format", "csv", "--out", "{T}/missing/log.csv"], "does not exist"),
    (["export", "{T}/run", "--format", "csv", "--out", "{T}/run/log/part-00000.parquet"], "inside the log it exports"),
    (["export", "{T}/run/log", "--format", "mat", "--out", "{T}/run/log/x.mat"], "inside the log it exports"),
    (["export", "{T}/run", "--format", "csv", "--out", "{T}/run/metrics.json"], "would overwrite the run's own metrics.json"),
    (["export", "{T}/corrupt", "--format", "csv"], "log part {T}/corrupt/log/part-00000.parquet cannot be read"),
    (["export", "{T}/corrupt", "--format", "mat", "--out", "{T}/x.mat"], "part-00000.parquet cannot be read"),
    (["export", "{T}/badschema", "--format", "csv"], "log schema {T}/badschema/log/_schema.json cannot be read"),
    (["export", "{T}/run", "--format", "csv", "--out", "{T}/d"], "is a folder"),
    (["bench", "--json", "{T}/missing/bench.json"], "--json '{T}/missing/bench.json': folder '{T}/missing' does not exist"),
    (["bench", "--json", "{T}/d"], "is a folder"),
    (["run", "task1-parallel", "--bogus"], "unrecognized arguments: --bogus"),
    (["run", "task1-parallel", "--out", ""], "argument --out: '' is invalid; valid: a folder path"),
    (["compare", "--out", ""], "argument --out: '' is invalid; valid: a folder path"),
    (["export", "{T}/run", "--format", "csv", "--out", ""], "argument --out: '' is invalid; valid: a file path"),
]


def _tree(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) if p.is_file() else None
            for p in sorted(root.rglob("*"))}


@pytest.fixture
def bad_input_dir(tmp_path, monkeypatch):
    (tmp_path / "f.txt").write_text("a file\n")
    (tmp_path / "d").mkdir()
    for name in ("run", "mixed"):
        (tmp_path / name / "log").mkdir(parents=True)
        (tmp_path / name / "config.toml").write_text("seed = 0\n")
        (tmp_path / name / "metrics.json").write_text("{}\n")
    (tmp_path / "mixed" / "mine.txt").write_text("notes\n")
    (tmp_path / "mixed" / "package.json").write_text("{}\n")  # a .json a run does not write: not deleted
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "notes.txt").write_text("keep me\n")
    (tmp_path / "latin1.toml").write_bytes(b"[experiment]\ndescription = \"caf\xe9\"\n")
    (tmp_path / "seed.toml").write_text("seed = -3\n")
    (tmp_path / "other.toml").write_text('seed = 0\n\n[experiment]\nname = "task1-parallel"\n')  # another run's
    (tmp_path / "cmp" / "task1-hybrid" / "seed-0").mkdir(parents=True)  # an earlier comparison
    (tmp_path / "cmp" / "task1-hybrid" / "seed-0" / "config.toml").write_text("seed = 0\n")
    (tmp_path / "cmp" / "report.md").write_text("# report\n")
    for name, bad in (("corrupt", "part-00000.parquet"), ("badschema", "_schema.json")):  # a damaged log
        (tmp_path / name / "log").mkdir(parents=True)
        (tmp_path / name / "log" / bad).write_text("garbage\n")
    monkeypatch.chdir(tmp_path)  # a default output folder (runs/...) would appear here
    return tmp_path


def _reached(*a, **k):
    raise AssertionError("validation let this through to the work itself")


@pytest.mark.parametrize("args, message", BAD_INPUT, ids=[" ".join(a)[:60] for a, _ in BAD_INPUT])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(bad_input_dir, monkeypatch, capsys, args, message):
    T = str(bad_input_dir)
    # the work behind each command must not be reached (and would take minutes)
    import compliant.app.serve_cell
    import compliant.bench
    import compliant.tasks.compare
    import compliant.tasks.runner
    for mod, name in ((compliant.tasks.runner, "run_experiment"), (compliant.tasks.compare, "compare_all"),
                      (compliant.app.serve_cell, "main_serve"), (compliant.bench, "main")):
        monkeypatch.setattr(mod, name, _reached)
    before = _tree(bad_input_dir)
    try:
        status = main([a.replace("{T}", T) for a in args])
    except SystemExit as e:  # argparse's own errors
        status = e.code
    except Exception:  # noqa: BLE001 - anything else is a traceback in the real command
        pytest.fail("traceback:\n" + traceback.format_exc())
    out, err = capsys.readouterr()
    assert status == 2, (out, err)
    assert out == "" and len(err.strip().splitlines()) == 1, err
    assert err.startswith("compliant: ") and message.replace("{T}", T) in err, err
    assert _tree(bad_input_dir) == before


def test_bad_input_in_a_real_process_is_one_line_without_traceback(tmp_path):
    (tmp_path / "f.txt").write_text("x")
    for args in (["run", "task1-parallel", "--out", str(tmp_path / "f.txt")], ["serve-cell", "--ft-port", "70000"],
                 ["run", "task1-parallel", "--seed", "-1", "--out", str(tmp_path / "new")]):
        p = run_cli(*args)
        assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]


def _metrics(d: Path) -> dict:
    m = json.loads((d / "metrics.json").read_text())
    for k in ("wall_time_s", "real_time_factor"):  # the only keys that depend on the machine's speed
        m.pop(k)
    return m


@pytest.mark.parametrize("name", ALL)
def test_a_runs_own_config_repeats_the_run(tmp_path, name):
    """`run X --out a && run X --config a/config.toml --out b` gives the same metrics (issue 14 section 4)."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", name, "--out", str(a), "--seed", "3", *SHORT]) in (0, 1)
    assert main(["run", name, "--config", str(a / "config.toml"), "--out", str(b), "--quiet"]) in (0, 1)
    assert (b / "config.toml").read_text() == (a / "config.toml").read_text()
    assert _metrics(b) == _metrics(a)


def test_overwrite_replaces_a_run_and_only_a_run(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "task1-parallel", "--out", str(out), *SHORT]) == 0
    first = (out / "config.toml").read_text()
    (out / "log" / "part-99999.parquet").write_text("from an earlier, longer run")
    short25 = [a if a != "task.force_n=20" else "task.force_n=25" for a in SHORT]
    capsys.readouterr()
    assert main(["run", "task1-parallel", "--out", str(out), *short25]) == 2
    assert "already holds a run; pass --overwrite" in capsys.readouterr().err
    assert (out / "config.toml").read_text() == first  # the refused run wrote nothing
    assert main(["run", "task1-parallel", "--out", str(out), "--overwrite", *short25]) == 0
    assert "force_n = 25.0" in (out / "config.toml").read_text() and not (out / "log" / "part-99999.parquet").exists()
    assert json.loads((out / "metrics.json").read_text())["completed"]


def test_export_out_and_units_sidecar(tmp_path):
    run = tmp_path / "run"
    assert main(["run", "task1-parallel", "--out", str(run), *SHORT]) == 0
    dest = tmp_path / "elsewhere.csv"
    assert main(["export", str(run), "--format", "csv", "--out", str(dest)]) == 0
    header = dest.read_text().splitlines()[0].split(",")
    assert header == flat_names(EXPERIMENT_COLUMNS)
    np.loadtxt(dest, delimiter=",", skiprows=1)  # a plain numeric table after the one header row
    units = json.loads((tmp_path / "elsewhere.units.json").read_text())
    assert list(units) == header
    assert (units["t"], units["q_1"], units["qd_hat_6"], units["f_e_y"], units["f_e_mz"], units["phase"]) == (
        "s", "rad", "rad/s", "N", "N m", "")
    assert main(["export", str(run), "--format", "mat", "--out", str(tmp_path / "x.mat")]) == 0
    assert (tmp_path / "x.mat").is_file()


def test_overwrite_never_deletes_a_file_a_run_does_not_write(tmp_path):
    """A run's own names only: a user's figure or a note in log/ is refused by name, not deleted (review of #14)."""
    from compliant.app.outdirs import check_out_dir, make_out_dir
    from compliant.errors import ConfigError

    run = tmp_path / "run"
    (run / "log").mkdir(parents=True)
    for f in ("config.toml", "metrics.json", "overview.png", "travel_y.png", "log/_schema.json", "log/part-00000.parquet",
              "log/.part-00001.parquet.tmp"):
        (run / f).write_text("x")
    for user_file in ("myplot.png", "log/notes.json", "log/backup.parquet", "log/part-1.parquet"):
        (run / user_file).write_text("keep me")
        with pytest.raises(ConfigError, match="entries a run does not write"):
            check_out_dir(run, overwrite=True)
        (run / user_file).unlink()
    assert make_out_dir(run, overwrite=True) == run and list(run.iterdir()) == []


def test_run_experiment_refuses_a_folder_holding_a_run_before_writing(tmp_path):
    """The Python API too: an earlier run's config.toml is not overwritten before the log refuses (review of #14)."""
    from compliant.errors import ConfigError
    from compliant.tasks.experiments import load_config
    from compliant.tasks.runner import run_experiment

    for marker in ("config.toml", "log/part-00000.parquet"):
        d = tmp_path / marker.split("/")[0].replace(".", "_")
        (d / marker).parent.mkdir(parents=True, exist_ok=True)
        (d / marker).write_text("from an earlier run\n")
        with pytest.raises(ConfigError, match="already holds a run; choose a new folder"):
            run_experiment(load_config("task1-parallel"), d, progress=False)
        assert (d / marker).read_text() == "from an earlier run\n" and len(list(d.rglob("*"))) == marker.count("/") + 1
