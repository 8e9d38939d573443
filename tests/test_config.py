"""Configuration: schema validation, experiment files, overrides, generated reference."""

import re
from pathlib import Path

import pytest

from compliant.config import Field, Schema, load_toml, parse_set, to_toml
from compliant.errors import ConfigError
from compliant.tasks.experiments import (
    ALL,
    PAIRS,
    SEED_MAX,
    check_seed,
    list_experiments,
    load_config,
    resolve,
)
from compliant.tasks.schema import SCHEMA, reference
from compliant.tasks.setup import cell_config


def test_every_builtin_experiment_loads_and_validates():
    names = [n for n, _ in list_experiments()]
    assert names[:6] == list(ALL)  # the thesis's six first, then the scenarios of ours (tests/test_scenarios.py)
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
    with pytest.raises(ConfigError, match="unknown scenario 'task3'.*valid: task1-hybrid"):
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
    assert doc.read_text() == reference(), "run `compliant config-reference > docs/configuration.md`"


@pytest.mark.parametrize("name", ALL)
def test_to_toml_reads_back_equal_for_every_builtin_experiment(tmp_path, name):
    # a run's config.toml (seed included) is a valid --config: the top-level seed must precede the tables
    cfg = load_config(name, seed=7)
    text = to_toml(cfg)
    assert text.startswith("seed = 7\n")
    assert load_config(config_file=_write(tmp_path / "config.toml", text)) == cfg
    assert load_config(name, config_file=str(tmp_path / "config.toml")) == cfg
    # an explicit seed wins over the file's
    assert load_config(config_file=str(tmp_path / "config.toml"), seed=3)["seed"] == 3


def test_to_toml_strings_with_quotes_newlines_and_control_characters(tmp_path):
    cfg = load_config("task2-parallel", seed=0)
    cfg["experiment.description"] = 'say "hi" \\ back\nslash\ttab\x7f\x01 é'
    assert load_toml(_write(tmp_path / "c.toml", to_toml(cfg)))["experiment.description"] == cfg["experiment.description"]


def test_seed_from_a_file_is_checked_and_old_log_seed_is_read(tmp_path):
    with pytest.raises(ConfigError, match=r"seed = -1 is invalid; valid: an integer in \[0, 4294967295\]"):
        load_config(config_file=_write(tmp_path / "neg.toml", "seed = -1\n"))
    with pytest.raises(ConfigError, match="seed = 1.5 is invalid"):
        load_config(config_file=_write(tmp_path / "f.toml", "seed = 1.5\n"))
    with pytest.raises(ConfigError, match="--seed = -1 is invalid"):
        load_config("task1-hybrid", seed=-1)
    assert (check_seed(0), check_seed(SEED_MAX), check_seed("12")) == (0, SEED_MAX, 12)
    for bad in (SEED_MAX + 1, True, "x", None):
        with pytest.raises(ConfigError):
            check_seed(bad)
    # the config.toml of earlier versions: the seed after [log], which TOML reads as log.seed
    old = _write(tmp_path / "old.toml", "[task]\nforce_n = 25.0\n\n[log]\nflush_rows = 250\nseed = 4\n")
    cfg = load_config(config_file=old)
    assert (cfg["seed"], cfg["task.force_n"], "log.seed" in cfg) == (4, 25.0, False)


def test_set_of_a_key_twice_is_refused_and_huge_ints_do_not_overflow():
    with pytest.raises(ConfigError, match=r"--set task.force_n given twice \('task.force_n=20' and 'task.force_n=30'\)"):
        parse_set(["task.force_n=20", "task.force_n=30"])
    with pytest.raises(ConfigError, match=r"sensor.latency_samples = .* is invalid; valid: an integer in \[0, 20\]"):
        load_config(overrides=["sensor.latency_samples=1" + "0" * 400])


def test_unreadable_config_files_are_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match="is a directory"):
        load_config(config_file=str(tmp_path))
    (tmp_path / "latin1.toml").write_bytes(b"[experiment]\ndescription = \"caf\xe9\"\n")
    with pytest.raises(ConfigError, match="is not UTF-8 text"):
        load_config(config_file=str(tmp_path / "latin1.toml"))


def _numeric_fields():
    return [f for f in SCHEMA.fields.values() if f.type in ("float", "int", "vec3", "vec6") and f.choices is None]


def _as_set(f, v):
    v = int(v) if f.type == "int" else v
    return f"{f.key}=[{', '.join([repr(v)] * (3 if f.type == 'vec3' else 6))}]" if f.type.startswith("vec") else f"{f.key}={v!r}"


@pytest.mark.parametrize("key", [f.key for f in _numeric_fields()])
def test_advertised_bounds_are_accepted_at_defaults_or_the_rule_says_why(key):
    """What the reference advertises is what load_config and the cell accept, the other keys at defaults;
    where a cross-key rule refuses a bound, the key's `valid` text states the rule and the error names it."""
    f = SCHEMA.field(key)
    for v in (f.lo, f.hi):
        if v is None:
            continue
        try:
            cfg = load_config(overrides=[_as_set(f, v)])
            cell_config(cfg)
        except ConfigError as e:
            others = set(re.findall(r"[a-z0-9_]+\.[a-z0-9_.]+[a-z0-9_]", f.rule)) - {key}
            assert others, f"{key} = {v:g} is advertised ({f.valid_text()}) but refused: {e}"
            assert any(o in str(e) for o in others), (key, v, f.rule, str(e))
            assert f.rule in reference()
        # just outside the advertised range: refused, with the range in the message
        for out in ((v - max(abs(v), 1.0) * 1e-3) if v == f.lo else (v + max(abs(v), 1.0) * 1e-3),):
            if f.type == "int":
                out = v - 1 if v == f.lo else v + 1
            with pytest.raises(ConfigError, match=re.escape(f.valid_text())):
                load_config(overrides=[_as_set(f, out)])


def test_force_n_at_its_advertised_minimum_is_accepted_at_defaults():
    # issue 14: 5 N was inside the advertised [5, 80] but refused (the rule was force_n > contact_threshold_n = 5)
    assert load_config("task1-parallel", overrides=["task.force_n=5"])["task.force_n"] == 5.0
    with pytest.raises(ConfigError, match="task.force_n = 5.5 N must be at least task.contact_threshold_n = 6 N"):
        load_config("task1-parallel", overrides=["task.contact_threshold_n=6", "task.force_n=5.5"])
    with pytest.raises(ConfigError, match=r"control.period_s = 0.0035 s must be a whole multiple of control.physics_dt_s"):
        load_config(overrides=["control.period_s=0.0035"])
