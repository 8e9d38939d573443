"""The compiled physics substeps of `Cell.step` (`compliant._plant`, built from native/plant.cpp).

Per control period the cell runs n physics substeps, each with the plant's
applied forces (Stribeck correction, tool spring: `forces.PlantForces`) and
one `mj_step`, then the `mj_forward` of the control instant. In Python that
is 2n + 1 calls into MuJoCo and n NumPy force evaluations (about 35 us of
interpreter per period on top of MuJoCo's own time); `compliant._plant`
runs the same loop through MuJoCo's C API in one call. The Python loop
stays the reference: the compiled one is tested equal to it to round-off
(tests/test_plant_native.py; its matrix products are plain loops where
NumPy calls BLAS).

MuJoCo is not linked: the extension looks its functions up in the
libmujoco of the installed `mujoco` package and reads `mjData` with the
headers of the `mujoco` wheel it was built against, so it is used only when
the two versions are the same (`why_not` says otherwise). The backend
switch is `CellConfig.backend` ("auto": compiled when it can be;
"compiled": ConfigError when it cannot; "python").
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..errors import ConfigError

try:
    from .. import _plant
except ImportError as e:  # built as an optional extension: no compiler, no extension
    _plant = None
    WHY_NOT = f"compliant._plant is not built ({e}); reinstall with a C++17 compiler to get it"
else:
    WHY_NOT = ""
    if not hasattr(_plant.Substeps, "start"):  # a build from before the physics thread (the runner needs it)
        WHY_NOT = "compliant._plant is an older build (no Substeps.start); reinstall compliant to rebuild it"
    elif _plant.MUJOCO_HEADER_VERSION != mujoco.mj_version():
        WHY_NOT = (f"compliant._plant was built against MuJoCo {_plant.MUJOCO_HEADER_VERSION}, "
                   f"{mujoco.mj_version()} is installed; reinstall compliant to rebuild it")

BACKENDS = ("auto", "compiled", "python")
_EMPTY, _EMPTY1 = np.zeros((0, 0)), np.zeros(0)  # no friction correction: no matrices, no table


def mujoco_library() -> str:
    """Path of the libmujoco shared library the `mujoco` package loads."""
    root = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so.*", "libmujoco.so", "libmujoco.*.dylib", "libmujoco.dylib"):
        hits = sorted(root.glob(pattern))
        if hits:
            return str(hits[0])
    raise FileNotFoundError(f"no libmujoco shared library in {root}")


def unsupported(cell) -> str:
    """Why the compiled substeps cannot run `cell` ("" if they can)."""
    f = cell.forces
    if f.spring is None:  # the compiled loop drives the spring dof of the spring tool [a simplification: Python then]
        return "robot 1 carries a rigid tool (no spring dof; the compiled loop drives the spring tool's)"
    if f.friction is not None and f.friction.active and not f.friction.tabulated:
        return "the arms' Stribeck exponents differ (the compiled correction reads one table)"
    return ""


def compiled_substeps(cell, backend: str):
    """A `_plant.Substeps` running `cell`'s substeps, or None for the Python loop (see the module doc)."""
    if backend not in BACKENDS:
        raise ConfigError(f"CellConfig.backend = {backend!r} is invalid; valid: {', '.join(BACKENDS)}")
    if backend == "python":
        return None
    why = WHY_NOT or unsupported(cell)
    plant = None
    if not why:
        f, d = cell.forces, cell.data
        fric = f._fric_tab  # the tabulated correction (the one the compiled loop has)
        try:
            plant = _plant.Substeps(
                model=cell.model, data=d, lib=mujoco_library(), qpos=d.qpos, qvel=d.qvel,
                qfrc=d.qfrc_applied, Ku=f._Ku if fric else _EMPTY, KTdF=f._KTdF if fric else _EMPTY,
                U=f._U if fric else _EMPTY1, G=f._G if fric else _EMPTY1, spring_q=f.spring.q, spring_v=f.spring.v,
                spring_f=f.spring.table.forces, spring_h=f.spring.table.h, substeps=cell.n_substeps,
            )
        except (RuntimeError, OSError, ValueError) as e:
            why = f"compliant._plant refused this MuJoCo: {e}"
    if why and backend == "compiled":
        raise ConfigError(f"CellConfig.backend = 'compiled' requested but {why}")
    return plant

