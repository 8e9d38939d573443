"""A run's video from its log: each frame's row applied to the cell model (`scene.Replay`), drawn offscreen.

    rp = Replay.from_run(run_dir)
    with FrameRenderer(rp, 640, 480, camera="cell") as fr:
        img = fr.frame(i)                       # (480, 640, 3) uint8, overlay included
    render_video(rp, "run.mp4", fps=30)         # imageio-ffmpeg's own ffmpeg, H.264

Headless. The OpenGL context is MuJoCo's EGL one (`MUJOCO_GL=egl`, the default
without a display) or OSMesa's (`MUJOCO_GL=osmesa`, or when EGL cannot start);
without either, one line names the Debian packages to install.

Speed (software rendering, llvmpipe, on a small machine). What the cell's
default look cost per 640x480 frame, measured on a 2-core machine: 4096 px
shadow maps ~220 ms, the floor plane's 5 cm render grid (25600 quads) ~12 ms,
MuJoCo's bitmap text 2-3 ms. The video therefore draws the cell without
shadows, reflections, skybox or haze, with a 1 m floor grid, 12x6 facets on
round primitives, no MSAA and no site markers (`draft_visuals`): a named
simplification of the look, not of the geometry (every geom and mesh of the
model is drawn at its size and pose; only the floor's grid lines, which no
physics reads, are coarser). The overlay's text is pasted into the read-back
frame from glyph tiles (`TextBlitter`). The frame is read back bottom-up and
ffmpeg (a second process, fed through a pipe while the next frame renders)
flips and encodes it; llvmpipe runs on one thread (`LP_NUM_THREADS=1` unless
set), the other core being ffmpeg's. `compliant bench` (section `render`)
measures the result.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..errors import CompliantError, ConfigError
from .scene import Replay

__all__ = ["VIEWS", "FrameRenderer", "render_video", "camera_names", "gl_context", "draft_visuals",
           "check_encoder", "open_writer", "INSTALL_VIEW", "RenderStats", "TextBlitter"]

INSTALL_VIEW = "pip install 'compliant[view]'"
INSTALL_GL = ("no OpenGL back end for offscreen rendering (MUJOCO_GL={gl}: {why}); install EGL or OSMesa, "
              "e.g. on Debian/Ubuntu `apt-get install libegl1 libgl1-mesa-dri` (EGL) or `apt-get install libosmesa6` "
              "(then MUJOCO_GL=osmesa)")
# named views besides the model's own cameras: (what they frame, azimuth [deg], elevation [deg], distance factor).
# MuJoCo's free camera looks along (cos az cos el, sin az cos el, sin el); distance factor 0: the tool view
VIEWS = {
    "cell": ("both arms, the tool and the work-piece", 115.0, -18.0, 0.85),
    "tool": ("robot 1's tool and the work-piece, close, following the tip", 130.0, -15.0, 0.0),
    "front": ("the cell from robot 1's side (looking along +y of W)", 90.0, -5.0, 0.8),
    "side": ("the cell from the side (looking along -x of W)", 180.0, -10.0, 0.8),
    "top": ("the cell from above", 90.0, -89.0, 0.8),
}
TOOL_VIEW_DISTANCE_M = 0.9
FLOOR_GRID_M = 1.0
SLICES, STACKS = 12, 6  # facets of the round primitives (MuJoCo's default 28, 16)


def draft_visuals(model: mujoco.MjModel, width: int, height: int) -> None:
    """The fast look (module doc), set on `model` in place: render-only fields, no physics reads them."""
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    model.vis.quality.shadowsize = 0
    model.vis.quality.offsamples = 0
    model.vis.quality.numslices = min(int(model.vis.quality.numslices), SLICES)
    model.vis.quality.numstacks = min(int(model.vis.quality.numstacks), STACKS)
    model.vis.headlight.ambient[:] = np.maximum(model.vis.headlight.ambient, 0.3)
    model.vis.headlight.diffuse[:] = np.maximum(model.vis.headlight.diffuse, 0.6)
    planes = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    model.geom_size[planes, 2] = np.maximum(model.geom_size[planes, 2], FLOOR_GRID_M)  # size[2]: render grid spacing


# ------------------------------------------------------------------ OpenGL context
def gl_context(width: int, height: int):
    """An offscreen GL context of MuJoCo's (EGL, else OSMesa); CompliantError with one line if none starts.

    `MUJOCO_GL` chooses (egl, osmesa, glfw); unset: egl without a display, then osmesa if EGL fails.
    """
    asked = os.environ.get("MUJOCO_GL", "").lower().strip()
    if asked in ("", "enable", "enabled", "on", "true", "1"):
        tries = ("egl", "osmesa") if not os.environ.get("DISPLAY") else ("glfw", "egl", "osmesa")
    else:
        tries = (asked,)
    # llvmpipe (Mesa's software rasterizer) on one thread: measured faster per frame on a loaded 2-core
    # machine (its threads wait on each other), and it leaves the other core to ffmpeg
    os.environ.setdefault("LP_NUM_THREADS", "1")
    errors = []
    for gl in tries:
        try:
            ctx = _context(gl, width, height)
        except Exception as e:  # noqa: BLE001  (ImportError, OSError, GL errors: each back end fails its own way)
            text = str(e).splitlines()[0] if str(e) else type(e).__name__
            errors.append(f"{gl}: {text[:90]}")
            continue
        return ctx
    raise CompliantError(INSTALL_GL.format(gl=asked or "unset", why="; ".join(errors)))


def _context(gl: str, width: int, height: int):
    if gl == "egl":
        _platform("egl")
        from mujoco.egl import GLContext  # noqa: PLC0415 (optional: EGL, only when a frame is drawn)
    elif gl == "osmesa":
        _platform("osmesa")
        from mujoco.osmesa import GLContext  # noqa: PLC0415 (optional: OSMesa, only when a frame is drawn)
        from OpenGL import osmesa  # noqa: PLC0415 (optional: PyOpenGL's OSMesa binding, with the line above)
        if not bool(osmesa.OSMesaCreateContextExt):  # checked first: a GLContext without it fails again in __del__
            raise OSError("libOSMesa is not installed")
    elif gl == "glfw":
        from mujoco.glfw import GLContext  # noqa: PLC0415 (optional: GLFW, only with a display)
    else:
        raise ValueError(f"MUJOCO_GL={gl!r} is not one of egl, osmesa, glfw")
    ctx = GLContext(width, height)
    ctx.make_current()
    return ctx


def _platform(name: str) -> None:
    """PyOpenGL binds one platform per process: a failed try of another is forgotten before this one."""
    if os.environ.get("PYOPENGL_PLATFORM", name) != name:
        for mod in [m for m in sys.modules if m == "OpenGL" or m.startswith("OpenGL.")]:
            del sys.modules[mod]
        for mod in [m for m in sys.modules if m.startswith(("mujoco.egl", "mujoco.osmesa"))]:
            del sys.modules[mod]
    os.environ["PYOPENGL_PLATFORM"] = name


# ------------------------------------------------------------------ cameras
def camera_names(model: mujoco.MjModel) -> list[str]:
    """What `--camera` takes: the named views, then the model's own cameras."""
    own = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, k) or f"camera{k}" for k in range(model.ncam)]
    return list(VIEWS) + own


def _scene_box(replay: Replay, rows) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box [m] of every body's origin, robot 1's tip and the work-piece over a few of `rows`."""
    d = replay.data
    pts = []
    for i in np.unique(np.asarray(rows)[np.linspace(0, len(rows) - 1, min(len(rows), 5)).astype(int)]):
        replay.apply(int(i))
        pts.append(d.xpos[1:].copy())
        pts.append(replay.tip_position()[None])
        X = replay.plate_pose()
        if X is not None:
            pts.append(X[None, :3, 3])
    p = np.concatenate(pts)
    return p.min(axis=0), p.max(axis=0)


class _Camera:
    """The frame's MjvCamera: a model camera (fixed) or a named view (free; "tool" follows the tip)."""

    def __init__(self, replay: Replay, name: str, rows, width: int, height: int):
        m = replay.model
        names = camera_names(m)
        if name not in names:
            raise ConfigError(f"--camera {name!r} is not a camera of this run; valid: {', '.join(names)}")
        self.cam = mujoco.MjvCamera()
        self.follow = False
        self.replay = replay
        if name not in VIEWS:
            self.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self.cam.fixedcamid = names.index(name) - len(VIEWS)
            return
        _, az, el, k = VIEWS[name]
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.azimuth, self.cam.elevation = az, el
        lo, hi = _scene_box(replay, rows)
        fovy = math.radians(float(m.vis.global_.fovy))
        aspect = width / height
        if k == 0.0:  # close on the tool: distance fixed, look-at on the tip (set per frame)
            self.follow = True
            self.cam.distance = TOOL_VIEW_DISTANCE_M
            return
        self.cam.lookat[:] = 0.5 * (lo + hi)
        radius = 0.5 * float(np.linalg.norm(hi - lo)) + 0.15  # the arms' links reach past their origins
        half = math.atan(math.tan(fovy / 2) * min(1.0, aspect))  # the narrower half-angle of the view
        self.cam.distance = k * radius / math.sin(half)

    def update(self) -> None:
        if self.follow:
            tip = self.replay.tip_position()
            X = self.replay.plate_pose()
            self.cam.lookat[:] = tip if X is None else 0.5 * (tip + X[:3, 3])


# ------------------------------------------------------------------ frames
class FrameRenderer:
    """Frames of `replay` at width x height [px] from `camera`, with the overlay (time, phase, force) unless off."""

    def __init__(self, replay: Replay, width: int = 640, height: int = 480, camera: str = "cell", overlay: bool = True,
                 rows=None):
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= 4096 or v % 2:
                raise ConfigError(f"frame {name} {v!r} px is not valid; valid: an even number of pixels in [16, 4096]")
        self.replay = replay
        self.width, self.height = int(width), int(height)
        self.overlay = bool(overlay)
        m = replay.model
        rows = replay.rows() if rows is None else rows
        self.camera = _Camera(replay, camera, rows, self.width, self.height)  # checked before any GL
        draft_visuals(m, self.width, self.height)
        self._gl = gl_context(self.width, self.height)
        self._scene = mujoco.MjvScene(m, maxgeom=max(1000, 2 * m.ngeom))
        for f in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                  mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_HAZE):
            self._scene.flags[f] = 0
        self._ctx = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        self._text = TextBlitter(max(9, round(self.height / 32)))
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._opt = mujoco.MjvOption()
        self._opt.sitegroup[:] = 0  # the model's sites (frames: tip, flange, sensor, plate) are markers, not bodies
        self._pert = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self.raw = np.empty((self.height, self.width, 3), dtype=np.uint8)  # the last frame, bottom row first

    def draw(self, i: int) -> np.ndarray:
        """Row i's frame into `raw` (bottom-up, as OpenGL reads it) and return `raw`."""
        rp = self.replay
        rp.apply(i)
        self.camera.update()
        mujoco.mjv_updateScene(rp.model, rp.data, self._opt, self._pert, self.camera.cam,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(self.raw, None, self._rect, self._ctx)
        if self.overlay:
            left, right = overlay_text(rp.signals(i))
            self._text.box(self.raw, left.split("\n"), right.split("\n"), top=False)
            self._text.box(self.raw, [rp.label], None, top=True)
        return self.raw

    def frame(self, i: int) -> np.ndarray:
        """Row i's frame, (height, width, 3) uint8, top row first (a new array)."""
        return np.flipud(self.draw(i)).copy()

    def close(self) -> None:
        if self._gl is not None:
            self._ctx.free()
            self._gl.free()
            self._gl = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class TextBlitter:
    """Lines of text on an opaque dark box in a bottom-up RGB frame, from glyph tiles rendered once (Pillow).

    The text is pasted into the read-back frame with NumPy, not drawn in GL: MuJoCo's bitmap text
    (`mjr_overlay`, `mjr_text`) cost 2-3 ms a 640x480 frame on llvmpipe, a third of the frame;
    the tiles cost ~0.2 ms. Each glyph is pre-blended on the box colour, so a paste is a copy."""

    BOX = (30, 30, 30)
    COLOURS = ((190, 190, 190), (255, 255, 255))  # labels, values

    def __init__(self, size_px: int):
        from PIL import Image, ImageDraw, ImageFont  # noqa: PLC0415 (heavy: Pillow, only when frames are drawn)

        font = ImageFont.load_default(size=size_px)
        asc, desc = font.getmetrics()
        self.line = asc + desc + 2
        self.pad = max(3, size_px // 3)
        self.tiles: list[dict[str, np.ndarray]] = [{}, {}]
        for k, colour in enumerate(self.COLOURS):
            for code in range(32, 127):
                c = chr(code)
                w = max(1, int(math.ceil(font.getlength(c))))
                img = Image.new("RGB", (w, self.line), self.BOX)
                ImageDraw.Draw(img).text((0, 1), c, font=font, fill=colour)
                self.tiles[k][c] = np.asarray(img)[::-1].copy()  # bottom row first, as the frame
        self._unknown = "?"

    def width(self, text: str, k: int = 1) -> int:
        t = self.tiles[k]
        return sum(t.get(c, t[self._unknown]).shape[1] for c in text)

    def _put(self, raw: np.ndarray, x: int, y: int, text: str, k: int) -> None:
        """Text with its bottom-left corner at column x, row y of the bottom-up frame (clipped)."""
        t = self.tiles[k]
        H, W = raw.shape[:2]
        for c in text:
            g = t.get(c, t[self._unknown])
            h, w = g.shape[:2]
            if x + w > W or y + h > H:
                return
            raw[y:y + h, x:x + w] = g
            x += w

    def box(self, raw: np.ndarray, left: list[str], right: list[str] | None, top: bool) -> None:
        H, W = raw.shape[:2]
        pad, lh = self.pad, self.line
        wl = max(self.width(t, 0) for t in left)
        wr = max(self.width(t) for t in right) if right else 0
        w = min(W, wl + (wr + 2 * pad if right else 0) + 2 * pad)
        h = min(H, len(left) * lh + 2 * pad)
        y0 = H - h if top else 0
        raw[y0:y0 + h, :w] = self.BOX
        for n, a in enumerate(left):
            y = y0 + h - pad - (n + 1) * lh
            self._put(raw, pad, y, a, 0 if right else 1)
            if right:
                self._put(raw, wl + 3 * pad, y, right[n], 1)


def overlay_text(s: dict) -> tuple[str, str]:
    """The overlay's two columns: labels and values (time, phase, force, errors)."""
    f = s["f_e"]
    e_pos = "-" if not math.isfinite(s["e_pos"]) else f"{1e3 * s['e_pos']:+.2f} mm"
    e_f = "-" if not math.isfinite(s["e_f"]) else f"{s['e_f']:+.2f} N"
    left = "t\nphase\nf_e\n|f_e|\ne_f\ne_pos"
    right = (f"{s['t']:.2f} s\n{s['phase_name']}\n({f[0]:+.1f}, {f[1]:+.1f}, {f[2]:+.1f}) N\n"
             f"{float(np.linalg.norm(f[:3])):.1f} N\n{e_f}\n{e_pos}")
    return left, right


# ------------------------------------------------------------------ video
def check_encoder():
    """imageio_ffmpeg (its own ffmpeg binary), or a ConfigError with one line naming the extra."""
    try:
        import imageio_ffmpeg  # noqa: PLC0415 (optional: the `view` extra)
    except ImportError:
        raise ConfigError(f"compliant render needs imageio-ffmpeg (it ships its own ffmpeg): {INSTALL_VIEW}") from None
    return imageio_ffmpeg


# H.264 for speed: x264's fastest preset without look-ahead or frame threads (measured at 640x480 on this
# 2-core machine: 4.6 ms a frame through the pipe against 12.7 ms for veryfast; files ~1.7x larger, same crf)
ENCODER_PARAMS = ("-vf", "vflip", "-preset", "ultrafast", "-tune", "zerolatency", "-crf", "23")


def open_writer(ffmpeg, out, size: tuple[int, int], fps: float):
    """imageio-ffmpeg's frame writer for bottom-up RGB frames (ffmpeg flips them), primed."""
    writer = ffmpeg.write_frames(str(out), tuple(size), fps=float(fps), codec="libx264", quality=None,
                                 macro_block_size=2, ffmpeg_log_level="error", output_params=list(ENCODER_PARAMS))
    return writer


@dataclass(frozen=True)
class RenderStats:
    frames: int
    video_s: float      # the video's length
    wall_s: float       # rendering and encoding
    out: Path

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else math.inf

    @property
    def x_real_time(self) -> float:
        return self.video_s / self.wall_s if self.wall_s > 0 else math.inf


def render_video(replay: Replay, out, fps: float = 30.0, camera: str = "cell", t_from=None, t_to=None,
                 size: tuple[int, int] = (640, 480), progress=None, overlay: bool = True) -> RenderStats:
    """Encode the rows of [t_from, t_to] at `fps` into the H.264 file `out`; `progress(k, n)` after each frame.

    Every input is checked before the file is opened. The video is written beside `out` (a hidden
    ``.<name>.tmp.mp4``) and renamed to it once whole: a failed or interrupted render leaves no partial
    `out`, and an earlier file of that name as it was.
    """
    ffmpeg = check_encoder()
    rows = replay.rows(t_from, t_to, fps)
    out = Path(out)
    tmp = out.with_name(f".{out.name}.tmp.mp4")  # ffmpeg takes the container from the suffix
    w, h = size
    t0 = time.perf_counter()
    with FrameRenderer(replay, w, h, camera, overlay, rows=rows) as fr:
        writer = open_writer(ffmpeg, tmp, (w, h), fps)
        done = False
        try:
            writer.send(None)
            for k, i in enumerate(rows):
                writer.send(fr.draw(int(i)))
                if progress is not None:
                    progress(k + 1, len(rows))
            done = True
        finally:
            writer.close()
            if done:
                os.replace(tmp, out)
            else:
                tmp.unlink(missing_ok=True)
    wall = time.perf_counter() - t0
    return RenderStats(len(rows), len(rows) / float(fps), wall, out)
