"""Fault injection on a plant, and the link monitor that detects what it injects.

`FaultyPlant(plant, faults)` wraps the runner's plant (the in-process
`sim.cell.Cell` or the networked `cell_client.UDPCell`) and applies the
`--fault` specs of `runtime.faults` in plant time (the reading's `t`, s):

  ft-nan@T[:D]      the F/T wrench is NaN (simulation's form of invalid data)
  ft-status@T[:D]   the F/T sample is flagged unusable (`ft_ok=False`, device status)
  ft-dropout@T:D    no new F/T sample: the last one (wrench, status, `ft_seq`) repeats
  packet-loss:P%    each joint-state datagram is lost with P (the previous state
                    repeats) and each torque datagram is lost with P (the plant
                    holds the last torque, ZOH); independent, seeded draws, counted
                    in the reading's `lost`. Networked, the datagrams themselves
                    are dropped (`UDPCell.inject_drops`), so the
                    link's sequence numbers show the gaps as a real loss would.
  overrun@T:D       in-process only: the controller stalls once for D, so the plant
                    runs ceil(D / T) extra periods on the held torque and the next
                    reading is that much later on the plant clock (`clock()`), which
                    the supervisor's watchdog sees. Networked runs inject overruns in
                    the real-time loop instead (`FixedRateLoop(faults=...)`).

`LinkMonitor` is the wrench-path and link check the runner calls once per
cycle, before the safety supervisor (`Experiment.monitor`). Its rules, with
`T` the control period and `stale_s` the configuration's `safety.stale_s`:

  1. a non-finite F/T wrench trips NON_FINITE at once;
  2. an F/T sample flagged unusable (`ft_ok` False: device status, saturation)
     trips NON_FINITE at once, with the device's reason;
  3. an F/T sample number (`ft_seq`) that has not advanced for more than
     `stale_s` trips STALE;
  4. a joint-state number (`seq`) that has not advanced for more than
     `stale_s` trips STALE;
  5. link loss: the reading's `lost` counts datagrams lost on the link
     (gaps in the STATE and TORQUE numbers; late or superseded datagrams are
     not lost). More than `max_lost` lost in the last `window` cycles trips
     STALE. Defaults (our choice): 5 in 50 cycles, more than 10 % of the
     cycles' packets over 0.2 s at 250 Hz. Periods the plant ran on a held
     torque (`held`) are counted, not judged: they also follow from timing,
     which the watchdog judges.

A trip goes through `SafetySupervisor.trip`, so the supervisor's safe state
applies in the same cycle, the event is in `safety.events` and the log's
`safety` column carries the reason code.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from ..control.safety import TripReason
from ..errors import ConfigError
from .contract import Reading
from .faults import Fault, FTDropout, FTNaN, FTStatus, Overrun, PacketLoss

PlantReading = Reading  # the name of `plant.Reading` before the plant contract had one reading type


_NAN6 = np.full(6, np.nan)
_NAN6.flags.writeable = False
_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False


class FaultyPlant:
    """Wraps a plant and applies faults to its readings and writes (see the module docstring).

    Everything else (config, home_q1, truth(), warnings(), counters, ...) is
    the wrapped plant's. `simulate_overrun` False leaves `overrun` faults to
    the real-time loop.
    """

    def __init__(self, plant, faults: tuple[Fault, ...], seed: int = 0, simulate_overrun: bool = True):
        self._p = plant
        self.faults = tuple(faults)
        for f in self.faults:
            if not isinstance(f, Fault):
                raise ConfigError(f"FaultyPlant needs parsed faults (runtime.faults.parse_fault), got {f!r}")
        ss = np.random.SeedSequence([int(seed), 0xFA]).spawn(2)
        self._rng_state, self._rng_torque = np.random.default_rng(ss[0]), np.random.default_rng(ss[1])
        self._loss = [f for f in self.faults if isinstance(f, PacketLoss)]
        self._stalls = sorted((f for f in self.faults if isinstance(f, Overrun)), key=lambda f: f.t_s) if simulate_overrun else []
        self._networked = hasattr(plant, "answers_seq")
        self.held = self.lost = 0  # in-process: torque periods held, datagrams lost by this wrapper
        self.injected = {"states_lost": 0, "torques_lost": 0, "ft_stale": 0, "ft_nan": 0, "ft_status": 0, "stalls": 0}
        self._inner_seq = None  # (seq, ft_seq) of the inner reading `_reading` was made from
        self._reading: Reading | None = None
        self._ft_last: Reading | None = None
        if self._networked and self._loss:  # drop the datagrams themselves
            plant.inject_drops(self._lose_state, self._lose_torque)

    def _lose_state(self, t: float) -> bool:
        lose = any(f.lose(t, self._rng_state.random()) for f in self._loss)
        self.injected["states_lost"] += lose
        return lose

    def _lose_torque(self, t: float) -> bool:
        lose = any(f.lose(t, self._rng_torque.random()) for f in self._loss)
        self.injected["torques_lost"] += lose
        return lose

    def __getattr__(self, name):  # config, home_q1, home_q2, plate_load_F, truth, warnings, counters, ...
        return getattr(self._p, name)

    def _active(self, cls, t: float) -> bool:
        return any(isinstance(f, cls) and f.active(t) for f in self.faults)

    # ------------------------------------------------------------------ plant interface
    def reset(self, *a, **kw):
        self._inner_seq, self._reading, self._ft_last = None, None, None
        self._p.reset(*a, **kw)
        return self.read()

    def read(self) -> Reading:
        """The inner plant's reading with the faults applied, once per new joint state or F/T sample.

        Keyed on both numbers: a networked cell can bring a new F/T sample with a repeated joint state
        (the controller's tick found no newer state), and that sample must reach the monitor. In
        process both advance together (`ft_seq = seq`).
        """
        r = self._p.read()
        key = (r.seq, r.ft_seq)
        if key != self._inner_seq or self._reading is None:
            self._inner_seq = key
            self._reading = self._apply(r)
        return self._reading

    def _apply(self, r: Reading) -> Reading:
        t, prev = r.t, self._reading
        if not self._networked and prev is not None and self._lose_state(t):
            self.lost += 1  # the joint state of this period never arrived
            r = replace(r, t=prev.t, q1=prev.q1, q2=prev.q2, seq=prev.seq)
        r = replace(r, held=r.held + self.held, lost=r.lost + self.lost)
        if self._ft_last is not None and self._active(FTDropout, t):
            self.injected["ft_stale"] += 1
            last = self._ft_last
            r = replace(r, wrench=last.wrench, raw=last.raw, status=last.status, ft_seq=last.ft_seq,
                        ft_ok=last.ft_ok, ft_reason=last.ft_reason)
        if self._active(FTNaN, t):
            self.injected["ft_nan"] += 1
            r = replace(r, wrench=_NAN6)
        if self._active(FTStatus, t):
            self.injected["ft_status"] += 1
            r = replace(r, ft_ok=False, ft_reason="device status non-zero (injected ft-status fault)")
        self._ft_last = r
        return r

    def write(self, tau1, tau2=None) -> None:
        if self._networked:
            self._p.write(tau1, tau2)
            return
        if self._loss and self._lose_torque(float(self._p.read().t)):  # the plant's time, not the (maybe stale) reading's
            self.held += 1  # the cell keeps the last torques (ZOH)
            self.lost += 1
            return
        self._p.write(tau1, tau2)

    def step(self):
        out = self._p.step()
        if self._stalls and self._reading is not None and self._stalls[0].t_s <= self._reading.t + 1e-12:
            f = self._stalls.pop(0)
            self.injected["stalls"] += 1
            for _ in range(max(1, math.ceil(f.duration_s / self._p.period_s - 1e-9))):
                out = self._p.step()  # the controller is stalled: the plant runs on the held torque
        return out

    def clock(self) -> float:
        """Plant time [s] of the newest reading: the in-process watchdog's clock."""
        return float(self._p.read().t)


@dataclass
class LinkLimits:
    """Thresholds of `LinkMonitor` (s; cycles). stale_s: the configuration's safety.stale_s."""

    stale_s: float = 0.02
    window: int = 50
    max_lost: int = 5
    late_factor: float = 1.5

    def __post_init__(self):
        if not (math.isfinite(self.stale_s) and self.stale_s > 0):
            raise ConfigError(f"LinkLimits.stale_s must be > 0 s, got {self.stale_s!r}")
        if not isinstance(self.window, int) or self.window < 1:
            raise ConfigError(f"LinkLimits.window must be an int >= 1 cycles, got {self.window!r}")
        if not isinstance(self.max_lost, int) or not 0 <= self.max_lost < self.window:
            raise ConfigError(f"LinkLimits.max_lost must be an int in [0, window), got {self.max_lost!r}")
        if not (math.isfinite(self.late_factor) and self.late_factor >= 1):
            raise ConfigError(f"LinkLimits.late_factor must be >= 1, got {self.late_factor!r}")


class LinkMonitor:
    """Per-cycle wrench-path and link checks (rules in the module docstring).

    Call `monitor(reading, t, safety)` once per control cycle, before the
    supervisor's step; `clock` is the time source that tells late cycles
    (the plant clock in-process, `time.perf_counter` in real time).
    """

    def __init__(self, period_s: float, limits: LinkLimits | None = None, clock=None):
        if not (math.isfinite(period_s) and period_s > 0):
            raise ConfigError(f"period_s must be > 0 s, got {period_s!r}")
        self.T = float(period_s)
        self.limits = limits or LinkLimits()
        self.clock = clock
        self._stale_cycles = int(math.floor(self.limits.stale_s / self.T + 1e-9))  # more than this trips
        self._window = deque(maxlen=self.limits.window)
        self._seq = self._ft_seq = self._held = self._lost = self._wall = None
        self.state_stale = self.ft_stale = 0  # consecutive cycles without a new sample
        # plant times (Reading.t) of the last reading with a new F/T sample and of the first one after it
        # without (None: the last one was new); a STALE trip keeps them in `stale_trip`
        self._ft_new_t = self._ft_gap_t = self._state_new_t = None
        self.stale_trip: dict | None = None
        self._w_good = None
        self.counts = {"cycles": 0, "states_not_new": 0, "ft_not_new": 0, "held": 0, "lost": 0, "late_cycles": 0}

    def __call__(self, reading, t: float, safety):
        """Check one reading, trip `safety` when a rule fires; return the reading the estimators may use.

        That is `reading` itself, except that a non-finite or unusable F/T
        wrench is replaced by the last usable one (the supervisor has tripped
        on it: nothing computes a command from it, and the compensation and
        filters do not get NaN).
        """
        c = self.counts
        c["cycles"] += 1
        now = self.clock() if self.clock is not None else None
        c["late_cycles"] += now is not None and self._wall is not None and now - self._wall > self.limits.late_factor * self.T
        self._wall = now
        seq, ft_seq = reading.seq, getattr(reading, "ft_seq", reading.seq)
        held, lost = getattr(reading, "held", 0), getattr(reading, "lost", 0)
        new_state = self._seq is None or seq != self._seq
        new_ft = self._ft_seq is None or ft_seq != self._ft_seq
        d_lost = max(0, lost - self._lost) if self._lost is not None else 0
        c["held"] += max(0, held - self._held) if self._held is not None else 0
        c["lost"] += d_lost
        self._seq, self._ft_seq, self._held, self._lost = seq, ft_seq, held, lost
        self.state_stale = 0 if new_state else self.state_stale + 1
        self.ft_stale = 0 if new_ft else self.ft_stale + 1
        if new_state:
            self._state_new_t = reading.t
        if new_ft:
            self._ft_new_t, self._ft_gap_t = reading.t, None
        elif self._ft_gap_t is None:
            self._ft_gap_t = reading.t
        c["states_not_new"] += not new_state
        c["ft_not_new"] += not new_ft
        self._window.append(d_lost)
        w = reading.wrench
        usable = math.isfinite(float(np.sum(w))) and getattr(reading, "ft_ok", True)
        if usable:
            self._w_good = w
        else:
            reading = replace(reading, wrench=self._w_good if self._w_good is not None else _ZERO6)
        if safety.tripped:
            return reading
        if not math.isfinite(float(np.sum(w))):
            safety.trip(TripReason.NON_FINITE, t, message="F/T wrench is not finite (NaN or inf from the sensor path)")
        elif not getattr(reading, "ft_ok", True):
            safety.trip(TripReason.NON_FINITE, t, message=f"F/T sample unusable: {getattr(reading, 'ft_reason', '') or 'flagged by the device'}")
        elif self.ft_stale > self._stale_cycles:
            self.stale_trip = {"stream": "ft", "last_new_t": self._ft_new_t, "first_not_new_t": self._ft_gap_t}
            safety.trip(TripReason.STALE, t, self.ft_stale * self.T, self.limits.stale_s,
                        f"F/T sample number has not advanced for {self.ft_stale} cycles ({self.ft_stale * self.T * 1e3:.0f} ms; "
                        f"last new sample with the state of plant time {self._ft_new_t:.3f} s)")
        elif self.state_stale > self._stale_cycles:
            self.stale_trip = {"stream": "state", "last_new_t": self._state_new_t, "first_not_new_t": self._state_new_t}
            safety.trip(TripReason.STALE, t, self.state_stale * self.T, self.limits.stale_s,
                        f"joint state has not advanced for {self.state_stale} cycles ({self.state_stale * self.T * 1e3:.0f} ms; "
                        f"last new state at plant time {self._state_new_t:.3f} s)")
        elif sum(self._window) > self.limits.max_lost:
            n = sum(self._window)
            safety.trip(TripReason.STALE, t, n, self.limits.max_lost,
                        f"robot link lost {n} datagrams in the last {len(self._window)} cycles (limit {self.limits.max_lost})")
        return reading

    def as_dict(self) -> dict:
        """The counters, and `stale_trip`: None, or the stream (\"ft\" or \"state\") whose STALE rule tripped with
        the plant times [s] (`Reading.t`, the plant's clock, which the faults use; the log's and the trip's `t`
        are the controller's) of its last new sample and of the first reading without one (for a joint
        state the same: a repeated state repeats its time)."""
        return {**self.counts, "stale_trip": self.stale_trip}
