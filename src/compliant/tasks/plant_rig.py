"""What `compliant run --plant/--ft/--fault` adds to an experiment run: the plant, its checks, its pacing.

    rig = PlantRig(cfg, plant="udp://127.0.0.1:50250", ft="netft://127.0.0.1:49152", faults=["packet-loss:5%"])
    ex = Experiment(cfg, out_dir, plant=rig.build(), monitor=rig.monitor, clock=rig.clock)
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

Real time (`run_realtime`): the experiment runs in a worker thread and a
`FixedRateLoop` in the calling thread; each loop cycle lets the worker run
one control cycle (`Pacer`). Before the loop starts, its phase is set half a
period after the arrival of the server's state datagrams, so each cycle
reads a state that has just arrived and its torques reach the server before
the server's next tick. The garbage collector is collected, frozen and
disabled here for the run (the loop's own handling would delay its start
and break the phase).

`metrics.json` gains `faults` (the specs), `injected` (what the fault layer
did), `monitor` (its counters) and, networked, `loop` (compute time and
lateness percentiles of the controller's loop), `link` (client, server and
F/T driver counters) and `ground_truth` ("sim-only channel" or "none"; with
none, `f_true`/`plate_*` are NaN in the log and `contact_lost_s` is null).
"""

from __future__ import annotations

import gc
import threading
import time
import urllib.parse

from ..drivers.netft import NetFTDriver
from ..drivers.wago import WagoFTReader
from ..drivers.wago_analog import WrenchScaling
from ..errors import ConfigError, DeviceError
from ..plant.faults import Overrun, parse_faults
from ..plant.faulty import FaultyPlant, LinkLimits, LinkMonitor
from ..runtime.cell_client import UDPCell
from ..runtime.loop import FixedRateLoop, LoopResult, LoopStats, OverrunPolicy
from ..runtime.robot_link import load_key
from . import setup

PLANT_SCHEMES = ("udp",)
FT_SCHEMES = ("netft", "modbus")


def _parse(url: str, schemes: tuple[str, ...], what: str) -> tuple[str, str, int]:
    form = " or ".join(f"{s}://HOST:PORT" for s in schemes)
    if not isinstance(url, str) or not url.strip():
        raise ConfigError(f"{what} URL must be a non-empty string like {form}, got {url!r}")
    try:
        p = urllib.parse.urlsplit(url.strip())
        port = p.port
    except ValueError as e:
        raise ConfigError(f"{what} URL {url!r}: {e}; valid: {form} with PORT in 1..65535") from e
    if p.scheme not in schemes:
        raise ConfigError(f"{what} URL {url!r}: scheme {p.scheme or '(none)'!r} is not supported; valid: {form}")
    if not p.hostname:
        raise ConfigError(f"{what} URL {url!r} has no host; valid: {form}")
    if port is None or not 1 <= port <= 65535:
        raise ConfigError(f"{what} URL {url!r} needs a port in 1..65535; valid: {form}")
    if p.path not in ("", "/") or p.query or p.fragment or p.username or p.password:
        raise ConfigError(f"{what} URL {url!r} must be exactly {form} (no path, query or user)")
    return p.scheme, p.hostname, port


def parse_plant_url(url: str) -> tuple[str, int]:
    """`udp://HOST:PORT` -> (host, port); ConfigError naming the bad part."""
    _, host, port = _parse(url, PLANT_SCHEMES, "--plant")
    return host, port


def parse_ft_url(url: str) -> tuple[str, str, int]:
    """`netft://HOST:PORT` or `modbus://HOST:PORT` -> (protocol, host, port)."""
    return _parse(url, FT_SCHEMES, "--ft")


def make_ft_sensor(protocol: str, host: str, port: int, cell_config, timeout_s: float = 0.001):
    """The F/T driver for a served cell: Net F/T (RDT, 1e6 counts per unit) or WAGO (the cell's analog gains)."""
    if protocol == "netft":
        return NetFTDriver(host, port, 1e6, 1e6, timeout_s=timeout_s)
    if protocol == "modbus":
        scaling = WrenchScaling.from_gains(cell_config.ft.wago_gains)
        return WagoFTReader(host, port, scaling=scaling, timeout_s=max(timeout_s, 0.002))
    raise ConfigError(f"F/T protocol {protocol!r} is invalid; valid: {', '.join(FT_SCHEMES)}")


class Pacer:
    """Hands one control cycle at a time from the loop's thread to the experiment's thread."""

    def __init__(self):
        self._go, self._done = threading.Semaphore(0), threading.Semaphore(0)
        self.waiting, self.finished = threading.Event(), threading.Event()
        self._ended = False

    def wait_tick(self) -> None:  # experiment thread
        self.waiting.set()
        self._go.acquire()
        if self._ended:
            raise DeviceError("the real-time loop ended before the experiment did")

    def cycle_done(self) -> None:  # experiment thread
        self._done.release()

    def finish(self) -> None:  # experiment thread, at its end
        self.finished.set()
        self._done.release()

    def cycle(self, k: int, t: float) -> bool:  # loop thread: the FixedRateLoop callback
        if self.finished.is_set():
            return False
        self._go.release()
        self._done.acquire()
        return not self.finished.is_set()

    def end(self) -> None:  # loop thread, after the loop
        self._ended = True
        self._go.release()


def _without_last(res: LoopResult) -> LoopResult:
    """Drop the final cycle, which held the experiment's post-processing (metrics, not control)."""
    s = res.stats
    if s.count < 2:
        return res
    overran = s.lateness_s[-1] + s.compute_s[-1] > s.period_s
    stats = LoopStats(s.period_s, s.compute_s[:-1].copy(), s.lateness_s[:-1].copy(), s.overruns - int(overran),
                      s.max_consecutive_overruns, s.missed_deadlines, s.gc_disabled, s.stalls)
    return LoopResult(stats, res.stop_reason, res.trip)


def run_realtime(fn, udp, *, duration_s: float, faults=(), overrun_policy: OverrunPolicy | None = None,
                 join_timeout_s: float = 30.0):
    """Run `fn()` (an experiment using `udp`) paced by a FixedRateLoop at udp.period_s; return (fn(), LoopResult).

    `duration_s` bounds the loop; `faults` are given to the loop (its
    `Overrun` faults stall a cycle). Exceptions of `fn` are re-raised here.
    """
    pacer = Pacer()
    udp.pace(pacer)
    box: dict = {}

    def work():
        try:
            box["value"] = fn()
        except BaseException as e:  # noqa: BLE001  re-raised in the caller's thread
            box["error"] = e
        finally:
            pacer.finish()

    th = threading.Thread(target=work, name="compliant-experiment", daemon=True)
    th.start()
    result = None
    gc_was_enabled = gc.isenabled()
    try:
        while not pacer.waiting.wait(0.05):
            if pacer.finished.is_set():
                break
        if not pacer.finished.is_set():
            # The loop's schedule starts one period after run() is called; with the garbage collector
            # handled here (collected, frozen, disabled) that call is the only delay, so the phase set
            # below holds. GC pauses reach ~20 ms (design.md): none during the run.
            loop = FixedRateLoop(period_s=udp.period_s, overrun_policy=overrun_policy or OverrunPolicy("count"),
                                 faults=tuple(faults), manage_gc=False)
            gc.collect()
            gc.freeze()
            gc.disable()
            T = udp.period_s
            arrival = udp.align()
            target = arrival + udp.phase_s  # first deadline: a state arrival + phase, whole periods later
            while target - T < time.perf_counter() + 0.002:
                target += T
            start = target - T
            time.sleep(max(0.0, start - time.perf_counter() - 0.001))
            while time.perf_counter() < start:
                pass
            result = loop.run(pacer.cycle, duration_s=duration_s)
            result.stats.gc_disabled = True
    finally:
        pacer.end()
        th.join(timeout=join_timeout_s)
        gc.unfreeze()
        if gc_was_enabled:
            gc.enable()
    if "error" in box:
        raise box["error"]
    if th.is_alive():
        raise DeviceError(f"the experiment thread did not end within {join_timeout_s:g} s of the loop")
    return box.get("value"), (_without_last(result) if result is not None and result.stop_reason == "callback" else result)



class PlantRig:
    """Validated `--plant`, `--ft`, `--fault` options of one run (ConfigError on bad ones, before any output).

    `key_file`: the robot link's shared key (None: `robot_link.default_key_path()`,
    which `$COMPLIANT_KEY_FILE` overrides), read when networked.
    """

    def __init__(self, cfg: dict, plant: str | None = None, ft: str | None = None, faults=(), key_file=None):
        self.cfg = cfg
        self.faults = parse_faults(list(faults or ()))
        self.net = self.key = None
        if plant is not None or ft is not None:
            if plant is None:
                raise ConfigError(f"--ft {ft!r} needs --plant udp://HOST:PORT: the in-process cell has its own sensor")
            if ft is None:
                raise ConfigError(f"--plant {plant!r} needs --ft netft://HOST:PORT or modbus://HOST:PORT: "
                                  "the robot link carries no wrench")
            if cfg["experiment.cell"] != "thesis":  # simplification: the robot link's cell client models the thesis cell
                raise ConfigError(f"--plant {plant!r}: a networked cell serves the thesis cell only (experiment.cell = 'thesis'); "
                                  f"scenario {cfg['experiment.name']!r} (experiment.cell = {cfg['experiment.cell']!r}) runs in process")
            self.net = (parse_plant_url(plant), parse_ft_url(ft))
            self.key = load_key(key_file)
        self.udp = None
        self.plant = None
        self.monitor = None  # LinkMonitor, and the watchdog's clock: set by build(), given to Experiment
        self.clock = None

    @property
    def networked(self) -> bool:
        return self.net is not None

    def build(self):
        """The plant for `Experiment(cfg, out_dir, plant=...)`."""
        cfg, seed = self.cfg, int(self.cfg.get("seed", 0))
        if self.net is not None:
            (host, port), (proto, ft_host, ft_port) = self.net
            cell_config = setup.cell_config(cfg)
            ft = make_ft_sensor(proto, ft_host, ft_port, cell_config)
            try:
                self.udp = UDPCell(cell_config, host, port, ft=ft, fingerprint=setup.cell_fingerprint(cfg), key=self.key)
            except BaseException:
                ft.close()
                raise
            base = self.udp
        else:
            base = setup.build_cell(cfg, seed)
        self.plant = FaultyPlant(base, self.faults, seed, simulate_overrun=self.net is None) if self.faults else base
        if self.net is not None:
            self.clock = time.perf_counter
        elif self.faults:
            self.clock = self.plant.clock
        else:
            self.clock = None
        # the watchdog (safety.watchdog_s) judges cycle gaps on `clock`; the monitor checks each reading
        self.monitor = LinkMonitor(cfg["control.period_s"], LinkLimits(stale_s=cfg["safety.stale_s"]), self.clock)
        return self.plant

    def _bound_s(self) -> float:
        return setup.expected_duration_s(self.cfg) + self.cfg["task.max_time_s"] + 10.0

    def run(self, ex, progress) -> dict:
        """Run the experiment `ex` (built on `self.plant`) and add this rig's metrics."""
        if self.net is None:
            metrics = ex.run(progress)
        else:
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
        if self.net is not None and metrics["injected"] and metrics["loop"] is not None:
            metrics["injected"]["stalls"] = metrics["loop"]["stalls"]  # networked, the loop injects them (FixedRateLoop)
        metrics["monitor"] = self.monitor.as_dict()
        return metrics

    def close(self) -> None:
        if self.udp is not None:
            self.udp.close()
