"""The work-piece robot 1 presses on: the thesis plate, or a curved surface (a cylinder or a sphere).

    WorkpieceModel()                                   # the plate of `CellGeometry.plate` (thesis 4.1)
    WorkpieceModel("cylinder", radius_m=0.12, length_m=0.4)
    WorkpieceModel("sphere", radius_m=0.15, X_WP=X)    # fixed with its front point at X (4, 4) in W

Frames, for every shape (as `compliant.trajectory.surface` charts them, so a
surface path in P runs on the simulated piece):

- P, the work-piece frame. Plate: at the front-face centre, -y_P the outward
  normal there (`CellGeometry`). Cylinder: on its axis (z_P), mid-length.
  Sphere: at its centre. The front point, the surface point facing robot 1
  with -y_P its outward normal, is (0, -R, 0) in P for both; the scene's
  `plate_front` site is P itself (the front-face centre only for the plate).
- pad, the body frame of the work-piece in the scene (the `plate_pad` site),
  at its back point (0, b, 0) in P, axes of P: b = thickness (plate) or R
  (cylinder, sphere). Held, the soft pad (`PadModel`) sits there between the
  piece and robot 2's gripper bracket, exactly as for the plate (the pad is
  modelled by its stiffness only; a flat pad on a curved back is a
  simplification: its contact patch is not modelled).

Mounting (`CellConfig.plate`): "held" by robot 2 through the pad at the
grip of `CellGeometry` (`X_pad_G`), "fixed" in the world with P at `X_WP`
(None: the front point where the thesis plate's front-face centre rests,
`CellGeometry.X_WP()`, with the plate's axes: the layout's homes then stand
off any shape as they do the plate), or "none".

[est] Cylinder and sphere: solid bodies of the plate's sandwich-panel
density (200 kg/m^3) by default: the 0.12 m x 0.4 m cylinder weighs 3.6 kg
(the plate's mass), the 0.15 m sphere 2.8 kg. In the MuJoCo scene the body,
geom and sites keep the plate's names (`plate`, `plate_front`, `plate_pad`,
joints `plate_x` ... `plate_rz`) whatever the shape, so `Cell.contact`,
`Cell.plate_pose` and the logs read any work-piece.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .inertia import Body
from .plate import PlateModel

SHAPES = ("plate", "cylinder", "sphere")


def _translate_y(y: float) -> np.ndarray:
    T = np.eye(4)
    T[1, 3] = y
    return T


@dataclass(frozen=True)
class WorkpieceModel:
    """Shape and size of the work-piece [m, kg/m^3]; X_WP: pose of P when fixed (None: the geometry's).

    shape "plate" takes its size from `CellGeometry.plate` (a `PlateModel`);
    radius_m (cylinder, sphere), length_m (cylinder, along z_P) and
    density_kgpm3 are the curved shapes'.
    """

    shape: str = "plate"
    radius_m: float = 0.12
    length_m: float = 0.40
    density_kgpm3: float = 200.0
    X_WP: tuple | None = None

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise ConfigError(f"WorkpieceModel.shape = {self.shape!r} is invalid; valid: one of {SHAPES}")
        for name in ("radius_m", "length_m", "density_kgpm3"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ConfigError(f"WorkpieceModel.{name} = {v!r} is invalid; valid: a finite number > 0")
        if self.X_WP is not None:
            X = np.asarray(self.X_WP, dtype=float)
            ok = X.shape == (4, 4) and np.all(np.isfinite(X)) and np.allclose(X[3], (0, 0, 0, 1))
            if ok:
                R = X[:3, :3]
                ok = np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0
            if not ok:
                raise ConfigError(f"WorkpieceModel.X_WP = {np.round(X, 4).tolist()} is invalid; valid: None or a (4, 4) rigid transform")
            object.__setattr__(self, "X_WP", tuple(tuple(float(v) for v in row) for row in X))

    def back_y(self, plate: PlateModel) -> float:
        """y_P of the back point (the pad) [m]: the plate's thickness or the radius."""
        return plate.thickness_m if self.shape == "plate" else self.radius_m

    def front_point_P(self) -> np.ndarray:
        """(3,) the front point in P: the origin (plate) or (0, -R, 0)."""
        return np.zeros(3) if self.shape == "plate" else np.array([0.0, -self.radius_m, 0.0])

    @property
    def mass_kg(self) -> float:
        """The curved shapes' mass (the plate's is `PlateModel.mass_kg`)."""
        r = self.radius_m
        if self.shape == "cylinder":
            return self.density_kgpm3 * np.pi * r * r * self.length_m
        return self.density_kgpm3 * 4.0 / 3.0 * np.pi * r**3

    def body_from_back(self, plate: PlateModel) -> Body:
        """Inertial in the pad frame (origin at the back point, axes of P): the centre R in front of it."""
        if self.shape == "plate":
            return plate.body_from_back()
        m, r = self.mass_kg, self.radius_m
        c = np.array([0.0, -r, 0.0])
        if self.shape == "cylinder":
            ixx = m * (3.0 * r * r + self.length_m**2) / 12.0
            return Body(m, c, np.diag([ixx, ixx, 0.5 * m * r * r]))
        return Body(m, c, np.eye(3) * 0.4 * m * r * r)

    def X_P_pad(self, plate: PlateModel) -> np.ndarray:
        """The pad frame (back point) in P."""
        return _translate_y(self.back_y(plate))

    def fixed_pose(self, X_W_front: np.ndarray) -> np.ndarray:
        """(4, 4) pose of P when fixed: X_WP, or the one that puts the front point at X_W_front (the plate's P)."""
        if self.X_WP is not None:
            return np.asarray(self.X_WP, dtype=float)
        X = np.array(X_W_front, dtype=float)
        X[:3, 3] -= X[:3, :3] @ self.front_point_P()
        return X

    def normal_W(self, X_WP: np.ndarray, p_W, plate: PlateModel) -> np.ndarray:
        """(3,) outward unit surface normal at the surface point nearest p_W, the piece at X_WP (W)."""
        X_WP = np.asarray(X_WP, dtype=float)
        R, o = X_WP[:3, :3], X_WP[:3, 3]
        p = R.T @ (np.asarray(p_W, float) - o)
        if self.shape == "plate":
            n = np.array([0.0, -1.0, 0.0])
        else:
            d = p.copy()  # from the centre (sphere) or the axis (cylinder)
            if self.shape == "cylinder":
                d[2] = 0.0
            n = d / np.linalg.norm(d)
        return R @ n
