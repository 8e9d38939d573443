"""Shared by the arm tests: `needs_example_robots` (skip where the optional extra is not installed), `line_poses`."""

from importlib import metadata

import numpy as np
import pytest


def has_example_robots() -> bool:
    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return False
    return True


needs_example_robots = pytest.mark.skipif(not has_example_robots(), reason="needs pip install 'compliant[robots]'")


def line_poses(robot, q, dx=(0.0, 0.0, 0.0), steps=5):
    """Poses from fkine(q) moving straight by dx [m], orientation kept."""
    X0 = robot.fkine(q)
    out = []
    for s in np.linspace(0.0, 1.0, steps):
        X = X0.copy()
        X[:3, 3] += s * np.asarray(dx)
        out.append(X)
    return out
