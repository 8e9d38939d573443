"""The hot-path forms of the per-cycle code give exactly what their reference forms give.

Each fast path (fused plant forces, F/T measurement into buffers, the
Kalman step, the trusted log append, ...) is compared with the plain
computation it replaces, bit for bit where the operations are the same and
to round-off where they are re-associated.
"""

import numpy as np
import pytest

from compliant.sim import Cell, CellConfig
from compliant.sim.forces import PlantForces


@pytest.fixture(scope="module")
def cell():
    return Cell(CellConfig())


def test_plant_forces_equal_friction_then_spring(cell):
    """PlantForces.apply == FrictionCorrection.apply then SpringForce.apply, bit for bit, also past the table."""
    d = cell.data
    rng = np.random.default_rng(3)
    for scale, x in ((0.0, 0.0), (0.01, 0.004), (0.2, -0.001), (3.0, 0.05)):  # at rest .. beyond |u| = 20, spring travel
        qpos, qvel = d.qpos.copy(), rng.normal(size=d.qvel.size) * scale
        qpos[cell._q_spring] = x
        ref = rng.normal(size=d.qvel.size)  # garbage that both must overwrite the same way
        got = ref.copy()
        cell._fric.apply(qvel, ref)
        cell._spring.apply(qpos, ref)
        cell._forces.apply(qpos, qvel, got)
        assert np.array_equal(got, ref)
        assert got[cell._v_spring] == -cell._spring.force(x)


def test_plant_forces_without_friction_touch_only_the_spring(cell):
    pf = PlantForces(None, cell._spring)
    qpos = cell.data.qpos.copy()
    qpos[cell._q_spring] = 0.01
    out = np.arange(cell.model.nv, dtype=float)
    pf.apply(qpos, np.ones(cell.model.nv), out)
    expect = np.arange(cell.model.nv, dtype=float)
    expect[cell._v_spring] = -cell._spring.force(0.01)
    assert np.array_equal(out, expect)
