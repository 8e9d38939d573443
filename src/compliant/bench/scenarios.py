"""Scenario arms per control period beside today's RX160 run (issue 16 "Speed and memory").

Whole runs (`end_to_end.run_once`, the runner loop without its figures) of
``ur5-cylinder-line`` (a 6-joint UR5 of example-robot-data) and
``panda-plate-circle`` (the 7-joint Panda) beside ``task1-parallel`` (the
RX160 pair; the floor), measured in the same section run. The figure is the
runner's wall time per control period (`wall_us_per_cycle`: wall time of
the loop / control periods); x floor = scenario / floor, targets 1.0x for
the 6-joint arm and 1.3x for the 7-joint one.

What is compared, and what is not: the runs do different tasks (a line
around a cylinder, a circle on a flat plate, the thesis's circle on the
inclined plate), so their totals are not comparable; the cost of one
control period is. Within a period the runs differ in more than the arm:
the scenario runs include the surface-path reference (`trajectory.surface`)
where the RX160 run has its circle arc, their work-piece is fixed (robot 2
is ``none``) where the RX160 cell also simulates robot 2 holding the plate
on its joint hold, and the UR5 and Panda models come from URDF (numeric
IK at setup). `plant_period_us`, MuJoCo's own time per period (timed on
the physics thread), is reported beside each run to show the physics part.

Every run is shortened by the same kind of overrides (`SHORT`:
identification off, a 1 cm circle or a 4 cm line); the per-period cost
does not depend on the length of the path, the wall time of the section
does. Rounds are interleaved -- floor, ur5, panda, floor, ... -- so a
drift of the shared host hits both sides of a ratio; x floor is the median
of the per-round ratios (the target's figure); ``x_floor_best``, the
ratio of the two sides' best runs, is reported beside it: contention on a
shared host only adds time, and with the physics thread on the second
core a busy host slows a whole run 2-4x, which interleaving whole runs
does not cancel. Quick mode: one round; full mode: three (median).
Without example-robot-data the two scenario rows are skipped (None).
"""

from __future__ import annotations

import statistics

from ..errors import ConfigError
from ..tasks.experiments import ALL, SCENARIO_KEYS_ROBOT2, SCENARIO_SECTIONS
from .cell import erd_robots_dir
from .end_to_end import _config, run_once

FLOOR = "task1-parallel"
SCENARIOS = ("ur5-cylinder-line", "panda-plate-circle")
TARGET_X_FLOOR = {"ur5-cylinder-line": 1.0, "panda-plate-circle": 1.3}  # issue 16: 6-joint <= 1.0x, 7-joint <= 1.3x
NO_ID = "identification.enabled=false"
SHORT = {  # a short path on each (simplification: the cost per period, not the whole task, is the figure)
    "task1-parallel": (NO_ID, "circle.radius_m=0.01"),
    "ur5-cylinder-line": (NO_ID, "path.points_uv_m=[[-0.02,0],[0.02,0]]"),
    "panda-plate-circle": (NO_ID, "circle.radius_m=0.01"),
}


def _overrides(name: str, extra=()) -> list[str]:
    """`SHORT[name]` with `extra` on top (an extra item replaces the short one of the same key).

    The thesis cell (the floor) refuses a scenario cell's keys, so the extra items it would not read are
    left out of its run (`experiments.check_cell_keys`).
    """
    if name in ALL:
        extra = [item for item in extra if not _scenario_only(item.split("=", 1)[0].strip())]
    keys = {item.split("=", 1)[0].strip() for item in extra}
    return [item for item in SHORT[name] if item.split("=", 1)[0].strip() not in keys] + list(extra)


def _scenario_only(key: str) -> bool:
    return key.startswith(SCENARIO_SECTIONS) or key in SCENARIO_KEYS_ROBOT2


def run(quick: bool = True, rounds: int | None = None, overrides=(), progress=None) -> dict:
    """`rounds` interleaved rounds (default 1 quick, 3 full) of floor and scenarios; `overrides` are
    `--set` items applied to every run on top of `SHORT` (for short test runs)."""
    n = rounds if rounds is not None else (1 if quick else 3)
    if n < 1:
        raise ConfigError(f"scenarios bench rounds = {n}; valid: a whole number >= 1")
    names = (FLOOR,) + (SCENARIOS if erd_robots_dir() is not None else ())
    got: dict[str, list[dict]] = {k: [] for k in names}
    for i in range(n):
        for name in names:
            if progress is not None:
                progress(f"scenarios: {name} ({i + 1}/{n})")
            got[name].append(run_once(name, _overrides(name, overrides)))
    floor = got[FLOOR]
    runs = []
    for name in (FLOOR,) + SCENARIOS:
        cfg = _config(name, _overrides(name, overrides))
        row = {"experiment": name, "role": "floor" if name == FLOOR else "scenario",
               "robot1": cfg["robot1.arm"], "robot2": cfg["robot2.arm"],
               "overrides": _overrides(name, overrides), "target_x_floor": TARGET_X_FLOOR.get(name)}
        rs = got.get(name)
        if not rs:  # example-robot-data not installed
            runs.append(row | {"skipped": "example-robot-data not installed", "wall_us_per_cycle": None,
                               "x_floor": None})
            continue
        us = [r["wall_us_per_cycle"] for r in rs]
        row |= {"wall_us_per_cycle": statistics.median(us), "wall_us_per_cycle_runs": us,
                "wall_us_per_cycle_best": min(us),
                "plant_period_us": _median_or_none(r["plant_period_us"] for r in rs),
                "cycles": rs[0]["cycles"], "sim_time_s": rs[0]["sim_time_s"],
                "control_period_s": rs[0]["control_period_s"], "completed": all(r["completed"] for r in rs)}
        if name == FLOOR:
            row["x_floor"] = None
        else:
            pairs = [r["wall_us_per_cycle"] / f["wall_us_per_cycle"] for r, f in zip(rs, floor, strict=True)]
            best = min(f["wall_us_per_cycle"] for f in floor)
            row |= {"x_floor": statistics.median(pairs), "x_floor_rounds": pairs, "x_floor_best": min(us) / best}
        runs.append(row)
    return {"floor": FLOOR, "rounds": n, "order": list(names), "runs": runs, "targets_x_floor": dict(TARGET_X_FLOOR)}


def _median_or_none(values):
    v = [x for x in values if x is not None]
    return statistics.median(v) if v else None
