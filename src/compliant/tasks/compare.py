"""`compliant compare`: run all six experiments and write the report beside the thesis's results.

The comparison sentences (which scheme tracks position or force better, the
Z1 < Z2 < Z3 ordering, travel within 20 %) are generated from the numbers by
`compliant.analysis.report`. The explanations below say *why* a simulated
cell can differ from the real one; they name mechanisms, never numbers, so
they stay true when the numbers move.
"""

from __future__ import annotations

from pathlib import Path

from ..analysis.report import write_report
from .experiments import ALL, load_config
from .runner import run_experiment

EXPLANATIONS = {
    "task1": (
        "The simulated cell has the thesis's geometry, gains, 250 Hz loop, spring tool (corrected eq. 2.27), "
        "quantized encoders and a noisy, biased F/T sensor, but its plant differs from the real arms in ways "
        "that favour tracking: the controller's model differs from the plant only by the stated perturbation "
        "(link masses, centres of mass, friction), there are no drive dynamics, no gear backlash or elasticity, "
        "no resolver noise beyond quantization and no cable forces, and the Stribeck friction is the model's "
        "own shape. Position errors therefore come mostly from the friction h_hat leaves uncompensated and "
        "from the force loop's disturbance on the motion axes. The force error is driven by the plate's "
        "slope along the circle (tip velocity along y): the integral action of both schemes follows it, and "
        "parallel control's extra impedance spring and damping along y make its force loop better damped "
        "than hybrid's, which is why it tracks force better in both the thesis and the simulation."
    ),
    "task2": (
        "Robot 2 swings the plate with a joint computed-torque controller on a model that knows the plate's "
        "payload; the swing's velocity steps at its start and end are smoothed by a spline over 50 ms. The "
        "plate hangs from robot 2's gripper on a foam pad [est stiffness], which adds a lightly damped mode "
        "the real soft material may not have: the force oscillation while the plate moves comes from it and "
        "from the robot-2 loop, and it disappears when robot 2 stops. The y travel is set by our pivot "
        "choice (0.49 m below the work point, an open choice of the thesis), which was chosen to give the "
        "thesis's ~60 mm, plus the circle's own slope."
    ),
    "impedance": (
        "Z3 is basic impedance control: f_d = 0 in its law, K_fP = 1, and our choice places its set-point "
        "force_n / K_y behind the contact point so that the spring alone nominally presses with 30 N. Its "
        "force error then follows K_y times the plate's displacement, as the thesis describes; Z2's stiffer, "
        "lightly damped contact axis (zeta 0.04) sits between Z1 and Z3. The simulated plate and pad are "
        "stiffer and lighter than the real work-piece, which changes the amplitude of the Z2/Z3 errors but "
        "not their ordering mechanism."
    ),
    "task1-hybrid": (
        "Table 4.1's force axis is very lightly damped: K_fD = 6.2 N s/m acts against the tool spring's few kN/m "
        "amplified by 1 + K_fP = 15, so what damps the force loop is mostly joint friction, of which h_hat "
        "compensates 70 % (compensation.friction_fraction). The force therefore swings in slow stick-slip cycles "
        "of a few newtons as the joints reverse along the circle, and holds in steps where the circle is slow. "
        "The real arm adds drive dynamics, gear compliance and unmodelled damping that the simulated plant lacks."
    ),
    "task1-parallel": (
        "Parallel Z1 adds the impedance's B and K along y to smaller force gains (K_fP = 9, K_fD = 4): its force "
        "loop is better damped than hybrid's and the stick-slip steps are smaller. The position error comes from "
        "the force loop's coupling into x and z (the arm's task inertia is not diagonal in the compliance frame) "
        "and from friction left uncompensated on the motion axes."
    ),
    "task2-hybrid": (
        "On top of task 1's mechanisms, robot 2's swing moves the contact point along y at up to "
        "A * 2 pi / P * 0.49 m (about 16 mm/s with the thesis's 3.5 deg and 12 s): the force integral follows it "
        "with a lag, and the lightly damped force axis rings where the swing reverses."
    ),
    "task2-parallel": (
        "The force integral follows the swing, while the impedance spring K along y pulls the tip back toward the "
        "contact point by up to K times the 60 mm travel; the integral absorbs it slowly, which shows as the slow "
        "force drift that also appears in the thesis's Fig. 4.9."
    ),
    "task2-z2": (
        "Z2's contact axis (K = 10 kN/m, B = 20 N s/m, Lambda = 7 kg: zeta 0.04) with halved force gains: the "
        "stiffer spring resists the plate's travel ten times harder than Z1's and the weaker integral cannot "
        "absorb it, so the force error grows with the tip's displacement from the contact point and the lightly "
        "damped axis rings. At a swing extreme the force nearly vanishes (brief contact loss), consistent with "
        "the thesis's own peak error of about 28 N against the 30 N reference."
    ),
    "task2-z3": (
        "Basic impedance: the force is K_y times the set-point's depth behind the surface and follows the plate's "
        "displacement directly. When the plate recedes more than force_n / K_y the tip stays at its set-point and "
        "leaves the plate, so contact is lost for part of each swing and the tip travels less than the plate, as "
        "in the thesis. With no force loop disturbing the motion axes, its position error is the smallest, as "
        "the thesis's discussion expects."
    ),
}


def compare_all(out_dir, seed: int = 0, progress: bool = True, names=ALL) -> Path:
    """Run every experiment in `names` into `out_dir/<name>/` and write `out_dir/report.md`."""
    out = Path(out_dir)
    cases = []
    for name in names:
        cfg = load_config(name, seed=seed)
        res = run_experiment(cfg, out / name, progress=progress)
        from ..analysis.log import LOG_DIRNAME, read_log  # noqa: PLC0415

        cases.append({"name": name, "metrics": res.metrics, "log": read_log(out / name / LOG_DIRNAME)})
    return write_report(cases, out, EXPLANATIONS)
