"""Output folders of the CLI: checked before anything is written, created (or replaced) only after.

A run folder holds what `runner.run_experiment` and `compliant export` write:
`config.toml`, `metrics.json`, `identification.json`, the figures of
`analysis.figures.plot_run`, exports (`log.csv`, `log.units.json`, `log.mat`)
and the log folder `log/` (`part-NNNNN.parquet`, `_schema.json`, the hidden
`.part-NNNNN.parquet.tmp`); a new run output belongs in `RUN_FILES` (until then
`--overwrite` refuses a folder holding it, naming it). Names, not suffixes: a
user's own `plot.png` or `log/notes.json` is not a run's. `--out` may name a new folder, an empty
one, or (with `--overwrite`) a folder that looks like a run (it has
`config.toml` or `metrics.json`). Overwriting deletes only entries of those
kinds; a folder holding anything else is refused whole, so `--overwrite` can
never delete a file a run did not write.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from ..analysis.log import LOG_DIRNAME, RUN_MARKERS, looks_like_run
from ..errors import ConfigError

RUN_FIGURE_STEMS = ("overview", "torques", "plate_angle", "position_error", "force_y", "travel_y", "orientation_error",
                    "path")  # analysis.figures.plot_run (kept equal by a test)
RUN_FIGURES = tuple(f"{s}.{ext}" for s in RUN_FIGURE_STEMS for ext in ("png", "svg", "pdf"))  # --figure-format
RUN_FILES = ("config.toml", "metrics.json", "identification.json", "log.csv", "log.units.json", "log.mat", *RUN_FIGURES,
             "render.mp4",  # `compliant render`'s default video
             "view.rrd")  # run --view without a display (app/view_command.py)
LOG_FILE_RE = re.compile(r"^(_schema\.json|part-\d{5,}\.parquet|\.part-\d{5,}\.parquet\.tmp)$")  # analysis.log


def _foreign(d: Path) -> list[str]:
    """Entries of the run folder `d` that a run does not write (sorted names)."""
    bad = []
    for e in d.iterdir():
        if e.is_symlink():
            bad.append(e.name)
        elif e.is_dir():
            if e.name != LOG_DIRNAME or any(x.is_dir() or x.is_symlink() or not LOG_FILE_RE.match(x.name)
                                            for x in e.iterdir()):
                bad.append(e.name + "/")
        elif e.name not in RUN_FILES:
            bad.append(e.name)
    return sorted(bad)


def _nearest_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_out_dir(path: Path, overwrite: bool = False, flag: str = "--out") -> None:
    """ConfigError (one line) unless `path` can take a new run; writes nothing."""
    what = f"{flag} {str(path)!r}"
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise ConfigError(f"{what} is a file, not a folder; valid: a new or empty folder, or a run folder with --overwrite")
        if not any(path.iterdir()):
            return
        if not looks_like_run(path):
            raise ConfigError(f"{what} is a non-empty folder that is not a run (no {' or '.join(RUN_MARKERS)}); "
                              "choose a new or empty folder")
        if not overwrite:
            raise ConfigError(f"{what} already holds a run; pass --overwrite to replace it, or choose a new folder")
        foreign = _foreign(path)
        if foreign:
            shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
            raise ConfigError(f"{what} holds entries a run does not write ({shown}); --overwrite replaces only a run's "
                              "own files: move them or choose a new folder")
        base = path
    else:
        base = _nearest_existing(path)
        if not base.is_dir():
            raise ConfigError(f"{what}: {str(base)!r} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ConfigError(f"{what}: folder {str(base)!r} is not writable")


def make_out_dir(path: Path, overwrite: bool = False, flag: str = "--out") -> Path:
    """Create `path` (with parents), or empty the run in it when `overwrite`; call after every check passed."""
    check_out_dir(path, overwrite, flag)
    if path.is_dir():
        for e in path.iterdir():  # only a run's own entries are left by check_out_dir
            if e.is_dir():
                shutil.rmtree(e)
            else:
                e.unlink()
        return path
    created = []
    p = path.absolute()
    while not p.exists():
        created.append(p)
        p = p.parent
    try:
        for d in reversed(created):
            d.mkdir()
    except OSError as e:  # /proc/x, a read-only file system, ...: undo the folders made so far
        for d in created:
            if d.is_dir():
                d.rmdir()
        raise ConfigError(f"{flag} {str(path)!r} cannot be created: {e.strerror or e}") from None
    return path


EXPORT_FILES = ("log.csv", "log.units.json", "log.mat")  # analysis.export's default outputs in a run folder


def check_export_out(src: Path, out: Path) -> None:
    """ConfigError unless `export src --out out` leaves the run intact: `out` is not in the log folder
    being exported (it would overwrite or add to it) nor one of the run's own files but an export."""
    check_out_file(out, "--out")
    src = src.absolute()
    log_dir = src / LOG_DIRNAME if (src / LOG_DIRNAME).is_dir() else (src.parent if src.is_file() else src)
    dest = out.absolute()
    what = f"--out {str(out)!r}"
    if dest.parent.resolve() == log_dir.resolve():
        raise ConfigError(f"{what} is inside the log it exports ({str(log_dir)!r}); valid: a file outside it")
    run_dir = log_dir.parent if log_dir.name == LOG_DIRNAME else None
    if run_dir is not None and dest.parent.resolve() == run_dir.resolve() and dest.name in RUN_FILES \
            and dest.name not in EXPORT_FILES:
        raise ConfigError(f"{what} would overwrite the run's own {dest.name}; valid: another file name")


COMPARE_FILES = ("report.md", "figures")  # analysis.report.write_report


def check_compare_dir(out: Path, run_dirs: list[Path]) -> None:
    """ConfigError unless `out` can take a comparison whose runs go to `run_dirs` (`out/<name>/seed-<s>`):
    a new or empty folder, or an earlier comparison (its report, figures and experiment folders only)
    without runs of these seeds. The report and its figures are rewritten, nothing else; writes nothing."""
    if not (out.is_dir() and not out.is_symlink() and any(out.iterdir())):
        check_out_dir(out)
        return
    what = f"--out {str(out)!r}"
    own = {*COMPARE_FILES, *(d.relative_to(out).parts[0] for d in run_dirs)}
    foreign = sorted(e.name for e in out.iterdir() if e.name not in own or e.is_symlink())
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise ConfigError(f"{what} holds entries a comparison does not write ({shown}); choose a new or empty folder")
    taken = [d for d in run_dirs if d.exists() or d.is_symlink()]
    if taken:
        raise ConfigError(f"{what} already holds the runs of seed {taken[0].name.removeprefix('seed-')} "
                          f"({taken[0].relative_to(out)}, ...); choose a new folder or other seeds (--seed)")
    for d in run_dirs:  # e.g. an experiment's folder that is a file
        check_out_dir(d)


def check_out_file(path: Path, flag: str) -> None:
    """ConfigError unless `path` names a file that can be written: its folder exists, it is not a folder."""
    what = f"{flag} {str(path)!r}"
    if path.is_dir():
        raise ConfigError(f"{what} is a folder; valid: a file name in an existing folder")
    parent = path.absolute().parent
    if not parent.is_dir():
        raise ConfigError(f"{what}: folder {str(parent)!r} does not exist; valid: a file name in an existing folder")
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ConfigError(f"{what} is not writable")
