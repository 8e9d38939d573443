"""The arm model and its algorithms: robots (DH table or URDF, the thesis arms), kinematics, IK, dynamics.

Robot models: `Robot`, `rx160()`, `rx160l()`, tools; any URDF arm or an
example-robot-data model by name (`robot_from_source`, `robot_from_urdf`);
`reach_check` (can the arm reach every point, with margins). Dynamics of thesis 2.3:
Newton-Euler and its terms, friction, balancer, task-space dynamics, forward
dynamics, parameter sets. Kinematics: `compliant.model.kinematics`; IK:
`compliant.model.ik`.

Signs: f_e is the wrench the tip exerts on the environment (at the tip, W
axes, linear first); the joint torque that exerts it is +J^T f_e, part of
h(q, qd, f_e) of eq. 2.45. tau_frc and tau_spr are what the motors must
supply because of friction and the spring.
"""

from .balancer import NOMINAL_BALANCER, Balancer, BalancerParams, carried_fraction, size_balancer
from .dh import DHRow, JointLimits, dh_fkine, dh_transform
from .forward import accel, accel_explicit
from .friction import NOMINAL_FRICTION, FrictionModel, FrictionParams, coupling_matrix
from .params import Perturbation, attach_nominal, parameter_summary, perturbed
from .reach import SIGMA_MIN, characteristic_length, reach_check, reach_check_path, scaled_sigma_min
from .rigid import (
    GRAVITY,
    NE,
    coriolis_ne,
    external_forces,
    gravity_ne,
    h,
    h_star,
    inertia_ne,
    kinetic_energy,
    potential_energy,
    rne,
    tau_e_ne,
)
from .robot import LinkInertial, Robot
from .rx160 import rx160, rx160l
from .sources import (
    EXAMPLE_ROBOTS,
    estimated_friction,
    example_robot_urdf,
    robot_from_source,
    robot_from_urdf,
    source_names,
)
from .task_space import TaskDynamics, task_dynamics, task_inertia
from .tools import Tool, gripper_tool, spring_ball_tool, spring_force, spring_length

# the names `compliant.robots` and `compliant.dynamics` (import aliases) re-export
ROBOT_NAMES = ("DHRow", "JointLimits", "LinkInertial", "Robot", "Tool", "dh_fkine", "dh_transform", "gripper_tool",
               "rx160", "rx160l", "spring_ball_tool", "spring_force", "spring_length")
DYNAMICS_NAMES = ("GRAVITY", "NE", "NOMINAL_BALANCER", "NOMINAL_FRICTION", "Balancer", "BalancerParams",
                  "FrictionModel", "FrictionParams", "Perturbation", "TaskDynamics", "accel", "accel_explicit",
                  "attach_nominal", "carried_fraction", "coriolis_ne", "coupling_matrix", "external_forces",
                  "gravity_ne", "h", "h_star", "inertia_ne", "kinetic_energy", "parameter_summary", "perturbed",
                  "potential_energy", "rne", "size_balancer", "task_dynamics", "task_inertia", "tau_e_ne")
__all__ = [
    "Balancer",
    "BalancerParams",
    "DHRow",
    "EXAMPLE_ROBOTS",
    "FrictionModel",
    "FrictionParams",
    "GRAVITY",
    "JointLimits",
    "LinkInertial",
    "NE",
    "NOMINAL_BALANCER",
    "NOMINAL_FRICTION",
    "Perturbation",
    "Robot",
    "SIGMA_MIN",
    "TaskDynamics",
    "Tool",
    "accel",
    "accel_explicit",
    "attach_nominal",
    "carried_fraction",
    "characteristic_length",
    "coriolis_ne",
    "coupling_matrix",
    "dh_fkine",
    "dh_transform",
    "estimated_friction",
    "example_robot_urdf",
    "external_forces",
    "gravity_ne",
    "gripper_tool",
    "h",
    "h_star",
    "inertia_ne",
    "kinetic_energy",
    "parameter_summary",
    "perturbed",
    "potential_energy",
    "reach_check",
    "reach_check_path",
    "rne",
    "robot_from_source",
    "robot_from_urdf",
    "rx160",
    "rx160l",
    "scaled_sigma_min",
    "size_balancer",
    "source_names",
    "spring_ball_tool",
    "spring_force",
    "spring_length",
    "task_dynamics",
    "task_inertia",
    "tau_e_ne",
]
