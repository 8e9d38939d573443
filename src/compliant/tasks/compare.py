"""`compliant compare`: run all six experiments and write the report beside the thesis's results.

Each experiment runs with `seeds` seeds (`seed`, `seed + 1`, ...; each draws
its own plant perturbation and sensor noise) into `out_dir/<name>/seed-<s>/`.
The comparison sentences (which scheme tracks position or force better, the
Z1 < Z2 < Z3 ordering, travel within 20 %) are generated from the numbers by
`compliant.analysis.report`, which states an ordering only when the means
over the seeds differ by more than the seeds' spread, and calls the two even
otherwise. The explanations below say *why* a simulated
cell can differ from the real one; they name mechanisms, never numbers, so
they stay true when the numbers move.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..analysis.figures import parse_formats
from ..analysis.log import LOG_DIRNAME
from ..analysis.report import aggregate, write_report
from ..analysis.view import log_view
from ..errors import ConfigError
from .experiments import ALL, SEED_MAX, load_config
from .runner import run_experiment, run_line
from .summary import approach_line, approach_speed

DEFAULT_SEEDS = 3  # enough to see the seed-to-seed spread the orderings are judged against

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


def seed_list(seed: int, seeds: int) -> list[int]:
    """The seeds a comparison runs: `seed` .. `seed + seeds - 1`; ConfigError for fewer than one, or past SEED_MAX."""
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ConfigError(f"seeds = {seeds!r} is invalid; valid: an integer >= 1 (the number of seeds per experiment)")
    if int(seed) + seeds - 1 > SEED_MAX:
        raise ConfigError(f"--seed {seed} with --seeds {seeds} runs seeds up to {int(seed) + seeds - 1}; "
                          f"valid: --seed + --seeds - 1 <= {SEED_MAX}")
    return list(range(int(seed), int(seed) + seeds))


def run_dirs(out_dir, names=ALL, seed: int = 0, seeds: int = DEFAULT_SEEDS) -> list[Path]:
    """The run folders `compare_all` writes, in its order: `out_dir/<name>/seed-<s>/`."""
    out = Path(out_dir)
    return [out / name / f"seed-{s}" for name in names for s in seed_list(seed, seeds)]


@dataclass
class Comparison:
    """What `compare_all` did: the report's path and the cases (per-seed metrics) it was written from."""

    report: Path
    cases: list[dict]

    def summary(self) -> str:
        return summary_table(self.cases)


def compare_all(out_dir, seed: int = 0, progress: bool = True, names=ALL, seeds: int = DEFAULT_SEEDS,
                overrides=None, figure_formats=("png",)) -> Comparison:
    """Run every experiment in `names` with `seeds` seeds from `seed` on and write `out_dir/report.md`.

    `overrides`: `--set` strings applied to every experiment (tests use them for short runs). Every
    configuration is validated before the first run. The report's time plots show each experiment's
    first seed. `figure_formats`: ("png",) and a vector format ("svg", "pdf"), for the runs and the report.
    """
    out = Path(out_dir)
    seeds_run = seed_list(seed, seeds)
    figure_formats = parse_formats(figure_formats)
    for name in names:
        if (out / name / "config.toml").is_file():
            raise ConfigError(f"{str(out / name)!r} holds a single run (a comparison written before --seeds); "
                              "choose a new folder")
    cfgs = {(name, s): load_config(name, overrides=overrides, seed=s) for name in names for s in seeds_run}
    n, k = len(cfgs), 0
    cases = []
    for name in names:
        per_seed, log, first = [], None, None
        for s in seeds_run:
            k += 1
            d = out / name / f"seed-{s}"
            res = run_experiment(cfgs[(name, s)], d, progress=progress, label=f"{name} seed {s}", run_of=(k, n),
                                 figure_formats=figure_formats)
            per_seed.append(res.metrics)
            if log is None:  # the report's time plots: the bounded view of the log, read in chunks
                log = log_view(d / LOG_DIRNAME, settle_s=cfgs[(name, s)]["task.settle_s"])
                first = d
        cases.append({"name": name, "metrics": per_seed[0], "seeds": per_seed, "seed_list": seeds_run, "log": log,
                      "run_dir": first})
    return Comparison(write_report(cases, out, EXPLANATIONS, formats=figure_formats), cases)


def summary_table(cases: list[dict]) -> str:
    """The table `compliant compare` prints at the end: per experiment, the means over its seeds with
    their range (max - min) and the runs completed; then a line for each run that did not complete and
    one per experiment whose approach went faster than 1.5x the commanded speed."""
    head = (f"{'experiment':16s} {'seeds':>5s} {'completed':>9s}  {'pos. err mean [mm]':>22s}  "
            f"{'force err mean [N]':>22s}  {'y range p-p [mm]':>22s}")
    lines = [head, "-" * len(head)]
    notes = []
    for c in cases:
        runs = c["seeds"]
        agg = aggregate(runs)
        cells = []
        for key in ("position_error_mm", "force_error_n", "tip_y_range_mm"):
            v, r = agg[key], agg["seed_range"][key]
            if isinstance(v, dict):
                v, r = v["mean"], r["mean"]
            cells.append("-" if v is None else f"{v:.2f} (range {r:.2f})")
        done = sum(1 for m in runs if m.get("completed"))
        lines.append(f"{c['name']:16s} {len(runs):5d} {f'{done}/{len(runs)}':>9s}  {cells[0]:>22s}  {cells[1]:>22s}  "
                     f"{cells[2]:>22s}")
        seeds = c.get("seed_list") or list(range(len(runs)))
        notes += ["  " + run_line(f"{c['name']} seed {s}", m) for s, m in zip(seeds, runs) if not m.get("completed")]
        over = [approach_speed(m) for m in runs if approach_line("", m)]
        if over:
            peaks, ref = [v for v, _ in over], over[0][1]
            notes.append(f"  {c['name']}: approach up to {min(peaks):.0f}-{max(peaks):.0f} mm/s (fastest 40 ms or at "
                         f"contact), up to {max(peaks) / ref:.1f}x the commanded {ref:.0f} mm/s ({len(over)} of "
                         f"{len(runs)} seeds); metrics.json `approach`")
    return "\n".join(lines + notes)
