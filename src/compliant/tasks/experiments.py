"""The built-in scenarios: readable TOML files shipped with the package, and the user's own.

A scenario is one TOML file of the configuration schema (`schema.py`): the six
thesis experiments are six of them (`scenarios/task1-hybrid.toml`, ...); a user
writes their own from a template (`scenario_template`, `compliant scenario new
--from NAME`) and runs it by path (`compliant run mine.toml`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from ..config import load_toml, parse_set
from ..errors import ConfigError
from ..model.tools import ATI_DELTA_HEIGHT, rigid_tip_radius_max
from . import compliance_frame
from .schema import SCHEMA

# `compliant run task1` / `task2` run the thesis's pair of schemes side by side.
PAIRS = {"task1": ("task1-hybrid", "task1-parallel"), "task2": ("task2-hybrid", "task2-parallel")}
ALL = ("task1-hybrid", "task1-parallel", "task2-hybrid", "task2-parallel", "task2-z2", "task2-z3")  # the thesis's six


def _folder():
    return resources.files("compliant.tasks") / "scenarios"


def builtin_names() -> tuple[str, ...]:
    """Every built-in scenario: the thesis's six first, then ours in name order."""
    ours = sorted(p.name[:-5] for p in _folder().iterdir() if p.name.endswith(".toml") and p.name[:-5] not in ALL)
    return ALL + tuple(ours)


def is_scenario_file(name: str) -> bool:
    """`name` names a file (ends in .toml or holds a path separator) rather than a built-in."""
    return name.endswith(".toml") or "/" in name or "\\" in name


def experiment_path(name: str):
    """The file of the built-in scenario `name`, or ConfigError listing the valid names."""
    p = _folder() / f"{name}.toml"
    names = builtin_names()
    if name not in names or not p.is_file():
        valid = ", ".join(names + tuple(PAIRS))
        raise ConfigError(f"unknown scenario {name!r}; valid: {valid}, or a scenario file (NAME.toml)")
    return p


scenario_path = experiment_path


def list_experiments() -> list[tuple[str, str]]:
    """(name, description) of every built-in scenario."""
    return [(n, load_toml(experiment_path(n)).get("experiment.description", "")) for n in builtin_names()]


def resolve(name: str) -> tuple[str, ...]:
    """A scenario name, a pair name or a scenario file -> the scenarios it runs."""
    if name in PAIRS:
        return PAIRS[name]
    if is_scenario_file(name):
        if not Path(name).is_file():
            raise ConfigError(f"scenario file {name!r} not found; valid: an existing TOML file, or a built-in "
                              f"name ({', '.join(builtin_names())})")
        return (name,)
    experiment_path(name)
    return (name,)


def run_name(name: str, cfg: dict) -> str:
    """The name a run of `name` goes by (its output folder): a built-in's, or a file's `experiment.name` / stem."""
    if not is_scenario_file(name):
        return name
    given = cfg.get("experiment.name", "custom")
    return given if given != "custom" else Path(name).stem


SEED_MAX = 2**32 - 1  # the conventional seed range (32 bits); a TOML integer holds it exactly


def check_seed(value, where: str = "--seed") -> int:
    """`value` as a seed (an integer in [0, SEED_MAX]), or ConfigError naming `where`."""
    try:
        ok = not isinstance(value, (bool, float)) and int(value) == int(str(value).strip())
    except (TypeError, ValueError):
        ok = False
    if not ok or not 0 <= int(value) <= SEED_MAX:
        raise ConfigError(f"{where} = {value!r} is invalid; valid: an integer in [0, {SEED_MAX}]")
    return int(value)


def check_consistency(cfg: dict) -> None:
    """Checks that involve more than one key; ConfigError naming the keys.

    Each rule is also stated in the `rule` of the fields it involves (schema.py),
    so the reference and the range in an error message tell the whole story.
    """
    f, thr, lost = cfg["task.force_n"], cfg["task.contact_threshold_n"], cfg["safety.contact_loss_n"]
    if not f >= thr:
        raise ConfigError(f"task.force_n = {f:g} N must be at least task.contact_threshold_n = {thr:g} N "
                          "(the force that flags contact)")
    if not f >= 2 * lost:
        raise ConfigError(f"task.force_n = {f:g} N must be at least 2 x safety.contact_loss_n = {2 * lost:g} N, "
                          "or the contact-loss check would trip in normal operation")
    if cfg["force.profile"] != "constant":
        check_force_profile(cfg)
    check_cell_keys(cfg)
    T, dt = cfg["control.period_s"], cfg["control.physics_dt_s"]
    n = T / dt
    if abs(n - round(n)) > 1e-6:  # the cell's own check (sim.config.CellConfig), named by the keys
        raise ConfigError(f"control.period_s = {T:g} s must be a whole multiple of control.physics_dt_s = {dt:g} s "
                          f"(it is {n:.4g} steps)")
    check_approach_gains(cfg)
    compliance_frame.check(cfg)


# the keys only a scenario cell reads (experiment.cell = "scenario"); the thesis cell lays itself out
SCENARIO_SECTIONS = ("robot1.", "workpiece.", "path.", "gains.impedance.")
RIGID_TOOL_KEYS = ("robot1.tool_length_m", "robot1.tool_mass_kg", "robot1.tool_tip_radius_m")  # robot1.tool = "rigid" only
SPRING_TOOL_KEYS = ("plant.tool_damping_nspm", "plant.tool_body_mass_scale")  # robot1.tool = "spring-ball" only
SCENARIO_KEYS_ROBOT2 = ("robot2.arm", "robot2.urdf", "robot2.base_link", "robot2.tip_link", "robot2.base_xyz_m", "robot2.base_rpy_deg",
                        "robot2.tool_length_m", "robot2.tool_mass_kg", "robot2.swing_axis", "robot2.motion",
                        "robot2.joint_path_deg", "robot2.pose_path")


def check_cell_keys(cfg: dict) -> None:
    """A key the run's cell would not read is refused, not ignored (ConfigError naming it)."""
    if cfg["experiment.cell"] == "thesis":
        if cfg["experiment.scheme"] == "impedance":
            raise ConfigError("experiment.scheme = 'impedance' is offered in scenario cells only; valid for the thesis cell: "
                              "hybrid or parallel (its basic impedance is parallel with task.force_reference = false, Z3)")
        for key, f in SCHEMA.fields.items():
            if (key.startswith(SCENARIO_SECTIONS) or key in SCENARIO_KEYS_ROBOT2) and cfg[key] != f.default:
                raise ConfigError(f"{key} = {cfg[key]!r} applies to a scenario cell only; valid: experiment.cell = 'scenario' "
                                  f"with it, or the default {f.default!r} (the thesis cell lays out its RX160 pair and plate)")
        return
    for k in ("robot1.", "robot2."):
        if cfg[k + "arm"] != "urdf":
            for name in ("urdf", "base_link", "tip_link"):
                if cfg[k + name]:
                    raise ConfigError(f"{k}{name} = {cfg[k + name]!r} is read only with {k}arm = 'urdf' (it is "
                                      f"{cfg[k + 'arm']!r}); valid: {k}arm = 'urdf', or leave {k}{name} empty")
    check_robot1_tool(cfg)
    if cfg["experiment.scheme"] == "impedance" and not cfg["gains.impedance.k"][1] > 0:
        raise ConfigError(f"gains.impedance.k[1] = {cfg['gains.impedance.k'][1]:g} is invalid with experiment.scheme = "
                          "'impedance'; valid: > 0 N/m (the reference sits f_d / K_y into the surface)")
    if cfg["experiment.scheme"] == "impedance" and cfg["task.impedance_preload"]:
        raise ConfigError("task.impedance_preload = true does not apply to experiment.scheme = 'impedance' (it places its "
                          "reference f_d / K_y into the surface itself); valid: task.impedance_preload = false")
    if not sum(c * c for c in cfg["robot2.swing_axis"]) > 1e-6:
        raise ConfigError(f"robot2.swing_axis = {list(cfg['robot2.swing_axis'])} is invalid; valid: a direction (not zero)")
    motion = cfg["robot2.motion"]
    if motion != "swing":
        key = "robot2.joint_path_deg" if motion == "joints" else "robot2.pose_path"
        t_prev = 0.0
        for i, row in enumerate(cfg[key]):
            if not row[0] > t_prev:
                raise ConfigError(f"{key}[{i}] = {list(row)}: t = {row[0]:g} s is invalid; valid: after "
                                  f"{'the path starts (0 s)' if i == 0 else f'{key}[{i - 1}] at {t_prev:g} s'} (increasing times)")
            t_prev = row[0]
        if cfg["experiment.task"] != "task2":
            raise ConfigError(f"robot2.motion = {motion!r} moves the work-piece in task 2 only; valid: experiment.task = 'task2' with it")
    if cfg["experiment.task"] == "task2" and cfg["robot2.arm"] == "none":
        raise ConfigError("experiment.task = 'task2' moves the work-piece with robot 2, but robot2.arm = 'none'; valid: "
                          "task1 (the work-piece fixed), or a robot 2 arm")


def check_robot1_tool(cfg: dict) -> None:
    """The rigid tool's keys go with robot1.tool = 'rigid', the spring tool's plant keys with the spring tool;
    the rigid tool's tip ball fits on it."""
    if cfg["robot1.tool"] == "rigid":
        for key in SPRING_TOOL_KEYS:
            if cfg[key] != SCHEMA.fields[key].default:
                raise ConfigError(f"{key} = {cfg[key]!r} is read only with robot1.tool = 'spring-ball' (it is 'rigid', "
                                  f"whose plant body is the model's); valid: robot1.tool = 'spring-ball', or leave {key} out")
    else:
        for key in RIGID_TOOL_KEYS:
            if cfg[key] != SCHEMA.fields[key].default:
                raise ConfigError(f"{key} = {cfg[key]!r} is read only with robot1.tool = 'rigid' (it is {cfg['robot1.tool']!r}, "
                                  f"whose length and mass are the thesis's); valid: robot1.tool = 'rigid', or leave {key} out")
        return
    r, L = cfg["robot1.tool_tip_radius_m"], cfg["robot1.tool_length_m"]
    r_max = rigid_tip_radius_max(L)
    if not r < r_max:
        raise ConfigError(f"robot1.tool_tip_radius_m = {r:g} m is invalid for robot1.tool_length_m = {L:g} m; "
                          f"valid: below {r_max:g} m (half the tool's length, and the ball clear of the "
                          f"{ATI_DELTA_HEIGHT:g} m F/T transducer)")


def check_force_profile(cfg: dict) -> None:
    """The phase-3 force levels of a ramp or sequence: each a force the contact checks accept; sequence times in order."""
    thr, lost = cfg["task.contact_threshold_n"], cfg["safety.contact_loss_n"]
    lo = max(5.0, thr, 2 * lost)
    if cfg["force.profile"] == "ramp":
        levels = [("force.end_n", cfg["force.end_n"])]
    else:
        seq, blend = cfg["force.sequence"], cfg["force.blend_s"]
        levels = [(f"force.sequence[{i}]", F) for i, (_, F) in enumerate(seq)]
        for i in range(len(seq)):
            t_prev = seq[i - 1][0] if i else 0.0
            if seq[i][0] < t_prev + blend - 1e-12:
                raise ConfigError(f"force.sequence[{i}] = {list(seq[i])} starts its level change at {seq[i][0] - blend:g} s, before "
                                  f"{'the path starts' if i == 0 else f'force.sequence[{i - 1}] ends at {t_prev:g} s'}; valid: "
                                  f"times increasing by at least force.blend_s = {blend:g} s")
    for key, F in levels:
        if not lo <= F <= 80.0:
            raise ConfigError(f"{key}: F = {F:g} N is invalid; valid: a force in [{lo:g}, 80] N (at least "
                              "task.contact_threshold_n and 2 x safety.contact_loss_n)")


def check_approach_gains(cfg: dict) -> None:
    """The approach axis with an exact model, e''' + kd e'' + kp e' + ki e = 0, is stable only for ki < kp kd."""
    kp, kd, ki = cfg["gains.approach.kp"], cfg["gains.approach.kd"], cfg["gains.approach.ki"]
    if ki > 0 and not ki < kp * kd:
        raise ConfigError(f"gains.approach.ki = {ki:g} 1/s^3 must be below gains.approach.kp * gains.approach.kd = "
                          f"{kp * kd:g} (the approach axis loop s^3 + kd s^2 + kp s + ki is unstable otherwise)")


def load_config(name: str | None = None, config_file: str | None = None, overrides: list[str] | None = None, seed: int | None = None) -> dict[str, Any]:
    """Defaults <- scenario (a built-in name or a file) <- --config file <- --set overrides, validated.

    The seed is the top-level key `seed` of a configuration file (a run's
    `config.toml` holds it) unless `seed` is given; without either, `cfg` has
    no `seed` (the runner uses 0). `log.seed` is read as `seed`: older versions
    wrote the run's seed after the `[log]` table, where TOML files it.
    """
    values: dict[str, Any] = {}
    if name is not None:
        values.update(load_toml(name if is_scenario_file(name) else experiment_path(name)))
    if config_file is not None:
        file_values = load_toml(config_file)
        other = file_values.get("experiment.name")
        if name is not None and not is_scenario_file(name) and other in ALL and other != name:  # e.g. another experiment's run config.toml
            raise ConfigError(f"--config {str(config_file)!r} is a configuration of the built-in experiment {other!r}, "
                              f"not of {name!r} (its [experiment] keys would run {other!r} under {name!r}'s name and "
                              f"thesis numbers); valid: experiment {other!r} with this file, or a file naming no other built-in")
        values.update(file_values)
    values.update(parse_set(overrides or []))
    file_seed = None
    for key in ("log.seed", "seed"):
        if key in values:
            file_seed = check_seed(values.pop(key), key)
    cfg = SCHEMA.validate(values)
    check_consistency(cfg)
    if seed is not None:
        cfg["seed"] = check_seed(seed)
    elif file_seed is not None:
        cfg["seed"] = file_seed
    return cfg
