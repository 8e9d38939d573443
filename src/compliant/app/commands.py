"""What the `compliant` subcommands do; `compliant.cli` only parses arguments."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from .. import bench
from ..analysis.export import export
from ..analysis.report import THESIS_RESULTS
from ..errors import ConfigError
from ..tasks import compare, runner
from ..tasks.experiments import ALL, list_experiments, load_config, resolve, run_name
from ..tasks.plant_rig import PlantRig
from ..tasks.scenario_cell import is_scenario
from ..tasks.schema import reference
from ..tasks.setup import cell_config, check_scenario
from ..tasks.summary import side_by_side
from ..tasks.template import scenario_template
from . import serve_cell, study_commands, view_command, view_commands
from .outdirs import check_compare_dir, check_export_out, check_out_dir, check_out_file, make_out_dir


def cmd_experiments(args) -> int:
    for name, desc in list_experiments():
        kind = "thesis" if name in ALL else "ours  "
        print(f"{name:24s} {kind} {desc}")
    print(f"{'task1':24s} pair   task1-hybrid + task1-parallel, side by side with the thesis")
    print(f"{'task2':24s} pair   task2-hybrid + task2-parallel, side by side with the thesis")
    print("or a scenario file: compliant run mine.toml (start one with `compliant scenario new --from NAME`)")
    return 0


def cmd_scenario(args) -> int:
    text = scenario_template(args.source, args.name)  # args.scenario_cmd == "new", the only action
    sys.stdout.write(text)
    return 0


def cmd_config_reference(args) -> int:
    sys.stdout.write(reference())
    return 0


def _out_dir(base: str | None, name: str, many: bool) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    if base is None:
        return Path("runs") / f"{name}-{stamp}"
    return Path(base) / name if many else Path(base)


def cmd_run(args) -> int:
    names = resolve(args.name)
    key_file = getattr(args, "key", None)  # --key FILE: the robot link's shared key
    if key_file is not None and getattr(args, "plant", None) is None:  # as --ft: meaningless in-process
        raise ConfigError(f"--key {key_file!r} needs --plant udp://HOST:PORT: the in-process cell has no robot link")
    # Validate every configuration, option and output folder before running any of them: a typo fails
    # fast and nothing is written (a run's folder is created or replaced only after every check passed).
    cfgs = [load_config(n, args.config, args.set, args.seed) for n in names]
    for cfg in cfgs:
        cfg.setdefault("seed", 0)  # the run's config.toml records the seed it ran with
    overwrite = getattr(args, "overwrite", False)
    names = [run_name(n, cfg) for n, cfg in zip(names, cfgs)]  # a file runs under its experiment.name or stem
    outs = [_out_dir(args.out, name, len(names) > 1) for name in names]
    for cfg, out in zip(cfgs, outs):
        cell_config(cfg)  # the cell's own checks (sim.config), which the runner would meet first
        if is_scenario(cfg):
            check_scenario(cfg)  # a scenario's arms, work-piece, path, identification and robot 2's motion
        PlantRig(cfg, getattr(args, "plant", None), getattr(args, "ft", None), getattr(args, "fault", None) or [],
                 key_file=key_file)
        check_out_dir(out, overwrite)
    views = view_command.live_view(args, cfgs, outs)  # --view: the stream of each run (checked here)

    results = []
    for name, cfg, out, view in zip(names, cfgs, outs, views):
        make_out_dir(out, overwrite)
        try:
            res = runner.run_experiment(cfg, out, progress=not args.quiet, plant=getattr(args, "plant", None), ft=getattr(args, "ft", None), faults=getattr(args, "fault", None) or [],
                                        key_file=key_file, watch=view.start() if view else None,
                                        figure_formats=getattr(args, "figure_format", ("png",)))
        finally:
            streamed = view.close() if view else None
        results.append((name, res))
        print(f"{name}: wrote {out}" + (f"; {streamed}" if streamed else ""))
    print(side_by_side([(n, r.metrics) for n, r in results], THESIS_RESULTS, quiet=args.quiet))
    return 0 if all(r.metrics.get("completed") for _, r in results) else 1


def cmd_serve_cell(args) -> int:
    cfg = load_config(args.name, args.config, args.set, args.seed)
    ft_port = args.ft_port if args.ft_port is not None else (49152 if args.ft_protocol == "netft" else 1502)
    return serve_cell.main_serve(cfg, host=args.host, port=args.port, ft_protocol=args.ft_protocol, ft_port=ft_port,
                      duration_s=args.duration_s, sessions=args.sessions, truth=not args.no_truth,
                      command_timeout_s=args.command_timeout_s, key_file=getattr(args, "key", None))


def cmd_compare(args) -> int:
    out = Path(args.out) if args.out else Path("runs") / f"compare-{time.strftime('%Y%m%d-%H%M%S')}"
    seeds = getattr(args, "seeds", 3)
    check_compare_dir(out, compare.run_dirs(out, ALL, args.seed, seeds))
    res = compare.compare_all(out, seed=args.seed, progress=not args.quiet, seeds=seeds,
                              figure_formats=getattr(args, "figure_format", ("png",)))
    print(res.summary())
    print(f"report: {res.report}")
    return 0 if all(m.get("completed") for c in res.cases for m in c["seeds"]) else 1


def cmd_export(args) -> int:
    run_dir = Path(args.run_dir)
    if not run_dir.exists():
        raise ConfigError(f"run directory {str(run_dir)!r} does not exist")
    if not run_dir.is_dir():
        raise ConfigError(f"{str(run_dir)!r} is a file; valid: a run folder (or its log/ folder)")
    out = getattr(args, "out", None)
    if out is not None:
        check_export_out(run_dir, Path(out))
    print(export(run_dir, args.format, out))
    return 0


def cmd_bench(args) -> int:
    if args.json:  # checked now, not after minutes of measuring
        check_out_file(Path(args.json), "--json")
    return bench.main(quick=args.quick, json_path=args.json)


COMMANDS = {
    "experiments": cmd_experiments,
    "scenarios": cmd_experiments,
    "scenario": cmd_scenario,
    "config-reference": cmd_config_reference,
    "run": cmd_run,
    "serve-cell": cmd_serve_cell,
    "compare": cmd_compare,
    "export": cmd_export,
    "bench": cmd_bench,
    "view": view_command.cmd_view,
    "sweep": study_commands.cmd_sweep,
    "tune": study_commands.cmd_tune,
    "render": view_commands.cmd_render,
}


def dispatch(args) -> int:
    return COMMANDS[args.cmd](args)
