"""Performance metrics of one run, computed from its log (thesis section 4.3).

All metrics are taken over the *evaluation window*: the samples of phase 3
(the circle, `PHASE_CIRCLE`) whose time is at least `settle_s` after the
first phase-3 sample. The thesis's statistics are of the absolute error:
`max |e|`, `mean |e|` and `std |e|` (population std, ddof = 0).

- `position_error_mm`: of the logged `e_pos` (signed radius error on the
  circle in the xz-plane, m), reported in mm.
- `force_error_n`: of the logged `e_f = f_e_y - f_ref_y` (N).
- `tip_y_range_mm`: peak-to-peak range of the tip along the W y axis (the
  force axis of the compliance frame), `max(p_y) - min(p_y)` over the window,
  mm (a scenario: along its force axis at the path's start); what the thesis calls the "maximum displacement" (its ~60 mm in task 2
  is the plate's swing from one extreme to the other). `tip_y_offset_max_mm`:
  the largest `|p_y - p_y(t3)|` over the window, the offset from where the
  tip was when phase 3 began (what the travel figure plots), mm.
- `orientation_error_deg`: per XYZ Euler angle (`phi`, `theta`, `psi`), max
  and mean of `|wrap(euler_ref - euler)|` in degrees (wrapped to (-180, 180]).
- `contact_lost_s`: time in the window during which the true contact force
  is below `contact_loss_threshold_n` (default 1 N: the runner passes
  `safety.contact_loss_n`, the safety supervisor's contact-loss level, not
  the phase-2 contact flag `task.contact_threshold_n`). "Contact force" is the norm of
  the linear part of `f_true` by default (`contact_axis=None`): independent of
  the plate's inclination and of the frame; pass `contact_axis=1` to use the
  y component only. Each sample counts for the interval to the next logged
  sample (the last sample of the log for the median interval).
- `sim_time_s`: simulated time covered by the whole log, `t[-1] - t[0]` plus
  one control period (N rows at 4 ms -> N * 0.004 s).
- `approach` (phase 1, not part of the thesis's metrics; None without an
  approach in the log): `duration_s`; `speed_mm_s` (`max`, `mean`, `p95`) of
  the tip along the approach axis (W y), backward differences of the logged
  `p`; `reference_speed_mm_s`, the top speed of `p_ref` (the thesis asks for
  a constant approach velocity); `speed_at_contact_mm_s`, the tip's speed in
  the last approach cycle (None without `p_ref` in the log). A
  `speed_mm_s.max` well above the reference means the arm moved in stick-slip.
  `steady_speed_mm_s` (`min`, `max`, `window_s`): the speed over windows of
  `APPROACH_WINDOW_S` (40 ms) that end in the last 80 % of the approach and
  before the ball first touches the plate (true contact force > 0; every
  window when the log has no ground truth), or None if there are none: one
  4 ms difference of the encoder-based `p` moves in steps of 3.9 mm/s (one
  joint-1 count is 15 um at the tip), 40 ms in steps of 0.4 mm/s.

- `normal_force_error_n` (with `plate_normal=True`: a plate work-piece, whose
  frame P has its inward face normal along +y_P): of
  `f_true . y_P - |f_ref|`, the true contact force along the true plate
  normal (the logged `plate_euler`) against the task's force level, N.
  `tangential_leak_n`: of `|f_true - (f_true . y_C) y_C|`, the true contact
  force in the xz-plane of the compliance frame C in use (its motion axes in
  hybrid control: friction and the normal force the frame's tilt leaks
  there), N; C from the log's `frame_euler` (a moving frame), else W's axes
  (a thesis run with the fixed frame); None for a scenario path's frame,
  which is not logged. Both None without the columns they need.
  `frame_held_s` (the estimated compliance frame only; its log has `frame_held`):
  time in the window during which the estimate held its last valid value.

Renamed keys (one release): `normal_travel_mm_max` is now `tip_y_range_mm`
and `contact_threshold_n` is now `contact_loss_threshold_n`; the old keys are
still written, with the same values, and listed under `deprecated_keys`
(old -> new). They will be removed in the next release.

If the window is empty (the run stopped before phase 3 or before settling),
the statistics are None and `samples` is 0: the runner still gets a
`metrics.json` for a failed run. `settle_s`, `window_s` (start, end) and
`samples` are part of the result; the runner adds `safety_events`,
`completed` and `wall_time_s`.
"""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import numpy as np

from ..errors import ConfigError, ShapeError
from .log import PHASE_APPROACH, PHASE_BIAS, PHASE_CIRCLE
from .stream import CHUNK_ROWS, ExactMedian, PairwiseSum, log_chunks, log_groups

__all__ = ["compute_metrics", "abs_stats", "circle_radius_error", "wrap_angle",
           "save_metrics", "load_metrics", "EULER_NAMES", "DEFAULT_CONTACT_LOSS_N", "DEPRECATED_KEYS"]

EULER_NAMES = ("phi", "theta", "psi")
DEFAULT_CONTACT_LOSS_N = 1.0
DEFAULT_CONTACT_THRESHOLD_N = DEFAULT_CONTACT_LOSS_N  # the old name, for one release
# metrics.json keys renamed in this release: old -> new. Both are written (same value) for one release.
DEPRECATED_KEYS = {"normal_travel_mm_max": "tip_y_range_mm", "contact_threshold_n": "contact_loss_threshold_n"}


def abs_stats(e, scale: float = 1.0) -> dict:
    """`{max, mean, std}` of `|e| * scale` (std with ddof = 0); None values for an empty `e`."""
    a = np.abs(np.asarray(e, dtype=float)) * scale
    if a.size == 0:
        return {"max": None, "mean": None, "std": None}
    return {"max": float(a.max()), "mean": float(a.mean()), "std": float(a.std())}


def wrap_angle(a):
    """Wrap angles [rad] to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def circle_radius_error(p_W, centre_W, radius_m: float) -> np.ndarray:
    """Signed radius error [m] of tip positions on a circle in the xz-plane of W.

    `p_W`: (N, 3) or (3,) tip positions [m]; `centre_W`: (3,) circle centre;
    returns `sqrt((x - cx)^2 + (z - cz)^2) - radius_m` (positive outside).
    For the runner, which logs it as `e_pos`.
    """
    p = np.asarray(p_W, dtype=float)
    c = np.asarray(centre_W, dtype=float)
    if p.shape[-1:] != (3,) or p.ndim > 2 or c.shape != (3,):
        raise ShapeError(f"p_W must be (3,) or (N, 3) and centre_W (3,), got {p.shape} and {c.shape}")
    if not (np.isfinite(radius_m) and radius_m > 0):
        raise ConfigError(f"radius_m must be a finite value > 0 m, got {radius_m!r}")
    return np.hypot(p[..., 0] - c[0], p[..., 2] - c[2]) - radius_m


def _need(log, name, ncols=None):
    if name not in log:
        raise ConfigError(f"log has no column {name!r} needed for the metrics; columns: {sorted(log)}")
    a = np.asarray(log[name])
    if ncols is not None and (a.ndim != 2 or a.shape[1] < ncols):
        raise ShapeError(f"log column {name!r} must be (N, {ncols}), got {a.shape}")
    return a


def _durations(t: np.ndarray) -> np.ndarray:
    """Interval of each sample to the next one; the last one gets the median interval."""
    if t.size == 0:
        return t.copy()
    if t.size == 1:
        return np.zeros(1)
    d = np.diff(t)
    return np.append(d, np.median(d))


def evaluation_window(log, settle_s: float) -> np.ndarray:
    """Boolean mask of phase-3 samples at least `settle_s` after phase 3 starts."""
    _check_settle(settle_s)
    t = _need(log, "t").astype(float)
    phase = _need(log, "phase")
    if phase.shape != t.shape:
        raise ShapeError(f"log columns 't' and 'phase' must have the same length, got {t.shape}, {phase.shape}")
    circle = phase == PHASE_CIRCLE
    if not circle.any():
        return circle
    t3 = t[circle][0]
    return circle & (t >= t3 + settle_s - 1e-9)


_METRIC_GROUPS = ("t", "phase", "e_pos", "e_f", "p", "euler_ref", "euler", "f_true")
_PREFIX_GROUPS = ("t", "phase", "p", "p_ref", "f_true")  # what the approach metrics read


def compute_metrics(log, settle_s: float, contact_loss_n: float = DEFAULT_CONTACT_LOSS_N,
                    contact_axis: int | None = None, normal_axis=None, plate_normal: bool = False,
                    estimated_frame: bool = False, feed=()) -> dict:
    """Metrics of one run from its log: a dict group name -> array (as `read_log` returns) or a log on disk.

    Needs `t`, `phase`, `e_pos` [m], `e_f` [N], `p` (N, 3) [m], `euler_ref`,
    `euler` (N, 3) [rad] and `f_true` (N, >= 3) [N]. `contact_loss_n`: the
    true force below which contact counts as lost (`contact_lost_s`). See the
    module docstring for the definitions; lengths are returned in mm and
    angles in degrees. `normal_axis` (3,): the direction the `tip_y_*` figures measure along
    (a scenario's force axis at the start of its path); None: the y axis of W (the thesis's).

    The log is read once, in bounded chunks (`stream.log_chunks`): counts and extremes as it goes,
    while the window's values of each statistic go to scratch files (8 bytes a sample each, deleted at
    the end); the sums of the means, then the squared deviations of the std, are taken from those in
    chunks, each in NumPy's own pairwise order (`stream.PairwiseSum`), so the figures are NumPy's batch
    ones to the last bit and the memory does not grow with the log. `feed`: other readers of the same
    pass (objects with `groups` and `feed(chunk)`, such as `view.ViewBuilder`), so the log is read once. The approach metrics read the rows before the first phase after the
    approach (identification and approach), kept in memory: bounded by those phases, not by the run.
    `estimated_frame`: the run's compliance frame is the estimated one (`frame_held_s` is written only then).
    """
    if not (isinstance(contact_loss_n, (int, float, np.floating)) and math.isfinite(contact_loss_n)
            and contact_loss_n >= 0):
        raise ConfigError(f"contact_loss_n must be a finite force >= 0 N, got {contact_loss_n!r}")
    if contact_axis not in (None, 0, 1, 2):
        raise ConfigError(f"contact_axis must be None (norm of the force) or 0, 1, 2, got {contact_axis!r}")
    _check_settle(settle_s)
    groups = log_groups(log)
    for name, k in (("t", 0), ("phase", 0), ("e_pos", 0), ("e_f", 0), ("p", 3), ("euler_ref", 3), ("euler", 3),
                    ("f_true", 3)):
        if name not in groups:
            raise ConfigError(f"log has no column {name!r} needed for the metrics; columns: {sorted(groups)}")
        if k and groups[name] < k:
            raise ShapeError(f"log column {name!r} must be (N, {k}), got width {groups[name]}")
    axis = None if normal_axis is None else np.asarray(normal_axis, float)
    prefix = {k: [] for k in _PREFIX_GROUPS if k in groups}
    in_prefix = True
    with tempfile.TemporaryDirectory(prefix="compliant-metrics-") as scratch:
        w = _Window(settle_s, contact_loss_n, contact_axis, axis, Path(scratch), groups, plate_normal, estimated_frame)
        extra = tuple(g for f in feed for g in f.groups)
        for c in log_chunks(log, _METRIC_GROUPS + (("p_ref",) if "p_ref" in groups else ()) + w.extra_groups + extra):
            w.count(c)
            for f in feed:
                f.feed(c)
            if in_prefix:  # identification and approach: up to the first row of a later phase
                later = np.flatnonzero((c["phase"] != PHASE_BIAS) & (c["phase"] != PHASE_APPROACH))
                end = later[0] if later.size else len(c["t"])
                for k in prefix:
                    prefix[k].append(np.array(c[k][:end]))
                in_prefix = not later.size
        w.reduce()
    out = w.result()
    out["approach"] = approach_metrics({k: np.concatenate(v) for k, v in prefix.items()})
    for old, new in DEPRECATED_KEYS.items():  # the old names, for one release
        out[old] = out[new]
    out["deprecated_keys"] = dict(DEPRECATED_KEYS)
    return out


def euler_xyz_y_axis(eul) -> np.ndarray:
    """(N, 3) y columns of R = Rx(phi) Ry(theta) Rz(psi) for XYZ Euler angles (N, 3) [rad]."""
    a, b, c = (np.asarray(eul, float)[:, k] for k in range(3))
    sa, ca, sb, cb, sc, cc = np.sin(a), np.cos(a), np.sin(b), np.cos(b), np.sin(c), np.cos(c)
    return np.column_stack([-sc * cb, ca * cc - sa * sc * sb, sa * cc + ca * sc * sb])


def _check_settle(settle_s) -> None:
    if not (isinstance(settle_s, (int, float, np.floating)) and math.isfinite(settle_s) and settle_s >= 0):
        raise ConfigError(f"settle_s must be a finite number >= 0 s, got {settle_s!r}")


_SCALE_DEG = 180.0 / np.pi


class _Window:
    """The evaluation-window statistics of `compute_metrics`: fed chunk by chunk (`count`), then `reduce`.

    Each statistic is the batch formula's: `abs_stats` takes `a = |e| * scale` over the window, and
    `a.max()`, `a.mean() = sum(a) / n`, `a.std() = sqrt(sum((a - mean)^2) / n)`, the sums NumPy's
    pairwise ones (`PairwiseSum`); `contact_lost_s` sums the durations of the window's samples below
    the contact-loss force, each the step to the next sample (the last: the median step). The values
    summed are written to one scratch file each in `scratch` as they come and read back in chunks.
    `normal_force_error_n` and `tangential_leak_n` (module doc) are two more such statistics where the
    log has their columns (`groups`: the log's group -> width); `frame_held_s` sums durations as
    `contact_lost_s` does.
    """

    def __init__(self, settle_s, contact_loss_n, contact_axis, axis, scratch: Path, groups=None,
                 plate_normal: bool = False, estimated_frame: bool = False):
        self.settle_s, self.thr, self.contact_axis, self.axis = float(settle_s), contact_loss_n, contact_axis, axis
        groups = groups or {}
        self.normal = bool(plate_normal and "plate_euler" in groups and "f_ref" in groups)
        self.frame = "frame_euler" in groups
        self.leak = self.frame or axis is None  # C has W's axes without a logged frame (the thesis cell)
        self.held = bool(estimated_frame and "frame_held" in groups)
        self.extra_groups = tuple(g for g, on in (("plate_euler", self.normal), ("f_ref", self.normal),
                                                   ("frame_euler", self.frame), ("frame_held", self.held)) if on)
        self._NAMES = ("pos", "f") + EULER_NAMES + (("normal",) if self.normal else ()) + (("leak",) if self.leak else ())
        self._DURATIONS = ("lost",) + (("held",) if self.held else ())
        self.n = 0
        self.t_first = self.t_last = None
        self.steps = ExactMedian()
        self.t3 = self.y3 = None
        self.n_w = 0
        self.window = None  # [t first, t last] of the window
        self.max = dict.fromkeys(self._NAMES, -np.inf)
        self.nanmax = dict.fromkeys(self._NAMES, False)
        self.y_min, self.y_max, self.y_off = np.inf, -np.inf, -np.inf
        self.n_dur = dict.fromkeys(self._DURATIONS, 0)
        self._t_prev = None  # the previous chunk's last t (time steps across chunks)
        self._dur_prev = dict.fromkeys(self._DURATIONS, False)  # the previous chunk's last sample counts for a duration
        self._paths = {name: scratch / name for name in self._NAMES + self._DURATIONS}
        self._files = {name: open(p, "wb") for name, p in self._paths.items()}  # noqa: SIM115 (closed in reduce)

    def _mask(self, c):
        """The window (phase 3 from settle_s after its first sample) of chunk c; sets t3 on the way."""
        circle = c["phase"] == PHASE_CIRCLE
        t = c["t"].astype(float)
        if self.t3 is None and circle.any():
            i = np.flatnonzero(circle)[0]
            self.t3 = t[i]
            p = np.asarray(c["p"])[i]
            self.y3 = p[1] if self.axis is None else (p[None, :3] @ self.axis)[0]
        if self.t3 is None:
            return np.zeros(t.shape, bool), t
        return circle & (t >= self.t3 + self.settle_s - 1e-9), t

    def _abs(self, c, m):
        """name -> |e| * scale over the window samples of chunk c (the arrays abs_stats makes)."""
        out = {"pos": np.abs(np.asarray(c["e_pos"], dtype=float)[m]) * 1e3,
               "f": np.abs(np.asarray(c["e_f"], dtype=float)[m]) * 1.0}
        d = wrap_angle(np.asarray(c["euler_ref"])[m][:, :3] - np.asarray(c["euler"])[m][:, :3])
        for j, name in enumerate(EULER_NAMES):
            out[name] = np.abs(np.asarray(d[:, j], dtype=float)) * _SCALE_DEG
        if self.normal or self.leak:
            f = np.asarray(c["f_true"], dtype=float)[m][:, :3]
        if self.normal:  # the true force along the true plate normal y_P against the task's level
            n = euler_xyz_y_axis(np.asarray(c["plate_euler"], dtype=float)[m])
            f_task = np.linalg.norm(np.asarray(c["f_ref"], dtype=float)[m][:, :3], axis=1)
            out["normal"] = np.abs(np.einsum("ij,ij->i", f, n) - f_task)
        if self.leak:  # the true force in the xz-plane of the compliance frame in use
            y = (euler_xyz_y_axis(np.asarray(c["frame_euler"], dtype=float)[m]) if self.frame
                 else np.tile([0.0, 1.0, 0.0], (f.shape[0], 1)))
            out["leak"] = np.abs(np.linalg.norm(f - np.einsum("ij,ij->i", f, y)[:, None] * y, axis=1))
        return out

    def _flagged(self, c, m):
        """name -> the window samples of chunk c whose durations the statistic sums (contact lost, frame held)."""
        f_true = np.asarray(c["f_true"])[m]
        f = np.linalg.norm(f_true[:, :3], axis=1) if self.contact_axis is None else f_true[:, self.contact_axis]
        out = {"lost": np.zeros(m.shape, bool)}
        out["lost"][m] = f < self.thr
        if self.held:
            out["held"] = np.zeros(m.shape, bool)
            out["held"][m] = np.asarray(c["frame_held"])[m] > 0
        return out

    def _spill(self, name, a) -> None:
        self._files[name].write(np.ascontiguousarray(a, dtype=float).tobytes())

    def count(self, c) -> None:
        t = c["t"].astype(float)
        if t.size == 0:
            return
        if self.t_first is None:
            self.t_first = t[0]
        self.steps.add(np.diff(t) if self._t_prev is None else np.diff(np.r_[self._t_prev, t]))
        for name in self._DURATIONS:
            if self._dur_prev[name]:  # the previous chunk's last sample lasted until this chunk's first
                self._spill(name, [t[0] - self._t_prev])
            self._dur_prev[name] = False
        self._t_prev = t[-1]
        self.t_last = t[-1]
        self.n += t.size
        m, t = self._mask(c)
        k = int(m.sum())
        if not k:
            return
        tw = t[m]
        self.window = [float(tw[0]) if self.window is None else self.window[0], float(tw[-1])]
        self.n_w += k
        for name, a in self._abs(c, m).items():
            mx = a.max()
            if np.isnan(mx):
                self.nanmax[name] = True
            self.max[name] = max(self.max[name], mx)
            self._spill(name, a)
        p = np.asarray(c["p"])[m]
        py = p[:, 1] if self.axis is None else p @ self.axis
        self.y_min, self.y_max = min(self.y_min, py.min()), max(self.y_max, py.max())
        self.y_off = max(self.y_off, np.abs(py - self.y3).max())
        for name, flag in self._flagged(c, m).items():
            self.n_dur[name] += int(flag.sum())
            self._spill(name, np.diff(t)[flag[:-1]])  # each flagged sample lasts until the next one
            self._dur_prev[name] = bool(flag[-1])

    def _read(self, name):
        """The spilled values of `name`, in chunks."""
        with open(self._paths[name], "rb") as fh:
            while (a := np.fromfile(fh, dtype=float, count=CHUNK_ROWS)).size:
                yield a

    def reduce(self) -> None:
        """The means (one read of the spilled values) and the std's deviations (a second)."""
        for name in self._DURATIONS:
            if self._dur_prev[name]:  # the log's last sample counts for the median step (one sample: 0)
                self._spill(name, [self.steps.value if self.n > 1 else 0.0])
        for fh in self._files.values():
            fh.close()
        sums = {name: PairwiseSum(self.n_w) for name in self._NAMES}
        sums.update({name: PairwiseSum(self.n_dur[name]) for name in self._DURATIONS})
        for name, s in sums.items():
            for a in self._read(name):
                s.add(a)
        self.sum_dur = {name: sums.pop(name) for name in self._DURATIONS}
        self.mean = {name: s.value / self.n_w for name, s in sums.items()} if self.n_w else {}
        self.dev = {}
        for name in ("pos", "f") + tuple(k for k in ("normal", "leak") if k in self._NAMES):
            d = PairwiseSum(self.n_w)
            for a in self._read(name):
                x = a - self.mean[name]
                d.add(x * x)
            self.dev[name] = d

    # -------------------------------------------------------------- the result
    def _stats(self, name, std=True) -> dict:
        if not self.n_w:
            return {"max": None, "mean": None, "std": None} if std else {"max": None, "mean": None}
        mx = float("nan") if self.nanmax[name] else float(self.max[name])
        out = {"max": mx, "mean": float(self.mean[name])}
        if std:
            out["std"] = float(np.sqrt(self.dev[name].value / self.n_w))
        return out

    def result(self) -> dict:
        n = self.n_w
        sim = 0.0
        if self.n:
            sim = float(self.t_last - self.t_first + (self.steps.value if self.n > 1 else 0.0))
        return {
            "settle_s": self.settle_s,
            "window_s": self.window if n else None,
            "samples": n,
            "position_error_mm": self._stats("pos"),
            "force_error_n": self._stats("f"),
            "tip_y_range_mm": float((self.y_max - self.y_min) * 1e3) if n else None,
            "tip_y_offset_max_mm": float(self.y_off * 1e3) if n else None,
            "orientation_error_deg": {name: self._stats(name, std=False) for name in EULER_NAMES},
            "contact_loss_threshold_n": float(self.thr),
            "contact_lost_s": float(self.sum_dur["lost"].value) if n else None,
            "sim_time_s": sim,
            "normal_force_error_n": self._stats("normal") if self.normal and n else None,
            "tangential_leak_n": self._stats("leak") if self.leak and n else None,
            **({"frame_held_s": float(self.sum_dur["held"].value) if n else None} if self.held else {}),
        }


def approach_metrics(log) -> dict | None:
    """Phase 1 of `log`: its duration and the tip's speed along W y against the reference's (module doc)."""
    phase = _need(log, "phase")
    idx = np.flatnonzero(phase == PHASE_APPROACH)
    if idx.size < 2 or idx[0] == 0:
        return None
    t = _need(log, "t").astype(float)
    rows = np.r_[idx[0] - 1, idx]  # the cycle before the approach: the first speed is a backward difference
    dt = np.diff(t[rows])
    v = np.diff(_need(log, "p", 3)[rows, 1]) / dt * 1e3
    v_ref = np.diff(_need(log, "p_ref", 3)[rows, 1]) / dt * 1e3 if "p_ref" in log else None
    return {
        "duration_s": float(t[idx[-1]] - t[idx[0]] + dt[-1]),
        "speed_mm_s": {"max": float(v.max()), "mean": float(v.mean()), "p95": float(np.percentile(v, 95))},
        "reference_speed_mm_s": None if v_ref is None else float(v_ref.max()),
        "speed_at_contact_mm_s": float(v[-1]),
        "steady_speed_mm_s": steady_approach_speed(log),
    }


APPROACH_WINDOW_S = 0.04  # s, window of `steady_speed_mm_s` (module doc)


def steady_approach_speed(log, window_s: float = APPROACH_WINDOW_S, last: float = 0.8) -> dict | None:
    """`{min, max, window_s}` of the tip's speed along W y [mm/s] over `window_s` windows that end in the
    last `last` share of the approach and before the ball touches the plate (module doc); None if none."""
    idx = np.flatnonzero(_need(log, "phase") == PHASE_APPROACH)
    if idx.size < 2:
        return None
    t = _need(log, "t").astype(float)
    y = _need(log, "p", 3)[:, 1]
    w = max(1, round(window_s / float(np.median(np.diff(t[idx])))))
    t0 = t[idx[0]]
    ends = idx[(idx - w >= 0) & (t[idx] - t0 >= (1.0 - last) * (t[idx[-1]] - t0))]
    if "f_true" in log:
        f = np.linalg.norm(np.asarray(log["f_true"], dtype=float)[idx, :3], axis=1)
        touched = np.flatnonzero(f > 0.0)  # NaN (no ground truth) never counts as touching
        if touched.size:
            ends = ends[ends < idx[touched[0]]]
    if ends.size == 0:
        return None
    v = (y[ends] - y[ends - w]) / (t[ends] - t[ends - w]) * 1e3
    return {"min": float(v.min()), "max": float(v.max()), "window_s": round(float(t[ends[0]] - t[ends[0] - w]), 6)}


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def save_metrics(metrics: dict, path) -> Path:
    """Write metrics as strict JSON (NaN/inf become null); return the path."""
    path = Path(path)
    path.write_text(json.dumps(_jsonable(metrics), indent=2, allow_nan=False) + "\n")
    return path


def load_metrics(path) -> dict:
    """Read a `metrics.json` (a file or a run directory holding one)."""
    p = Path(path)
    if p.is_dir():
        p = p / "metrics.json"
    if not p.exists():
        raise ConfigError(f"no metrics file at {p}")
    return json.loads(p.read_text())
