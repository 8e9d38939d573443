"""What `compliant run --plant/--ft/--fault` adds to an experiment run: the plant, its checks, its pacing.

    rig = PlantRig(cfg, plant="udp://127.0.0.1:50250", ft="netft://127.0.0.1:49152", faults=["packet-loss:5%"])
    ex = Experiment(cfg, out_dir, plant=rig.build())
    metrics = rig.run(ex, progress)          # real time when networked
    rig.close()

In-process (no `plant`), faults wrap the simulated cell (`FaultyPlant`); the
safety supervisor's watchdog then runs on the plant clock, so a simulated
controller stall (`overrun@T:D`) shows as the gap it causes. Networked, the
plant is a `UDPCell` to `compliant serve-cell`, the controller is paced by a
`FixedRateLoop` (which also injects `overrun` stalls), and the watchdog runs
on the wall clock (`time.perf_counter`). With either clock the watchdog trips
when the gap between two cycles exceeds the larger of its default (2.5
control periods) and `safety.stale_s` (a gap is a measurement that stopped
advancing; on a general-purpose OS, raise `safety.stale_s` above the
scheduler's stalls, see docs/hardware.md). In both, a `LinkMonitor` checks
the wrench path and the link every cycle before the supervisor.

`metrics.json` gains `faults` (the specs), `injected` (what the fault layer
did), `monitor` (its counters) and, networked, `loop` (compute time and
lateness percentiles of the controller's loop), `link` (client, server and
F/T driver counters) and `ground_truth` ("sim-only channel" or "none"; with
none, `f_true`/`plate_*` are NaN in the log and `contact_lost_s` is null).
"""

from __future__ import annotations

import time

from ..errors import ConfigError
from .faults import Overrun, parse_faults
from .plant_faults import FaultyPlant, LinkLimits, LinkMonitor


class PlantRig:
    """Validated `--plant`, `--ft`, `--fault` options of one run (ConfigError on bad ones, before any output)."""

    def __init__(self, cfg: dict, plant: str | None = None, ft: str | None = None, faults=()):
        from .cell_client import parse_ft_url, parse_plant_url  # noqa: PLC0415

        self.cfg = cfg
        self.faults = parse_faults(list(faults or ()))
        self.net = None
        if plant is not None or ft is not None:
            if plant is None:
                raise ConfigError(f"--ft {ft!r} needs --plant udp://HOST:PORT: the in-process cell has its own sensor")
            if ft is None:
                raise ConfigError(f"--plant {plant!r} needs --ft netft://HOST:PORT or modbus://HOST:PORT: "
                                  "the robot link carries no wrench")
            self.net = (parse_plant_url(plant), parse_ft_url(ft))
        self.udp = None
        self.plant = None
        self.monitor = None

    @property
    def networked(self) -> bool:
        return self.net is not None

    def build(self):
        """The plant for `Experiment(cfg, out_dir, plant=...)`."""
        from ..tasks import setup  # noqa: PLC0415

        cfg, seed = self.cfg, int(self.cfg.get("seed", 0))
        if self.net is not None:
            from .cell_client import UDPCell, make_ft_sensor  # noqa: PLC0415
            from .cell_server import cell_fingerprint  # noqa: PLC0415

            (host, port), (proto, ft_host, ft_port) = self.net
            cell_config = setup.cell_config(cfg)
            ft = make_ft_sensor(proto, ft_host, ft_port, cell_config)
            try:
                self.udp = UDPCell(cell_config, host, port, ft=ft, fingerprint=cell_fingerprint(cfg))
            except BaseException:
                ft.close()
                raise
            base = self.udp
        else:
            base = setup.build_cell(cfg, seed)
        self.plant = FaultyPlant(base, self.faults, seed, simulate_overrun=self.net is None) if self.faults else base
        return self.plant

    def _bound_s(self) -> float:
        from ..tasks import setup  # noqa: PLC0415

        return setup.expected_duration_s(self.cfg) + self.cfg["task.max_time_s"] + 10.0

    def run(self, ex, progress) -> dict:
        """Run the experiment `ex` (built on `self.plant`) and add this rig's metrics."""
        cfg = self.cfg
        if self.net is not None:
            clock = time.perf_counter
        elif self.faults:
            clock = self.plant.clock
        else:
            clock = None
        ex.safety.clock = clock
        if clock is not None:  # a cycle gap is measurements not advancing: the stale limit applies to it too
            ex.safety.watchdog_s = max(ex.safety.watchdog_s, cfg["safety.stale_s"])
        self.monitor = ex.monitor = LinkMonitor(cfg["control.period_s"], LinkLimits(stale_s=cfg["safety.stale_s"]), clock)
        if self.net is None:
            metrics = ex.run(progress)
        else:
            from .cell_client import run_realtime  # noqa: PLC0415

            stalls = [f for f in self.faults if isinstance(f, Overrun)]
            metrics, loop = run_realtime(lambda: ex.run(progress), self.udp, duration_s=self._bound_s(), faults=stalls)
            self.udp.finish()
            metrics["loop"] = loop.stats.as_dict() if loop is not None else None
            metrics["link"] = self.udp.stats()
            truth = self.udp.welcome is not None and self.udp.welcome.truth
            metrics["ground_truth"] = "sim-only channel" if truth else "none"
            if not truth:
                metrics["contact_lost_s"] = None  # no true contact force on hardware
        metrics["faults"] = [f.spec for f in self.faults]
        metrics["injected"] = dict(self.plant.injected) if isinstance(self.plant, FaultyPlant) else {}
        metrics["monitor"] = self.monitor.as_dict()
        return metrics

    def close(self) -> None:
        if self.udp is not None:
            self.udp.close()
