"""Fault injection in experiment runs: every `--fault` kind ends in the safe state, with the reason logged.

Unit level: the fault layer (`FaultyPlant`) on a tiny scripted plant and the
link monitor's rules on synthetic readings. Run level: short in-process
task-1 runs (`run_experiment`) with each fault; the detection time follows
from the rule, the logged command from that cycle on is the supervisor's
safe-state law, and the log up to the stop reads back complete.
"""


import numpy as np
import pinocchio as pin
import pytest

from compliant.analysis.log import LOG_DIRNAME, read_log
from compliant.cli import main
from compliant.control.safety import SafetyLimits, SafetySupervisor, TripReason
from compliant.plant.faults import parse_faults
from compliant.plant.faulty import FaultyPlant, LinkLimits, LinkMonitor, PlantReading
from compliant.robots import rx160
from compliant.tasks.experiments import load_config
from compliant.tasks.runner import run_experiment

T = 0.004
SHORT = ["identification.enabled=false", "circle.peak_speed_mps=0.1"]


# ---- the fault layer on a scripted plant ------------------------------------------------


class Scripted:
    """A plant whose reading k has t = k T, q1 = k, wrench = k; records writes and steps."""

    period_s = T

    def __init__(self):
        self.k, self.writes = 0, []

    def reset(self):
        self.k = 0

    def read(self):
        k = self.k
        return PlantReading(k * T, np.full(6, float(k)), np.zeros(6), np.full(6, float(k)), None, 0, k, k)

    def write(self, tau1, tau2=None):
        self.writes.append(self.k)

    def step(self):
        self.k += 1


def drive(plant, n):
    out = []
    plant.reset()
    for _ in range(n):
        out.append(plant.read())
        plant.write(np.zeros(6), np.zeros(6))
        plant.step()
    return out


def test_ft_dropout_repeats_the_last_sample_and_ft_nan_makes_it_nan():
    p = FaultyPlant(Scripted(), parse_faults(["ft-dropout@0.018s:0.012s", "ft-nan@0.058s"]))
    r = drive(p, 20)
    k_drop = [k for k in range(20) if 0.018 <= k * T < 0.030]
    assert k_drop == [5, 6, 7]
    for k in k_drop:  # the sample of cycle 4 repeats: wrench and number
        assert r[k].ft_seq == 4 and r[k].wrench[0] == 4.0 and r[k].seq == k and r[k].q1[0] == k
    assert r[8].ft_seq == 8 and r[8].wrench[0] == 8.0
    assert all(not np.isfinite(r[k].wrench).any() for k in range(15, 20)) and np.isfinite(r[14].wrench).all()
    assert p.injected["ft_stale"] == 3 and p.injected["ft_nan"] == 5


def test_packet_loss_drops_states_and_torques_seeded():
    inner = Scripted()
    p = FaultyPlant(inner, parse_faults(["packet-loss:100%@0.018s:0.008s"]), seed=3)
    r = drive(p, 10)
    assert [x.seq for x in r] == [0, 1, 2, 3, 4, 4, 4, 7, 8, 9]  # states of cycles 5 and 6 never arrived
    assert inner.writes == [0, 1, 2, 3, 4, 7, 8, 9]  # nor did their torques: the plant held (ZOH)
    assert r[7].held == 2 and r[7].lost == 4 and p.injected == {**p.injected, "states_lost": 2, "torques_lost": 2}
    a = [x.seq for x in drive(FaultyPlant(Scripted(), parse_faults(["packet-loss:30%"]), seed=1), 200)]
    b = [x.seq for x in drive(FaultyPlant(Scripted(), parse_faults(["packet-loss:30%"]), seed=1), 200)]
    assert a == b and 30 < 200 - len(set(a)) < 90  # reproducible; about 30 % of the states lost


def test_simulated_overrun_runs_the_plant_on_the_held_torque():
    inner = Scripted()
    p = FaultyPlant(inner, parse_faults(["overrun@0.018s:20ms"]))
    r = drive(p, 8)
    assert [x.t for x in r] == pytest.approx([0, T, 2 * T, 3 * T, 4 * T, 5 * T, 11 * T, 12 * T])
    assert inner.writes == [0, 1, 2, 3, 4, 5, 11, 12] and p.injected["stalls"] == 1  # 5 periods without a command
    assert p.clock() == pytest.approx(13 * T)


def test_networked_plant_gets_the_loss_hooks():
    class Net(Scripted):
        answers_seq = True
        drop_state = drop_torque = None

        def inject_drops(self, state, torque):  # UDPCell's hook
            self.drop_state, self.drop_torque = state, torque

    inner = Net()
    p = FaultyPlant(inner, parse_faults(["packet-loss:100%"]))
    assert inner.drop_state(0.0) and inner.drop_torque(0.0)
    drive(p, 3)
    assert inner.writes == [0, 1, 2]  # the datagram layer drops them, not the wrapper


def test_a_new_ft_sample_with_a_repeated_state_reaches_the_monitor():
    class Net(Scripted):  # a networked cell whose tick found no newer state, but a newer F/T sample
        answers_seq = True

        def inject_drops(self, state, torque):
            pass

        def read(self):
            k = self.k
            return PlantReading(0.0, np.zeros(6), np.zeros(6), np.full(6, float(k)), None, 0, 0, k)

    p = FaultyPlant(Net(), ())
    r = drive(p, 4)
    assert [x.ft_seq for x in r] == [0, 1, 2, 3] and [x.wrench[0] for x in r] == [0, 1, 2, 3] and r[3].seq == 0


# ---- the link monitor's rules -----------------------------------------------------------


def reading(k, ft_seq=None, wrench=None, ok=True, lost=0, seq=None):
    w = np.zeros(6) if wrench is None else wrench
    return PlantReading(k * T, np.zeros(6), np.zeros(6), w, None, 0, k if seq is None else seq,
                        k if ft_seq is None else ft_seq, ok, "" if ok else "device status 0x80000000", 0, lost)


@pytest.fixture
def safety():
    return SafetySupervisor(rx160(), SafetyLimits(stale_s=0.02), period_s=T)


def run_monitor(safety, readings):
    mon = LinkMonitor(T, LinkLimits(stale_s=0.02))
    out = []
    for r in readings:
        out.append(mon(r, r.t, safety))
        if safety.tripped:
            break
    return mon, out


def test_nan_and_unusable_wrench_trip_at_once_and_are_withheld(safety):
    _, out = run_monitor(safety, [reading(0, wrench=np.ones(6)), reading(1), reading(2, wrench=np.full(6, np.nan))])
    assert safety.trip_event.reason == TripReason.NON_FINITE and safety.trip_event.t == 2 * T
    assert np.array_equal(out[-1].wrench, np.zeros(6))  # the last usable wrench, never NaN, to the estimators
    s2 = SafetySupervisor(rx160(), period_s=T)
    run_monitor(s2, [reading(0), reading(1, ok=False)])
    assert s2.trip_event.reason == TripReason.NON_FINITE and "device status" in s2.trip_event.message


@pytest.mark.parametrize("frozen, what", [("ft", "F/T sample"), ("state", "joint state")])
def test_stale_trips_after_more_than_stale_s(safety, frozen, what):
    rs = [reading(k, ft_seq=min(k, 3) if frozen == "ft" else None, seq=min(k, 3) if frozen == "state" else None)
          for k in range(20)]
    mon, out = run_monitor(safety, rs)
    # number 3 repeats from cycle 4 on: 5 stale cycles (20 ms) are allowed, the 6th (24 ms > 20 ms) trips
    assert len(out) == 10 and safety.trip_event.reason == TripReason.STALE and what in safety.trip_event.message
    # dated on the plant's clock (the readings' t): the last new sample, and the first reading without one
    gap = mon.as_dict()["stale_trip"]
    assert gap["stream"] == frozen and gap["last_new_t"] == pytest.approx(3 * T)
    assert gap["first_not_new_t"] == pytest.approx(4 * T if frozen == "ft" else 3 * T)
    assert f"plant time {3 * T:.3f} s" in safety.trip_event.message


def test_link_loss_rule_more_than_5_in_50(safety):
    lost = np.cumsum([1 if k % 10 == 0 else 0 for k in range(200)])  # 5 in every 50 cycles: tolerated
    mon, out = run_monitor(safety, [reading(k, lost=int(lost[k])) for k in range(200)])
    assert not safety.tripped and mon.counts["lost"] == 19
    lost = np.cumsum([1 if k in (10, 20, 30, 40, 50) or k == 58 else 0 for k in range(100)])
    s2 = SafetySupervisor(rx160(), period_s=T)
    mon, out = run_monitor(s2, [reading(k, lost=int(lost[k])) for k in range(100)])
    assert s2.trip_event.reason == TripReason.STALE and s2.trip_event.t == pytest.approx(58 * T)
    assert "lost 6 datagrams in the last 50 cycles" in s2.trip_event.message


def test_monitor_trip_gives_the_safe_command_in_the_same_cycle(safety):
    class Ctl:
        calls = 0

        def step(self, m, ref):
            Ctl.calls += 1
            return np.ones(6)

    from compliant.tasks.setup import blank_measurement  # noqa: PLC0415

    r1 = rx160()
    m = blank_measurement()
    m.q[:] = [0.1, -0.3, 1.2, 0.0, 0.5, 0.0]
    mon = LinkMonitor(T)
    mon(reading(0), 0.0, safety)
    assert np.array_equal(safety.step(m, Ctl(), None), np.ones(6))
    m.t = T
    mon(reading(1, wrench=np.full(6, np.nan)), T, safety)
    tau = safety.step(m, Ctl(), None)
    g = pin.computeGeneralizedGravity(r1.model, r1.data, m.q) + r1.balancer(m.q)
    assert Ctl.calls == 1 and np.allclose(tau, g)  # gravity hold (qd = 0), the controller not asked


# ---- whole runs: each fault ends in the safe state ------------------------------------


def safe_law(log, i, robot, q_trip, damping_per_s=10.0):
    """The supervisor's "damp" safe state at log row i: g(q) + tau_spr(q) - D qd, D = damping diag M(q_trip)."""
    q, qd = log["q"][i], log["qd_hat"][i]
    D = damping_per_s * np.diag(pin.crba(robot.model, robot.data, q_trip))
    tau = pin.computeGeneralizedGravity(robot.model, robot.data, q) + robot.balancer(q) - D * qd
    return np.clip(tau, -robot.limits.tau_max, robot.limits.tau_max)


@pytest.mark.parametrize("spec, reason, t_detect, words", [
    ("ft-nan@0.998s", "non_finite", 1.0, "not finite"),  # fault times between two cycles (t = k 4 ms)
    ("ft-status@0.998s", "non_finite", 1.0, "device status"),
    ("ft-dropout@0.998s:0.2s", "stale", 1.0 + 5 * T, "F/T sample number has not advanced for 6 cycles"),
    ("overrun@0.998s:20ms", "watchdog", 1.0 + T, "24.00 ms exceeds the watchdog 10.00 ms"),
    ("packet-loss:5%", "stale", None, "lost 6 datagrams in the last 50 cycles"),
])
def test_fault_run_ends_in_the_safe_state_with_the_reason_logged(tmp_path, spec, reason, t_detect, words):
    cfg = load_config("task1-parallel", None, SHORT, 0)
    res = run_experiment(cfg, tmp_path, progress=False, faults=[spec])
    m = res.metrics
    assert not m["completed"] and m["faults"] == [spec]
    trips = [e for e in m["safety_events"] if e["trip"]]
    assert trips[0]["reason"] == reason and words in trips[0]["message"]
    if t_detect is not None:
        assert trips[0]["t"] == pytest.approx(t_detect)
    log = read_log(tmp_path / LOG_DIRNAME)  # intact: every cycle up to the stop, then the safe tail
    t = log["t"]
    assert np.allclose(np.diff(t), T) and t[0] == 0.0 and len(t) == round(m["sim_time_s"] / T)
    code = log["safety"]
    i0 = int(np.argmax(code != 0))
    assert code[i0] == TripReason[reason.upper()] and (code[:i0] == 0).all() and (code[i0:] == code[i0]).all()
    assert t[i0] == pytest.approx(trips[0]["t"])  # the safe state begins in the detection cycle
    assert t[-1] - t[i0] == pytest.approx(0.5, abs=2 * T)  # the runner's safe tail, then the end
    robot = rx160()
    # the damping uses M at the last q the supervisor checked: this cycle's (its own rules) or the last one's (the monitor's)
    q_trip = next(log["q"][j] for j in (i0, i0 - 1)
                  if np.allclose(log["tau"][i0], safe_law(log, i0, robot, log["q"][j]), rtol=1e-9, atol=1e-9))
    for i in (i0 + 1, len(t) - 1):
        assert np.allclose(log["tau"][i], safe_law(log, i, robot, q_trip), rtol=1e-9, atol=1e-9)
    assert not np.allclose(log["tau"][i0 - 1], safe_law(log, i0 - 1, robot, q_trip), atol=1e-3)  # before: the controller
    assert np.isfinite(log["f_e"]).all()  # the NaN wrench never reached the estimators
    assert m["monitor"]["cycles"] == len(t)


def test_fault_cli_errors_exit_2(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["run", "task1-parallel", "--quiet", "--out", str(out), "--fault", "ft-nan@10"]) == 2
    assert "duration with a unit" in capsys.readouterr().err
    assert main(["run", "task1-parallel", "--quiet", "--out", str(out), "--fault", "lightning@1s"]) == 2
    assert "unknown kind" in capsys.readouterr().err and not out.exists()
