"""A finished run replayed on its own cell model: the logged state of any row put into MuJoCo's `MjData`.

    rp = Replay.from_run("runs/task2-parallel-...")
    for i in rp.rows(t_from=5.0, t_to=8.0, fps=30):
        rp.apply(i)               # qpos from row i, then mj_kinematics
        rp.data.site_xpos[...]    # the cell as it stood at rp.t[i]
        rp.signals(i)             # t, phase, f_e, e_pos, e_f of the row (overlays)

No re-simulation. The cell is built from the run's `config.toml` exactly as
the run built its plant (`tasks.setup.build_cell` with the run's seed: the
same perturbed arms, scenario arms, tools, work-piece and layout), and each
row's logged positions are applied to it:

- robot 1's joints from `q` (the encoder angles the controller read), robot
  2's from `q2` (when the cell has a robot 2 and the row's values are finite;
  a row without them, NaN, shows robot 2 at its home, as the cell starts);
- the work-piece: `plate_p` / `plate_euler` is the plant's frame P (the
  `plate_front` site) at the row's time. A held piece hangs on robot 2's tool
  through six pad joints (three slides along, then three hinges about, the
  axes of its rest frame: X = [Rx(a) Ry(b) Rz(c), (x, y, z)] relative to it,
  which is XYZ Euler angles, eq. 2.6); `apply` solves those six values so that
  the site's world pose equals the logged one. A fixed piece is where the
  model put it; NaN plate columns (hardware) leave the pad at rest;
- the spring-ball tool's slide joint: its compression d_e(0) - d_e(f) (eq. 2.27)
  from the axial force f = z_F . f_e of the logged compensated wrench, as the
  controller's tip model computes it. Simplification: the plant's true
  deflection (spring dynamics, hard stop) is not logged, so the controller's
  static spring model stands for it.

The log is never held whole: `from_run` reads the `t` column (and the part
files' row counts); a row's other columns are read from its part file only
(a few hundred rows), the last few parts kept.

The log records no format version; a log is taken as this version's when its
schema holds the groups the replay reads with the widths of the run's arms
(`REQUIRED`), and is refused with one line otherwise.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from pathlib import Path

import mujoco
import numpy as np
import pyarrow.parquet as pq

from ..analysis.log import LOG_DIRNAME, PHASE_NAMES, _parts, _read_part, read_schema
from ..errors import ConfigError
from ..model.tools import spring_length
from ..sim.scene import PLATE_JOINTS
from ..spatial.euler import euler_to_rot, rot_to_euler
from ..tasks.experiments import load_config
from ..tasks.setup import build_cell

__all__ = ["Replay", "REQUIRED", "SIGNALS"]

# groups the replay reads, with the width each must have (None: the arm's joint count, checked separately)
REQUIRED = {"t": 0, "phase": 0, "q": None, "q2": None, "p": 3, "f_e": 6, "e_pos": 0, "e_f": 0,
            "plate_p": 3, "plate_euler": 3}
SIGNALS = ("t", "phase", "p", "f_e", "e_pos", "e_f")   # what `signals` returns (besides the phase name)
_STATE = ("q", "q2", "plate_p", "plate_euler", "f_e")  # what `apply` reads
_CACHE_PARTS = 4


def _pose(R, p) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p
    return X


class Replay:
    """The run's cell (`model`, `data`), its config `cfg`, the log's times `t`, a `label`; see the module doc."""

    def __init__(self, run_dir, cfg: dict, model: mujoco.MjModel, log_dir: Path, n1: int, n2: int, spring_tool,
                 home_q2=None):
        self.run_dir = Path(run_dir)
        self.cfg = cfg
        self.model = model
        self.data = mujoco.MjData(model)
        self.log_dir = log_dir
        self.n1, self.n2 = n1, n2
        self.label = (f"{cfg.get('experiment.name', '?')} ({cfg.get('experiment.scheme', '?')}, "
                      f"seed {cfg.get('seed', 0)})")
        self._tool = spring_tool  # robot 1's Tool when it has the spring (its length model), else None
        self._home_q2 = home_q2  # robot 2's home [rad] (the cell's), for rows without q2
        if log_dir is not None:  # None: a run still going, its rows given to `apply_row` (`from_config`)
            self._check_schema()
            self._index_parts()
        else:
            self.t = np.zeros(0)
        self._index_model()
        self._cache: OrderedDict[int, dict[str, np.ndarray]] = OrderedDict()
        if log_dir is not None and len(self.t) == 0:
            raise ConfigError(f"run {self.run_dir}: its log holds no rows (the run ended before its first flush)")

    # ------------------------------------------------------------------ building
    @classmethod
    def from_run(cls, run_dir) -> Replay:
        """The replay of run directory `run_dir` (its `config.toml` and `log/`); ConfigError with one line if it is none."""
        d = Path(run_dir)
        if not d.is_dir():
            raise ConfigError(f"run directory {str(d)!r} does not exist; give a folder written by `compliant run`")
        if not (d / "config.toml").is_file():
            raise ConfigError(f"{str(d)!r} is not a run directory (no config.toml); give a folder written by `compliant run`")
        log_dir = d / LOG_DIRNAME
        if not log_dir.is_dir() or not _parts(log_dir):
            raise ConfigError(f"run {str(d)!r} has no log ({LOG_DIRNAME}/part-*.parquet); nothing to replay")
        cfg = load_config(config_file=str(d / "config.toml"))
        cfg.setdefault("seed", 0)
        cell = build_cell(cfg, int(cfg["seed"]))
        tool = cell.robot1.tool if cell.robot1.tool is not None and cell.robot1.tool.spring else None
        return cls(d, cfg, cell.model, log_dir, cell.n1, cell.n2, tool, home_q2=cell.home_q2)

    @classmethod
    def from_config(cls, cfg: dict, out_dir=None) -> Replay:
        """The cell of configuration `cfg` without a log (a run in progress): rows go to `apply_row`."""
        cell = build_cell(cfg, int(cfg.get("seed", 0)))
        tool = cell.robot1.tool if cell.robot1.tool is not None and cell.robot1.tool.spring else None
        return cls(out_dir or ".", cfg, cell.model, None, cell.n1, cell.n2, tool, home_q2=cell.home_q2)

    def _check_schema(self) -> None:
        cols = {c.name: c for c in read_schema(self.log_dir)}
        widths = dict(REQUIRED, q=self.n1, q2=max(self.n2, 1))
        for name, k in widths.items():
            c = cols.get(name)
            w = None if c is None else (c.width if c.components else 0)
            if w != k:
                got = "lacks it" if c is None else f"has width {w}"
                raise ConfigError(f"log {self.log_dir} is not a log of this version for this run's cell: column {name!r} "
                                  f"{got}, expected width {k}; re-run it with this version of compliant")
        self._cols = cols

    def _index_parts(self) -> None:
        """Each part file with its first row; the whole `t` column (8 bytes a row)."""
        self._files = _parts(self.log_dir)
        counts = [_read_part(lambda f: pq.ParquetFile(f).metadata.num_rows, f) for f in self._files]
        self._starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        ts = [_read_part(lambda f: pq.read_table(f, columns=["t"]), f).column("t").to_numpy() for f in self._files]
        self.t = np.concatenate(ts) if ts else np.zeros(0)
        self.t.setflags(write=False)

    def _index_model(self) -> None:
        m = self.model

        def qadr(name):
            return int(m.joint(name).qposadr[0])

        def has_joint(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name) >= 0

        self._q1 = np.array([qadr(f"r1/j{i}") for i in range(1, self.n1 + 1)])
        self._q2 = np.array([qadr(f"r2/j{i}") for i in range(1, self.n2 + 1)]) if self.n2 else None
        self._pad = np.array([qadr(f"plate_{n}") for n in PLATE_JOINTS]) if has_joint("plate_x") else None
        self._spring = qadr("r1/spring") if has_joint("r1/spring") and self._tool is not None else None
        self._site_tip = m.site("r1/tip").id
        self._site_flange = m.site("r1/flange").id
        has_plate = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "plate_front") >= 0
        self._site_plate = m.site("plate_front").id if has_plate else None
        self._body_plate = m.body("plate").id if has_plate else None
        if has_plate:  # the site's fixed pose in the plate body
            q = m.site_quat[self._site_plate]
            R = np.empty(9)
            mujoco.mju_quat2Mat(R, q)
            self._X_body_site = _pose(R.reshape(3, 3), m.site_pos[self._site_plate])
        mujoco.mj_resetData(m, self.data)
        self._qpos0 = self.data.qpos.copy()
        if self._q2 is not None and self._home_q2 is not None:  # a row without q2: robot 2 at home
            self._qpos0[self._q2] = self._home_q2

    # ------------------------------------------------------------------ rows
    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    def rows(self, t_from=None, t_to=None, fps=None) -> np.ndarray:
        """Row indices from t_from to t_to [s] (default: the whole log), one per 1/fps s (the nearest row), or every row."""
        t0, t1 = float(self.t[0]), float(self.t[-1])
        a = t0 if t_from is None else _number(t_from, "--from")
        b = t1 if t_to is None else _number(t_to, "--to")
        for name, v in (("--from", a), ("--to", b)):
            if not t0 <= v <= t1:
                raise ConfigError(f"{name} {v:g} s is outside the log's time range [{t0:g}, {t1:g}] s")
        if not a < b:
            raise ConfigError(f"--from {a:g} s must be before --to {b:g} s (the log spans [{t0:g}, {t1:g}] s)")
        if fps is None:
            i0 = int(np.searchsorted(self.t, a, side="left"))
            i1 = int(np.searchsorted(self.t, b, side="right"))
            return np.arange(i0, i1, dtype=np.int64)
        fps = _number(fps, "--fps")
        if not fps > 0:
            raise ConfigError(f"--fps {fps:g} must be > 0 (frames per second)")
        n = int(math.floor((b - a) * fps + 1e-9)) + 1
        times = a + np.arange(n) / fps
        j = np.clip(np.searchsorted(self.t, times), 1, len(self.t) - 1)
        nearer_left = (times - self.t[j - 1]) <= (self.t[j] - times)
        return np.where(nearer_left, j - 1, j).astype(np.int64)

    def _row(self, i: int) -> tuple[dict[str, np.ndarray], int]:
        """The part holding row i (read once, the last few kept) and i's index in it."""
        i = int(i)
        if not 0 <= i < len(self.t):
            raise ConfigError(f"log row {i} is outside [0, {len(self.t) - 1}]")
        k = int(np.searchsorted(self._starts, i, side="right")) - 1
        part = self._cache.get(k)
        if part is None:
            names = list(dict.fromkeys(_STATE + SIGNALS))
            flat = [f for n in names for f in self._cols[n].flat]
            table = _read_part(lambda f: pq.read_table(f, columns=flat), self._files[k])
            part = {}
            for n in names:
                c = self._cols[n]
                arrs = [table.column(f).to_numpy() for f in c.flat]
                part[n] = np.stack(arrs, axis=1) if c.components else arrs[0]
            self._cache[k] = part
            if len(self._cache) > _CACHE_PARTS:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(k)
        return part, i - int(self._starts[k])

    # ------------------------------------------------------------------ state
    def apply(self, i: int) -> None:
        """Put row i's logged state into `data.qpos` (see the module doc) and run `mj_kinematics`."""
        part, j = self._row(i)
        self.apply_row({k: part[k][j] for k in _STATE})

    def apply_row(self, row) -> None:
        """`apply` of a row given as its values (group -> value: q, q2, plate_p, plate_euler, f_e)."""
        m, d = self.model, self.data
        d.qpos[:] = self._qpos0
        d.qpos[self._q1] = row["q"]
        if self._q2 is not None:
            q2 = row["q2"]
            if np.all(np.isfinite(q2)):
                d.qpos[self._q2] = q2
        if self._spring is not None:
            self._set_spring(row["f_e"])
        mujoco.mj_kinematics(m, d)
        if self._pad is not None:
            p, eul = row["plate_p"], row["plate_euler"]
            if np.all(np.isfinite(p)) and np.all(np.isfinite(eul)):
                self._set_pad(_pose(euler_to_rot(eul, "XYZ"), p))
                mujoco.mj_kinematics(m, d)

    def _set_spring(self, f_e) -> None:
        """The slide's compression d_e(0) - d_e(f), f = z_F . f_e[:3] (the flange axis from the arm's pose)."""
        d = self.data
        mujoco.mj_kinematics(self.model, d)
        z_F = d.site_xmat[self._site_flange].reshape(3, 3)[:, 2]
        f = float(z_F @ f_e[:3]) if np.all(np.isfinite(f_e[:3])) else 0.0
        d.qpos[self._spring] = self._tool.length(0.0) - spring_length(f)

    def _set_pad(self, X_WP) -> None:
        """The six pad joints that put the plate's frame P at X_WP (pad at zero: its rest frame on robot 2's tool)."""
        d = self.data
        X_W0 = _pose(d.xmat[self._body_plate].reshape(3, 3), d.xpos[self._body_plate])  # pad joints at zero
        X_W_body = X_WP @ np.linalg.inv(self._X_body_site)
        X_rel = np.linalg.inv(X_W0) @ X_W_body
        d.qpos[self._pad[:3]] = X_rel[:3, 3]
        d.qpos[self._pad[3:]] = rot_to_euler(X_rel[:3, :3], "XYZ", check=False)

    def signals(self, i: int) -> dict:
        """Row i's overlay signals: t [s], phase (code) and phase_name, p (3,) [m], f_e (6,) [N, N m], e_pos [m], e_f [N]."""
        part, j = self._row(i)
        out = {"t": float(part["t"][j]), "phase": int(part["phase"][j])}
        out["phase_name"] = PHASE_NAMES.get(out["phase"], f"phase {out['phase']}")
        out["p"] = np.array(part["p"][j], dtype=float)
        out["f_e"] = np.array(part["f_e"][j], dtype=float)
        out["e_pos"] = float(part["e_pos"][j])
        out["e_f"] = float(part["e_f"][j])
        return out

    # ------------------------------------------------------------------ poses of the model after apply
    def tip_position(self) -> np.ndarray:
        """Robot 1's tip site in W [m] (after `apply`)."""
        return self.data.site_xpos[self._site_tip].copy()

    def plate_pose(self) -> np.ndarray | None:
        """The work-piece's frame P in W, (4, 4) (after `apply`), or None without one."""
        if self._site_plate is None:
            return None
        return _pose(self.data.site_xmat[self._site_plate].reshape(3, 3), self.data.site_xpos[self._site_plate])


def _number(v, name: str) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} {v!r} is not a number") from None
    if not math.isfinite(x):
        raise ConfigError(f"{name} {v!r} is not a finite number")
    return x
