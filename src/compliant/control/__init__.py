"""Controllers of thesis 3.2, their compensation h_hat, switching, the safety supervisor and a tuning aid.

Interface (`base`): ``controller.reset(state)``, ``tau = controller.step(measurement, reference)``.

==========================  =======================================  ==================
scheme                      class                                    thesis
==========================  =======================================  ==================
joint PID                   `JointPID`                               eq. 3.1, Fig. 3.5
task PID through J^T        `TaskPID`                                eq. 3.2, Fig. 3.6
computed torque (joint)     `JointComputedTorque` (+ `TaskToJoint`)  Fig. 3.4, 3.2.1
computed torque (task)      `TaskComputedTorque`                     Figs. 3.4, 3.6
explicit force              `ForceControl`                           eq. 3.3, Fig. 3.7
hybrid position/force       `HybridControl`                          eqs. 3.4-3.6
impedance                   `ImpedanceControl`                       eq. 3.11
parallel position/force     `ParallelControl`                        eqs. 3.12-3.16
phase-1 approach (ours)     `ApproachControl` (wraps a motion law)   extends 3.4-3.5, 3.16
==========================  =======================================  ==================

Redundant arms (n > 6): the laws through J^-1 take the dynamically consistent
J^+ and a null-space posture term, `NullSpacePosture` (`control.nullspace`).

Signs: f_e is exerted BY the tip on the environment; +J^T f_e is part of
h_hat; S = 1 on motion axes, 0 on force axes of the compliance frame.
"""

from .approach import ApproachControl
from .base import Controller, ControllerState, Measurement, Reference
from .compensation import Compensation
from .computed_torque import JointComputedTorque, TaskComputedTorque, TaskToJoint
from .force import ForceControl, force_integral_seed
from .frames import PoseError
from .gains import (
    IMPEDANCES,
    TABLE_4_1,
    TABLE_4_2,
    ForceGains,
    HybridGains,
    ImpedanceGains,
    ParallelGains,
    PIDGains,
)
from .hybrid import HybridControl
from .impedance import ImpedanceControl
from .joint_pid import JointPID
from .nullspace import NullSpacePosture
from .parallel import ParallelControl
from .safety import SafetyEvent, SafetyLimits, SafetySupervisor, TripReason
from .switching import BumplessSwitch, hold_reference
from .task_pid import TaskPID
from .terms import ModelTerms
from .tuning import AxisTuning, TuningWarning, contact_axis, impedance_axes, pd_axes, table_4_3

__all__ = [
    "ApproachControl", "AxisTuning", "BumplessSwitch", "Compensation", "Controller", "ControllerState",
    "ForceControl", "ForceGains", "HybridControl", "HybridGains", "IMPEDANCES", "ImpedanceControl", "ImpedanceGains",
    "JointComputedTorque", "JointPID", "Measurement", "ModelTerms", "NullSpacePosture", "PIDGains", "ParallelControl",
    "ParallelGains", "PoseError", "Reference", "SafetyEvent", "SafetyLimits", "SafetySupervisor",
    "TABLE_4_1", "TABLE_4_2", "TaskComputedTorque", "TaskPID", "TaskToJoint", "TripReason", "TuningWarning",
    "contact_axis", "force_integral_seed", "hold_reference", "impedance_axes", "pd_axes", "table_4_3",
]
