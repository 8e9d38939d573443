"""`compliant run ... --view`: the run streamed to Rerun while it goes (the runner's `watch` hook).

`LiveView(cfg, sink)` is called with every logged row (`tasks.runner.Experiment`'s `watch`); every
`every`-th row (default: the control rate over `LIVE_FPS`, every 50th cycle at 250 Hz) it takes the
row just logged (`LogWriter.last_row`), poses its own copy of the run's cell with it
(`scene.Replay.apply_row`: a cell built from the same configuration and seed before the run, its own
`MjData`, so it never touches the plant's while the period's physics runs beside it) and buffers a
frame (`recording.Recorder`). Frames are sent every `FLUSH_S` of wall time (one Rerun call per
entity: a call costs about a millisecond however many frames it holds), and at `close`. The rate is
lower than a replay's (`DEFAULT_FPS`): posing a frame costs about 0.5 ms of Python on a loaded
2-core host, and Rerun's own threads take about as much again: 5 frames a second of the run (and a
send every 2 s) keep the stream under 10 % of the run (`bench.viewer` on a quiet host: 1.06x at 5,
1.14x at 10). The sink is the
native viewer (spawned) or an .rrd file; what is written is the same recording `compliant view`
writes of a finished run (entities: `recording`). `bench.viewer` measures what it costs a run.
"""

from __future__ import annotations

import time
import uuid
from pathlib import Path

from .recording import Recorder, rerun_module, save, spawn
from .scene import Replay

__all__ = ["LiveView", "FLUSH_S", "LIVE_FPS"]

FLUSH_S = 2.0   # wall seconds between sends
LIVE_FPS = 5.0  # frames per second of simulated time while a run streams


class LiveView:
    """The runner's `watch(ex, t, phase, e_pos, e_f)` that streams to Rerun; never stops the run.

    A failure of the stream (posing, buffering, sending, closing) ends the stream, not the run: it is
    kept as one line in `failed` (None while it streams) and nothing more is sent.

    `sink`: a path (an .rrd file, written), "spawn" (the native viewer, started if not running) or a
    `rerun.RecordingStream` already connected. `fps`: frames per second of simulated time.
    """

    def __init__(self, cfg: dict, sink, fps: float = LIVE_FPS, flush_s: float = FLUSH_S, name: str | None = None):
        rr = rerun_module()
        self.replay = Replay.from_config(cfg)
        self.every = max(1, int(round(1.0 / (fps * cfg["control.period_s"]))))
        if isinstance(sink, rr.RecordingStream):
            self.rec = sink
        else:
            self.rec = rr.RecordingStream("compliant", recording_id=str(uuid.uuid4()))
            if sink == "spawn":
                spawn(self.rec, rr)
            else:
                save(self.rec, Path(sink), rr)
        self.rec.send_recording_name(name or cfg.get("experiment.name", "run"))
        self.recorder = Recorder(self.rec, self.replay.model, rr)
        self.recorder.static()
        self.flush_s = float(flush_s)
        self._k = -1
        self._sent = time.perf_counter()
        self.busy_s = 0.0  # wall time spent in the frames' work and sends (`bench.viewer`)
        self.failed: str | None = None  # one line once the stream failed (it stops; the run does not)

    def __call__(self, ex, t, phase, e_pos, e_f) -> bool:
        self._k += 1
        if self.failed is not None or self._k % self.every:
            return False
        t0 = time.perf_counter()
        try:
            row = ex.log.last_row()
            self.replay.apply_row(row)
            self.recorder.add(row, self.replay.data)
            if t0 - self._sent >= self.flush_s:
                self.recorder.flush()
                self._sent = t0
        except Exception as e:  # noqa: BLE001  (the stream is a spectator: it stops, the run goes on)
            self.failed = f"the stream stopped at t = {float(t):.3f} s ({_one_line(e)})"
        self.busy_s += time.perf_counter() - t0
        return False

    def close(self) -> None:
        """Send what is left and close the stream (the file is complete after this); never raises."""
        t0 = time.perf_counter()
        try:
            if self.failed is None:
                self.recorder.close()
            self.rec.disconnect()
        except Exception as e:  # noqa: BLE001  (after the run: its log and results are written already)
            self.failed = self.failed or f"the stream failed at its close ({_one_line(e)})"
        self.busy_s += time.perf_counter() - t0


def _one_line(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}".replace("\n", " ")[:200]
