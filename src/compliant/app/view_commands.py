"""`compliant render`: a finished run's video (compliant.viewer)."""

from __future__ import annotations

import sys
from pathlib import Path

from ..analysis.log import LOG_DIRNAME
from ..errors import ConfigError
from ..viewer.render import check_encoder, render_video
from ..viewer.scene import Replay
from .outdirs import check_out_file

DEFAULT_VIDEO = "render.mp4"


class RenderProgress:
    """A bar on a terminal; one line per `step_pct` % otherwise (a log file or CI); nothing when quiet."""

    def __init__(self, name: str, enabled: bool, stream=None, step_pct: int = 10):
        self.stream = sys.stderr if stream is None else stream
        self.name, self.enabled, self.step = name, enabled, step_pct
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(enabled and isatty and isatty())
        self._last = -1

    def __call__(self, k: int, n: int) -> None:
        if not self.enabled:
            return
        pct = 100 * k // n
        if self.tty:
            if pct != self._last:
                bar = "#" * (pct // 4) + "-" * (25 - pct // 4)
                self.stream.write(f"\r{self.name:20s} [{bar}] {pct:3d}%  frame {k}/{n}")
                if k == n:
                    self.stream.write("\n")
                self.stream.flush()
        elif pct // self.step != self._last // self.step or k == n:
            if pct != self._last:
                self.stream.write(f"{self.name}: {pct}% (frame {k}/{n})\n")
                self.stream.flush()
        self._last = pct


def _check_out(run_dir: Path, out: Path) -> None:
    check_out_file(out, "--out")
    if out.suffix.lower() != ".mp4":
        raise ConfigError(f"--out {str(out)!r} is not an .mp4 file; valid: a file name ending in .mp4")
    if out.absolute().parent.resolve() == (run_dir / LOG_DIRNAME).resolve():
        raise ConfigError(f"--out {str(out)!r} is inside the run's log folder; valid: a file outside {LOG_DIRNAME}/")


def cmd_render(args) -> int:
    run_dir = Path(args.run_dir)
    check_encoder()  # before minutes of anything else: the one line naming the extra
    if not run_dir.is_dir():
        raise ConfigError(f"run directory {str(run_dir)!r} does not exist or is not a folder; give a folder written by `compliant run`")
    out = Path(args.out) if args.out else run_dir / DEFAULT_VIDEO
    _check_out(run_dir, out)
    replay = Replay.from_run(run_dir)
    replay.rows(args.t_from, args.t_to, args.fps)  # a bad range is refused here, before any GL or file
    progress = RenderProgress(replay.cfg.get("experiment.name", run_dir.name), not args.quiet)
    s = render_video(replay, out, fps=args.fps, camera=args.camera, t_from=args.t_from, t_to=args.t_to,
                     size=args.size, progress=progress)
    w, h = args.size
    print(f"{out}: {s.frames} frames, {s.video_s:.1f} s at {args.fps:g} fps, {w}x{h}, camera {args.camera}; "
          f"rendered in {s.wall_s:.1f} s ({s.frames_per_s:.0f} frames/s, {s.x_real_time:.1f}x real time)")
    return 0
