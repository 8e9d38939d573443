"""`needs_example_robots`: skip a test of an example-robot-data arm where the optional extra is not installed."""

from importlib import metadata

import pytest


def has_example_robots() -> bool:
    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return False
    return True


needs_example_robots = pytest.mark.skipif(not has_example_robots(), reason="needs pip install 'compliant[robots]'")
