"""What a newcomer waits for: a fresh venv, `pip install .`, then the first run (README, quick start).

    python benchmarks/bench_install.py [--repo PATH] [--cold] [--no-native] [--keep] [--repeat N]
                                    [--json FILE]

Copies the repository's files (what a fresh clone holds, plus uncommitted edits: `git ls-files` with
untracked, not ignored files) into a temporary folder, makes a new venv there, runs `pip install SRC`
(pip's cache as it is; `--cold` adds --no-cache-dir; `--log` keeps pip's time-stamped log, from which
the phases of pip's own work are timed: its build environment, the dependencies, the wheel build), then `compliant run task2 --quiet --out TMP`.
Prints the install's wall and CPU time, each extension's compile and link time (wall and CPU, recorded
by setup.py's build_ext through COMPLIANT_BUILD_TIMES), what the build leaves on disk in the source
tree's build/ (pip builds in the tree), the installed extensions' size, the first run's time and the load
average before and after: the machine may be shared, so compare CPU times across runs and quote the
load average beside any wall time. `--no-native` installs with COMPLIANT_NO_NATIVE=1 (no extension built:
pip's own share of the install, the floor). `--keep` keeps the temporary folder (and prints where it is).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path


def _loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "n/a"


def _size(path: Path) -> int:
    if not path.exists():
        return 0
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def _timed(cmd: list[str], cwd: Path, env: dict, log: Path) -> dict:
    """Run cmd; wall time, and CPU time of it and every process it waited for (RUSAGE_CHILDREN)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with log.open("w") as out:
        rc = subprocess.call(cmd, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if rc != 0:
        sys.exit(f"bench_install: {' '.join(cmd)} failed with exit code {rc}; see {log}")
    return {"wall_s": round(wall, 1), "cpu_s": round(cpu, 1)}


def _copy_repo(repo: Path, dest: Path) -> None:
    files = subprocess.run(["git", "-C", str(repo), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           check=True, capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = repo / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


# pip's own progress lines (its --log file stamps each one): the phases of `pip install SRC`
_PHASES = (("build env (build requirements)", "Installing build dependencies: started",
            "Installing build dependencies: finished"),
           ("get requirements to build", "Getting requirements to build wheel: started",
            "Getting requirements to build wheel: finished"),
           ("metadata", "Preparing metadata (pyproject.toml): started", "Preparing metadata (pyproject.toml): finished"),
           ("build the wheel (the compiles)", "Building wheel for compliant (pyproject.toml): started",
            "Building wheel for compliant (pyproject.toml): finished"),
           ("install the wheels", "Installing collected packages:", None))


def _pip_phases(log: Path) -> dict:
    """Wall time of each phase of pip's work, from the time stamps of its --log file.

    "resolve and fetch the dependencies" is the gap between the metadata and the wheel build (pip resolves,
    then downloads or takes from its cache each run-time dependency), "install the wheels" runs from pip's
    "Installing collected packages" to its last line.
    """
    stamped = []
    for line in log.read_text(errors="replace").splitlines():
        m = re.match(r"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d,\d{3}) (.*)", line)
        if m:
            stamped.append((datetime.strptime(m[1], "%Y-%m-%dT%H:%M:%S,%f").timestamp(), m[2].strip()))
    if not stamped:
        return {}

    def first(text, last=False):
        hits = [t for t, msg in stamped if msg.startswith(text)]
        return (hits[-1] if last else hits[0]) if hits else None

    out = {}
    for name, start, end in _PHASES:
        t0 = first(start, last=end is None)  # pip's own install comes last (the build env has one too)
        t1 = first(end) if end else stamped[-1][0]
        if t0 is not None and t1 is not None:
            out[name] = round(t1 - t0, 1)
    meta_end, wheel_start = first(_PHASES[2][2]), first(_PHASES[3][1])
    if meta_end is not None and wheel_start is not None:
        out["resolve and fetch the dependencies"] = round(wheel_start - meta_end, 1)
    out["pip, start to end"] = round(stamped[-1][0] - stamped[0][0], 1)
    order = [name for name, *_ in _PHASES[:3]] + ["resolve and fetch the dependencies", _PHASES[3][0], _PHASES[4][0],
                                                  "pip, start to end"]
    return {k: out[k] for k in order if k in out}


def _per_extension(times: dict) -> dict:
    """Sum of compile CPU, the compile span (first start to last end) and the link, per extension."""
    out: dict = {}
    for c in times["commands"]:
        e = out.setdefault(c["extension"], {"compile_cpu_s": 0.0, "units": {}, "link_wall_s": 0.0, "link_cpu_s": 0.0,
                                            "start": c["start_s"], "end": c["start_s"] + c["wall_s"]})
        e["start"] = min(e["start"], c["start_s"])
        e["end"] = max(e["end"], c["start_s"] + c["wall_s"])
        if c["step"] == "link":
            e["link_wall_s"] += c["wall_s"]
            e["link_cpu_s"] += c["cpu_s"]
        else:
            e["compile_cpu_s"] += c["cpu_s"]
            e["units"][Path(c["step"]).name] = {"wall_s": c["wall_s"], "cpu_s": c["cpu_s"],
                                                "max_rss_mb": round(c["max_rss_kb"] / 1024)}
    for e in out.values():
        e["wall_s"] = round(e.pop("end") - e.pop("start"), 1)
        e["cpu_s"] = round(e["compile_cpu_s"] + e["link_cpu_s"], 1)
        e["compile_cpu_s"] = round(e["compile_cpu_s"], 1)
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", default=str(Path(__file__).resolve().parents[1]),
                    help="the repository (default: this one)")
    ap.add_argument("--cold", action="store_true", help="pip install --no-cache-dir (the cold-cache figure)")
    ap.add_argument("--no-native", action="store_true", help="build no extension (pip's own time, the floor)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    ap.add_argument("--python", default=sys.executable, help="the interpreter the venv is made from")
    ap.add_argument("--repeat", type=int, default=1, metavar="N",
                    help="measure N times, each from scratch, and print the min and median (default 1)")
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    args = ap.parse_args(argv)
    repo = Path(args.repo).resolve()
    if not (repo / "setup.py").is_file():
        sys.exit(f"bench_install: --repo {repo} holds no setup.py")
    if args.repeat < 1:
        sys.exit(f"bench_install: --repeat {args.repeat}: must be at least 1")
    runs = []
    for i in range(args.repeat):
        if args.repeat > 1:
            print(f"--- run {i + 1} of {args.repeat}", flush=True)
        runs.append(_once(args, repo))
        _print(runs[-1])
    out = runs[0] if args.repeat == 1 else {"runs": runs, "summary": _summary(runs)}
    if args.repeat > 1:
        _print_summary(out["summary"])
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return out


def _once(args, repo: Path) -> dict:
    """One measurement from scratch: a copy of the files, a new venv, pip install, the first run."""
    tmp = Path(tempfile.mkdtemp(prefix="compliant-install-"))
    src, venv, times_file = tmp / "src", tmp / "venv", tmp / "build-times.json"
    res: dict = {"repo": str(repo), "cold": args.cold, "no_native": args.no_native, "cpus": os.cpu_count(),
                 "load_before": _loadavg()}
    try:
        _copy_repo(repo, src)
        subprocess.run([args.python, "-m", "venv", str(venv)], check=True)
        py = venv / "bin" / "python"
        env = {**os.environ, "COMPLIANT_BUILD_TIMES": str(times_file), "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
        for k in ("COMPLIANT_NO_NATIVE", "COMPLIANT_DEBUG_NATIVE", "COMPLIANT_BUILD_JOBS", "VIRTUAL_ENV"):
            env.pop(k, None)
        if args.no_native:
            env["COMPLIANT_NO_NATIVE"] = "1"
        pip = [str(py), "-m", "pip", "install", "--log", str(tmp / "pip-debug.log"),
               *(["--no-cache-dir"] if args.cold else []), str(src)]
        res["install"] = _timed(pip, tmp, env, tmp / "pip.log")
        res["pip_phases"] = _pip_phases(tmp / "pip-debug.log")
        res["load_after_install"] = _loadavg()
        if times_file.is_file():
            t = json.loads(times_file.read_text())
            res["jobs"] = t["jobs"]
            res["extensions"] = _per_extension(t)
        else:
            res["extensions"] = {}
        res["build_dir_mb"] = round(_size(src / "build") / 1e6, 1)
        site = Path(subprocess.run([str(py), "-c", "import compliant, os; print(os.path.dirname(compliant.__file__))"],
                                   check=True, capture_output=True, text=True, cwd=tmp).stdout.strip())
        res["installed_so_mb"] = {p.name.split(".")[0]: round(p.stat().st_size / 1e6, 2) for p in site.glob("_*.so")}
        check = ("import compliant.control.native as n, compliant.sim.substeps as s;"
                 "print(n.AVAILABLE, repr(n.WHY_NOT), repr(s.WHY_NOT))")
        res["compiled_paths"] = subprocess.run([str(py), "-c", check], check=True, capture_output=True, text=True,
                                               cwd=tmp).stdout.strip()
        exe = venv / "bin" / "compliant"
        res["first_run"] = _timed([str(exe), "run", "task2", "--quiet", "--out", str(tmp / "run")], tmp, env,
                                  tmp / "run.log")
        res["load_after_run"] = _loadavg()
        res["first_command_wall_s"] = round(res["install"]["wall_s"] + res["first_run"]["wall_s"], 1)
    finally:
        if args.keep:
            res["kept"] = str(tmp)
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    return res


def _summary(runs: list[dict]) -> dict:
    """Min and median over the runs of each time printed (wall and CPU), keyed by what _print calls it."""
    series: dict = {}

    def add(key, value):
        series.setdefault(key, []).append(value)

    for r in runs:
        add("pip install . wall", r["install"]["wall_s"])
        add("pip install . cpu", r["install"]["cpu_s"])
        for phase, wall in r.get("pip_phases", {}).items():
            add(f"  {phase} wall", wall)
        for name, e in r["extensions"].items():
            add(f"  {name} wall", e["wall_s"])
            add(f"  {name} cpu", e["cpu_s"])
            for unit, u in e["units"].items():
                add(f"    {unit} wall", u["wall_s"])
                add(f"    {unit} cpu", u["cpu_s"])
        add("compliant run task2 wall", r["first_run"]["wall_s"])
        add("compliant run task2 cpu", r["first_run"]["cpu_s"])
        add("first README command wall", r["first_command_wall_s"])
    out = {k: {"min": min(v), "median": round(statistics.median(v), 1), "n": len(v)} for k, v in series.items()}
    out["load averages"] = [[r["load_before"], r["load_after_install"], r["load_after_run"]] for r in runs]
    return out


def _print_summary(s: dict) -> None:
    print(f"--- {s[next(iter(s))]['n']} runs: min / median")
    for key, v in s.items():
        if key != "load averages":
            print(f"{key:40s} {v['min']:8.1f} {v['median']:8.1f}")
    print("load average (before, after install, after run):", "; ".join(", ".join(x) for x in s["load averages"]))


def _print(r: dict) -> None:
    print(f"cpus {r['cpus']}, parallel compiles {r.get('jobs', '?')}, pip cache {'off' if r['cold'] else 'as is'}"
          + (", no extensions (COMPLIANT_NO_NATIVE=1)" if r["no_native"] else ""))
    print(f"{'step':34s} {'wall s':>8s} {'cpu s':>8s}")
    print(f"{'pip install . (all of it)':34s} {r['install']['wall_s']:8.1f} {r['install']['cpu_s']:8.1f}")
    for phase, wall in r.get("pip_phases", {}).items():
        print(f"{'  ' + phase:34s} {wall:8.1f}")
    for name, e in r["extensions"].items():
        print(f"{'  ' + name + ' (compile + link)':34s} {e['wall_s']:8.1f} {e['cpu_s']:8.1f}")
        for unit, u in e["units"].items():
            print(f"{'    ' + unit:34s} {u['wall_s']:8.1f} {u['cpu_s']:8.1f}   peak {u['max_rss_mb']} MB")
        print(f"{'    link':34s} {e['link_wall_s']:8.1f} {e['link_cpu_s']:8.1f}")
    print(f"{'compliant run task2':34s} {r['first_run']['wall_s']:8.1f} {r['first_run']['cpu_s']:8.1f}")
    print(f"{'first README command':34s} {r['first_command_wall_s']:8.1f}")
    print(f"build/ left in the source tree: {r['build_dir_mb']} MB; installed extensions (MB): {r['installed_so_mb']}")
    print(f"compiled paths (native available, why not, plant why not): {r['compiled_paths']}")
    print(f"load average: before {r['load_before']}, after install {r['load_after_install']}, "
          f"after run {r['load_after_run']}")
    if "kept" in r:
        print(f"kept: {r['kept']}")


if __name__ == "__main__":
    main()
