"""What keeps Table 4.2's contact loop stable in the cell (docs/user-guide.md, "What keeps the contact loop stable").

On the perfect-model test plant the thesis's parallel force gains are unstable against the 5.5 kN/m
tool spring (tests/test_control_closed_loop.py). In the cell they are not, because the F/T reading
carries the inertial force of the tool beyond the gauges (0.97 kg, an estimate): the shortened
task-1 run with that body made 100 times lighter oscillates at the bare loop's mode (the aid with the
cell's 30 Hz wrench filter: 12.4 Hz; 13.4 Hz unfiltered), with the estimate it does not. Table 4.1's hybrid axis holds on that inertia or on the joint friction the 70 %
compensation leaves (seed-dependent: tested only without both, where it oscillates near 7 Hz).
"""

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from compliant.analysis.log import LOG_DIRNAME, PHASE_CIRCLE, PHASE_SWITCH, read_log
from compliant.control.tuning import contact_axis
from compliant.tasks.experiments import load_config
from compliant.tasks.runner import run_experiment

SHORT = ["identification.enabled=false", "circle.peak_speed_mps=0.1"]


def contact_oscillation(run_dir):
    """(RMS [N], spectral peak [Hz]) of the true contact force along y, 5 Hz high-passed, 0.3 s after contact on."""
    log = read_log(run_dir / LOG_DIRNAME)
    sel = np.flatnonzero((log["phase"] == PHASE_SWITCH) | (log["phase"] == PHASE_CIRCLE))
    t = log["t"][sel]
    x = sosfiltfilt(butter(4, 5.0, "highpass", fs=250.0, output="sos"), log["f_true"][sel, 1])[t >= t[0] + 0.3]
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size)))
    fr = np.fft.rfftfreq(x.size, 0.004)
    return float(np.sqrt(np.mean(x**2))), float(fr[fr >= 5.0][np.argmax(spec[fr >= 5.0])])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("stability")
    out = {}
    light, no_friction = ["plant.tool_body_mass_scale=0.01"], ["plant.friction_scale=0", "compensation.friction=false"]
    for name, case, extra in (("as built", "task1-parallel", []), ("light tool", "task1-parallel", light),
                              ("hybrid light tool no friction", "task1-hybrid", light + no_friction)):
        res = run_experiment(load_config(case, overrides=SHORT + extra, seed=0), base / name.replace(" ", "-"),
                             progress=False)
        out[name] = (res.metrics, contact_oscillation(base / name.replace(" ", "-")))
    return out


def test_the_thesis_parallel_gains_hold_the_contact_with_the_tools_inertia_in_the_reading(runs):
    m, (rms, _) = runs["as built"]
    assert m["completed"] and not m["safety_events"] and m["contact_lost_s"] == 0.0
    assert rms < 3.0  # measured 1.12 N (seed 0): the circle's own force ripple


def test_without_the_tools_inertia_the_contact_axis_oscillates_at_the_bare_loops_rate(runs):
    m, (rms, f_peak) = runs["light tool"]
    bare = contact_axis(7, 20, 1000, 9, 13, 4, 5500, warn=False, wrench_cutoff_hz=30.0)  # read as the cell does
    assert rms > 10.0  # measured 21.6 N: a limit cycle that lifts the ball off the plate
    assert m["contact_lost_s"] > 0.0
    assert 2 * np.pi * f_peak == pytest.approx(bare.wd_sampled, rel=0.05)  # 12.44 Hz against the aid's 12.41 Hz
    assert f_peak > 1.3 * runs["as built"][1][1]  # the estimate's mode is slower (8.0 Hz)


def test_hybrid_oscillates_without_both_the_tools_inertia_and_the_joint_friction(runs):
    # (with the friction alone it held on seeds 0 and 1, 1.9 and 4.0 N, and rang on seed 2, 10.2 N: not a
    # property to hold a test to; docs/user-guide.md has the table)
    m, (rms, f_peak) = runs["hybrid light tool no friction"]
    # the arm's ~29 kg along y at the circle, the force read through the cell's 30 Hz wrench filter
    bare = contact_axis(29.0, 0, 0, 14, 20.2, 6.2, 5500, warn=False, wrench_cutoff_hz=30.0)
    assert not bare.stable
    assert rms > 10.0  # measured 16.9 N at 7.1 Hz
    assert 2 * np.pi * f_peak == pytest.approx(bare.wd_sampled, rel=0.12)  # the aid: 7.9 Hz (8.2 Hz unfiltered)
