"""The `compliant` command: selects and overrides, nothing more (design principle 7).

Usage and configuration errors exit with status 2 and a one-line message,
never a traceback; a failed or safety-stopped run exits with 1.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import os
import sys

from ..errors import CompliantError, ConfigError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: status 2, one line (the usage is one --help away)
        print(f"compliant: {message} (see `{self.prog} --help`)", file=sys.stderr)
        raise SystemExit(2)


def _int_in(lo: int, hi: int | None, note: str = ""):
    """argparse type: an integer in [lo, hi] (hi None: no upper bound)."""
    valid = f"an integer in [{lo}, {'inf' if hi is None else hi}]{note}"

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: {valid}") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: {valid}")
        return v

    return parse


def _seconds(lo_open: bool, note: str = ""):
    """argparse type: a finite number of seconds, > 0 (lo_open) or >= 0."""
    valid = ("a number > 0" if lo_open else "a number >= 0") + f" s{note}"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: {valid}") from None
        if not math.isfinite(v) or v < 0 or (lo_open and v == 0):
            raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: {valid}")
        return v

    return parse


def _path(what: str):
    """argparse type: a non-empty path (`--out ''` would otherwise mean the working folder)."""

    def parse(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: a {what} path")
        return text

    return parse


def _bind_address(text: str) -> str:
    """argparse type: an IPv4 address literal or localhost (the link and devices are IPv4; no name lookup)."""
    if text == "localhost":
        return text
    try:
        ipaddress.IPv4Address(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: an IPv4 address of this machine such as "
                                         "127.0.0.1 (loopback), 0.0.0.0 (every interface), or localhost") from None
    return text


def _figure_formats(text: str) -> tuple[str, ...]:
    """argparse type: "png", "png,svg" or "png,pdf" -> ("png", ...): PNG always, plus a vector copy for papers
    (the formats of analysis.figures.FIGURE_FORMATS, kept equal by a test; not imported: matplotlib is heavy)."""
    parts = [p.strip().lower() for p in text.split(",")]
    bad = [p for p in parts if p not in FIGURE_FORMATS]
    if bad:
        raise argparse.ArgumentTypeError(f"{bad[0]!r} is invalid; valid: png, svg, pdf, comma-separated, e.g. png,svg "
                                         "(PNG is always written)")
    return ("png",) + tuple(dict.fromkeys(p for p in parts if p != "png"))


FIGURE_FORMATS = ("png", "svg", "pdf")
_FIG_HELP = "figure files: png (always) plus svg or pdf, e.g. png,svg (default png)"
_PORT = _int_in(0, 65535, " (0: ephemeral)")
# the range of tasks.experiments.check_seed, which checks seeds from configuration files (kept equal by a test)
_SEED = _int_in(0, 2**32 - 1)


def _size(text: str) -> tuple[int, int]:
    """argparse type: WIDTHxHEIGHT in pixels, each even and in [16, 4096]."""
    valid = "WIDTHxHEIGHT in pixels, e.g. 640x480 (each even, 16 to 4096)"
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: {valid}") from None
    if not all(16 <= v <= 4096 and v % 2 == 0 for v in (w, h)):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: {valid}")
    return w, h


def _render_args(sub) -> None:
    """`compliant render` (compliant.viewer; app/view_commands.py)."""
    r = sub.add_parser("render", help="a video of a finished run from its log (offscreen MuJoCo, no re-simulation)")
    r.add_argument("run_dir", help="a run folder written by `compliant run`")
    r.add_argument("--out", metavar="FILE.mp4", type=_path("file"), help="video file (default <run_dir>/render.mp4; its folder must exist)")
    r.add_argument("--fps", type=_seconds(True, " (frames per second)"), default=30.0, help="frames per second of run time (default 30)")
    r.add_argument("--camera", default="cell", metavar="NAME",
                   help="cell (default), tool, front, side, top, or a camera of the model (an unknown name lists them)")
    r.add_argument("--from", dest="t_from", type=_seconds(False), metavar="S", help="start at this run time [s] (default: the log's start)")
    r.add_argument("--to", dest="t_to", type=_seconds(False), metavar="S", help="end at this run time [s] (default: the log's end)")
    r.add_argument("--size", type=_size, default=(640, 480), metavar="WxH", help="frame size in pixels (default 640x480)")
    r.add_argument("--quiet", action="store_true", help="no progress bar (the final line still prints)")


def _study_args(sub) -> None:
    """`compliant sweep` and `compliant tune` (compliant.studies; app/study_commands.py)."""
    common = _Parser(add_help=False)
    common.add_argument("name", help="built-in scenario name (`compliant scenarios`) or a scenario file NAME.toml")
    common.add_argument("--config", help="TOML file whose keys override the scenario's")
    common.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one key in every run (as for run)")
    common.add_argument("--seed", type=_SEED, default=0, help="first seed (default 0): the runs use seeds SEED .. SEED+K-1")
    common.add_argument("--workers", type=_int_in(1, 512), help="local worker processes (default: one per core)")
    common.add_argument("--cluster", metavar="ADDRESS", help="run on the Ray cluster at ray://HOST:PORT, HOST:PORT or auto "
                        "instead of the local pool (pip install 'compliant[cluster]')")
    common.add_argument("--quiet", action="store_true", help="no progress")
    sw = sub.add_parser("sweep", parents=[common], help="run the full factorial of configuration keys; metrics table and figures")
    sw.add_argument("--grid", action="append", default=[], metavar="KEY=SPEC", required=True,
                    help="a swept key: KEY=START:STOP:STEP (inclusive) or KEY=V1,V2,... (a vector key: V1;V2)")
    sw.add_argument("--seeds", type=_int_in(1, 100), default=1, metavar="K", help="seeds per combination (default 1)")
    sw.add_argument("--out", type=_path("folder"), help="output folder (default runs/sweep-<name>-<timestamp>/); new or empty")
    sw.add_argument("--keep-logs", action="store_true", help="keep every run's folder (log, metrics, figures) under OUT/runs/")
    tu = sub.add_parser("tune", parents=[common], help="tune a scenario's gains with Optuna; best.toml, figures, report")
    tu.add_argument("--trials", type=_int_in(1, 100000), default=50, metavar="N", help="trials in all, counting a resumed study's (default 50)")
    tu.add_argument("--seeds", type=_int_in(1, 100), default=3, metavar="K", help="seeds per trial, scored on their mean (default 3)")
    tu.add_argument("--eval-seeds", type=_int_in(1, 100), default=3, metavar="E",
                    help="unseen seeds for the report (default 3: seeds 1000 .. 1000+E-1)")
    tu.add_argument("--study", metavar="URL", help="the study's database, an SQLAlchemy URL (default sqlite:///OUT/study.db)")
    tu.add_argument("--objective", choices=("weighted", "pareto"), default="weighted",
                    help="weighted: w_pos * mean position error [mm] + w_f * mean force error [N]; pareto: both, a Pareto front")
    tu.add_argument("--weights", type=_weights, default=(1.0, 1.0), metavar="W_POS,W_F", help="the weighted objective's weights (default 1,1)")
    tu.add_argument("--sampler", choices=("tpe", "cmaes", "nsga2"), default="tpe", help="Optuna sampler (default tpe)")
    tu.add_argument("--no-prune", action="store_true", help="run every trial to the end (default: a run in the worst quarter at half the path stops there)")
    tu.add_argument("--damping-floor", type=_seconds(False, " (a damping ratio)"), default=0.04,
                    help="least damping ratio the sampled motion loop must keep (the tuning aid; default 0.04)")
    tu.add_argument("--out", type=_path("folder"), help="output folder (default runs/tune-<name>/); new, empty, or this tuning's to resume it")


def _view_args(sub) -> None:
    """`compliant view` (compliant.viewer; app/view_command.py)."""
    vw = sub.add_parser("view", help="replay a run in 3D with its signals on one timeline (Rerun; pip install 'compliant[view]')")
    vw.add_argument("run_dir", help="a run's folder (written by `compliant run`)")
    vw.add_argument("--save", metavar="FILE", type=_path("file"), help="write the recording to FILE.rrd (open it with `rerun FILE.rrd`) "
                    "instead of streaming to the viewer; its folder must exist")
    vw.add_argument("--fps", type=_seconds(True, " (frames per second of simulated time)"), help="frames per second (default 30)")
    vw.add_argument("--from", dest="t_from", type=_seconds(False), metavar="S", help="start at S seconds of the run (default: its start)")
    vw.add_argument("--to", dest="t_to", type=_seconds(False), metavar="S", help="end at S seconds of the run (default: its end)")


def _weights(text: str) -> tuple[float, float]:
    try:
        w = tuple(float(x) for x in text.split(","))
    except ValueError:
        w = ()
    if len(w) != 2 or not all(math.isfinite(x) and x >= 0 for x in w) or not sum(w) > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; valid: two numbers >= 0, not both 0, e.g. 1,1")
    return w


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="compliant", description="Compliance control of collaborating robots (thesis experiments in a simulated cell).")
    sub = p.add_subparsers(dest="cmd", metavar="COMMAND", parser_class=_Parser)
    sub.add_parser("scenarios", help="list the built-in scenarios (the thesis's six experiments and ours)")
    sub.add_parser("experiments", help="the same list as `scenarios` (the older name)")
    scn = sub.add_parser("scenario", help="scenario files: `scenario new --from NAME > mine.toml` writes a commented template")
    scn_sub = scn.add_subparsers(dest="scenario_cmd", metavar="ACTION", parser_class=_Parser, required=True)
    new = scn_sub.add_parser("new", help="print a commented scenario file to start from (every key, with its meaning and range)")
    new.add_argument("--from", dest="source", default="task2-parallel", metavar="NAME",
                     help="built-in scenario (or file) to start from (default task2-parallel)")
    new.add_argument("--name", help="the new scenario's experiment.name (default my-NAME)")
    run = sub.add_parser("run", help="run a scenario (a built-in name, a pair task1 / task2, or a file) in the simulated cell")
    run.add_argument("name", help="built-in scenario name (`compliant scenarios`), task1 / task2 for the hybrid + parallel pair, or a scenario file NAME.toml")
    run.add_argument("--config", help="TOML file whose keys override the experiment's")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one key, e.g. task.force_n=20")
    run.add_argument("--out", type=_path("folder"), help="output folder (default runs/<name>-<timestamp>/); it must be new, empty, or a run with --overwrite")
    run.add_argument("--overwrite", action="store_true", help="replace the run already in --out (refused for a folder that is not a run)")
    run.add_argument("--seed", type=_SEED, help="seed of every random source (default: the --config file's seed, else 0)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--plant", help="udp://HOST:PORT of a networked cell (`compliant serve-cell`) instead of the in-process cell")
    run.add_argument("--ft", help="netft://HOST:PORT or modbus://HOST:PORT wrench sensor (with --plant)")
    run.add_argument("--key", metavar="FILE", help="robot-link key file shared with serve-cell (with --plant; default $COMPLIANT_KEY_FILE, else ~/.config/compliant/cell.key)")
    run.add_argument("--fault", action="append", default=[], metavar="SPEC", help="inject a fault, e.g. ft-dropout@12s:0.2s, packet-loss:5%%, ft-nan@10s, overrun@8s:20ms")
    run.add_argument("--view", action="store_true", help="stream the run to the 3D viewer (Rerun) while it goes; "
                     "without a display into OUT/view.rrd (pip install 'compliant[view]')")
    run.add_argument("--figure-format", type=_figure_formats, default=("png",), metavar="FORMATS", help=_FIG_HELP)
    _view_args(sub)
    srv = sub.add_parser("serve-cell", help="serve the simulated cell as a robot controller on UDP, with its F/T device (for run --plant)")
    srv.add_argument("name", nargs="?", help="experiment whose cell to serve (default: the schema's defaults); use the one you will run")
    srv.add_argument("--config", help="TOML file whose keys override the experiment's")
    srv.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one key (as for run)")
    srv.add_argument("--seed", type=_SEED, help="seed of the plant and sensor noise (default: the --config file's seed, else 0; as the run's)")
    srv.add_argument("--host", type=_bind_address, default="127.0.0.1", help="bind address (default 127.0.0.1, loopback only)")
    srv.add_argument("--port", type=_PORT, default=50250, help="UDP port of the robot link (default 50250; 0: ephemeral)")
    srv.add_argument("--ft-protocol", choices=("netft", "modbus"), default="netft", help="F/T device: ATI Net F/T (RDT/UDP) or WAGO coupler (Modbus TCP)")
    srv.add_argument("--ft-port", type=_PORT, help="port of the F/T device (default 49152 netft, 1502 modbus; 0: ephemeral)")
    srv.add_argument("--duration-s", type=_seconds(True), default=600.0, help="serve this long, then exit (default 600 s)")
    srv.add_argument("--sessions", type=_int_in(0, None), default=0, help="exit after this many controller sessions (default 0: no limit)")
    srv.add_argument("--command-timeout-s", type=_seconds(False), default=0.012,
                     help="hold a stale torque at most this long, then the drives hold position (default 0.012 s; 0: hold it, plain zero-order hold)")
    srv.add_argument("--key", metavar="FILE", help="robot-link key file (default $COMPLIANT_KEY_FILE, else ~/.config/compliant/cell.key; created with mode 0600 if absent)")
    srv.add_argument("--no-truth", action="store_true", help="do not send the sim-only ground-truth channel (the run then logs NaN, as on hardware)")
    cmp_ = sub.add_parser("compare", help="run all six experiments and write a report beside the thesis's results")
    cmp_.add_argument("--out", type=_path("folder"), help="output folder (default runs/compare-<timestamp>/); new, empty, or an earlier comparison")
    cmp_.add_argument("--seed", type=_SEED, default=0, help="first seed (default 0): the experiments run with seeds SEED .. SEED+N-1")
    cmp_.add_argument("--seeds", type=_int_in(1, 100), default=3, metavar="N",
                      help="seeds per experiment (default 3); an ordering is stated only when it exceeds their spread")
    cmp_.add_argument("--quiet", action="store_true", help="no progress bar or per-run lines (the summary table still prints)")
    cmp_.add_argument("--figure-format", type=_figure_formats, default=("png",), metavar="FORMATS", help=_FIG_HELP)
    exp = sub.add_parser("export", help="export a run's log as CSV or MATLAB")
    exp.add_argument("run_dir")
    exp.add_argument("--format", required=True, choices=("csv", "mat"))
    exp.add_argument("--out", metavar="FILE", type=_path("file"), help="output file (default <run_dir>/log.csv or log.mat; its folder must exist); "
                     "csv also writes <FILE stem>.units.json")
    _study_args(sub)
    _render_args(sub)
    sub.add_parser("config-reference", help="print the configuration reference (Markdown, generated from the schema)")
    bench = sub.add_parser("bench", help="speed and memory figures beside their floors (Pinocchio, mj_step) and targets")
    bench.add_argument("--quick", action="store_true", help="about a minute instead of about five")
    bench.add_argument("--json", metavar="FILE", help="also write every figure, the machine and the settings as JSON")
    return p


def main(argv: list[str] | None = None) -> int:
    # The control cycle works on 6x6 matrices: a threaded BLAS only adds wake-up stalls (measured: dpotri
    # 2.05 -> 1.05 us, and 9-12 ms stalls under load, see docs/benchmarks.md). Before numpy is imported;
    # an explicit OPENBLAS_NUM_THREADS in the environment wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    parser = _parser()
    args = parser.parse_args(argv)
    if args.cmd is None:
        parser.print_help()
        return 0
    try:
        from . import commands  # noqa: PLC0415 (heavy: numpy and the rest load after OPENBLAS_NUM_THREADS is set)

        return commands.dispatch(args)
    except ConfigError as e:
        print(f"compliant: {e}", file=sys.stderr)
        return 2
    except CompliantError as e:
        print(f"compliant: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("compliant: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
