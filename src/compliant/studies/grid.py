"""A sweep's grid: `--grid KEY=START:STOP:STEP` or `--grid KEY=V1,V2,...`, checked as `--set` is, before anything runs.

A range includes STOP when the steps land on it (10:50:5 is 10, 15, ..., 50). A vector key's values
are separated by `;` (`--grid gains.hybrid.kfp='[10,10,10,10,10,10];[14,14,14,14,14,14]'`), as its
values hold commas. Every combination of the grid (the full factorial) is validated with the
scenario, `--config` and `--set` by the configuration's own checks (`tasks.experiments.load_config`
and the cell's), so a bad value fails with the configuration's one-line error before the first run.
"""

from __future__ import annotations

import itertools
import math

from ..errors import ConfigError
from ..tasks.experiments import load_config
from ..tasks.scenario_cell import is_scenario
from ..tasks.schema import SCHEMA
from ..tasks.setup import cell_config, check_scenario

MAX_RUNS = 10000  # combinations x seeds of one sweep


def _range(item: str, spec: str, is_int: bool) -> list[str]:
    parts = spec.split(":")
    try:
        a, b, s = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"--grid {item!r}: {spec!r} is invalid; valid: START:STOP:STEP (three numbers) or V1,V2,...") from None
    if not (s > 0 and b >= a and all(map(math.isfinite, (a, b, s)))):
        raise ConfigError(f"--grid {item!r}: {spec!r} is invalid; valid: START:STOP:STEP with STOP >= START and STEP > 0")
    n = int(math.floor((b - a) / s + 1e-9)) + 1
    if n > MAX_RUNS:
        raise ConfigError(f"--grid {item!r}: {n} values; valid: at most {MAX_RUNS}")
    vals = [a + i * s for i in range(n)]
    return [str(round(v)) if is_int else repr(round(v, 12)) for v in vals]


def parse_grid(items: list[str]) -> list[tuple[str, list[str]]]:
    """['task.force_n=10:50:5', ...] -> [(key, [value text, ...]), ...]; ConfigError naming the bad item."""
    out: list[tuple[str, list[str]]] = []
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--grid {item!r}: expected KEY=START:STOP:STEP or KEY=V1,V2,..., e.g. --grid task.force_n=10:50:5")
        key, spec = (x.strip() for x in item.split("=", 1))
        field = SCHEMA.fields.get(key)
        if field is None:
            raise ConfigError(f"--grid {item!r}: unknown key {key!r}; valid: a configuration key (`compliant config-reference`)")
        if key in (k for k, _ in out):
            raise ConfigError(f"--grid {key} given twice; valid: each key once")
        vector = field.type in ("vec3", "vec6", "pairs", "rows7")
        if not vector and spec.count(":") == 2 and field.type in ("float", "int"):
            vals = _range(item, spec, field.type == "int")
        else:
            vals = [v.strip() for v in spec.split(";" if vector else ",")]
        if not vals or any(not v for v in vals):
            raise ConfigError(f"--grid {item!r}: an empty value; valid: START:STOP:STEP or V1,V2,... "
                              f"({'separated by ;' if vector else 'separated by ,'})")
        out.append((key, vals))
    return out


def combinations(grid: list[tuple[str, list[str]]]) -> list[dict[str, str]]:
    """The full factorial: one {key: value text} per combination, the last key varying fastest."""
    keys = [k for k, _ in grid]
    return [dict(zip(keys, vals)) for vals in itertools.product(*(v for _, v in grid))]


def check_all(name: str, config: str | None, sets: list[str], combos: list[dict[str, str]], seeds: list[int]) -> list[dict]:
    """The configuration of every combination (seed: the first), each checked as `compliant run` checks one."""
    if len(combos) * len(seeds) > MAX_RUNS:
        raise ConfigError(f"the grid has {len(combos)} combinations x {len(seeds)} seeds = {len(combos) * len(seeds)} runs; "
                          f"valid: at most {MAX_RUNS}")
    grid_keys = set(combos[0]) if combos else set()
    clash = sorted(k for k in grid_keys if any(s.split("=", 1)[0].strip() == k for s in sets))
    if clash:
        raise ConfigError(f"{clash[0]} is both swept (--grid) and set (--set); valid: one of the two")
    cfgs = []
    for combo in combos:
        cfg = load_config(name, config, list(sets) + [f"{k}={v}" for k, v in combo.items()], seeds[0])
        cell_config(cfg)
        if is_scenario(cfg):
            check_scenario(cfg)
        cfgs.append(cfg)
    return cfgs
