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
from pathlib import Path

import numpy as np

from ..errors import ConfigError, ShapeError
from .log import PHASE_APPROACH, PHASE_CIRCLE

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
    if not (isinstance(settle_s, (int, float, np.floating)) and math.isfinite(settle_s) and settle_s >= 0):
        raise ConfigError(f"settle_s must be a finite number >= 0 s, got {settle_s!r}")
    t = _need(log, "t").astype(float)
    phase = _need(log, "phase")
    if phase.shape != t.shape:
        raise ShapeError(f"log columns 't' and 'phase' must have the same length, got {t.shape}, {phase.shape}")
    circle = phase == PHASE_CIRCLE
    if not circle.any():
        return circle
    t3 = t[circle][0]
    return circle & (t >= t3 + settle_s - 1e-9)


def compute_metrics(log, settle_s: float, contact_loss_n: float = DEFAULT_CONTACT_LOSS_N,
                    contact_axis: int | None = None, normal_axis=None, plate_normal: bool = False,
                    estimated_frame: bool = False) -> dict:
    """Metrics of one run from its log (group name -> array, as `read_log` returns).

    Needs `t`, `phase`, `e_pos` [m], `e_f` [N], `p` (N, 3) [m], `euler_ref`,
    `euler` (N, 3) [rad] and `f_true` (N, >= 3) [N]. `contact_loss_n`: the
    true force below which contact counts as lost (`contact_lost_s`). See the
    module docstring for the definitions; lengths are returned in mm and
    angles in degrees. `normal_axis` (3,): the direction the `tip_y_*` figures measure along
    (a scenario's force axis at the start of its path); None: the y axis of W (the thesis's).
    `estimated_frame`: the run's compliance frame is the estimated one (`frame_held_s` is written only then).
    """
    if not (isinstance(contact_loss_n, (int, float, np.floating)) and math.isfinite(contact_loss_n)
            and contact_loss_n >= 0):
        raise ConfigError(f"contact_loss_n must be a finite force >= 0 N, got {contact_loss_n!r}")
    if contact_axis not in (None, 0, 1, 2):
        raise ConfigError(f"contact_axis must be None (norm of the force) or 0, 1, 2, got {contact_axis!r}")
    t = _need(log, "t").astype(float)
    w = evaluation_window(log, settle_s)
    e_pos = _need(log, "e_pos")[w]
    e_f = _need(log, "e_f")[w]
    p = _need(log, "p", 3)[w]
    d_eul = wrap_angle(_need(log, "euler_ref", 3)[w] - _need(log, "euler", 3)[w])
    f_true = _need(log, "f_true", 3)[w]

    n = int(w.sum())
    tw = t[w]
    if normal_axis is None:
        py, p_all = p[:, 1], _need(log, "p", 3)[:, 1]
    else:
        axis = np.asarray(normal_axis, float)
        py, p_all = p @ axis, _need(log, "p", 3) @ axis
    y_range = float((py.max() - py.min()) * 1e3) if n else None
    y_offset = None
    if n:
        y3 = p_all[np.flatnonzero(_need(log, "phase") == PHASE_CIRCLE)[0]]
        y_offset = float(np.abs(py - y3).max() * 1e3)
    out = {
        "settle_s": float(settle_s),
        "window_s": [float(tw[0]), float(tw[-1])] if n else None,
        "samples": n,
        "position_error_mm": abs_stats(e_pos, 1e3),
        "force_error_n": abs_stats(e_f),
        "tip_y_range_mm": y_range,
        "tip_y_offset_max_mm": y_offset,
        "orientation_error_deg": {},
        "contact_loss_threshold_n": float(contact_loss_n),
        "contact_lost_s": None,
        "sim_time_s": float(t[-1] - t[0] + (np.median(np.diff(t)) if t.size > 1 else 0.0)) if t.size else 0.0,
    }
    for j, name in enumerate(EULER_NAMES):
        s = abs_stats(d_eul[:, j], 180.0 / np.pi)
        out["orientation_error_deg"][name] = {"max": s["max"], "mean": s["mean"]}
    if n:
        f = np.linalg.norm(f_true[:, :3], axis=1) if contact_axis is None else f_true[:, contact_axis]
        out["contact_lost_s"] = float(_durations(t)[w][f < contact_loss_n].sum())
    out["normal_force_error_n"], out["tangential_leak_n"] = contact_split(log, w, plate_normal, normal_axis is None)
    if estimated_frame and "frame_held" in log:  # how long the estimate held its last valid value in the window
        out["frame_held_s"] = float(_durations(t)[w][np.asarray(log["frame_held"])[w] > 0].sum()) if n else None
    out["approach"] = approach_metrics(log)
    for old, new in DEPRECATED_KEYS.items():  # the old names, for one release
        out[old] = out[new]
    out["deprecated_keys"] = dict(DEPRECATED_KEYS)
    return out


def euler_xyz_y_axis(eul) -> np.ndarray:
    """(N, 3) y columns of R = Rx(phi) Ry(theta) Rz(psi) for XYZ Euler angles (N, 3) [rad]."""
    a, b, c = (np.asarray(eul, float)[:, k] for k in range(3))
    sa, ca, sb, cb, sc, cc = np.sin(a), np.cos(a), np.sin(b), np.cos(b), np.sin(c), np.cos(c)
    return np.column_stack([-sc * cb, ca * cc - sa * sc * sb, sa * cc + ca * sc * sb])


def contact_split(log, w, plate_normal: bool, w_axes: bool):
    """(`normal_force_error_n`, `tangential_leak_n`) stats over the window `w` (module doc); None where not computable.

    `w_axes`: without `frame_euler` in the log, C has W's axes (the thesis cell)."""
    if not w.any() or "f_true" not in log:
        return None, None
    f = np.asarray(log["f_true"], float)[w, :3]
    normal = None
    if plate_normal and "plate_euler" in log and "f_ref" in log:
        n = euler_xyz_y_axis(np.asarray(log["plate_euler"], float)[w])
        f_task = np.linalg.norm(np.asarray(log["f_ref"], float)[w, :3], axis=1)
        normal = abs_stats(np.einsum("ij,ij->i", f, n) - f_task)
    if "frame_euler" in log:
        y = euler_xyz_y_axis(np.asarray(log["frame_euler"], float)[w])
    elif w_axes:
        y = np.tile([0.0, 1.0, 0.0], (f.shape[0], 1))
    else:
        return normal, None
    tangential = f - np.einsum("ij,ij->i", f, y)[:, None] * y
    return normal, abs_stats(np.linalg.norm(tangential, axis=1))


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
