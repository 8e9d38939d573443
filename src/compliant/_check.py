"""Input validation helpers: shapes and finiteness, with errors that say what is valid."""

from __future__ import annotations

import math

import numpy as np

from .errors import ShapeError


def vec(x, n: int, name: str = "vector") -> np.ndarray:
    """Return `x` as a float (n,) array; raise ShapeError naming `name` otherwise."""
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ShapeError(f"{name} must have shape ({n},), got {a.shape}")
    if not math.isfinite(float(a.sum())):  # NaN/inf propagate through the sum; ~10x cheaper than np.isfinite().all()
        raise ShapeError(f"{name} must be finite, got {a}")
    return a


def mat(x, shape: tuple[int, int], name: str = "matrix") -> np.ndarray:
    """Return `x` as a float array of `shape`; raise ShapeError naming `name` otherwise."""
    a = np.asarray(x, dtype=float)
    if a.shape != tuple(shape):
        raise ShapeError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    if not math.isfinite(float(a.sum())):
        raise ShapeError(f"{name} must be finite")
    return a
