"""The built-in experiments: readable TOML files shipped with the package."""

from __future__ import annotations

from importlib import resources
from typing import Any

from ..config import load_toml, parse_set
from ..errors import ConfigError
from .schema import SCHEMA

# `compliant run task1` / `task2` run the thesis's pair of schemes side by side.
PAIRS = {"task1": ("task1-hybrid", "task1-parallel"), "task2": ("task2-hybrid", "task2-parallel")}
ALL = ("task1-hybrid", "task1-parallel", "task2-hybrid", "task2-parallel", "task2-z2", "task2-z3")


def experiment_path(name: str):
    p = resources.files("compliant.tasks") / "experiments" / f"{name}.toml"
    if name not in ALL or not p.is_file():
        valid = ", ".join(ALL + tuple(PAIRS))
        raise ConfigError(f"unknown experiment {name!r}; valid: {valid}")
    return p


def list_experiments() -> list[tuple[str, str]]:
    """(name, description) of every built-in experiment."""
    return [(n, load_toml(experiment_path(n)).get("experiment.description", "")) for n in ALL]


def resolve(name: str) -> tuple[str, ...]:
    """An experiment name or a pair name -> the experiments it runs."""
    if name in PAIRS:
        return PAIRS[name]
    experiment_path(name)
    return (name,)


def check_consistency(cfg: dict) -> None:
    """Checks that involve more than one key; ConfigError naming the keys."""
    f, thr, lost = cfg["task.force_n"], cfg["task.contact_threshold_n"], cfg["safety.contact_loss_n"]
    if not f > thr:
        raise ConfigError(f"task.force_n = {f:g} N must exceed task.contact_threshold_n = {thr:g} N (the force that flags contact)")
    if not f >= 2 * lost:
        raise ConfigError(f"task.force_n = {f:g} N must be at least 2 x safety.contact_loss_n = {2 * lost:g} N, "
                          "or the contact-loss check would trip in normal operation")


def load_config(name: str | None = None, config_file: str | None = None, overrides: list[str] | None = None, seed: int | None = None) -> dict[str, Any]:
    """Defaults <- built-in experiment <- --config file <- --set overrides, validated."""
    values: dict[str, Any] = {}
    if name is not None:
        values.update(load_toml(experiment_path(name)))
    if config_file is not None:
        values.update(load_toml(config_file))
    values.update(parse_set(overrides or []))
    cfg = SCHEMA.validate(values)
    check_consistency(cfg)
    if seed is not None:
        cfg["seed"] = int(seed)
    return cfg
