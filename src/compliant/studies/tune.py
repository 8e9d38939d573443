"""`compliant tune`: Optuna searches a scenario's gains (`space`), the study in a database, the trials on a pool.

The driver holds the study and uses Optuna's ask-and-tell: it asks for a trial, checks the
constraints it can check without running (the tuning aid's sampled damping), hands the trial's
scenario and seeds to the pool (`pool`), answers the runs' pruning questions with the study's
pruner (`trial.report` / `trial.should_prune`), and tells the study what the runs gave.

Objective (`--objective`): `weighted` minimises w_pos * mean position error [mm] + w_f * mean force
error [N] (phase 3, the metrics' window), the mean over the trial's K seeds; `pareto` minimises
the two as two objectives (Optuna's multi-objective study, a Pareto front; pruning does not apply).
The worst seed's errors are kept with each trial (user attributes).

Constraints (`constraints`): the runs completed, no safety event, no contact loss in phase 3, the
peak measured force below `safety.wrench_limit_n`, the sampled damping above its floor. A trial
that fails one is infeasible: Optuna's samplers get the constraint values (`Trial.set_constraint`) and
the best trial is chosen among feasible ones only. A pruned trial is PRUNED, a run that raised FAIL.

The first trial of a new study is the thesis's gains (all factors 1), so the tuned gains are
compared with them on the tuning seeds too. The study is named `tune-SCENARIO-OBJECTIVE`; running the
same command again resumes it (trials left RUNNING by an interrupted session are marked FAIL) until
`--trials` trials have finished in all.
"""

from __future__ import annotations

from pathlib import Path

from ..config import to_toml
from ..errors import ConfigError
from ..tasks.experiments import load_config
from . import figures
from .progress import StudyProgress
from .space import DAMPING_FLOOR, as_sets, gains_of, min_sampled_damping, space_of

POLL_S = 0.2
SAMPLERS = ("tpe", "cmaes", "nsga2")
MISSING = 1e3  # the objective of a trial whose runs gave no phase-3 errors (infeasible anyway)
CONSTRAINTS = ("completed", "safety_events", "contact_lost_s", "peak_force_over_limit_n", "damping_below_floor")


def optuna_module():
    try:
        import optuna  # noqa: PLC0415 (optional: the tune extra)
    except ImportError:
        raise ConfigError("compliant tune needs Optuna: pip install 'compliant[tune]' (or pip install optuna)") from None
    return optuna


def make_sampler(optuna, name: str, pareto: bool, seed: int):
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, multivariate=True)
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed)
    if pareto:
        raise ConfigError("--sampler cmaes is single-objective; valid: tpe or nsga2 with --objective pareto")
    return optuna.samplers.CmaEsSampler(seed=seed)


def summarize(rows: list[dict], floor_gap: float) -> dict:
    """A trial's runs -> its scores (mean and worst over seeds) and constraint values (<= 0: met)."""
    def vals(k):
        return [r[k] for r in rows if r.get(k) is not None]

    pos, f = vals("position_error_mean_mm"), vals("force_error_mean_n")
    complete = len(pos) == len(rows) and len(f) == len(rows)
    limit_gap = max((r["peak_force_n"] - r["force_limit_n"] for r in rows if r.get("peak_force_n") is not None), default=0.0)
    c = [0.0 if all(r.get("completed") for r in rows) else 1.0,
         float(sum(r.get("safety_events") or 0 for r in rows)),
         float(max((r.get("contact_lost_s") or 0.0) for r in rows)),
         float(limit_gap) if limit_gap > 0 else 0.0,
         float(floor_gap) if floor_gap > 0 else 0.0]
    return {"position_error_mm": sum(pos) / len(pos) if complete else None,
            "force_error_n": sum(f) / len(f) if complete else None,
            "worst_position_error_mm": max(pos) if pos else None, "worst_force_error_n": max(f) if f else None,
            "constraints": c, "feasible": all(x <= 0 for x in c),
            "errors": [r["error"] for r in rows if r.get("error")]}


class Tuning:
    def __init__(self, name: str, config: str | None, sets: list[str], trials: int, seeds: list[int], out: Path,
                 study_url: str | None = None, objective: str = "weighted", weights=(1.0, 1.0), sampler: str = "tpe",
                 prune: bool = True, damping_floor: float = DAMPING_FLOOR, eval_seeds: list[int] | None = None):
        self.optuna = optuna_module()
        self.name, self.config, self.sets, self.trials, self.seeds, self.out = name, config, list(sets), trials, seeds, out
        self.pareto = objective == "pareto"
        self.objective, self.weights, self.damping_floor = objective, tuple(weights), damping_floor
        self.prune = prune and not self.pareto
        self.eval_seeds = eval_seeds if eval_seeds is not None else [1000 + i for i in range(3)]
        if set(self.eval_seeds) & set(seeds):
            raise ConfigError(f"evaluation seeds {self.eval_seeds} overlap the tuning seeds {seeds}; valid: unseen seeds")
        self.base = load_config(name, config, self.sets, seeds[0])  # checked now: a bad --set fails before any run
        self.space = space_of(self.base)
        self.study_url = study_url or f"sqlite:///{out / 'study.db'}"
        self.sampler_name = sampler
        self.sampler = make_sampler(self.optuna, sampler, self.pareto, seeds[0])

    # ---------------------------------------------------------------- the study
    def open_study(self):
        optuna = self.optuna
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        # "hopeless": in the worst quarter of the trials that reached half the path (at least 4 of them)
        pruner = (optuna.pruners.PercentilePruner(75.0, n_startup_trials=4, n_min_trials=4) if self.prune
                  else optuna.pruners.NopPruner())
        kw = {"directions": ["minimize", "minimize"]} if self.pareto else {"direction": "minimize"}
        try:
            study = optuna.create_study(study_name=f"tune-{Path(self.name).stem}-{self.objective}", storage=self.study_url,
                                        sampler=self.sampler, pruner=pruner, load_if_exists=True, **kw)
        except (ValueError, ImportError, optuna.exceptions.OptunaError) as e:
            raise ConfigError(f"--study {self.study_url!r}: {str(e).splitlines()[0]}; valid: an SQLAlchemy URL "
                              "Optuna accepts, e.g. sqlite:///DIR/study.db or postgresql://USER@HOST/DB") from None
        except Exception as e:  # SQLAlchemy's own (a driver that is not installed, a server that does not answer)
            raise ConfigError(f"--study {self.study_url!r}: {type(e).__name__}: {str(e).splitlines()[0]}; valid: an "
                              "SQLAlchemy URL Optuna accepts, e.g. sqlite:///DIR/study.db") from None
        TS = optuna.trial.TrialState
        for t in study.get_trials(deepcopy=False, states=(TS.RUNNING,)):  # left by an interrupted session
            study.tell(t.number, state=TS.FAIL)
        if not study.trials:
            study.enqueue_trial({p.name: 1.0 for p in self.space}, user_attrs={"thesis": True})
        return study

    def distributions(self):
        """Each factor log-uniform in `Param.bounds` ([1/SPAN, SPAN], within the schema's range)."""
        FD = self.optuna.distributions.FloatDistribution
        return {p.name: FD(*p.bounds([float(x) for x in self.base[p.key]]), log=True) for p in self.space}

    def job(self, factors: dict, seeds: list[int], number: int) -> dict:
        gains = gains_of(self.base, factors)
        return {"name": self.name, "config": self.config, "sets": self.sets + as_sets(gains), "seeds": list(seeds),
                "out": str(self.out / "trials" / f"{number:05d}"), "keep_logs": False, "weights": self.weights}

    def value_of(self, s: dict):
        p, f = s["position_error_mm"], s["force_error_n"]
        if p is None or f is None:
            return (MISSING, MISSING) if self.pareto else MISSING
        return (p, f) if self.pareto else self.weights[0] * p + self.weights[1] * f

    def _tell(self, study, trial, rows: list[dict], floor_gap: float, pruned: bool = False):
        TS = self.optuna.trial.TrialState
        s = summarize(rows, floor_gap)
        for k in ("position_error_mm", "force_error_n", "worst_position_error_mm", "worst_force_error_n", "feasible"):
            trial.set_user_attr(k, s[k])
        trial.set_user_attr("constraints", s["constraints"])
        for k, c in zip(CONSTRAINTS, s["constraints"]):  # the samplers read them (Optuna >= 5)
            trial.set_constraint(k, c)
        trial.set_user_attr("seeds", [r.get("seed") for r in rows])
        if s["errors"]:
            trial.set_user_attr("errors", s["errors"][:3])
        if pruned:
            study.tell(trial, state=TS.PRUNED)
            return s, "pruned"
        if s["errors"] and not any(r.get("position_error_mean_mm") is not None for r in rows):
            study.tell(trial, state=TS.FAIL)
            return s, "failed: " + s["errors"][0][:80]
        study.tell(trial, self.value_of(s))
        return s, ("feasible" if s["feasible"] else "infeasible (" + ", ".join(n for n, c in zip(CONSTRAINTS, s["constraints"]) if c > 0) + ")")

    def best(self, study):
        """The best feasible complete trial (pareto: the front member with the least weighted sum), or None."""
        TS = self.optuna.trial.TrialState
        ok = [t for t in study.get_trials(deepcopy=False, states=(TS.COMPLETE,)) if t.user_attrs.get("feasible")]
        if not ok:
            return None
        w = self.weights
        return min(ok, key=lambda t: w[0] * t.user_attrs["position_error_mm"] + w[1] * t.user_attrs["force_error_n"])

    def front(self, study):
        TS = self.optuna.trial.TrialState
        ok = [t for t in study.get_trials(deepcopy=False, states=(TS.COMPLETE,)) if t.user_attrs.get("feasible")]
        pts = [(t.user_attrs["position_error_mm"], t.user_attrs["force_error_n"], t) for t in ok]
        return [t for p, f, t in pts if not any((p2 <= p and f2 <= f) and (p2 < p or f2 < f) for p2, f2, _ in pts)]

    # ---------------------------------------------------------------- the loop
    def run(self, pool, progress: bool = True):
        study = self.open_study()
        TS = self.optuna.trial.TrialState
        finished = len(study.get_trials(deepcopy=False, states=(TS.COMPLETE, TS.PRUNED, TS.FAIL)))
        todo = max(self.trials - finished, 0)
        prog = StudyProgress("trial", self.trials, progress)
        prog.done = finished
        dist = self.distributions()
        in_flight: dict[int, tuple] = {}
        asked = 0

        def best_text():
            b = self.best(study)
            if b is None:
                return "none feasible yet"
            return (f"#{b.number} pos {b.user_attrs['position_error_mm']:.3f} mm, force {b.user_attrs['force_error_n']:.3f} N")

        def decide(key, step, value):
            trial = in_flight[key][0]
            trial.report(value, step)
            return trial.should_prune()

        while asked < todo or in_flight:
            while asked < todo and len(in_flight) < pool.workers:
                trial = study.ask(dist)
                asked += 1
                factors = {p.name: trial.params[p.name] for p in self.space}
                cfg = load_config(self.name, self.config, self.sets + as_sets(gains_of(self.base, factors)), self.seeds[0])
                gap = self.damping_floor - min_sampled_damping(cfg)
                if gap > 0:  # infeasible before it runs: the tuning aid's sampled damping is below the floor
                    _, how = self._tell(study, trial, [{"seed": s, "completed": False} for s in self.seeds], gap)
                    zs = self.damping_floor - gap
                    prog.step(f"#{trial.number} not run: " + (f"sampled damping {zs:.3f} below the floor {self.damping_floor:g}"
                              if zs >= 0 else "the sampled motion loop is unstable") + " (infeasible)", best_text())
                    continue
                in_flight[trial.number] = (trial, gap)
                pool.submit(trial.number, self.job(factors, self.seeds, trial.number), pruning=self.prune)
            pool.serve(decide)
            for key, rows in pool.wait(POLL_S):
                trial, gap = in_flight.pop(key)
                pruned = any(r.get("pruned") for r in rows)
                s, how = self._tell(study, trial, rows, gap, pruned)
                vt = (f"pos {s['position_error_mm']:.3f} mm, force {s['force_error_n']:.3f} N"
                      if s["position_error_mm"] is not None and not pruned else "")
                prog.step(f"#{trial.number} {how}" + (f": {vt}" if vt else "") +
                          (f" (worst seed {s['worst_position_error_mm']:.3f} mm, {s['worst_force_error_n']:.3f} N)"
                           if vt and s["worst_position_error_mm"] is not None else ""), best_text())
        return study

    # ---------------------------------------------------------------- output
    def write_best(self, study) -> Path | None:
        b = self.best(study)
        if b is None:
            return None
        gains = gains_of(self.base, {p.name: b.params[p.name] for p in self.space})
        head = (f"# Gains tuned by `compliant tune {self.name}` (trial {b.number} of study "
                f"tune-{Path(self.name).stem}-{self.objective}; factors on the thesis's: "
                + ", ".join(f"{p.name} = {b.params[p.name]:.4g}" for p in self.space) + ").\n")
        if self.sets:
            head += "# Tuned with --set " + " --set ".join(self.sets) + "\n"
        head += f"# Use: compliant run {self.name} --config best.toml\n"
        p = self.out / "best.toml"
        p.write_text(head + to_toml(gains))
        return p

    def write_figures(self, study) -> list[Path]:
        TS = self.optuna.trial.TrialState
        trials = study.get_trials(deepcopy=False)
        w = self.weights
        vals = []
        for t in trials:
            ok = t.state == TS.COMPLETE and t.user_attrs.get("feasible")
            vals.append(w[0] * t.user_attrs["position_error_mm"] + w[1] * t.user_attrs["force_error_n"] if ok else None)
        label = f"{w[0]:g} x pos [mm] + {w[1]:g} x force [N] (mean over seeds)"
        out = [figures.convergence(vals, self.out, label)]
        pts = [(t.user_attrs["position_error_mm"], t.user_attrs["force_error_n"]) for t in trials
               if t.state == TS.COMPLETE and t.user_attrs.get("feasible")]
        front = [(t.user_attrs["position_error_mm"], t.user_attrs["force_error_n"]) for t in self.front(study)]
        th = next((t for t in trials if t.user_attrs.get("thesis") and t.state == TS.COMPLETE
                   and t.user_attrs.get("position_error_mm") is not None), None)
        thesis = None if th is None else (th.user_attrs["position_error_mm"], th.user_attrs["force_error_n"])
        out.append(figures.pareto(pts, front, thesis, self.out))
        return out

