"""`compliant view RUN [--save FILE] [--fps N] [--from S] [--to S]` and what `run --view` needs.

The run's Rerun recording (`viewer.recording`): with `--save FILE` written to FILE (an .rrd, which
`rerun FILE` or the web viewer opens, on any machine); without it streamed to the native viewer,
which is spawned where there is a display. Headless without `--save`: one line saying so. Every
check comes before anything is written; the file is written beside its name and renamed at the end,
so a failed or interrupted recording leaves no partial FILE.
"""

from __future__ import annotations

import os
import sys
import uuid
from pathlib import Path

from ..analysis.log import LOG_DIRNAME
from ..errors import ConfigError
from ..viewer.live import LiveView
from ..viewer.recording import DEFAULT_FPS, record_replay, rerun_module, spawn
from ..viewer.recording import save as save_to
from ..viewer.scene import Replay
from .outdirs import check_out_file

VIEW_FILE = "view.rrd"  # `run --view` on a machine without a display: the stream goes to <run>/view.rrd


def has_display() -> bool:
    """Whether a native viewer window can open here (X11 or Wayland on Linux; always on macOS, Windows)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _check_save(save: str, run_dir) -> Path:
    path = Path(save)
    if path.suffix != ".rrd":
        raise ConfigError(f"--save {save!r}: valid: a file name ending in .rrd (a Rerun recording)")
    check_out_file(path, "--save")
    if path.absolute().parent.resolve() == (Path(run_dir) / LOG_DIRNAME).resolve():
        raise ConfigError(f"--save {save!r} is inside the run's log folder; valid: a file outside {LOG_DIRNAME}/")
    return path


def cmd_view(args) -> int:
    rr = rerun_module()
    save = None if args.save is None else _check_save(args.save, args.run_dir)
    if save is None and not has_display():
        raise ConfigError("no display here for the viewer: write the recording with --save FILE.rrd, then open it "
                          "where there is one (rerun FILE.rrd) or serve it to a browser here "
                          "(rerun --serve-web --bind 127.0.0.1 FILE.rrd, then http://127.0.0.1:9090)")
    replay = Replay.from_run(args.run_dir)
    fps = DEFAULT_FPS if args.fps is None else args.fps
    rows = replay.rows(args.t_from, args.t_to, fps)
    rec = rr.RecordingStream("compliant", recording_id=str(uuid.uuid4()))
    tmp = None
    if save is None:
        spawn(rec, rr)
    else:
        tmp = save.with_name(f".{save.name}.tmp")
        save_to(rec, tmp, rr)
    rec.send_recording_name(replay.label)
    try:
        r = record_replay(replay, rows, rec, rr)
        rec.disconnect()
    except BaseException:
        rec.disconnect()
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise
    where = "the viewer"
    if tmp is not None:
        os.replace(tmp, save)
        where = f"{save} ({save.stat().st_size / 1e6:.1f} MB; open it with `rerun {save}`)"
    print(f"{replay.label}: {r.frames} frames, t = {r.t_first:.3f} .. {r.t_last:.3f} s, to {where}")
    return 0


def live_view(args, cfgs, outs) -> list:
    """`run --view`: one LiveView per run (None without --view), checked before any run starts."""
    if not getattr(args, "view", False):
        return [None] * len(cfgs)
    rr = rerun_module()
    if getattr(args, "plant", None) is not None or getattr(args, "fault", None):
        raise ConfigError("--view streams a run of the in-process cell; valid: without --plant and --fault "
                          "(view a networked or faulted run afterwards: compliant view RUN)")
    return [_LazyView(cfg, out, rr) for cfg, out in zip(cfgs, outs)]


class _LazyView:
    """A LiveView made when its run starts (its file goes into the run's folder, created by then).

    With a display the viewer is spawned here, before any run folder is made or emptied: a viewer
    that cannot start is one line and leaves every folder as it was (an --overwrite's earlier run too).
    """

    def __init__(self, cfg, out, rr):
        self.cfg, self.out = cfg, Path(out)
        self._rec = None
        if has_display():
            self.sink = "spawn"
            self._rec = rr.RecordingStream("compliant", recording_id=str(uuid.uuid4()))
            spawn(self._rec, rr)
        else:
            self.sink = self.out / VIEW_FILE
        self.view = None

    def start(self):
        self.view = LiveView(self.cfg, self.sink if self._rec is None else self._rec)
        return self.view

    def close(self) -> str:
        if self.view is not None:
            self.view.close()
            if self.view.failed is not None:
                return f"{self.view.failed}; the run's log is whole: compliant view {self.out}"
        return "streamed to the viewer" if self.sink == "spawn" else f"streamed to {self.sink} (no display; rerun {self.sink})"
