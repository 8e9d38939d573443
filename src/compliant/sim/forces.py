"""Forces the plant applies every physics step through `qfrc_applied` (MuJoCo has no term for them).

1. Stribeck drop (thesis 2.3.1.3, `compliant.dynamics.friction`). Per drive
   train with velocity w (w = K qd, w6 = qd6 + c56 qd5) the model is

       phi(w) = sign(w) (Fc + (Fs - Fc) exp(-|w/vs|^delta)) + Fv w.

   The scene gives each drive train `frictionloss` = Fs (MuJoCo's implicit
   dry friction: true stiction up to Fs, -Fs sign(w) while sliding) and
   `damping` = Fv (implicit viscous). What is left is the continuous
   correction, applied as a force along the motion,

       c(w) = (Fs - Fc) (1 - exp(-|w/vs|^delta)) sign(w),     tau = K^T c,

   zero at w = 0, so the explicit part has no jump for the integrator to
   chatter on (an explicit sign(w) (Fs - Fc) exp(...) excess would). Sliding,
   -Fs sign(w) + c(w) is exactly -phi(w) + Fv w.

2. The tool spring: the slide joint carries -F(x), x the deflection, F from
   `SpringTable` (the corrected eq. 2.27 inverted).
"""

from __future__ import annotations

import numpy as np

try:  # the C routine behind np.interp, without its Python argument checks (ours are fixed arrays)
    from numpy._core.multiarray import interp as _interp
except ImportError:  # pragma: no cover - other numpy layouts
    _interp = np.interp

from ..errors import ConfigError
from .tool import SpringTable


class FrictionCorrection:
    """Stribeck correction for the arms' drive trains: `apply(qvel, qfrc_applied)`.

    Drive-train velocities come from one matrix product w = K_s qvel (K_s
    stacks the arms' coupling matrices on their dof columns); the correction
    maps back with K_s^T. When every drive train has the same Stribeck
    exponent (the nominal models do), g(u) = (1 - exp(-|u|^delta)) sign(u)
    of the normalized velocity u = w / vs is read from a table (4001 points
    on |u| <= 20, linear interpolation: error below 1e-4 of Fs - Fc; g = +-1
    to double precision beyond); otherwise it is evaluated directly.
    """

    U_MAX = 20.0
    N_TABLE = 4001

    def __init__(self, arms, nv: int):
        """arms: list of (dof addresses (n_arm,), FrictionParams); nv: the model's number of dofs."""
        n = sum(len(dofs) for dofs, _ in arms)
        self.K = np.zeros((n, nv))
        dF, ivs, dl = [], [], []
        row = 0  # the arm's first drive-train row
        for dofs, p in arms:
            if p.n != len(dofs):
                raise ConfigError(f"friction parameters for {p.n} drive trains on an arm of {len(dofs)} joints")
            for i, dof in enumerate(dofs):
                self.K[row + i, int(dof)] = 1.0
            if p.coupling56 != 0.0:
                self.K[row + 5, int(dofs[4])] = p.coupling56
            row += len(dofs)
            dF.extend((p.static - p.coulomb).tolist())
            ivs.extend((1.0 / p.stribeck_velocity).tolist())
            dl.extend(p.stribeck_exponent.tolist())
        self.KT = np.ascontiguousarray(self.K.T)
        self.dF = np.array(dF)
        self.inv_vs = np.array(ivs)
        self.delta = np.array(dl)
        self.active = bool(np.any(self.dF > 0))
        self.tabulated = bool(np.all(self.delta == self.delta[0])) if n else False
        self._Ku = self.inv_vs[:, None] * self.K  # u = K_u qvel
        self._KTdF = self.KT * self.dF[None, :]  # tau = K^T diag(dF) g(u)
        if self.tabulated:
            self._U = np.linspace(-self.U_MAX, self.U_MAX, self.N_TABLE)
            self._G = self.g(self._U, self.delta[0])

    @staticmethod
    def g(u, delta):
        """(1 - exp(-|u|^delta)) sign(u)."""
        return (1.0 - np.exp(-np.abs(u) ** delta)) * np.sign(u)

    def torque(self, qvel) -> np.ndarray:
        """(nv,) joint-space correction K^T c(K qd) [N m] (zero on dofs that are not drive trains)."""
        u = self._Ku @ qvel
        gu = _interp(u, self._U, self._G) if self.tabulated else self.g(u, self.delta)
        return self._KTdF @ gu

    def apply(self, qvel, qfrc_applied) -> None:
        """Overwrite qfrc_applied with the correction (call before other applied forces)."""
        if self.active:
            qfrc_applied[:] = self.torque(qvel)


class SpringForce:
    """The tool spring on its slide joint: `apply(qpos, qfrc_applied)` writes -F(x)."""

    def __init__(self, qpos_adr: int, dof_adr: int, table: SpringTable | None = None):
        self.q = int(qpos_adr)
        self.v = int(dof_adr)
        self.table = table or SpringTable()
        self._f = self.table.force

    def force(self, x: float) -> float:
        return self._f(x)

    def apply(self, qpos, qfrc_applied) -> None:
        qfrc_applied[self.v] = -self._f(qpos[self.q])


class PlantForces:
    """Both applied forces of one physics substep in one call: `apply(qpos, qvel, qfrc_applied)`.

    The same values as ``friction.apply(qvel, qfrc_applied)`` followed by
    ``spring.apply(qpos, qfrc_applied)`` (the same matrix products, table
    lookups and order), with the products written into preallocated
    buffers and `qfrc_applied` (hot path: four calls per control period).
    `friction` may be None (only the spring), `spring` None (robot 1's rigid tool: no spring dof).
    """

    def __init__(self, friction: FrictionCorrection | None, spring: SpringForce | None):
        self.friction = friction
        self.spring = spring
        self._fric_on = friction is not None and friction.active
        self._fric_tab = self._fric_on and friction.tabulated
        self._u = np.empty(friction.K.shape[0]) if friction is not None else None
        # what apply reads, bound once (four calls per control period): matrices, table, spring dof
        if self._fric_tab:
            self._Ku, self._KTdF, self._U, self._G = friction._Ku, friction._KTdF, friction._U, friction._G
        self._sq, self._sv, self._sf = (spring.q, spring.v, spring._f) if spring is not None else (None, None, None)

    def apply(self, qpos, qvel, qfrc_applied) -> None:
        """Overwrite qfrc_applied with the friction correction (if on), then set the spring's dof to -F(x)."""
        if self._fric_tab:
            u = self._u
            np.matmul(self._Ku, qvel, out=u)
            np.matmul(self._KTdF, _interp(u, self._U, self._G), out=qfrc_applied)
        elif self._fric_on:
            qfrc_applied[:] = self.friction.torque(qvel)
        if self._sv is not None:
            qfrc_applied[self._sv] = -self._sf(qpos.item(self._sq))  # a Python float: cheaper scalar arithmetic, same value
