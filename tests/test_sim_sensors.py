"""Sensor models of the simulated cell: encoders and the SI-660-60 F/T (statistics with fixed seeds), configs."""

import numpy as np
import pytest

from compliant.drivers.wago_analog import LSB_V
from compliant.errors import ConfigError, ShapeError
from compliant.robots import rx160
from compliant.sim import FT_RANGE, FT_RESOLUTION, CellConfig, EncoderConfig, Encoders, FTSensor, FTSensorConfig

QUIET = dict(bias=(0.0,) * 6, noise_counts=0.0)


def rng(seed=0):
    return np.random.default_rng(seed)


def test_encoders_quantize_to_table_a2_resolution():
    res = rx160().limits.encoder_res
    enc = Encoders(res)
    q = np.random.default_rng(1).uniform(-2, 2, (2000, 6))
    out = np.array([enc.read(x) for x in q])
    assert np.all(np.abs(out - q) <= res / 2 + 1e-15)
    # outputs sit on the resolution grid
    k = out / res
    assert np.allclose(k, np.rint(k), atol=1e-6)
    # a slow ramp steps by exactly one resolution
    ramp = np.linspace(0, 20 * res[0], 500)
    vals = np.unique([enc.read(np.full(6, v))[0] for v in ramp])
    assert np.allclose(np.diff(vals), res[0])
    assert np.array_equal(Encoders(res, EncoderConfig(quantize=False)).read(q[0]), q[0])


def test_ft_counts_quantization():
    s = FTSensor(FTSensorConfig(**QUIET), rng())
    w = np.random.default_rng(2).uniform(-50, 50, (500, 6))
    for x in w:
        m = s.measure(x)
        assert np.all(np.abs(m.wrench - x) <= FT_RESOLUTION / 2 + 1e-12)
        assert np.array_equal(m.wrench, m.raw * FT_RESOLUTION)
        assert m.raw.dtype == np.int64 and m.status == 0
    assert FT_RESOLUTION[0] == 1 / 8 and FT_RESOLUTION[2] == 1 / 4 and FT_RESOLUTION[3] == 10 / 1333


def test_ft_bias_and_noise_statistics():
    bias = (3.0, -2.0, 5.0, 0.1, -0.15, 0.05)
    x = np.array([1.3, -7.7, 31.1, 0.21, -0.33, 0.047])
    for nc in (1.0, 3.0):
        s = FTSensor(FTSensorConfig(bias=bias, noise_counts=nc), rng(7))
        out = np.array([s.measure(x).wrench for _ in range(20000)])
        # mean: true value + bias; std: noise plus the uniform quantization error res^2/12
        assert np.allclose(out.mean(0), x + bias, atol=4 * nc * FT_RESOLUTION / np.sqrt(20000) + 0.02 * FT_RESOLUTION)
        expected = FT_RESOLUTION * np.sqrt(nc**2 + 1 / 12)
        assert np.allclose(out.std(0), expected, rtol=0.04)
    # noise off: constant output
    s = FTSensor(FTSensorConfig(bias=bias, noise_counts=0.0), rng())
    assert len({tuple(s.measure(x).raw) for _ in range(50)}) == 1


def test_ft_saturation_and_status():
    s = FTSensor(FTSensorConfig(**QUIET), rng())
    m = s.measure([700.0, -10.0, -2500.0, 0.0, 61.0, -80.0])
    assert np.allclose(m.wrench[[0, 2, 4, 5]], [660.0, -1980.0, 60.0, -60.0], atol=FT_RESOLUTION[[0, 2, 4, 5]])
    assert m.status == (1 << 0) | (1 << 2) | (1 << 4) | (1 << 5)
    assert m.wrench[1] == pytest.approx(-10.0)
    assert s.measure(np.zeros(6)).status == 0
    # just inside the range is not saturated
    assert s.measure(FT_RANGE * 0.999).status == 0


def test_ft_latency_in_whole_samples():
    for lat in (0, 1, 3):
        s = FTSensor(FTSensorConfig(latency_samples=lat, **QUIET), rng())
        seq = [s.sample(np.full(6, float(k))).wrench[0] for k in range(10)]
        expected = [max(k - lat, 0) for k in range(10)]
        assert seq == pytest.approx(expected, abs=FT_RESOLUTION[0] / 2)
    s.reset()
    assert s.sample(np.full(6, 5.0)).wrench[0] == pytest.approx(5.0)


def test_ft_wago_12_bit_path():
    cfg = FTSensorConfig(wago=True, **QUIET)
    s = FTSensor(cfg, rng())
    gains = np.array(cfg.wago_gains)
    step = LSB_V * gains  # 2.44 mV per step
    assert LSB_V == pytest.approx(2.441e-3, rel=1e-3)
    w = np.random.default_rng(4).uniform(-0.9, 0.9, (300, 6)) * FT_RANGE
    for x in w:
        m = s.measure(x)
        assert np.all(np.abs(m.wrench - x) <= step / 2 + 1e-9)
        k = m.wrench / step
        assert np.allclose(k, np.rint(k), atol=1e-6)
        assert np.all((m.raw & 0x7) == 0)  # the three lowest register bits are unused
    top = s.measure(FT_RANGE * 1.2)
    assert top.status == 0b111111
    assert np.all(top.raw == 0x7FF8)


def test_seeded_reproducibility():
    a = FTSensor(FTSensorConfig(), rng(11))
    b = FTSensor(FTSensorConfig(), rng(11))
    c = FTSensor(FTSensorConfig(), rng(12))
    x = np.array([1.0, 2.0, 30.0, 0.1, 0.2, 0.3])
    ra = [a.sample(x).raw for _ in range(20)]
    rb = [b.sample(x).raw for _ in range(20)]
    rc = [c.sample(x).raw for _ in range(20)]
    assert all(np.array_equal(p, q) for p, q in zip(ra, rb))
    assert not all(np.array_equal(p, q) for p, q in zip(ra, rc))


def test_sensor_configs_reject_bad_values():
    with pytest.raises(ConfigError, match="noise_counts"):
        FTSensorConfig(noise_counts=-1.0)
    with pytest.raises(ConfigError, match="latency_samples"):
        FTSensorConfig(latency_samples=1.5)
    with pytest.raises(ConfigError, match="bias"):
        FTSensorConfig(bias=(1.0, 2.0))
    with pytest.raises(ConfigError, match="wago_gains"):
        FTSensorConfig(wago_gains=(0.0,) * 6)
    with pytest.raises(ShapeError, match="F_S_S"):
        FTSensor(FTSensorConfig(), rng()).measure([1.0, 2.0])


def test_cell_config_rates_and_keys():
    assert CellConfig().substeps == 4
    assert CellConfig(timestep_s=0.0005, control_period_s=0.004).substeps == 8
    with pytest.raises(ConfigError, match="control_period_s.*whole number of physics steps"):
        CellConfig(timestep_s=0.001, control_period_s=0.0045)
    with pytest.raises(ConfigError, match="timestep_s"):
        CellConfig(timestep_s=0.004)
    with pytest.raises(ConfigError, match="contact_timeconst_s"):
        CellConfig(timestep_s=0.001, contact_timeconst_s=0.0015)
    with pytest.raises(ConfigError, match="plate"):
        CellConfig(plate="glued")
    with pytest.raises(ConfigError, match="robot2"):
        CellConfig(plate="held", robot2=False)
    with pytest.raises(ConfigError, match="hold_kp"):
        CellConfig(hold_kp=(1.0, 2.0))
    with pytest.raises(ConfigError, match="ft"):
        CellConfig(ft={"noise_counts": 1.0})
    assert CellConfig().contact_timeconst == pytest.approx(0.002)
