"""Scenarios: the built-in files, a user's file run by path, and the commented template."""

from __future__ import annotations

import pytest

from compliant.app.cli import main
from compliant.errors import ConfigError
from compliant.tasks.experiments import ALL, builtin_names, load_config, resolve, run_name
from compliant.tasks.template import scenario_template

NAMED = ("experiment.name", "experiment.description")


def test_the_thesis_six_are_built_in_scenarios_listed_first():
    assert builtin_names()[:6] == ALL


@pytest.mark.parametrize("name", ALL)
def test_template_loads_back_to_the_scenario_it_started_from(tmp_path, name):
    f = tmp_path / "mine.toml"
    f.write_text(scenario_template(name))
    mine, theirs = load_config(str(f)), load_config(name)
    assert mine["experiment.name"] == f"my-{name}"
    assert {k: v for k, v in mine.items() if k not in NAMED} == {k: v for k, v in theirs.items() if k not in NAMED}


def test_template_comments_every_key_with_its_valid_range():
    text = scenario_template("task2-parallel")
    assert "force_n = 30.0" in text
    assert "# desired contact force along the approach axis in phase 3 [N]; valid: a number in [5, 80] N" in text


def test_a_scenario_file_runs_under_its_own_name(tmp_path):
    f = tmp_path / "polish.toml"
    f.write_text('[experiment]\nname = "polish"\n[task]\nforce_n = 20.0\n')
    assert resolve(str(f)) == (str(f),)
    cfg = load_config(str(f))
    assert cfg["task.force_n"] == 20.0 and run_name(str(f), cfg) == "polish"
    g = tmp_path / "unnamed.toml"
    g.write_text("[task]\nforce_n = 20.0\n")
    assert run_name(str(g), load_config(str(g))) == "unnamed"


def test_bad_scenario_names_and_files_are_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown scenario 'nope'; valid: task1-hybrid, .*or a scenario file"):
        resolve("nope")
    with pytest.raises(ConfigError, match=r"scenario file 'missing.toml' not found"):
        resolve("missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[task]\nforce_n = 500\n")
    with pytest.raises(ConfigError, match=r"task.force_n = 500 is invalid; valid: a number in \[5, 80\] N"):
        load_config(str(bad))


def test_cli_scenarios_and_template(capsys, tmp_path):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert all(n in out for n in ALL)
    assert main(["scenario", "new", "--from", "task1-hybrid", "--name", "deburr"]) == 0
    text = capsys.readouterr().out
    f = tmp_path / "deburr.toml"
    f.write_text(text)
    assert load_config(str(f))["experiment.name"] == "deburr"
    with pytest.raises(SystemExit) as e:  # argparse's own usage error
        main(["scenario"])
    assert e.value.code == 2
    assert main(["scenario", "new", "--from", "nope"]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err
