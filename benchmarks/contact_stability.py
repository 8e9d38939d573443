"""What keeps the contact loop stable: the thesis's force gains with one plant or controller element off at a time.

    python benchmarks/contact_stability.py [--scheme parallel hybrid] [--seeds 0] [--out DIR] [--cases NAME ...]
    python benchmarks/contact_stability.py --sweep plant.tool_damping_nspm=15,10,8,6,4,2,0 --seeds 0 1 2

Each case is a shortened task 1 run (`--set identification.enabled=false --set
circle.peak_speed_mps=0.1`, plus the case's own `--set`s) through `python -m
compliant.cli run`, so every row of the table is a command anyone can rerun.
From the log it reports, over the contact (from 0.3 s after contact to the
end of phases 2-3):

- hp_rms: RMS [N] of the true contact force along y after a 4th-order 5 Hz
  Butterworth high-pass (zero phase), i.e. everything but the slow force
  changes of the ramp and the circle;
- peak: the frequency [Hz] of the largest peak of its spectrum above 5 Hz
  (the tuning aid puts Table 4.2's sampled loop on the 5.5 kN/m spring at
  12.4 Hz read through the cell's 30 Hz wrench filter, 13.4 Hz unfiltered);
- worst 0.5 s: the largest hp_rms over any 0.5 s of the contact (a mode that
  oscillates over part of the circle only shows here);
- the same RMS and peak of the measured force the control law uses (the log's
  f_e, after the wrench filter), where a mode the arm's inertia hides from the
  contact (the 125 Hz one without the filter) shows;
- contact lost [s] (the metrics' total) and the supervisor's trip.

Tables in docs/user-guide.md ("What keeps the contact loop stable") come from
this script; it prints Markdown rows.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from compliant.analysis.log import PHASE_CIRCLE, PHASE_SWITCH, read_log

SHORT = ("identification.enabled=false", "circle.peak_speed_mps=0.1")
# the plant's damping and disturbances and the controller's model errors, all off (the test plant's conditions)
ALL_OFF = ("plant.perturb=false", "plant.friction_scale=0", "compensation.friction=false", "plant.tool_damping_nspm=0",
           "sensor.noise_counts=0")
# one element of the loop switched off per case (the `--set`s added to SHORT)
CASES = {
    "as built": (),
    "plunger damping 0": ("plant.tool_damping_nspm=0",),
    "no joint friction (plant 0, compensation off)": ("plant.friction_scale=0", "compensation.friction=false"),
    "friction compensated 100 %": ("compensation.friction_fraction=1.0",),
    "friction not compensated": ("compensation.friction=false",),
    "velocity: differences, no Kalman": ("estimation.velocity=difference",),
    "wrench filter off": ("estimation.wrench=none",),
    "exact plant (no mass / friction perturbation)": ("plant.perturb=false",),
    "exact plant, friction compensated 100 %": ("plant.perturb=false", "compensation.friction_fraction=1.0"),
    "plate fixed to the world (no pad, no robot 2)": ("experiment.cell=scenario", "robot2.arm=none", "plate.incline_deg=0"),
    "all of the above at once (wrench filter on)": ALL_OFF,
    "all of the above and the wrench filter": (*ALL_OFF, "estimation.wrench=none"),
    "tool's inertia in the F/T reading (body x 0.01)": ("plant.tool_body_mass_scale=0.01",),
}


def run(scheme: str, seed: int, sets, out: Path) -> dict:
    """One shortened task-1 run; the measured figures of its contact."""
    cmd = [sys.executable, "-m", "compliant.cli", "run", f"task1-{scheme}", "--seed", str(seed), "--quiet",
           "--overwrite", "--out", str(out)]
    for s in (*SHORT, *sets):
        cmd += ["--set", s]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if not (out / "metrics.json").exists():
        raise RuntimeError(f"{' '.join(cmd)} wrote no metrics (exit {p.returncode}): {p.stderr.strip()[-400:]}")
    return {"command": " ".join(["compliant run", *cmd[4:]]), **measure(out)}


def _hp(x, fs):
    return sosfiltfilt(butter(4, 5.0, "highpass", fs=fs, output="sos"), x)


def _rms(y) -> float:
    return float(np.sqrt(np.mean(np.square(y))))


def measure(run_dir: Path) -> dict:
    m = json.loads((run_dir / "metrics.json").read_text())
    log = read_log(run_dir / "log")
    t, phase = log["t"], log["phase"]
    contact = np.flatnonzero((phase == PHASE_SWITCH) | (phase == PHASE_CIRCLE))
    trips = [f"{e['reason']} at {e['t']:.2f} s" for e in m.get("safety_events") or [] if e.get("trip")]
    out = {"completed": bool(m.get("completed")), "trips": trips, "torque_saturations": int(m.get("torque_saturations", 0)),
           "contact_lost_s": float(m.get("contact_lost_s") or 0.0)}
    nan = float("nan")
    out.update(hp_rms_n=nan, hp_rms_worst_n=nan, hp_rms_meas_n=nan, f_peak_hz=nan, f_peak_meas_hz=nan, growth=nan, contact_s=0.0)
    if contact.size < 100:
        return out
    T = float(np.median(np.diff(t)))
    keep = t[contact] >= t[contact[0]] + 0.3
    n_half = int(round(0.5 / T))
    for key, col in (("", "f_true"), ("_meas", "f_e")):
        x = _hp(log[col][contact, 1], 1.0 / T)[keep]
        spec = np.abs(np.fft.rfft(x * np.hanning(x.size)))
        fr = np.fft.rfftfreq(x.size, T)
        band = fr >= 5.0
        out[f"hp_rms{key}_n"] = _rms(x)
        out[f"f_peak{key}_hz"] = float(fr[band][np.argmax(spec[band])])
        if not key and x.size >= 2 * n_half:
            out["growth"] = _rms(x[-n_half:]) / max(_rms(x[:n_half]), 1e-12)
            out["hp_rms_worst_n"] = max(_rms(x[j:j + n_half]) for j in range(0, x.size - n_half + 1, n_half // 5))
    out["contact_s"] = float(t[contact[-1]] - t[contact[0]])
    return out


def row(name: str, scheme: str, seed: int, r: dict) -> str:
    trip = ", ".join(r["trips"]) or "none"
    return (f"| {scheme} | {name} | {seed} | {r['hp_rms_n']:.2f} | {r['hp_rms_worst_n']:.2f} | {r['f_peak_hz']:.1f} | "
            f"{r['hp_rms_meas_n']:.2f} | {r['f_peak_meas_hz']:.1f} | {r['contact_lost_s']:.2f} | {trip} |")


HEADER = ("| scheme | switched off | seed | true force: hp RMS [N] | worst 0.5 s [N] | peak [Hz] | "
          "measured force: hp RMS [N] | peak [Hz] | contact lost [s] | trip |\n|---|---|---|---|---|---|---|---|---|---|")


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheme", nargs="+", default=["parallel", "hybrid"], choices=["parallel", "hybrid"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--cases", nargs="+", help="case names (default: all); see CASES")
    ap.add_argument("--sweep", metavar="KEY=V1,V2,...", help="instead of the cases: one key over these values")
    ap.add_argument("--extra", nargs="*", default=[], metavar="KEY=VALUE", help="more --set for every run")
    ap.add_argument("--out", default="contact-stability-runs", help="folder of the runs (one sub-folder per run)")
    ap.add_argument("--json", metavar="FILE", help="write every row as JSON")
    a = ap.parse_args(argv)
    if a.sweep:
        key, vals = a.sweep.split("=", 1)
        cases = {f"{key}={v}": (f"{key}={v}",) for v in vals.split(",")}
    else:
        unknown = [c for c in a.cases or () if c not in CASES]
        if unknown:
            ap.error(f"unknown case(s) {unknown}; valid: {list(CASES)}")
        cases = {c: CASES[c] for c in (a.cases or CASES)}
    rows = []
    print(HEADER)
    for scheme in a.scheme:
        for name, sets in cases.items():
            for seed in a.seeds:
                slug = "".join(ch if ch.isalnum() else "-" for ch in name)[:60]
                r = run(scheme, seed, (*sets, *a.extra), Path(a.out) / f"{scheme}-{slug}-s{seed}")
                rows.append({"scheme": scheme, "case": name, "seed": seed, **r})
                print(row(name, scheme, seed, r), flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return rows


if __name__ == "__main__":
    main()
