"""The `compliant` command: listing, errors with exit status 2, a short run, export."""

import subprocess
import sys

import pytest

from compliant.cli import main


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
        (["run", "task3"], "unknown experiment 'task3'"),
        (["run", "task2", "--set", "task.forcen=1"], "unknown configuration key 'task.forcen'"),
        (["run", "task2", "--set", "task.force_n=500"], "task.force_n = '500' is invalid; valid: a number in [5, 80] N"),
        (["run", "task2", "--set", "task.contact_threshold_n=15", "--set", "task.force_n=10"], "must exceed task.contact_threshold_n"),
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
