"""The work-piece and the soft material between it and robot 2's gripper (thesis 4.1).

Plate: rigid, 60 x 60 x 5 cm (thesis 4.1). [est] Material: a rigid
sandwich panel (foam or honeycomb core with hard skins), 200 kg/m^3, so
3.6 kg. Not MDF: a 12.6 kg MDF plate (700 kg/m^3) would need about 104 % of
robot 2's joint-3 torque limit (242 N m, the xacro effort) just to hold it
at the default grip, where the arm alone already takes 59 % (and 85-115 %
over every grip of the plate's back we scanned). With 3.6 kg the hold takes
72 %. `density_kgpm3` is a parameter.

Soft material: the thesis only says the plate is held "via holding soft
materials in-between the work-piece and its gripper". [est] We model a
bonded square pad of soft polyurethane foam between a rigid bracket on the
gripper and the plate's back face: Young's modulus 50 kPa (soft PU foam is
10-100 kPa), Poisson 0.3, 0.3 m square, 20 mm thick. A thin elastic layer
gives, in its own frame (y = normal to the plate):

    normal      k_n = E A / t            = 2.25e5 N/m
    shear       k_s = G A / t            = 8.7e4  N/m   (x and z)
    bending     k_b = E (a^4 / 12) / t   = 1.7e3  N m/rad (about x and z)
    twist       k_t = G (a^4 / 6) / t    = 1.3e3  N m/rad (about y)

So the 30 N contact moves the face by about 0.13 mm, the 35 N weight sags it
by 0.4 mm in shear, and the spring tool (a few kN/m) stays by far the
softest element of the loop. Damping: a damping ratio of 0.1 per axis
(elastomer foam loss factor about 0.2) on the plate's mass and its inertia
about the pad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .inertia import Body, box


@dataclass(frozen=True)
class PlateModel:
    """Plate size [m] and density [kg/m^3] ([est] sandwich panel, see the module doc)."""

    width_m: float = 0.60  # along x_P
    height_m: float = 0.60  # along z_P
    thickness_m: float = 0.05  # along y_P
    density_kgpm3: float = 200.0

    def __post_init__(self):
        for name in ("width_m", "height_m", "thickness_m", "density_kgpm3"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"PlateModel.{name} must be a finite number > 0, got {v}")

    @property
    def mass_kg(self) -> float:
        return self.density_kgpm3 * self.width_m * self.height_m * self.thickness_m

    @property
    def half_sizes(self) -> np.ndarray:
        return 0.5 * np.array([self.width_m, self.thickness_m, self.height_m])

    def body_from_back(self) -> Body:
        """Inertial in the back-face frame (origin at the back-face centre, y_P toward robot 2)."""
        return box(self.mass_kg, self.half_sizes, (0.0, -0.5 * self.thickness_m, 0.0))


@dataclass(frozen=True)
class PadModel:
    """Soft layer between gripper bracket and plate [est] (see module doc)."""

    youngs_pa: float = 5.0e4
    poisson: float = 0.3
    side_m: float = 0.30
    thickness_m: float = 0.02
    damping_ratio: float = 0.1

    def __post_init__(self):
        for name in ("youngs_pa", "side_m", "thickness_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"PadModel.{name} must be a finite number > 0, got {v}")
        if not (0 <= self.poisson < 0.5):
            raise ConfigError(f"PadModel.poisson must be in [0, 0.5), got {self.poisson}")
        if not (np.isfinite(self.damping_ratio) and self.damping_ratio >= 0):
            raise ConfigError(f"PadModel.damping_ratio must be >= 0, got {self.damping_ratio}")

    @property
    def shear_modulus_pa(self) -> float:
        return self.youngs_pa / (2.0 * (1.0 + self.poisson))

    def stiffness(self) -> np.ndarray:
        """(6,) [N/m x3, N m/rad x3] along / about x_P, y_P (normal), z_P of the pad frame."""
        E, G, a, t = self.youngs_pa, self.shear_modulus_pa, self.side_m, self.thickness_m
        A = a * a
        k_n, k_s = E * A / t, G * A / t
        k_b, k_t = E * a**4 / 12.0 / t, G * a**4 / 6.0 / t
        return np.array([k_s, k_n, k_s, k_b, k_t, k_b])

    @staticmethod
    def _masses(plate: Body) -> np.ndarray:
        """(6,) the plate's mass (x3) and its inertia about each pad axis (x3), `plate` in the pad frame."""
        c = np.asarray(plate.com, float)
        I_o = plate.I + plate.mass * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        return np.r_[np.full(3, plate.mass), np.diag(I_o)]

    def damping(self, plate: Body) -> np.ndarray:
        """(6,) [N s/m x3, N m s/rad x3]: damping_ratio on the plate's mass / inertia about each pad axis.

        `plate` is the plate inertial in the pad frame (origin at the pad centre).
        """
        k = self.stiffness()
        m = self._masses(plate)
        return 2.0 * self.damping_ratio * np.sqrt(k * m)

    def mode_rates(self, plate: Body) -> np.ndarray:
        """(6,) sqrt(k / m) [rad/s] of each pad axis with the work-piece `plate` on it (uncoupled estimate)."""
        return np.sqrt(self.stiffness() / self._masses(plate))
