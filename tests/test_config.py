"""Configuration: schema validation, experiment files, overrides, generated reference."""

from pathlib import Path

import pytest

from compliant.config import Field, Schema, parse_set, render_reference, to_toml
from compliant.errors import ConfigError
from compliant.tasks.experiments import ALL, PAIRS, list_experiments, load_config, resolve
from compliant.tasks.schema import SCHEMA


def test_every_builtin_experiment_loads_and_validates():
    names = [n for n, _ in list_experiments()]
    assert names == list(ALL)
    for n in ALL:
        cfg = load_config(n)
        assert cfg["experiment.name"] == n
        assert cfg["experiment.task"] == n.split("-")[0]


def test_thesis_gains_in_the_files():
    h = load_config("task1-hybrid")
    assert h["gains.hybrid.kp"] == (5500.0, 3000.0, 5750.0, 4700.0, 4500.0, 5000.0)
    assert h["gains.hybrid.kfi"][1] == 20.2
    z1, z2, z3 = (load_config(n) for n in ("task2-parallel", "task2-z2", "task2-z3"))
    assert (z1["gains.parallel.lam"][1], z1["gains.parallel.k"][1], z1["gains.parallel.b"][1]) == (7.0, 1000.0, 20.0)
    assert (z2["gains.parallel.k"][1], z2["gains.parallel.kfp"][1], z2["gains.parallel.kfi"][1]) == (10000.0, 4.5, 6.5)
    assert (z3["gains.parallel.lam"][1], z3["gains.parallel.kfp"][1], z3["task.force_reference"]) == (2.5, 1.0, False)


def test_pairs_and_unknown_names():
    assert resolve("task2") == PAIRS["task2"]
    assert resolve("task1-hybrid") == ("task1-hybrid",)
    with pytest.raises(ConfigError, match="unknown experiment 'task3'.*valid: task1-hybrid"):
        resolve("task3")


def test_set_overrides_reach_any_key_and_are_checked():
    cfg = load_config("task2-parallel", overrides=["task.force_n=20", "plate.incline_deg=12", "circle.radius_m=0.03", "robot2.amplitude_deg=2"])
    assert (cfg["task.force_n"], cfg["plate.incline_deg"], cfg["circle.radius_m"], cfg["robot2.amplitude_deg"]) == (20.0, 12.0, 0.03, 2.0)
    cfg = load_config("task2-parallel", overrides=["gains.parallel.k=[1,2,3,4,5,6]", "identification.enabled=false"])
    assert cfg["gains.parallel.k"] == (1, 2, 3, 4, 5, 6) and cfg["identification.enabled"] is False
    for bad, msg in [
        ("task.force_n=200", r"task.force_n = '200' is invalid; valid: a number in \[5, 80\] N"),
        ("task.force_n=abc", "task.force_n"),
        ("circle.radius_m=0", r"circle.radius_m.*\[0.005, 0.1\]"),
        ("plate.incline_deg=40", "plate.incline_deg"),
        ("robot2.amplitude_deg=-1", "robot2.amplitude_deg"),
        ("task.forcen=1", "unknown configuration key 'task.forcen'; valid keys in \\[task\\]: task.force_n"),
        ("nosection.x=1", "valid sections"),
        ("gains.parallel.k=[1,2]", "gains.parallel.k"),
        ("sensor.latency_samples=1.5", "sensor.latency_samples"),
        ("experiment.scheme=pid", "one of 'hybrid', 'parallel'"),
        ("identification.enabled=maybe", "true or false"),
    ]:
        with pytest.raises(ConfigError, match=msg):
            load_config("task2-parallel", overrides=[bad])
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_set(["task.force_n"])


def test_config_file_and_round_trip(tmp_path):
    f = tmp_path / "my.toml"
    f.write_text("[task]\nforce_n = 25.0\n")
    cfg = load_config("task1-parallel", config_file=str(f))
    assert cfg["task.force_n"] == 25.0
    # the exact configuration written with a run reads back to the same values
    text = to_toml(cfg)
    back = load_config(config_file=_write(tmp_path / "back.toml", text))
    assert back == cfg
    with pytest.raises(ConfigError, match="not found"):
        load_config(config_file=str(tmp_path / "missing.toml"))
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(config_file=_write(tmp_path / "bad.toml", "[task\n"))


def _write(p: Path, text: str) -> str:
    p.write_text(text)
    return str(p)


def test_schema_rejects_bad_defaults_and_duplicates():
    with pytest.raises(ConfigError):
        Schema([Field("a.x", "float", 5.0, "x", lo=0, hi=1)])
    with pytest.raises(ValueError, match="duplicate"):
        Schema([Field("a.x", "float", 0.5, "x"), Field("a.x", "float", 0.5, "x")])


def test_generated_reference_is_committed_and_current():
    doc = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"
    assert doc.read_text() == render_reference(SCHEMA), "run `compliant config-reference > docs/configuration.md`"
