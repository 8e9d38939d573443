"""A tuning's search space and constraints.

The space (per scheme): the gains of the compliance frame's motion axes x and z (one factor for
the pair, so their ratio stays the thesis's) and of the force axis y, each a factor on the thesis's
value (Table 4.1 hybrid, Table 4.2 parallel), log-uniform in [1/SPAN, SPAN] (SPAN = 4), clipped to the
schema's range. The rotation axes and the parallel inertia Lambda keep the thesis's values: the
tasks' errors are measured in x, z (position) and y (force), and fewer dimensions keep a 200-trial
budget meaningful (a simplification, named here).

The tuning aid (`control.tuning`) bounds the space from the other side: a sampled motion loop
(the zero-order hold at `control.period_s`) keeps a damping ratio of about zeta - w_n T / 4, so a
large K_P with a small K_D is close to oscillating whatever the continuous zeta says. Every trial's
motion axes must keep `zeta_sampled >= damping floor` (default 0.04, below the thesis's own
smallest, 0.048 on rx, so the thesis's gains are feasible); a trial below it is infeasible and is
not run. The force loop in contact is not part of this check (it needs the plate's stiffness).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..tasks.schema import SCHEMA
from ..tasks.setup import tuning_report

SPAN = 4.0
DAMPING_FLOOR = 0.04


@dataclass(frozen=True)
class Param:
    """One tuned factor: `name` (as Optuna sees it) scales `key`'s entries `axes` from their thesis values."""

    name: str
    key: str
    axes: tuple[int, ...]

    def bounds(self, base: list[float]) -> tuple[float, float]:
        f = SCHEMA.fields[self.key]
        lo, hi = 1.0 / SPAN, SPAN
        v = min(base[i] for i in self.axes)
        w = max(base[i] for i in self.axes)
        if f.lo is not None and v > 0:
            lo = max(lo, f.lo / v)
        if f.hi is not None and w > 0:
            hi = min(hi, f.hi / w)
        return lo, hi


XZ, Y = (0, 2), (1,)
SPACES = {
    "hybrid": (Param("kp_xz", "gains.hybrid.kp", XZ), Param("kd_xz", "gains.hybrid.kd", XZ),
               Param("kfp_y", "gains.hybrid.kfp", Y), Param("kfi_y", "gains.hybrid.kfi", Y),
               Param("kfd_y", "gains.hybrid.kfd", Y)),
    "parallel": (Param("k_xz", "gains.parallel.k", XZ), Param("b_xz", "gains.parallel.b", XZ),
                 Param("kfp_y", "gains.parallel.kfp", Y), Param("kfi_y", "gains.parallel.kfi", Y),
                 Param("kfd_y", "gains.parallel.kfd", Y)),
}


def space_of(cfg: dict) -> tuple[Param, ...]:
    return SPACES[cfg["experiment.scheme"]]


def gains_of(cfg: dict, factors: dict[str, float]) -> dict[str, list[float]]:
    """{key: vec6} of the tuned keys: the thesis's (the scenario's) values with the factors applied."""
    out: dict[str, list[float]] = {}
    for p in space_of(cfg):
        v = out.setdefault(p.key, [float(x) for x in cfg[p.key]])
        for i in p.axes:
            v[i] = float(cfg[p.key][i]) * float(factors[p.name])
    return out


def as_sets(gains: dict[str, list[float]]) -> list[str]:
    return [f"{k}=[{', '.join(repr(x) for x in v)}]" for k, v in gains.items()]


def min_sampled_damping(cfg: dict) -> float:
    """The smallest damping ratio the sampled motion loop keeps over its axes (`setup.tuning_report`); -1 if unstable."""
    return min(a["zeta_sampled"] if a["stable"] else -1.0 for a in tuning_report(cfg).values())
