"""A run as a Rerun recording: the cell in 3D and its signals on one `time` timeline.

Why Rerun (docs/user-guide.md, "Replay in 3D"): a recording is a file
(`.rrd`) that its native or web viewer opens, and the viewer shows 3D
transforms, meshes and time series on one timeline to scrub; robotics
groups already use it. MuJoCo's own viewer has no time-series panel or
timeline and needs a display; Meshcat has no time-series panel.

What a recording holds (entity paths):

- ``world/cell/<body>``: every body of the cell's MuJoCo model (the model
  the run simulated: both arms, the tool, the work-piece) as a transform
  per frame (`data.xpos`, `data.xquat`, so in W), and below it, static,
  one entity per geom: ``world/cell/<body>/geom<k>`` with its pose in the
  body and its shape (boxes, spheres and ellipsoids, capsules, cylinders,
  planes as thin boxes, meshes as `Mesh3D`), colored as in the model.
  Height fields are left out (no cell has one).
- ``world/paths/ref/s<NNNN>`` and ``world/paths/tip/s<NNNN>``: the
  reference path `p_ref` and the actual tip trace `p` as line strips, cut
  into segments of `SEGMENT_S` seconds so that at any time the trace shows
  up to that time without a strip of the whole run being logged per frame.
- ``world/f_e``: the contact force `f_e` (its force part) as an arrow at
  the tip, `FORCE_SCALE_M_PER_N` metres per newton (1 cm per N: 30 N draws
  30 cm).
- ``world/C``: the compliance frame in use, at the tip, with its axes:
  from the log's `frame_euler` columns where the run had a moving frame,
  else W's axes (the thesis's fixed frame; a scenario's surface frame is
  not in its log, a simplification).
- ``signals/force_n`` (two series: f_e and f_ref along y_C, or, where the
  log has no frame, along the force reference's direction, the contact axis),
  ``signals/e_f_n``, ``signals/e_pos_mm``, ``signals/e_rot_deg`` (three
  series: tip orientation minus its reference, XYZ Euler angles, wrapped),
  ``signals/phase`` (the code) and ``events/phase`` (a text line at each
  change of phase).

Frames are decimated: the caller gives the rows (`Replay.rows(fps=...)` for
a log, every k-th control cycle while a run streams).
"""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa

from ..analysis.log import PHASE_NAMES
from ..analysis.stream import log_chunks, log_groups
from ..errors import ConfigError
from ..spatial import euler_to_rot

__all__ = ["FORCE_SCALE_M_PER_N", "SEGMENT_S", "DEFAULT_FPS", "AXES_M", "INSTALL", "rerun_module", "spawn", "save", "blueprint",
           "Recorder",
           "body_entities", "record_replay", "ROW_GROUPS"]

FORCE_SCALE_M_PER_N = 0.01  # the force arrow: 1 cm per newton
SEGMENT_S = 2.0             # the path strips' segment length [s]
DEFAULT_FPS = 30.0          # frames per second of the recording (of simulated time)
AXES_M = 0.1                # length of the compliance frame's axes [m]
INSTALL = "pip install 'compliant[view]'"

_PATH_RGB = {"ref": [40, 160, 40], "tip": [200, 30, 30]}
_G = None  # mujoco.mjtGeom values, filled on first use


def rerun_module():
    """`import rerun`, or a one-line ConfigError naming the extra that installs it."""
    try:
        import rerun  # noqa: PLC0415 (optional: the compliant[view] extra)
    except ImportError:
        raise ConfigError(f"the 3D viewer needs rerun-sdk, which is not installed: {INSTALL}") from None
    return rerun


def blueprint(rr):
    """The viewer's layout: the cell in 3D on the left, the signals stacked on the right, the phases below."""
    import rerun.blueprint as rrb  # noqa: PLC0415 (optional: the compliant[view] extra)

    series = [rrb.TimeSeriesView(origin=f"/signals/{k}", name=name) for k, name in (
        ("force_n", "force along y_C [N]"), ("e_f_n", "force error [N]"), ("e_pos_mm", "position error [mm]"),
        ("e_rot_deg", "orientation error [deg]"), ("phase", "phase"))]
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Vertical(rrb.Spatial3DView(origin="/world", name="cell"), rrb.TextLogView(origin="/events", name="phases"),
                     row_shares=[4, 1]),
        rrb.Vertical(*series), column_shares=[3, 2]), collapse_panels=True)


def save(rec, path, rr) -> None:
    """Write `rec` to the .rrd file `path`, with the layout (`blueprint`)."""
    rec.save(path, default_blueprint=blueprint(rr))


VIEWER_PORT = 9876  # Rerun's default: a viewer already listening there is reused


def spawn(rec, rr=None, port: int = VIEWER_PORT) -> None:
    """Stream `rec` to the native viewer, started if it is not running; one line if it cannot start.

    The viewer is started listening on 127.0.0.1 only (`--bind`; Rerun's own `spawn` leaves it on
    every interface), through Rerun's spawn helper so that its wait for the port and its reuse of a
    running viewer stay Rerun's; then `rec` connects to it over loopback. The helper is private to
    rerun-sdk (`rerun._spawn`): the `view` extra pins the minor version it was checked with.
    """
    rr = rerun_module() if rr is None else rr
    try:
        from rerun._spawn import _spawn_viewer  # noqa: PLC0415 (optional: the view extra)

        _spawn_viewer(port=port, extra_args=["--bind", "127.0.0.1"])
        rec.connect_grpc(f"rerun+http://127.0.0.1:{port}/proxy", default_blueprint=blueprint(rr))
    except Exception as e:  # noqa: BLE001  (whatever the viewer's start raises: one line, no traceback)
        raise ConfigError(f"the native viewer could not be started ({type(e).__name__}: {e}); "
                          "write the recording with --save FILE.rrd instead".replace("\n", " ")) from None


def body_entities(model) -> list[str]:
    """Entity path of every body but the world (index 1..nbody-1): ``world/cell/<name>``.

    A body name is kept as a path (``r1/link1`` -> ``world/cell/r1/link1``) unless one body's path
    would be the parent of another's (then the child would inherit its transform): then every
    ``/`` becomes ``.``. Unnamed bodies are ``body<i>``.
    """
    names = [model.body(i).name or f"body{i}" for i in range(model.nbody)]
    paths = [f"world/cell/{n}" for n in names]
    nested = any(b.startswith(a + "/") for a in paths for b in paths)
    if nested:
        paths = [f"world/cell/{n.replace('/', '.')}" for n in names]
    return paths


def _geom_types():
    global _G
    if _G is None:
        import mujoco  # noqa: PLC0415 (heavy; a recording always has a model)

        g = mujoco.mjtGeom
        _G = {"plane": int(g.mjGEOM_PLANE), "hfield": int(g.mjGEOM_HFIELD), "sphere": int(g.mjGEOM_SPHERE),
              "capsule": int(g.mjGEOM_CAPSULE), "ellipsoid": int(g.mjGEOM_ELLIPSOID),
              "cylinder": int(g.mjGEOM_CYLINDER), "box": int(g.mjGEOM_BOX), "mesh": int(g.mjGEOM_MESH)}
    return _G


def _rgba(model, g) -> list[int]:
    mat = int(model.geom_matid[g])
    rgba = model.mat_rgba[mat] if mat >= 0 and np.allclose(model.geom_rgba[g], (0.5, 0.5, 0.5, 1.0)) else model.geom_rgba[g]
    return [int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgba]


def _xyzw(wxyz) -> list[float]:
    return [float(wxyz[1]), float(wxyz[2]), float(wxyz[3]), float(wxyz[0])]


def geom_archetype(rr, model, g):
    """The Rerun archetype of geom g in its own frame (None: a type not drawn, a height field)."""
    G = _geom_types()
    kind = int(model.geom_type[g])
    s = model.geom_size[g]
    color = [_rgba(model, g)]
    if kind == G["box"]:
        return rr.Boxes3D(half_sizes=[s[:3]], colors=color, fill_mode="solid")
    if kind == G["sphere"]:
        return rr.Ellipsoids3D(half_sizes=[[s[0]] * 3], colors=color, fill_mode="solid")
    if kind == G["ellipsoid"]:
        return rr.Ellipsoids3D(half_sizes=[s[:3]], colors=color, fill_mode="solid")
    if kind == G["capsule"]:  # MuJoCo: centred, half-length s[1] along z; Rerun: from the origin along +z
        return rr.Capsules3D(lengths=[2 * s[1]], radii=[s[0]], translations=[[0.0, 0.0, -s[1]]], colors=color,
                             fill_mode="solid")
    if kind == G["cylinder"]:  # both centred on the origin, along z
        return rr.Cylinders3D(lengths=[2 * s[1]], radii=[s[0]], colors=color, fill_mode="solid")
    if kind == G["plane"]:  # infinite in MuJoCo where size is 0: drawn 4 m x 4 m
        hx, hy = (float(s[0]) or 2.0), (float(s[1]) or 2.0)
        return rr.Boxes3D(half_sizes=[[hx, hy, 1e-4]], centers=[[0.0, 0.0, -1e-4]], colors=color, fill_mode="solid")
    if kind == G["mesh"]:
        k = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[k]), int(model.mesh_vertnum[k])
        f0, nf = int(model.mesh_faceadr[k]), int(model.mesh_facenum[k])
        return rr.Mesh3D(vertex_positions=np.asarray(model.mesh_vert[v0:v0 + nv], dtype=np.float32),
                         triangle_indices=np.asarray(model.mesh_face[f0:f0 + nf], dtype=np.uint32),
                         albedo_factor=color[0])
    return None


def _wrap(a) -> np.ndarray:
    return (np.asarray(a, float) + math.pi) % (2 * math.pi) - math.pi


# a buffered frame's values, in this order (`Recorder.add`): scalars, then 3-vectors
_SCALARS = ("t", "phase", "e_pos", "e_f")
_VECTORS = ("p", "p_ref", "f_e", "f_ref", "euler", "euler_ref", "frame_euler")
_COL = {k: i for i, k in enumerate(_SCALARS)} | {k: slice(4 + 3 * j, 7 + 3 * j) for j, k in enumerate(_VECTORS)}
_WIDTH = len(_SCALARS) + 3 * len(_VECTORS)


def _growing_strips(rr, pts, lengths):
    """The strips pts[:L] for each L of `lengths`, as one Arrow array (Rerun converts a list of strips one
    strip at a time, some 70 us each)."""
    lengths = np.asarray(lengths, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    take = np.arange(int(lengths.sum())) - np.repeat(starts, lengths)
    flat = np.ascontiguousarray(pts[take], dtype=np.float32).ravel()
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32)
    dtype = rr.components.LineStrip3DBatch._ARROW_DATATYPE
    vec3 = dtype.value_type  # fixed_size_list<float32 not null>[3]
    points = pa.FixedSizeListArray.from_arrays(pa.array(flat, type=pa.float32()), type=vec3)
    return pa.ListArray.from_arrays(pa.array(offsets), points, type=dtype)


class Recorder:
    """Writes a cell's frames to a Rerun `RecordingStream` `rec`, in batches.

    `model`: the cell's MuJoCo model. `static()` logs its geometry once; `add(row, data)` buffers one
    instant (a log row's groups: t, phase, p, p_ref, euler, euler_ref, f_e, f_ref, e_pos, e_f and, if
    present, frame_euler; `data` posed at that row with its kinematics done: `xpos`, `xquat`): a copy
    into preallocated arrays, nothing more. `flush()` sends what was added, one `send_columns` per
    entity: a Rerun call costs about a millisecond whatever its length, so one a frame and entity would
    cost some 20 ms a frame. It flushes by itself every `batch` frames; `close()` flushes and closes.
    """

    def __init__(self, rec, model, rr=None, segment_s: float = SEGMENT_S, batch: int = 2048):
        self.rr = rerun_module() if rr is None else rr
        self.rec = rec
        self.model = model
        self.segment_s = float(segment_s)
        self.bodies = body_entities(model)
        self.frames = 0
        self.t_first = self.t_last = None
        self._phase = None
        self._last = {"ref": None, "tip": None}  # each path's current segment: (its points so far, its index)
        self._buf = np.full((int(batch), _WIDTH), np.nan)
        self._pose = np.empty((int(batch), model.nbody - 1, 7))
        self._n = 0

    def static(self) -> None:
        rr, rec, m = self.rr, self.rec, self.model
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        counts = [0] * m.nbody
        for g in range(m.ngeom):
            arch = geom_archetype(rr, m, g)
            b = int(m.geom_bodyid[g])
            if arch is None:
                continue
            path = f"{self.bodies[b]}/geom{counts[b]}"
            counts[b] += 1
            rec.log(path, rr.Transform3D(translation=m.geom_pos[g], quaternion=_xyzw(m.geom_quat[g])), arch,
                    static=True)
        rec.log("world/C", rr.TransformAxes3D(AXES_M), static=True)
        rec.log("signals/force_n", rr.SeriesLines(colors=[[200, 30, 30], [40, 160, 40]], names=["f_e", "f_ref"]),
                static=True)
        rec.log("signals/e_rot_deg", rr.SeriesLines(names=["phi", "theta", "psi"]), static=True)

    def add(self, row, data) -> None:
        """Buffer one instant: `row` its logged values (group -> value), `data` the model posed at it."""
        i = self._n
        b = self._buf[i]
        for k in _SCALARS:
            b[_COL[k]] = row[k]
        for k in _VECTORS[:-1]:
            b[_COL[k]] = row[k][:3]
        fe = row.get("frame_euler")
        b[_COL["frame_euler"]] = np.nan if fe is None else fe
        pose = self._pose[i]
        pose[:, :3] = data.xpos[1:]
        pose[:, 3:] = data.xquat[1:]
        self._n = i + 1
        if self._n == len(self._buf):
            self.flush()

    def flush(self) -> None:
        """Send the buffered frames (one call per entity)."""
        K = self._n
        if K == 0:
            return
        rr, rec = self.rr, self.rec
        B = self._buf[:K]
        t = B[:, 0].copy()
        self.frames += K
        self.t_first = float(t[0]) if self.t_first is None else self.t_first
        self.t_last = float(t[-1])
        idx = [rr.TimeColumn("time", duration=t)]
        pose = self._pose[:K]
        xyzw = pose[:, :, [4, 5, 6, 3]]  # MuJoCo's w x y z -> Rerun's x y z w
        for b in range(1, self.model.nbody):
            rec.send_columns(self.bodies[b], indexes=idx,
                             columns=rr.Transform3D.columns(translation=pose[:, b - 1, :3], quaternion=xyzw[:, b - 1]))
        p, f, f_ref = B[:, _COL["p"]], B[:, _COL["f_e"]], B[:, _COL["f_ref"]]
        rec.send_columns("world/f_e", indexes=idx, columns=rr.Arrows3D.columns(
            origins=p, vectors=FORCE_SCALE_M_PER_N * f, colors=np.tile(np.uint8([220, 60, 220]), (K, 1))))
        fe = B[:, _COL["frame_euler"]]
        R = np.tile(np.eye(3), (K, 1, 1))
        for k in np.flatnonzero(np.isfinite(fe).all(axis=1)):  # a moving compliance frame's rows
            R[k] = euler_to_rot(fe[k], "XYZ")
        rec.send_columns("world/C", indexes=idx, columns=rr.Transform3D.columns(translation=p, mat3x3=R.reshape(K, 9)))
        y = R[:, :, 1].copy()  # the force axis y_C ...
        n_ref = np.linalg.norm(f_ref, axis=1)
        along = ~np.isfinite(fe).all(axis=1) & (n_ref > 1e-9)  # ... or, without a logged frame, the reference's
        y[along] = f_ref[along] / n_ref[along, None]
        e_rot = np.rad2deg(_wrap(B[:, _COL["euler"]] - B[:, _COL["euler_ref"]]))
        phase = B[:, 1]
        cols = {"signals/force_n": np.stack([(y * f).sum(1), (y * f_ref).sum(1)], axis=1),
                "signals/e_f_n": B[:, 3], "signals/e_pos_mm": 1e3 * B[:, 2], "signals/e_rot_deg": e_rot,
                "signals/phase": phase}
        for path, v in cols.items():
            rec.send_columns(path, indexes=idx, columns=rr.Scalars.columns(scalars=v))
        prev = np.concatenate([[np.nan if self._phase is None else self._phase], phase[:-1]])
        ch = np.flatnonzero(phase != prev)
        if ch.size:
            rec.send_columns("events/phase", indexes=[rr.TimeColumn("time", duration=t[ch])], columns=rr.TextLog.columns(
                text=[f"t = {t[k]:.3f} s: phase {int(phase[k])} ({PHASE_NAMES.get(int(phase[k]), '?')})" for k in ch],
                level=["INFO"] * ch.size))
        self._phase = float(phase[-1])
        self._paths(t, {"ref": B[:, _COL["p_ref"]], "tip": p})
        self._n = 0

    def _paths(self, t, points) -> None:
        """The path strips: each segment of `segment_s` seconds grows by a point a frame (a frame's strip
        is its segment up to that frame), so that scrubbing shows the path up to the cursor."""
        rr, rec = self.rr, self.rec
        seg = (t // self.segment_s).astype(int)
        for name, x in points.items():
            ok = np.isfinite(x).all(axis=1)
            for s in np.unique(seg[ok]):
                rows = np.flatnonzero(ok & (seg == s))
                acc, s_prev = self._last[name] or (None, None)
                # a segment goes on from its points so far (a flush in its middle), a new one from the last point
                prefix = x[:0] if acc is None else (acc if s_prev == s else acc[-1:])
                pts = np.concatenate([prefix, x[rows]])
                lengths = len(prefix) + 1 + np.arange(len(rows))  # a frame's strip: its segment up to it
                keep = lengths >= 2
                if keep.any():
                    n = int(keep.sum())
                    rec.send_columns(f"world/paths/{name}/s{int(s):04d}",
                                     indexes=[rr.TimeColumn("time", duration=t[rows[keep]])],
                                     columns=rr.LineStrips3D.columns(
                                         strips=_growing_strips(rr, pts, lengths[keep]),
                                         colors=np.tile(np.uint8(_PATH_RGB[name]), (n, 1)),
                                         radii=np.full(n, 0.002, np.float32)))
                self._last[name] = (pts, int(s))

    def close(self) -> None:
        self.flush()
        self.rec.flush()


# the log groups a frame needs beyond the pose (`Recorder.add`); frame_euler only where the log has it
ROW_GROUPS = ("t", "phase", "p", "p_ref", "euler", "euler_ref", "f_e", "f_ref", "e_pos", "e_f")


def record_replay(replay, rows, rec, rr=None) -> Recorder:
    """The frames `rows` (row indices, ascending) of `replay` (a `scene.Replay`) into stream `rec`.

    The log is read in chunks (`analysis.stream.log_chunks`), the pose of each frame by `replay.apply`;
    returns the closed Recorder (its `frames`, `t_first`, `t_last`).
    """
    rows = np.unique(np.asarray(rows, dtype=np.int64))  # a rate above the log's repeats rows: once each
    groups = list(ROW_GROUPS) + (["frame_euler"] if "frame_euler" in log_groups(replay.log_dir) else [])
    recorder = Recorder(rec, replay.model, rr)
    recorder.static()
    start = 0
    for chunk in log_chunks(replay.log_dir, groups):
        n = len(chunk["t"])
        lo, hi = np.searchsorted(rows, [start, start + n])
        for i in rows[lo:hi]:
            j = int(i) - start
            replay.apply(int(i))
            recorder.add({k: v[j] for k, v in chunk.items()}, replay.data)
        start += n
        if hi == len(rows):
            break
    recorder.close()
    return recorder
