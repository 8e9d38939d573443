"""The Python-or-compiled choice of a control law, made once, at construction.

`make_terms` picks the model terms: the Python `ModelTerms` / `JointTerms`
(`control.terms`) or their compiled twin `NativeModelTerms` (`control.native`),
by the `backend` option ("auto": compiled when built and the robot fits).

`LawBackend` is what every law inherits: it builds the law's compiled kernel
(`_build_kernel`, or None) and binds `step` once, to the compiled path
(`_step_compiled`) when there is a kernel, else to the Python path
(`_step_python`). It rebinds only when told: `set_gains(g)` (also what
assigning `law.gains` does) and `configure(period_s=..., pose_error=...,
comp=..., terms=..., jdot_selected=..., posture=...)`, the inputs a kernel copies when it
is built. Assign them any other way after construction and the kernel would
not see it.

What stays per cycle on the compiled path is coverage, not a backend choice:
a kernel returns None for the cycles it does not cover and the law's Python
`_step` takes them on the same state (native/control.cpp, `pose_error`).
That happens when the XYZ Euler error is near its gimbal lock or another
Euler set is in use (`PoseError` switches sets there; the kernels implement
XYZ and the rotation vector only), and the Python law also takes the cycles
where the caller puts Python terms in `Measurement.terms`. Both depend on the
data of the cycle, so they stay per cycle.
"""

from __future__ import annotations

from ..errors import ConfigError
from . import native
from .terms import JointTerms, ModelTerms

#: controller attributes a compiled kernel copies when it is built (with the gains): change them with `configure`
KERNEL_INPUTS = frozenset(("period_s", "pose_error", "comp", "terms", "jdot_selected", "posture"))


class LawBackend:
    """See the module docstring: `gains` / `set_gains`, `configure`, and `step` bound once per build."""

    _kernel = None

    def __setattr__(self, name, value) -> None:
        # a kernel input assigned after construction would be seen by the Python path only: refuse it by name
        if name in KERNEL_INPUTS and "_gains" in self.__dict__:
            raise AttributeError(f"{type(self).__name__}.{name} is copied into the compiled kernel when it is built; "
                                 f"change it with configure({name}=...)")
        object.__setattr__(self, name, value)

    @property
    def gains(self):
        return self._gains

    @gains.setter
    def gains(self, g) -> None:
        self.set_gains(g)

    def set_gains(self, gains) -> None:
        """New gains: the law's compiled kernel is rebuilt for them and `step` rebound."""
        self._gains = gains
        self._bind()

    def configure(self, **inputs) -> None:
        """Replace kernel inputs (`KERNEL_INPUTS`) after construction; the kernel is rebuilt and `step` rebound."""
        bad = sorted(set(inputs) - KERNEL_INPUTS)
        if bad:
            raise ConfigError(f"configure() takes {', '.join(sorted(KERNEL_INPUTS))}; got {', '.join(bad)}")
        for name, value in inputs.items():
            object.__setattr__(self, name, value)
        self._inputs_changed()
        self._bind()

    def _inputs_changed(self) -> None:
        """Hook: what a law derives from its inputs besides the kernel."""

    def _bind(self) -> None:
        self._kernel = self._build_kernel()
        self.step = self._step_compiled if self._has_kernel() else self._step_python

    def _has_kernel(self) -> bool:
        return self._kernel is not None

    def _build_kernel(self):
        """The law's compiled kernel for the current gains and inputs, or None (Python only)."""
        return None


def make_terms(robot, frame: str = "tip", spring_tool: bool | None = None, backend: str = "auto",
               mode: str = "task"):
    """`ModelTerms` / `JointTerms`, or their compiled twin (`control.native`) when `backend` allows it."""
    if native.use_compiled(backend, robot):
        return native.NativeModelTerms(robot, frame, spring_tool, mode=mode)
    if mode in ("task", "pose"):  # the Python terms have no cheaper pose-only form
        return ModelTerms(robot, frame, spring_tool)
    return JointTerms(robot)
