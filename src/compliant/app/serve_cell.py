"""`compliant serve-cell`: build the simulated cell of a configuration and serve it on the robot link.

The server itself (`runtime.cell_server.CellServer`) takes a built cell; this
module is the command around it: the cell from the configuration
(`tasks.setup`), the shared key, the ready line and the loop's statistics.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from ..errors import ConfigError
from ..runtime import robot_link as rl
from ..runtime.cell_server import COMMAND_TIMEOUT_S, CellServer
from ..tasks import setup


def main_serve(cfg: dict, *, host: str, port: int, ft_protocol: str, ft_port: int, duration_s: float,
               sessions: int = 0, truth: bool = True, out=None, command_timeout_s: float = COMMAND_TIMEOUT_S,
               key_file=None) -> int:
    """What `compliant serve-cell` does: build the cell of `cfg`, serve it, print the URLs and stats.

    `key_file`: the shared key's file (None: `robot_link.default_key_path()`), created (0600) if absent.
    Returns 0, or 1 when a device died (`CellServer.failure`).
    """
    out = out or sys.stdout
    if cfg["experiment.cell"] != "thesis":  # as tasks.plant_rig: the cell client models the thesis cell only
        raise ConfigError(f"serve-cell serves the thesis cell only (experiment.cell = 'thesis'); scenario "
                          f"{cfg['experiment.name']!r} has experiment.cell = {cfg['experiment.cell']!r}: run it in process")
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"--duration-s must be > 0 s, got {duration_s!r}")
    if not (np.isfinite(command_timeout_s) and command_timeout_s >= 0):
        raise ConfigError(f"--command-timeout-s must be >= 0 s (0: no drive hold), got {command_timeout_s!r}")
    key = rl.load_key(key_file, create=True)
    seed = int(cfg.get("seed", 0))
    cell = setup.build_cell(cfg, seed)
    server = CellServer(cell, fingerprint=setup.cell_fingerprint(cfg), key=key, host=host, port=port, ft_protocol=ft_protocol,
                        ft_port=ft_port, truth=truth, seed=seed, max_duration_s=duration_s + 5.0,
                        command_timeout_s=command_timeout_s or None)
    sys.setswitchinterval(5e-4)  # the F/T device thread must not wait 5 ms for the GIL

    def ready(s):
        print(f"serve-cell: robot {s.link_url} ft {s.ft_url} period {s.T * 1e3:.2f} ms "
              f"truth {'on (sim-only)' if s.truth else 'off'} for {duration_s:g} s", file=out, flush=True)

    result = server.serve(duration_s, sessions, ready)
    print("serve-cell: loop " + json.dumps(result.stats.as_dict()), file=out, flush=True)
    return 1 if server.failure else 0
