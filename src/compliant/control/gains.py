"""Typed, validated gain sets of the thesis's controllers (section 3.2, Tables 4.1-4.3).

Every gain is a diagonal matrix in the compliance frame C (task space) or a
per-joint diagonal (joint space), stored as a (6,) or (n,) array; the
impedance mass `Lambda` may also be a full symmetric positive-definite
(6, 6) matrix. Gains are loaded from plain dicts (the shape a TOML/JSON
config file gives), with a scalar broadcast to every axis:

    HybridGains.from_dict({"kp": [5500, 3000, 5750, 4700, 4500, 5000], "kd": 24, ...})

Bad input raises `ConfigError` naming the key, the axis and the valid range.

Units (task space, linear axes / rotational axes):

===========  =====================================  ================================
key          law                                     unit
===========  =====================================  ================================
kp, kd, ki   computed-torque PD(+I) (eq. 3.5)        1/s^2, 1/s, 1/s^3 (acceleration)
kp, kd, ki   J^T PID (eq. 3.2)                       N/m, N s/m, N/(m s)  (N m/rad ...)
kfp          force proportional (eqs. 3.3, 3.6)      dimensionless
kfi          force integral                          1/s
kfd          velocity damping on force axes          N s/m, N m s/rad
Lambda, B, K impedance (eqs. 3.9-3.11)               kg, N s/m, N/m (kg m^2, ... /rad)
===========  =====================================  ================================

Keys accept the thesis spellings too (``K_P``, ``K_fI``, ``Λ`` ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from ..errors import ConfigError

AXES6 = ("x", "y", "z", "rx", "ry", "rz")

#: thesis spellings -> canonical keys
ALIASES = {
    "k_p": "kp", "k_d": "kd", "k_i": "ki",
    "k_fp": "kfp", "k_fi": "kfi", "k_fd": "kfd",
    "lambda": "Lambda", "λ": "Lambda", "Λ": "Lambda", "mass": "Lambda",
    "b": "B", "damping": "B", "k": "K", "stiffness": "K",
    "i_limit": "i_limit", "fi_limit": "fi_limit",
}


def _canonical(key: str) -> str:
    if key in ("Lambda", "B", "K"):
        return key
    return ALIASES.get(key.lower(), ALIASES.get(key, key.lower()))


def axis_vector(value, n: int, key: str, owner: str, *, strict: bool = False, allow_inf: bool = False) -> np.ndarray:
    """`value` (scalar or length-n sequence) as a float (n,) array of gains >= 0 (> 0 if `strict`)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{owner}: {key!r} must be a number or a list of {n} numbers, got {value!r}") from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ConfigError(f"{owner}: {key!r} must be a number or a list of {n} numbers (one per axis), got shape {a.shape}")
    bad = ~np.isfinite(a) if not allow_inf else np.isnan(a)
    if bad.any():
        raise ConfigError(f"{owner}: {key!r} must be finite, got {a.tolist()}")
    lim = "> 0" if strict else ">= 0"
    neg = (a <= 0) if strict else (a < 0)
    if neg.any():
        i = int(np.argmax(neg))
        ax = AXES6[i] if n == 6 else f"joint {i + 1}"
        raise ConfigError(f"{owner}: {key!r} must be {lim} on every axis (valid range {lim}), got {a[i]:g} on axis {ax}")
    a.flags.writeable = False
    return a


def spd_matrix(value, key: str, owner: str) -> tuple[np.ndarray, np.ndarray, bool]:
    """Return (M, M^-1, diagonal?) for a (6,) positive diagonal or a (6, 6) symmetric positive-definite mass."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{owner}: {key!r} must be a number, 6 numbers or a 6x6 matrix, got {value!r}") from None
    if a.ndim <= 1:
        d = axis_vector(a, 6, key, owner, strict=True)
        inv = 1.0 / d
        inv.flags.writeable = False
        return d, inv, True
    if a.shape != (6, 6):
        raise ConfigError(f"{owner}: {key!r} must be (6,) diagonal or (6, 6), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{owner}: {key!r} must be finite")
    if not np.allclose(a, a.T, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(a).max()))):
        raise ConfigError(f"{owner}: {key!r} must be symmetric (positive definite), got an asymmetric matrix")
    w = np.linalg.eigvalsh(a)
    if w[0] <= 0:
        raise ConfigError(
            f"{owner}: {key!r} must be positive definite (all eigenvalues > 0), smallest eigenvalue is {w[0]:g}"
        )
    inv = np.linalg.inv(a)
    inv = 0.5 * (inv + inv.T)
    a.flags.writeable = False
    inv.flags.writeable = False
    return a, inv, False


def _take(d: dict, owner: str, valid: dict) -> dict:
    """Map `d`'s keys to canonical names; refuse unknown ones and name the valid set."""
    if not isinstance(d, dict):
        raise ConfigError(f"{owner}: gains must be a dict, got {type(d).__name__}")
    out = {}
    for key, v in d.items():
        c = _canonical(str(key))
        if c not in valid:
            raise ConfigError(f"{owner}: unknown gain {key!r}; valid keys: {', '.join(valid)}")
        if c in out:
            raise ConfigError(f"{owner}: gain {key!r} given twice (as {c!r})")
        out[c] = v
    missing = [k for k, required in valid.items() if required and k not in out]
    if missing:
        raise ConfigError(f"{owner}: missing gain(s) {', '.join(map(repr, missing))}; required keys: "
                          f"{', '.join(k for k, r in valid.items() if r)}")
    return out


@dataclass(frozen=True)
class PIDGains:
    """Diagonal PID gains on `n` axes: kp > 0, kd >= 0, ki >= 0; |integral| clamped to i_limit (anti-windup)."""

    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray = None
    i_limit: np.ndarray = None
    n: int = 6
    owner: str = field(default="PID gains", compare=False)
    clamped: bool = field(init=False, compare=False, repr=False)

    def __post_init__(self):
        n, o = self.n, self.owner
        object.__setattr__(self, "kp", axis_vector(self.kp, n, "kp", o, strict=True))
        object.__setattr__(self, "kd", axis_vector(self.kd, n, "kd", o))
        object.__setattr__(self, "ki", axis_vector(0.0 if self.ki is None else self.ki, n, "ki", o))
        lim = math.inf if self.i_limit is None else self.i_limit
        object.__setattr__(self, "i_limit", axis_vector(lim, n, "i_limit", o, strict=True, allow_inf=True))
        object.__setattr__(self, "clamped", bool(np.isfinite(self.i_limit).any()))

    @classmethod
    def from_dict(cls, d: dict, n: int = 6, owner: str = "PID gains") -> PIDGains:
        g = _take(d, owner, {"kp": True, "kd": True, "ki": False, "i_limit": False})
        return cls(n=n, owner=owner, **g)

    def require_damping(self, owner: str) -> None:
        """Computed-torque PD needs kd > 0 on every axis (else the error dynamics are undamped)."""
        axis_vector(self.kd, self.n, "kd", owner, strict=True)


@dataclass(frozen=True)
class ForceGains:
    """Force-loop gains of eqs. 3.3, 3.6, 3.14 (all >= 0), diagonal in C; |integral| <= fi_limit [N s]."""

    kfp: np.ndarray
    kfi: np.ndarray = None
    kfd: np.ndarray = None
    fi_limit: np.ndarray = None
    owner: str = field(default="force gains", compare=False)
    clamped: bool = field(init=False, compare=False, repr=False)

    def __post_init__(self):
        o = self.owner
        object.__setattr__(self, "kfp", axis_vector(self.kfp, 6, "kfp", o))
        object.__setattr__(self, "kfi", axis_vector(0.0 if self.kfi is None else self.kfi, 6, "kfi", o))
        object.__setattr__(self, "kfd", axis_vector(0.0 if self.kfd is None else self.kfd, 6, "kfd", o))
        lim = math.inf if self.fi_limit is None else self.fi_limit
        object.__setattr__(self, "fi_limit", axis_vector(lim, 6, "fi_limit", o, strict=True, allow_inf=True))
        object.__setattr__(self, "clamped", bool(np.isfinite(self.fi_limit).any()))

    @classmethod
    def from_dict(cls, d: dict, owner: str = "force gains") -> ForceGains:
        g = _take(d, owner, {"kfp": True, "kfi": False, "kfd": False, "fi_limit": False})
        return cls(owner=owner, **g)


@dataclass(frozen=True)
class ImpedanceGains:
    """Target impedance of eq. 3.9: mass Lambda (positive definite), damping B >= 0, stiffness K >= 0.

    `Lambda` is kept as given ((6,) diagonal or (6, 6)); `Lambda_inv` is its
    inverse, `diagonal` says which form.
    """

    Lambda: np.ndarray
    B: np.ndarray
    K: np.ndarray
    owner: str = field(default="impedance gains", compare=False)
    Lambda_inv: np.ndarray = field(init=False, compare=False, repr=False)
    diagonal: bool = field(init=False, compare=False)

    def __post_init__(self):
        o = self.owner
        lam, inv, diag = spd_matrix(self.Lambda, "Lambda", o)
        object.__setattr__(self, "Lambda", lam)
        object.__setattr__(self, "Lambda_inv", inv)
        object.__setattr__(self, "diagonal", diag)
        object.__setattr__(self, "B", axis_vector(self.B, 6, "B", o))
        object.__setattr__(self, "K", axis_vector(self.K, 6, "K", o))

    @classmethod
    def from_dict(cls, d: dict, owner: str = "impedance gains") -> ImpedanceGains:
        g = _take(d, owner, {"Lambda": True, "B": True, "K": True})
        return cls(owner=owner, **g)

    @property
    def Lambda_diag(self) -> np.ndarray:
        return self.Lambda if self.diagonal else np.diag(self.Lambda)


@dataclass(frozen=True)
class HybridGains:
    """Table 4.1 layout: computed-torque PD on motion axes (kp, kd), PID force loop (kfp, kfi, kfd)."""

    motion: PIDGains
    force: ForceGains

    @classmethod
    def from_dict(cls, d: dict, owner: str = "hybrid gains") -> HybridGains:
        g = _take(d, owner, {"kp": True, "kd": True, "kfp": True, "kfi": False, "kfd": False,
                             "i_limit": False, "fi_limit": False})
        motion = PIDGains(g["kp"], g["kd"], None, None, 6, owner)  # eq. 3.5: no integral action
        motion.require_damping(owner)
        force = ForceGains(g["kfp"], g.get("kfi"), g.get("kfd"), g.get("fi_limit"), owner)
        return cls(motion, force)


@dataclass(frozen=True)
class ParallelGains:
    """Table 4.2 layout: impedance (Lambda, B, K) plus the PID force loop of eq. 3.14."""

    impedance: ImpedanceGains
    force: ForceGains

    @classmethod
    def from_dict(cls, d: dict, owner: str = "parallel gains") -> ParallelGains:
        g = _take(d, owner, {"Lambda": True, "B": True, "K": True, "kfp": True, "kfi": False, "kfd": False,
                             "fi_limit": False})
        imp = ImpedanceGains(g["Lambda"], g["B"], g["K"], owner)
        force = ForceGains(g["kfp"], g.get("kfi"), g.get("kfd"), g.get("fi_limit"), owner)
        return cls(imp, force)


def as_dict(gains) -> dict:
    """Plain-dict form of a gain set (lists), the inverse of `from_dict` (for logs and configs)."""
    if isinstance(gains, (HybridGains, ParallelGains)):
        out = {}
        for f in fields(gains):
            out.update(as_dict(getattr(gains, f.name)))
        return out
    out = {}
    for f in fields(gains):
        if f.name in ("owner", "n", "Lambda_inv", "diagonal", "clamped"):
            continue
        v = getattr(gains, f.name)
        out[f.name] = np.asarray(v).tolist()
    return out


# --------------------------------------------------------------------------- thesis presets
# Source: thesis Tables 4.1, 4.2, 4.3 (columns x, y, z, alpha, beta, gamma).

#: Table 4.1, hybrid position/force control. With S = diag(1, 0, 1, 1, 1, 1)
#: the position gains on y and the force gains on x, z and the rotations are
#: inactive (grey in the thesis).
TABLE_4_1 = {
    "kp": [5500, 3000, 5750, 4700, 4500, 5000],
    "kd": [24, 20, 26, 16, 16, 17.5],
    "kfp": [14] * 6,
    "kfd": [6.2] * 6,
    "kfi": [20.2] * 6,
}

#: Table 4.2, parallel position/force control; its y column is impedance Z1 of Table 4.3.
TABLE_4_2 = {
    "Lambda": [1, 7, 1, 1, 1, 1],
    "K": [5500, 1000, 5750, 4700, 4500, 5000],
    "B": [24, 20, 26, 16, 16, 17.5],
    "kfp": [0.2, 9, 0.2, 0.2, 0.2, 0.2],
    "kfd": [0, 4, 0, 0, 0, 0],
    "kfi": [0, 13, 0, 0, 0, 0],
}


def _with_y(base: dict, **y) -> dict:
    out = {k: list(v) for k, v in base.items()}
    for k, v in y.items():
        out[k][1] = v
    return out


#: Table 4.3 gives the y (contact) axis only; the other axes keep Table 4.2's
#: values (our choice: the thesis does not list them for Z2 and Z3).
IMPEDANCES = {
    "Z1": _with_y(TABLE_4_2, Lambda=7, K=1000, B=20, kfp=9, kfi=13, kfd=4),
    "Z2": _with_y(TABLE_4_2, Lambda=7, K=10000, B=20, kfp=4.5, kfi=6.5, kfd=0),
    "Z3": _with_y(TABLE_4_2, Lambda=2.5, K=1500, B=15, kfp=1, kfi=0, kfd=0),
}


def per_joint(v, n: int, what: str = "joint gains") -> np.ndarray:
    """Per-joint gains for an n-joint arm: as given (n values), or 6 spread over 7 joints.

    Simplification for a 7-joint arm given the 6 thesis-style gains: joints 1-4 take the arm gains
    (the third repeated for the elbow, joint 4), joints 5-7 the wrist gains.
    """
    v = np.asarray(v, dtype=float)
    if v.size == n:
        return v
    if v.size == 6 and n == 7:
        return np.r_[v[:3], v[2], v[3:]]
    raise ConfigError(f"{what} has {v.size} values for a {n}-joint arm; valid: {n} values (or 6 for 7 joints)")
