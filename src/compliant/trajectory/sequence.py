"""Chaining trajectories back to back with cumulative time (thesis 3.1).

``Sequence([a, b, c])`` runs ``a`` on ``[0, Ta)``, ``b`` on ``[Ta, Ta + Tb)``
and so on; at a boundary the later segment is used, and the end of the last
segment is held. Segments may be of any kind that follows the sampling
contract (vectors, rotations, poses), but all of the same kind.

Continuity is checked at construction (``continuity="velocity"`` by
default: positions and first rates must match within ``atol`` +
``rtol`` * |value|), so a gap in a reference is an error rather than a step
into a controller. Use ``continuity="position"`` to allow a velocity step,
or None to check nothing.
"""

from __future__ import annotations

import bisect

import numpy as np

from ..errors import ConfigError
from .base import Reseeded, Trajectory, VectorTrajectory, check_time


class Sequence(VectorTrajectory):
    """Back-to-back segments; ``starts[i]`` is the start time of segment i [s].

    For vector segments (all the same ``dim``) the sequence is itself a
    vector trajectory (``dim`` set, generic `reseed` works); otherwise
    ``dim`` is 0 and `reseed` raises.
    """

    def __init__(self, segments, continuity: str | None = "velocity", atol: float = 1e-9,
                 rtol: float = 1e-9):
        segs = list(segments)
        if not segs:
            raise ConfigError("a Sequence needs at least one trajectory")
        for i, s in enumerate(segs):
            if not (isinstance(s, Trajectory) or hasattr(s, "sample")) or not hasattr(s, "duration"):
                raise ConfigError(f"segment {i} ({type(s).__name__}) has no sample(t) / duration")
        if continuity not in ("velocity", "position", None):
            raise ConfigError(f"continuity must be 'velocity', 'position' or None, got {continuity!r}")
        dims = {s.dim if isinstance(s, VectorTrajectory) else 0 for s in segs}
        self.dim = dims.pop() if len(dims) == 1 else 0
        if self.dim == 0 and any(isinstance(s, VectorTrajectory) for s in segs):
            raise ConfigError(f"all segments must have the same kind and dimension, got "
                              f"{[(type(s).__name__, getattr(s, 'dim', None)) for s in segs]}")
        if all(hasattr(s, "sample_rot") for s in segs):
            self.sample_rot = self._sample_rot  # rotation-valued segments
        self.segments = segs
        durations = [float(s.duration) for s in segs]
        self.starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        self.duration = float(np.sum(durations))
        self._starts = self.starts.tolist()
        if continuity is not None:
            n_check = 2 if continuity == "velocity" else 1
            for i in range(len(segs) - 1):
                end = segs[i].sample(segs[i].duration)
                start = segs[i + 1].sample(0.0)
                for j, what in enumerate(("position", "velocity")[:n_check]):
                    e, s = np.asarray(end[j]), np.asarray(start[j])
                    if e.shape != s.shape:
                        raise ConfigError(f"segments {i} and {i + 1} give {what}s of shapes "
                                          f"{e.shape} and {s.shape}")
                    gap = float(np.max(np.abs(e - s))) if e.size else 0.0
                    if gap > atol + rtol * float(np.max(np.abs(e))):
                        raise ConfigError(
                            f"{what} jumps by {gap:.3g} between segment {i} (end, t = "
                            f"{self.starts[i] + durations[i]:g} s) and segment {i + 1} (start): "
                            f"end {e.ravel()} vs start {s.ravel()}"
                        )

    def segment_at(self, t) -> tuple[int, float]:
        """(index of the active segment, local time in it [s]) at sequence time `t`."""
        t = min(max(check_time(t), 0.0), self.duration)
        i = max(bisect.bisect_right(self._starts, t) - 1, 0)
        return i, t - self._starts[i]

    def _eval(self, t):
        i, tl = self.segment_at(t)
        return self.segments[i].sample(tl)

    def _sample_rot(self, t):
        """Rotation samples (``sample_rot``, present when every segment has one)."""
        i, tl = self.segment_at(t)
        return self.segments[i].sample_rot(tl)

    def reseed(self, p, v=None, a=None, t0: float = 0.0, t_blend: float | None = None):
        if self.dim == 0:
            raise ConfigError("only a sequence of vector trajectories can be re-seeded; "
                              "re-seed the active segment instead (segment_at)")
        return Reseeded(self, p, v, a, t0, t_blend)
