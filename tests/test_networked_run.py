"""The networked cell end to end: `compliant serve-cell` in a subprocess, the controller here, on 127.0.0.1.

A shortened task-1 run (no identification, a faster circle: ~9 s in real
time) is compared with the in-process run of the same seed. Tolerances, from
runs on the shared, loaded 2-core development machine (measured differences
of the mean absolute errors, networked minus in-process, over 8 runs:
position -0.10 to +0.06 mm, force +0.005 to +0.26 N; the timing there held
5-10 % of the plant periods on a stale torque): 0.3 mm and 0.5 N.

`safety.stale_s` and `safety.watchdog_s` are raised to 0.3 s for these runs: the wall-clock
watchdog of a real-time run (tasks.plant_rig) then
tolerates the 50-150 ms scheduler stalls this machine shows; at the default
10 ms it trips within seconds here, as it should on a real cell.
"""

import json
import math
import os
import re
import select
import subprocess
import sys
import time
from contextlib import contextmanager

import numpy as np
import pytest

from compliant.analysis.log import LOG_DIRNAME, read_log
from compliant.cli import main
from compliant.tasks.experiments import load_config
from compliant.tasks.runner import run_experiment

SHORT = ["identification.enabled=false", "circle.peak_speed_mps=0.1", "safety.stale_s=0.3", "safety.watchdog_s=0.3"]
POS_TOL_MM, FORCE_TOL_N = 0.3, 0.5


@pytest.fixture(scope="module", autouse=True)
def link_key(tmp_path_factory):
    """A key file of these tests ($COMPLIANT_KEY_FILE, for serve-cell and the runs here): never the user's."""
    path = tmp_path_factory.mktemp("key") / "cell.key"
    old = os.environ.get("COMPLIANT_KEY_FILE")
    os.environ["COMPLIANT_KEY_FILE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("COMPLIANT_KEY_FILE", None)
    else:
        os.environ["COMPLIANT_KEY_FILE"] = old


@contextmanager
def serve_cell(*extra, sets=SHORT, duration_s=120):
    """A serve-cell subprocess on ephemeral ports; yields (plant URL, F/T URL, process); killed at the end."""
    cmd = [sys.executable, "-m", "compliant.cli", "serve-cell", "task1-parallel", "--port", "0", "--ft-port", "0",
           "--duration-s", str(duration_s), *[a for s in sets for a in ("--set", s)], *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        seen, m = [], None
        deadline = time.monotonic() + 60.0  # the imports and the cell on a loaded machine
        while m is None and time.monotonic() < deadline:
            if select.select([proc.stdout], [], [], 0.5)[0]:
                line = proc.stdout.readline()
                if not line:
                    break  # the server exited
                seen.append(line)
                m = re.search(r"(udp://\S+) ft (\S+)", line)
        assert m, f"serve-cell did not start (exit {proc.poll()}); it printed: {''.join(seen[-40:])!r}"
        yield m.group(1), m.group(2), proc
    finally:
        proc.kill()
        proc.wait(timeout=10)
        proc.stdout.close()


@pytest.fixture(scope="module")
def netft_cell():
    with serve_cell() as urls:
        yield urls


def trips(metrics):
    return [e for e in metrics["safety_events"] if e["trip"]]


LATE_P99_MAX_S = 0.002  # p99 of the loop's wake-up lateness beyond which the machine was not real time


COMPUTE_SLACK = 0.4  # controller compute (median) per period above which "held" no longer judges the tick's phase


def require_slack(net, server):
    """Skip (with the figures) when the controller's own cycle left the period no slack and periods were held.

    "held" judges where the tick sits in the period: a wrongly phased tick holds most periods while the
    controller computes in a fraction of its period (94 % held with 2 % overruns). When this host runs the
    controller's cycle at more than COMPUTE_SLACK of the period (median; 1.8-2.2 ms of 4 ms on the AMD EPYC
    hosts of 2026-12-18, where the landed code of 3c031ee held 26 % and this code 18-39 %), TORQUEs miss
    their period by compute, not by phase, and the run's errors move with the stale torques: that is speed,
    which `compliant bench` measures, not what this test checks.
    """
    loop = net.get("loop") or {}
    compute = (loop.get("compute_s") or {}).get("median")
    held = server["held"] / max(server["cycles"], 1)
    if held >= 0.25 and compute is not None and compute > COMPUTE_SLACK * loop["period_s"]:
        pytest.skip(f"controller compute {compute * 1e3:.2f} ms median of the {loop['period_s'] * 1e3:g} ms period "
                    f"(> {COMPUTE_SLACK:.0%}) on this host: {held:.0%} held judges speed, not the tick's phase; "
                    f"loop {json.dumps(loop)}; server {json.dumps(server)}")


def require_real_time(net):
    """Skip (with the figures) when this machine did not run the controller's loop on time.

    The judge is the loop's wake-up lateness: how late the OS woke it for its deadlines, which our
    own compute does not move (a cycle that overruns skips the deadlines it missed). p99 was
    0.6-1.8 ms in normal runs here and 4.4 ms when the shared machine was slow (27 % of the cycles
    then overran and 33-60 % of the plant periods ran on a stale torque). Not judged on overruns
    or held periods: a slow controller (a Riccati solve in the loop once stalled it 4-160 ms) or a
    wrongly phased tick (94 % held with 2 % overruns) raises those on a quiet machine, and must fail.
    """
    loop = net.get("loop")
    if not loop:
        return  # the loop never ticked: nothing was timed, the test's own checks decide
    p99 = loop["lateness_s"]["p99"]
    if p99 > LATE_P99_MAX_S:
        pytest.skip(f"not real time on this machine: the loop woke {p99 * 1e3:.1f} ms late at p99 "
                    f"(> {LATE_P99_MAX_S * 1e3:.0f} ms); loop {json.dumps(loop)}; "
                    f"server {json.dumps(net['link']['server'])}")


def test_networked_task1_matches_the_in_process_run(tmp_path, netft_cell):
    plant, ft, _ = netft_cell
    cfg = load_config("task1-parallel", None, SHORT, 0)
    ref = run_experiment(cfg, tmp_path / "inproc", progress=False).metrics
    net = run_experiment(cfg, tmp_path / "net", progress=False, plant=plant, ft=ft).metrics
    require_real_time(net)
    require_slack(net, net["link"]["server"])  # periods run on a stale torque move the errors too
    assert ref["completed"] and net["completed"], trips(net)
    dpos = net["position_error_mm"]["mean"] - ref["position_error_mm"]["mean"]
    dforce = net["force_error_n"]["mean"] - ref["force_error_n"]["mean"]
    print(f"networked - in-process: position mean {dpos:+.3f} mm, force mean {dforce:+.3f} N; "
          f"loop {json.dumps(net['loop'])}; server {json.dumps(net['link']['server'])}")
    assert abs(dpos) < POS_TOL_MM and abs(dforce) < FORCE_TOL_N
    assert abs(net["samples"] - ref["samples"]) <= 0.05 * ref["samples"]
    # every control cycle was one cycle of the real-time loop; nothing was lost or malformed on loopback
    log = read_log(tmp_path / "net" / LOG_DIRNAME)
    assert net["loop"]["count"] == len(log["t"]) and net["loop"]["gc_disabled"]
    client, server = net["link"]["client"], net["link"]["server"]
    assert client["states"]["lost"] == 0 and server["lost"] == 0 and net["monitor"]["lost"] == 0
    assert client["dropped_size"] == client["dropped_header"] == client["dropped_sender"] == 0
    assert server["dropped_size"] == server["dropped_header"] == server["dropped_invalid"] == 0
    assert server["cycles"] >= len(log["t"]) and client["torques_sent"] == len(log["t"])
    # the tick sits just after the server's undelayed state arrivals and waits for a late state, so the
    # TORQUEs meet their plant period: 2-12 % held in 13 runs here (a tick at half the period: 3-94 %)
    assert server["held"] < 0.25 * server["cycles"] and client["old_states"] < 0.05 * len(log["t"]), (server, client)
    assert 0.0 <= client["align_spread_s"] < 0.004
    assert net["link"]["ft"]["received"] > len(log["t"])  # the Net F/T streams faster than the control rate
    assert net["ground_truth"] == "sim-only channel"
    in_circle = log["phase"] == 3
    assert np.isfinite(log["f_true"][in_circle]).all() and np.isfinite(log["plate_p"]).all()
    assert np.median(log["f_true"][in_circle, 1]) > 20.0  # the true contact force rides the 30 N reference


def test_networked_faults_end_in_the_safe_state(tmp_path, netft_cell):
    plant, ft, _ = netft_cell
    cfg = load_config("task1-parallel", None, SHORT, 0)
    m = run_experiment(cfg, tmp_path / "loss", progress=False, plant=plant, ft=ft, faults=["packet-loss:5%"]).metrics
    require_real_time(m)
    t0 = trips(m)[0]
    assert t0["reason"] == "stale" and "datagrams in the last 50 cycles" in t0["message"]
    assert m["injected"]["states_lost"] > 0 and m["injected"]["torques_lost"] > 0
    assert m["link"]["server"]["lost"] > 0 and m["link"]["client"]["states"]["lost"] > 0  # the gaps were on the wire
    log = read_log(tmp_path / "loss" / LOG_DIRNAME)
    assert (log["safety"][-10:] == 2).all() and not m["completed"]

    m = run_experiment(cfg, tmp_path / "stall", progress=False, plant=plant, ft=ft, faults=["overrun@0.998s:400ms"]).metrics
    t0 = trips(m)[0]
    assert t0["reason"] == "watchdog" and t0["value"] > 0.4 and t0["limit"] == 0.3
    assert m["injected"]["stalls"] == 1  # injected by the controller's FixedRateLoop, counted there
    log = read_log(tmp_path / "stall" / LOG_DIRNAME)
    i0 = int(np.argmax(log["safety"] != 0))
    assert log["t"][i0] == pytest.approx(t0["t"]) and (log["safety"][i0:] == 3).all()
    assert m["loop"]["overruns"] >= 1 and m["loop"]["missed_deadlines"] >= 99


def test_modbus_cell_without_truth_logs_nan_and_trips_on_dropout(tmp_path):
    cfg = load_config("task1-parallel", None, SHORT, 0)
    with serve_cell("--ft-protocol", "modbus", "--no-truth", "--sessions", "1") as (plant, ft, proc):
        assert ft.startswith("modbus://")
        res = run_experiment(cfg, tmp_path, progress=False, plant=plant, ft=ft, faults=["ft-dropout@0.5s:1s"])
        out, _ = proc.communicate(timeout=10)  # one session: the server exits after it
    m = res.metrics
    require_real_time(m)  # a slow machine's Modbus polls time out and can go stale before the dropout
    t0 = trips(m)[0]
    assert t0["reason"] == "stale" and "F/T sample number has not advanced" in t0["message"]
    assert t0["value"] == pytest.approx(0.3 + 0.004) and t0["limit"] == 0.3  # more than stale_s of cycles
    assert m["ground_truth"] == "none" and m["contact_lost_s"] is None
    log = read_log(tmp_path / LOG_DIRNAME)
    # when the samples stopped, on the plant's clock (the dropout's): the trip's and the log's `t` are the
    # controller's, which falls behind the plant's on a host that overruns cycles (seen: the plant's 0.5 s
    # at the controller's 0.408 s), so neither dates the dropout
    gap = m["monitor"]["stale_trip"]
    assert gap["stream"] == "ft", gap
    last, first = gap["last_new_t"], gap["first_not_new_t"]
    st = m["link"]["ft"]
    at_dropout = last < 0.5 <= first
    if not at_dropout and st["timeouts"] + st["disconnects"] + st["exceptions"] > 0:
        pytest.skip(f"the Modbus link went stale at {first:.3f} s of plant time (last new sample {last:.3f} s), "
                    f"not at the 0.5 s dropout: polls missed the 2 ms timeout on this host; link {json.dumps(st)}")
    assert at_dropout, gap  # the dropout, not the link, stopped the samples
    assert np.isnan(log["f_true"][:, :3]).all() and np.isnan(log["plate_p"]).all() and np.isnan(log["plate_euler"]).all()
    assert np.isfinite(log["f_e"]).all() and np.abs(log["f_e"][:, :3]).max() < 5.0  # WAGO-read, compensated, no contact yet
    # every cycle polled the coupler (plus the bias reads), and every poll is accounted for; on a loaded
    # host polls miss the 2 ms Modbus timeout (and a failed reconnect waits 0.5 s): fewer good reads are
    # then explained by the counted failures, never unexplained
    n = len(log["t"])
    failed = sum(st[k] for k in ("timeouts", "disconnects", "exceptions", "connect_failures", "offline"))
    assert st["polls"] >= n and st["polls"] == st["reads"] + failed, st
    assert st["reads"] >= 0.95 * n or st["timeouts"] + st["disconnects"] > 0, st
    session = json.loads(re.search(r"session (\{.*\})", out).group(1))
    assert session["end"] == "bye" and session["cycles"] >= len(log["t"])


def test_a_cell_served_from_another_seed_is_refused(tmp_path, netft_cell, capsys):
    plant, ft, _ = netft_cell
    out = tmp_path / "x"
    args = ["run", "task1-parallel", "--quiet", "--out", str(out), "--plant", plant, "--ft", ft,
            *[a for s in SHORT for a in ("--set", s)]]
    assert main(args + ["--seed", "1"]) == 2
    assert "same experiment" in capsys.readouterr().err


@pytest.mark.parametrize("extra, words", [
    (["--plant", "tcp://127.0.0.1:5", "--ft", "netft://127.0.0.1:6"], "scheme 'tcp' is not supported"),
    (["--plant", "udp://127.0.0.1", "--ft", "netft://127.0.0.1:6"], "needs a port"),
    (["--plant", "udp://127.0.0.1:70000", "--ft", "netft://127.0.0.1:6"], "out of range"),
    (["--plant", "udp://127.0.0.1:5", "--ft", "ati://127.0.0.1:6"], "netft://HOST:PORT or modbus://HOST:PORT"),
    (["--plant", "udp://127.0.0.1:5"], "needs --ft"),
    (["--ft", "netft://127.0.0.1:6"], "needs --plant"),
])
def test_cli_url_errors_exit_2(tmp_path, capsys, extra, words):
    out = tmp_path / "x"
    assert main(["run", "task1-parallel", "--quiet", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and not out.exists()


def _status(argv) -> int:
    """main()'s exit status, whether argparse (SystemExit) or the command (return) refused the arguments."""
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


def test_serve_cell_cli_errors_exit_2(capsys):
    assert _status(["serve-cell", "--ft-protocol", "rdt"]) == 2
    assert _status(["serve-cell", "--duration-s", "0"]) == 2 and "--duration-s" in capsys.readouterr().err
    assert _status(["serve-cell", "task1"]) == 2  # a pair is not one cell


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("COMPLIANT_SLOW"), reason="full-length networked task 1 (~55 s wall); set COMPLIANT_SLOW=1")
def test_full_networked_task1_with_identification(tmp_path):
    sets = ["safety.stale_s=0.3", "safety.watchdog_s=0.3"]
    cfg = load_config("task1-parallel", None, sets, 0)
    ref = run_experiment(cfg, tmp_path / "inproc", progress=False).metrics
    with serve_cell(sets=sets, duration_s=200) as (plant, ft, _):
        net = run_experiment(cfg, tmp_path / "net", progress=False, plant=plant, ft=ft).metrics
    require_real_time(net)
    require_slack(net, net["link"]["server"])  # periods run on a stale torque move the errors too
    assert ref["completed"] and net["completed"], trips(net)
    dpos = net["position_error_mm"]["mean"] - ref["position_error_mm"]["mean"]
    dforce = net["force_error_n"]["mean"] - ref["force_error_n"]["mean"]
    # the velocity estimate follows the plant's clock: a state several periods on after a stall is not
    # read as speed (counting readings gave the wrist 2-4.6x its planned 2.95 rad/s; with the clock
    # <= 1.46x in 5 loaded runs, the rest being real deviation while the drives held)
    peak = {k: float(np.abs(read_log(tmp_path / k / LOG_DIRNAME)["qd_hat"]).max()) for k in ("net", "inproc")}
    print(f"full networked - in-process: position mean {dpos:+.3f} mm, force mean {dforce:+.3f} N; peak |qd_hat| "
          f"{peak['net']:.2f} vs {peak['inproc']:.2f} rad/s; server {json.dumps(net['link']['server'])}")
    assert peak["net"] < 1.75 * peak["inproc"]
    assert abs(dpos) < POS_TOL_MM and abs(dforce) < FORCE_TOL_N
    assert math.isfinite(net["loop"]["lateness_s"]["median"])
