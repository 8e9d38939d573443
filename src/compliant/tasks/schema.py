"""The experiment configuration schema: every key, its unit, default and valid range.

Defaults are the thesis's task 2 with the parallel scheme (Z1); the built-in
experiment files in `experiments/` override what differs. Estimates that the
thesis does not give are marked [est] in the descriptions.
"""

from __future__ import annotations

from ..config import Field as F
from ..config import Schema, render_reference

# Thesis Table 4.1 (hybrid) and Table 4.2 (parallel = Z1 of Table 4.3), axes x y z alpha beta gamma.
HYBRID_KP = (5500.0, 3000.0, 5750.0, 4700.0, 4500.0, 5000.0)
HYBRID_KD = (24.0, 20.0, 26.0, 16.0, 16.0, 17.5)
HYBRID_KFP = (14.0,) * 6
HYBRID_KFD = (6.2,) * 6
HYBRID_KFI = (20.2,) * 6
PARALLEL_LAMBDA = (1.0, 7.0, 1.0, 1.0, 1.0, 1.0)
PARALLEL_K = (5500.0, 1000.0, 5750.0, 4700.0, 4500.0, 5000.0)
PARALLEL_B = (24.0, 20.0, 26.0, 16.0, 16.0, 17.5)
PARALLEL_KFP = (0.2, 9.0, 0.2, 0.2, 0.2, 0.2)
PARALLEL_KFD = (0.0, 4.0, 0.0, 0.0, 0.0, 0.0)
PARALLEL_KFI = (0.0, 13.0, 0.0, 0.0, 0.0, 0.0)
# Z3 of Table 4.3 (basic impedance): Table 4.2 with Lambda_y 2.5 kg, K_y 1500 N/m, B_y 15 N s/m (gains.IMPEDANCES)
IMPEDANCE_LAMBDA = (1.0, 2.5, 1.0, 1.0, 1.0, 1.0)
IMPEDANCE_K = (5500.0, 1500.0, 5750.0, 4700.0, 4500.0, 5000.0)
IMPEDANCE_B = (24.0, 15.0, 26.0, 16.0, 16.0, 17.5)

POS = dict(lo=0.0, hi=1e6)
RIGID = dict(rule="read with experiment.cell = 'scenario' and robot1.tool = 'rigid' only")
SCHEMES = ("hybrid", "parallel", "impedance")  # impedance: scenario cells only (experiments.check_cell_keys)
SC = dict(rule="read with experiment.cell = 'scenario' only")  # the thesis cell refuses a changed value (check_cell_keys)
# the arms a scenario may name: built-ins, example-robot-data models (model.sources.EXAMPLE_ROBOTS, checked equal by a test), a URDF
ARMS = ("rx160", "rx160l", "ur3", "ur5", "ur10", "panda", "urdf")

SCHEMA = Schema(
    [
        # ---------------------------------------------------------------- experiment
        F("experiment.name", "str", "custom", "name of the run (used in the output folder)"),
        F("experiment.description", "str", "", "one line shown by `compliant experiments`"),
        F("experiment.task", "str", "task2", "task1: fixed plate; task2: plate moved by robot 2 (thesis 4.3)", choices=("task1", "task2")),
        F("experiment.scheme", "str", "parallel", "compliance control scheme of robot 1 (thesis 3.2.3): hybrid, parallel, or (scenario cells) "
          "impedance: the target impedance of eq. 3.9 (gains.impedance.*) without a force loop, its reference pushed f_d / K_y "
          "into the surface so that it presses with the force profile at rest", choices=SCHEMES,
          rule="impedance with experiment.cell = 'scenario' only"),
        F("experiment.cell", "str", "thesis", "thesis: the thesis's cell (RX160 + RX160L, the plate of the thesis layout, its circle; "
          "the [plate] and [circle] keys); scenario: arms, work-piece and path from [robot1], [robot2], [workpiece] and [path]",
          choices=("thesis", "scenario")),
        # ---------------------------------------------------------------- the arms (experiment.cell = "scenario")
        F("robot1.arm", "str", "rx160", "robot 1 (presses with the spring tool and the F/T sensor): a built-in (rx160, rx160l), an "
          "example-robot-data arm (ur3, ur5, ur10, panda; pip install 'compliant[robots]') or urdf (robot1.urdf with its base and tip links)",
          choices=ARMS, **SC),
        F("robot1.urdf", "str", "", "URDF file of robot 1 when robot1.arm = 'urdf' (relative to the working folder, or absolute)", **SC),
        F("robot1.base_link", "str", "", "base link of robot 1's URDF (empty: the URDF's root link)", **SC),
        F("robot1.tip_link", "str", "", "tip (flange) link of robot 1's URDF; the tool is mounted along its z axis", **SC),
        F("robot1.base_xyz_m", "vec3", (0.0, 0.0, 0.0), "position of robot 1's base in W (scenario cells)", "m", -5.0, 5.0, **SC),
        F("robot1.base_rpy_deg", "vec3", (0.0, 0.0, 0.0), "orientation of robot 1's base in W: roll, pitch, yaw about the fixed x, y, z axes (scenario cells)", "deg", -180.0, 180.0, **SC),
        F("robot1.tool_yaw_deg", "float", 0.0, "turn of robot 1's tool about its own axis (the approach axis) at home, from x_E = -x_C (the thesis's); "
          "the ball tool does not care, a wrist near a joint limit does (scenario cells)", "deg", -180.0, 180.0, **SC),
        F("robot1.tool", "str", "spring-ball", "robot 1's tool: spring-ball (the thesis's spring-loaded rolling ball, length d_e(f) of eq. 2.27) "
          "or rigid (constant length robot1.tool_length_m, mass robot1.tool_mass_kg, a ball tip of robot1.tool_tip_radius_m; "
          "the pad and the contact are then the only compliance) (scenario cells)", choices=("spring-ball", "rigid"), **SC),
        F("robot1.tool_length_m", "float", 0.2, "robot1.tool = 'rigid': flange to tip along the flange z axis, the F/T transducer included", "m", 0.05, 1.0,
          **RIGID),
        F("robot1.tool_mass_kg", "float", 1.5, "robot1.tool = 'rigid': mass with the F/T transducer (0.913 kg at the flange), "
          "the rest a rod of radius 0.03 m to the tip [est]", "kg", 1.0, 20.0, **RIGID),
        F("robot1.tool_tip_radius_m", "float", 0.0125, "robot1.tool = 'rigid': radius of the ball at its tip (a ball-transfer unit: "
          "the spring tool's ball friction) [est]", "m", 0.002, 0.04, rule=RIGID["rule"] + "; below robot1.tool_length_m / 2 and robot1.tool_length_m - 0.0333 m (clear of the F/T transducer)"),
        F("robot1.sensor_mount_deg", "float", 0.0, "rotation of robot 1's F/T sensor about the flange z axis (scenario cells; the thesis mounts it at 0)", "deg", -180.0, 180.0, **SC),
        F("robot2.tool_length_m", "float", 0.195, "robot 2's rigid tool (its gripper), flange to grip point (scenario cells; 0.195 m: the thesis's gripper, eq. 2.26)", "m", 0.02, 1.0, **SC),
        F("robot2.tool_mass_kg", "float", 2.0, "mass of robot 2's rigid tool with its F/T transducer, centre of mass at 41 % of its length [est] (scenario cells)", "kg", 0.1, 20.0, **SC),
        F("robot2.swing_axis", "vec3", (1.0, 0.0, 0.0), "task 2 in a scenario cell: direction in W of the axis robot 2 turns the work-piece about "
          "(through the pivot; the thesis: x of W)", "", -1.0, 1.0, **SC),
        F("robot2.motion", "str", "swing", "task 2 in a scenario cell: how robot 2 moves the work-piece from the start of the path: swing "
          "(the thesis's sinusoidal turn, robot2.amplitude_deg ...), joints (robot2.joint_path_deg) or poses (robot2.pose_path)",
          choices=("swing", "joints", "poses"), **SC),
        F("robot2.joint_path_deg", "rows7", ((10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),), "robot2.motion = joints: rows [t, q1 ... q6]: "
          "robot 2's joint angles [deg] at t [s] after the path starts (increasing), a cubic spline from its home at rest, "
          "at rest at the last row", "", -1000.0, 1000.0, **SC),
        F("robot2.pose_path", "rows7", ((10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),), "robot2.motion = poses: rows [t, dx, dy, dz, rx, ry, rz]: "
          "the work-piece moved by (dx, dy, dz) [m] in W and turned by the rotation vector (rx, ry, rz) [deg] about its front "
          "point, at t [s] after the path starts (increasing), a cubic spline from its home at rest; robot 2 follows by IK",
          "", -1000.0, 1000.0, **SC),
        F("robot2.arm", "str", "rx160l", "robot 2 (holds the work-piece through the soft pad; rigid gripper): a built-in, an example-robot-data arm, urdf, "
          "or none (the work-piece is fixed in the world)", choices=ARMS + ("none",), **SC),
        F("robot2.urdf", "str", "", "URDF file of robot 2 when robot2.arm = 'urdf'", **SC),
        F("robot2.base_link", "str", "", "base link of robot 2's URDF (empty: the root link)", **SC),
        F("robot2.tip_link", "str", "", "tip (flange) link of robot 2's URDF", **SC),
        F("robot2.base_xyz_m", "vec3", (2.43, -0.28, 0.0), "position of robot 2's base in W (scenario cells; the thesis layout's by default)", "m", -5.0, 5.0, **SC),
        F("robot2.base_rpy_deg", "vec3", (0.0, 0.0, 0.0), "orientation of robot 2's base in W, roll-pitch-yaw (scenario cells)", "deg", -180.0, 180.0, **SC),
        # ---------------------------------------------------------------- work-piece and path (experiment.cell = "scenario")
        F("workpiece.shape", "str", "plate", "plate (the thesis's panel), cylinder (axis along z of the work-piece frame P) or sphere", choices=("plate", "cylinder", "sphere"), **SC),
        F("workpiece.radius_m", "float", 0.12, "radius of the cylinder or sphere", "m", 0.02, 2.0, **SC),
        F("workpiece.length_m", "float", 0.4, "length of the cylinder along its axis", "m", 0.02, 2.0, **SC),
        F("workpiece.xyz_m", "vec3", (1.3, 0.6, 1.0), "position in W of the work-piece's front point (surface coordinates u = v = 0, where its outward normal is -y_P)", "m", -5.0, 5.0, **SC),
        F("workpiece.rpy_deg", "vec3", (0.0, 0.0, 0.0), "orientation of the work-piece frame P in W, roll-pitch-yaw (0: the front faces -y_W, robot 1 presses along +y_W)", "deg", -180.0, 180.0, **SC),
        F("path.kind", "str", "circle", "path of phase 3 on the work-piece's surface: circle (the [circle] keys, as the thesis), line, polyline (stops at each vertex) "
          "or spline through path.points_uv_m", choices=("circle", "line", "polyline", "spline"), **SC),
        F("path.points_uv_m", "pairs", ((0.0, 0.0), (0.0, 0.1)), "line / polyline / spline: the via points in the surface coordinates (u, v) "
          "[arc lengths on the surface; on a cylinder u runs around it, v along its axis]; the first is where the tool makes contact", "m", -2.0, 2.0, **SC),
        F("path.peak_speed_mps", "float", 0.02, "line / polyline / spline: peak speed along the path (each stroke rest to rest on a quintic)", "m/s", 0.002, 0.1, **SC),
        # ---------------------------------------------------------------- phase 3 force profile (any cell)
        F("force.profile", "str", "constant", "the force reference of phase 3 along the force axis: constant (task.force_n, the thesis); "
          "ramp (from task.force_n to force.end_n over the whole path, a quintic); sequence (from task.force_n, then each "
          "[t, F] of force.sequence: F reached at t s after the path starts, over force.blend_s)", choices=("constant", "ramp", "sequence")),
        F("force.end_n", "float", 30.0, "ramp: the force at the path's end", "N", 5.0, 80.0,
          rule="at least task.contact_threshold_n and 2 x safety.contact_loss_n"),
        F("force.sequence", "pairs", ((10.0, 30.0),), "sequence: [t, F] pairs, t [s] after the path starts (increasing, each at least "
          "force.blend_s after the one before), F [N] the level reached there", "", 0.0, 600.0,
          rule="each F in [5, 80] N, at least task.contact_threshold_n and 2 x safety.contact_loss_n"),
        F("force.blend_s", "float", 0.5, "sequence: each level change is a quintic of this length, ending at its t", "s", 0.05, 10.0),
        # ---------------------------------------------------------------- rates
        F("control.period_s", "float", 0.004, "control period of both robots (thesis: 250 Hz)", "s", 0.001, 0.01,
          rule="a whole multiple of control.physics_dt_s"),
        F("control.physics_dt_s", "float", 0.001, "physics step of the simulated cell (1-5 kHz); the control period must be a whole multiple", "s", 0.0002, 0.001,
          rule="control.period_s a whole multiple of it"),
        F("control.backend", "str", "auto", "where the control laws and model terms run: compiled C++ (compliant._native, same equations, tested equal) or Python; auto: compiled when built", choices=("auto", "compiled", "python")),
        F("control.orientation", "str", "euler_xyz", "orientation error: XYZ Euler angles as the thesis (switching set near its singularity) or rotation vector", choices=("euler_xyz", "rotvec")),
        # ---------------------------------------------------------------- task phases (thesis 4.2)
        F("task.force_n", "float", 30.0, "desired contact force along the approach axis in phase 3", "N", 5.0, 80.0,
          rule="at least task.contact_threshold_n and 2 x safety.contact_loss_n"),
        F("task.contact_threshold_n", "float", 5.0, "phase 2: force along the approach that flags contact [est: open choice]", "N", 0.5, 20.0,
          rule="at most task.force_n"),
        F("task.approach_speed_mps", "float", 0.01, "phase 1: constant approach speed [est: open choice]", "m/s", 0.001, 0.05),
        F("task.start_distance_m", "float", 0.02, "phase 1: distance from the plate at the start of the approach [est: open choice]", "m", 0.005, 0.2),
        F("task.force_ramp_s", "float", 1.0, "phase 3: the force reference rises from the contact force to force_n (quintic) while the tip holds; the circle starts after it", "s", 0.1, 10.0),
        F("task.settle_s", "float", 2.0, "metrics skip this long after the circle starts", "s", 0.0, 20.0),
        F("task.retreat_m", "float", 0.0, "after the path: move back this far along the force axis (rest to rest, peak speed "
          "task.approach_speed_mps) under the approach's motion law, force reference 0; 0: none (the thesis ends on the path)", "m", 0.0, 0.2),
        F("task.max_time_s", "float", 120.0, "abort (safe stop) when the task has not completed by then", "s", 10.0, 600.0),
        F("task.force_reference", "bool", True, "false: f_d = 0 in the control law (basic impedance, Z3); the force error is still measured against force_n", ),
        F("task.impedance_preload", "bool", False, "shift the position reference along the approach by force_n / K into the plate, so that pure impedance nominally presses with force_n (Z3)"),
        # ---------------------------------------------------------------- circle (thesis 4.2, phase 3)
        F("circle.radius_m", "float", 0.05, "circle radius in the xz-plane of the compliance frame", "m", 0.005, 0.1),
        F("circle.peak_speed_mps", "float", 0.02, "peak tangential speed; the angle follows a quintic, so the circle lasts 1.875 * 2 pi r / v", "m/s", 0.002, 0.1),
        F("circle.start_angle_deg", "float", 0.0, "angle of the contact point on the circle (0: the centre is radius_m along -x from it) [est: open choice]", "deg", -180.0, 180.0),
        # ---------------------------------------------------------------- plate and robot 2 (thesis 4.1, 4.3)
        F("plate.incline_deg", "float", 0.0, "plate inclination about the world x axis (task 1: ~8.5 deg gives the thesis's 15 mm travel along y)", "deg", -15.0, 15.0),
        F("robot2.amplitude_deg", "float", 3.5, "task 2: amplitude of the plate's rotation about the world x axis", "deg", 0.0, 10.0),
        F("robot2.period_s", "float", 12.0, "task 2: period of robot 2's sinusoidal motion", "s", 4.0, 60.0),
        F("robot2.periods", "float", 2.0, "task 2: number of periods", "", 0.0, 5.0),
        F("robot2.pivot_distance_m", "float", 0.49, "task 2: distance from the rotation pivot to the work point along -z (0.49 m gives ~60 mm travel along y for 3.5 deg) [est: open choice]", "m", 0.0, 1.0),
        F("robot2.kp", "vec6", (2500.0, 2500.0, 2500.0, 900.0, 900.0, 900.0), "robot 2 joint computed-torque stiffness (acceleration units)", "1/s^2", 0.0, 1e5),
        F("robot2.kd", "vec6", (100.0, 100.0, 100.0, 60.0, 60.0, 60.0), "robot 2 joint computed-torque damping", "1/s", 0.0, 1e4),
        # ---------------------------------------------------------------- compliance frame (tasks.compliance_frame)
        F("compliance.frame", "str", "fixed", "the compliance frame C of the contact phases: fixed (the thesis: W's axes, or a scenario's "
          "path frame); work-piece (C rides on the work-piece, from robot 2's shared joint state, its kinematics and the grasp; "
          "C starts at the switch with the fixed frame's axes and turns with the work-piece from there, so on an inclined plate "
          "y_C stays the incline off its normal); "
          "estimated (C follows the surface normal robot 1 estimates from its own force and motion)",
          choices=("fixed", "work-piece", "estimated"), rule="work-piece and estimated: the thesis cell"),
        F("compliance.share_latency_samples", "int", 1, "work-piece frame: control cycles by which robot 2's measured state reaches "
          "robot 1's controller (1: the state robot 2's controller measured the cycle before) [est]", "samples", 1, 50),
        F("compliance.estimate_bandwidth_hz", "float", 0.25, "estimated frame: cut-off of the first-order complementary filter on "
          "the estimated surface normal (and of its rate) [our choice]", "Hz", 0.05, 20.0),
        F("compliance.estimate_min_force_n", "float", 5.0, "estimated frame: below this measured force the estimate holds its last "
          "valid value (logged in frame_held) [our choice]", "N", 0.5, 50.0),
        # ---------------------------------------------------------------- gains
        F("gains.hybrid.kp", "vec6", HYBRID_KP, "hybrid K_P (Table 4.1), computed-torque acceleration gains", "1/s^2", **POS),
        F("gains.hybrid.kd", "vec6", HYBRID_KD, "hybrid K_D (Table 4.1)", "1/s", **POS),
        F("gains.hybrid.kfp", "vec6", HYBRID_KFP, "hybrid K_fP (Table 4.1)", "", **POS),
        F("gains.hybrid.kfd", "vec6", HYBRID_KFD, "hybrid K_fD (Table 4.1), velocity damping on force axes", "N s/m", **POS),
        F("gains.hybrid.kfi", "vec6", HYBRID_KFI, "hybrid K_fI (Table 4.1)", "1/s", **POS),
        F("gains.hybrid.selection", "vec6", (1.0, 0.0, 1.0, 1.0, 1.0, 1.0), "diagonal of S in the compliance frame: 1 motion, 0 force", "", 0.0, 1.0),
        F("gains.parallel.lam", "vec6", PARALLEL_LAMBDA, "parallel/impedance Lambda (Table 4.2)", "kg", 1e-6, 1e6),
        F("gains.parallel.k", "vec6", PARALLEL_K, "parallel/impedance K (Table 4.2)", "N/m", **POS),
        F("gains.parallel.b", "vec6", PARALLEL_B, "parallel/impedance B (Table 4.2)", "N s/m", **POS),
        F("gains.parallel.kfp", "vec6", PARALLEL_KFP, "parallel K_fP (Table 4.2)", "", **POS),
        F("gains.parallel.kfd", "vec6", PARALLEL_KFD, "parallel K_fD (Table 4.2; damping opposes velocity, corrected eq. 3.14)", "N s/m", **POS),
        F("gains.parallel.kfi", "vec6", PARALLEL_KFI, "parallel K_fI (Table 4.2)", "1/s", **POS),
        F("gains.impedance.lam", "vec6", IMPEDANCE_LAMBDA, "impedance scheme Lambda (eq. 3.9; scenario cells; default Z3 of Table 4.3)", "kg", 1e-6, 1e6, **SC),
        F("gains.impedance.k", "vec6", IMPEDANCE_K, "impedance scheme K: the steady force along y is K_y x the "
          "reference's offset into the surface (scenario cells; Z3)", "N/m", **POS, **SC),
        F("gains.impedance.b", "vec6", IMPEDANCE_B, "impedance scheme B (scenario cells; Z3)", "N s/m", **POS, **SC),
        F("gains.joint.kp", "vec6", (2500.0, 2500.0, 2500.0, 900.0, 900.0, 900.0), "robot 1 joint computed-torque stiffness for the identification moves", "1/s^2", 0.0, 1e5),
        F("gains.joint.kd", "vec6", (100.0, 100.0, 100.0, 60.0, 60.0, 60.0), "robot 1 joint computed-torque damping for the identification moves", "1/s", 0.0, 1e4),
        F("gains.approach.kp", "float", 2000.0, "phase 1 only: stiffness of the free-motion law along the approach axis (y), acceleration units, both schemes (hybrid: replaces K_P y; parallel: K_y = lam_y kp) [our choice, not the thesis's]", "1/s^2", 1.0, 2e4,
          rule="gains.approach.kp * gains.approach.kd above gains.approach.ki"),
        F("gains.approach.kd", "float", 50.0, "phase 1 only: damping of the free-motion law along the approach axis (hybrid: replaces K_D y; parallel: B_y = lam_y kd) [our choice]", "1/s", 0.0, 200.0,
          rule="gains.approach.kp * gains.approach.kd above gains.approach.ki"),
        F("gains.approach.ki", "float", 20000.0, "phase 1 only: integral gain on the approach-axis position error, reset when the approach begins (0: off) [our choice]", "1/s^3", 0.0, 2e5,
          rule="below gains.approach.kp * gains.approach.kd"),
        F("gains.approach.accel_max", "float", 5.0, "phase 1 only: bound of the approach integral's acceleration (anti-windup) [our choice]", "m/s^2", 0.0, 50.0),
        # ---------------------------------------------------------------- estimation (thesis 3.2)
        F("estimation.velocity", "str", "kalman", "joint velocity estimate from the encoders (thesis 3.2: Kalman filter)", choices=("kalman", "difference")),
        F("estimation.velocity_bandwidth_hz", "float", 40.0, "-3 dB bandwidth of the Kalman velocity estimate (constant-acceleration model)", "Hz", 1.0, 120.0),
        F("estimation.wrench", "str", "kalman", "filter of the compensated F/T reading (thesis 3.2: Kalman filter)", choices=("kalman", "lowpass", "none")),
        F("estimation.wrench_cutoff_hz", "float", 30.0, "cut-off of the wrench filter (the Kalman random-walk filter is a first-order low-pass)", "Hz", 1.0, 120.0),
        # ---------------------------------------------------------------- compensation h_hat
        F("compensation.gravity", "bool", True, "h_hat includes g(q)"),
        F("compensation.coriolis", "bool", True, "h_hat includes C(q, qd) qd"),
        F("compensation.friction", "bool", True, "h_hat includes the (smooth) friction model"),
        F("compensation.friction_fraction", "float", 0.7, "fraction of the friction model h_hat compensates: a model that over-estimates the plant's friction turns viscous compensation into negative damping (the lightly damped rotation axes of Tables 4.1/4.2 then limit-cycle near 10 Hz); with +-20 % friction uncertainty 0.7 keeps the net damping positive [our choice]", "", 0.0, 1.0),
        F("compensation.balancer", "bool", True, "h_hat includes the joint-2 balancer model"),
        F("compensation.contact", "bool", True, "h_hat includes J^T f_e (eq. 2.49)"),
        F("compensation.approach_friction_ff", "bool", True, "phase 1 only: h_hat's friction term on the reference joint velocity J^-1 v_d instead of the measured one, so a sticking joint is compensated before it moves [our choice; phase 3 keeps the thesis's h_hat]"),
        # ---------------------------------------------------------------- F/T sensor (Appendix B) and identification (Appendix D)
        F("sensor.noise_counts", "float", 1.0, "Gaussian noise std in resolution steps (counts)", "counts", 0.0, 50.0),
        F("sensor.bias", "vec6", (3.0, -2.0, 5.0, 0.1, -0.15, 0.05), "transducer bias in S [est]", "N, N m", -100.0, 100.0),
        F("sensor.latency_samples", "int", 0, "whole control samples of F/T latency", "samples", 0, 20),
        F("sensor.wago", "bool", False, "read through the WAGO 12-bit +-10 V path (thesis 1.3.1.3)"),
        F("identification.enabled", "bool", True, "start with F/T bias and tool identification at three orientations (Appendix D)"),
        F("identification.method", "str", "three", "three: the thesis's three-orientation method; lstsq: least squares over the same poses", choices=("three", "lstsq")),
        F("identification.move_s", "float", 2.0, "duration of each move between identification poses", "s", 0.5, 10.0),
        F("identification.average_s", "float", 1.0, "averaging time at each pose", "s", 0.1, 10.0),
        # ---------------------------------------------------------------- plant (the simulated cell)
        F("plant.perturb", "bool", True, "the plant's inertials and friction differ from the controller's model, as a real robot's do"),
        F("plant.mass_spread", "float", 0.05, "each plant link mass is the model's times a uniform factor in [1 - s, 1 + s] [est]", "", 0.0, 0.5),
        F("plant.com_shift_m", "float", 0.005, "each plant link's centre of mass moves this far in a random direction [est]", "m", 0.0, 0.05),
        F("plant.friction_scale", "float", 1.0, "plant friction relative to the controller's model", "", 0.0, 5.0),
        F("plant.tool_damping_nspm", "float", 15.0, "viscous damping of the spring tool's plunger in its bushing, in parallel with "
          "the spring: the measured force carries it, so the force loop's K_fP multiplies it into damping of the contact "
          "axis (docs/user-guide.md, what keeps the contact loop stable) [est]", "N s/m", 0.0, 1000.0),
        F("plant.tool_body_mass_scale", "float", 1.0, "mass and inertia of the spring tool's body beyond the F/T gauges "
          "(0.97 kg: spring housing and the transducer's tool side, the plunger excluded) relative to the controller's "
          "tool model; the F/T reading carries its inertial force, which slows the force loop's mode "
          "(docs/user-guide.md, what keeps the contact loop stable) [est]", "", 0.01, 3.0),
        F("plant.friction_spread", "float", 0.2, "each plant joint's friction is further scaled by a uniform factor in [1 - s, 1 + s] [est]", "", 0.0, 0.9),
        # ---------------------------------------------------------------- safety
        F("safety.wrench_limit_n", "float", 150.0, "trip when |f| exceeds this", "N", 10.0, 2000.0),
        F("safety.force_rate_limit_nps", "float", 20000.0, "trip when the force rate exceeds this", "N/s", 10.0, 1e7),
        F("safety.contact_loss_n", "float", 1.0, "force below which contact counts as lost in phase 3", "N", 0.0, 20.0,
          rule="at most task.force_n / 2"),
        F("safety.contact_loss_s", "float", 0.5, "trip after contact has been lost this long in phase 3", "s", 0.004, 10.0),
        F("safety.contact_loss_trip", "bool", True, "false: losing contact in phase 3 is recorded (metrics contact_lost_s) but does not stop the run (basic impedance, Z3, is expected to lose it when the plate recedes more than force_n / K)"),
        F("safety.stale_s", "float", 0.02, "trip when measurements stop advancing this long", "s", 0.001, 1.0),
        F("safety.watchdog_s", "float", 0.01, "trip when one control cycle takes longer than this (2.5 periods at 250 Hz; a real-time run on a non-real-time kernel needs more)", "s", 0.002, 1.0),
        F("safety.speed_margin", "float", 1.0, "fraction of the maximum joint speeds that trips", "", 0.05, 1.0),
        F("safety.max_torque_step_nm", "float", 10.0, "largest joint-torque change a controller switch may cause in one cycle", "N m", 0.1, 500.0),
        # ---------------------------------------------------------------- log
        F("log.flush_rows", "int", 250, "rows per log part written to disk (a crash loses at most this many)", "rows", 1, 100000),
    ]
)

# Shown under the reference's title: what is not a schema key.
REFERENCE_NOTES = (
    "A configuration file may also give the run's `seed` as a top-level key (an integer in [0, 4294967295], "
    "before any `[table]`), as a run's own `config.toml` does, so that `--config <run>/config.toml` repeats "
    "that run; `--seed` wins over it. A rule after a range (\"and ...\") involves other keys and is checked "
    "once all keys are known."
)


def reference() -> str:
    """The configuration reference in Markdown (`compliant config-reference`, docs/configuration.md)."""
    return render_reference(SCHEMA, notes=REFERENCE_NOTES)
