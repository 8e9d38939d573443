"""One exception family for the whole package (design principle 8).

Every error says what was wrong and what is valid, so a user can fix the
input without reading the source.
"""


class CompliantError(Exception):
    """Base class of every error raised by `compliant`."""


class ConfigError(CompliantError, ValueError):
    """A configuration key, type or value is invalid (CLI exit status 2)."""


class ShapeError(CompliantError, ValueError):
    """An array has the wrong shape or holds NaN/inf."""


class UnreachableError(CompliantError, ValueError):
    """A pose lies outside the workspace, or no solution is inside the joint ranges."""


class SingularityError(CompliantError, ArithmeticError):
    """A representation or Jacobian is singular where a regular one is required."""


class SafetyTrip(CompliantError, RuntimeError):
    """The safety supervisor stopped the motion; `reason` says why."""

    def __init__(self, reason: str, t: float | None = None):
        super().__init__(reason if t is None else f"{reason} (t = {t:.3f} s)")
        self.reason = reason
        self.t = t


class DeviceError(CompliantError, IOError):
    """A hardware or network device misbehaved (timeout, bad packet, fault status)."""
