"""Sensors as the hardware gives them: joint encoders and the ATI Delta SI-660-60 F/T transducer.

Encoders (thesis Table A.2): positions quantized to `robot.limits.encoder_res`
(0.68-2.75 millidegrees); no velocity output (estimated downstream).

F/T transducer (thesis Tables B.1, B.2): the reading is the wrench the tool
exerts on the transducer, in the sensor frame S (`F_S_S`, ATI convention),
plus a constant bias and Gaussian noise, saturated at the calibrated ranges
(+-660 N Fx Fy, +-1980 N Fz, +-60 N m), then quantized to counts of one
resolution step (1/8 N, 1/8 N, 1/4 N, 10/1333 N m). Optional second path: the
F/T controller's analog outputs read by a WAGO 750-456 (+-10 V, 12 bits plus
sign, `compliant.drivers.wago_analog`), with a configured N/V scaling. A
latency of whole samples delays what the controller sees. Everything random
comes from the numpy Generator given to the model (reproducible from a seed).

Status word (`FTSample.status`): bit i set when channel i (Fx, Fy, Fz, Tx,
Ty, Tz) is saturated; 0 means healthy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..drivers.wago_analog import register_to_volts, volts_to_register
from ..errors import ConfigError, ShapeError

FT_RESOLUTION = np.array([1 / 8, 1 / 8, 1 / 4, 10 / 1333, 10 / 1333, 10 / 1333])  # N, N m per count (Table B.1)
FT_RANGE = np.array([660.0, 660.0, 1980.0, 60.0, 60.0, 60.0])  # N, N m (Table B.1)
FT_RANGE_COUNTS = np.rint(FT_RANGE / FT_RESOLUTION).astype(np.int64)
# [est] F/T controller analog scaling: the calibrated range onto +-10 V.
WAGO_GAINS = FT_RANGE / 10.0  # N/V x3, N m/V x3


@dataclass(frozen=True)
class EncoderConfig:
    """quantize: round joint positions to the encoder resolution (False: ideal encoders, for tests)."""

    quantize: bool = True


@dataclass(frozen=True)
class FTSensorConfig:
    """F/T transducer model.

    bias: (6,) [N, N m] constant offset in S [est: a few N, 0.1 N m; the task
        schema's default]. noise_counts: Gaussian noise std in resolution steps.
    latency_samples: whole samples (control periods) between measurement and
        reading. wago: read through the WAGO 12-bit analog path instead of
        counts; wago_gains: (6,) N/V, N m/V of the F/T controller's outputs.
    """

    bias: tuple = (3.0, -2.0, 5.0, 0.1, -0.15, 0.05)
    noise_counts: float = 1.0
    latency_samples: int = 0
    wago: bool = False
    wago_gains: tuple = tuple(WAGO_GAINS)

    def __post_init__(self):
        b = np.asarray(self.bias, dtype=float)
        if b.shape != (6,) or not np.all(np.isfinite(b)):
            raise ConfigError(f"FTSensorConfig.bias = {self.bias!r} is invalid; valid: 6 finite numbers [N, N m]")
        object.__setattr__(self, "bias", tuple(float(v) for v in b))
        if not (isinstance(self.noise_counts, (int, float)) and np.isfinite(self.noise_counts) and self.noise_counts >= 0):
            raise ConfigError(f"FTSensorConfig.noise_counts = {self.noise_counts!r} is invalid; valid: a number >= 0 (counts)")
        lat = self.latency_samples
        if isinstance(lat, bool) or not isinstance(lat, (int, np.integer)) or not (0 <= lat <= 1000):
            raise ConfigError(f"FTSensorConfig.latency_samples = {self.latency_samples!r} is invalid; valid: an integer in [0, 1000]")
        g = np.asarray(self.wago_gains, dtype=float)
        if g.shape != (6,) or not np.all(np.isfinite(g)) or np.any(g <= 0):
            raise ConfigError(f"FTSensorConfig.wago_gains = {self.wago_gains!r} is invalid; valid: 6 numbers > 0 (N/V, N m/V)")
        object.__setattr__(self, "wago_gains", tuple(float(v) for v in g))


class Encoders:
    """Joint encoders of one arm: `read(q)` -> quantized positions [rad]."""

    def __init__(self, resolution, config: EncoderConfig = EncoderConfig()):
        self.resolution = np.array(resolution, dtype=float)
        if np.any(self.resolution <= 0):
            raise ConfigError(f"encoder resolution must be > 0 rad, got {self.resolution}")
        self.quantize = bool(config.quantize)
        self._inv = 1.0 / self.resolution

    def read(self, q) -> np.ndarray:
        """Quantized positions [rad], a new array (q may be a view into the simulator's state)."""
        q = np.asarray(q, dtype=float)
        if not self.quantize:
            return q.copy()
        out = np.multiply(q, self._inv)  # the one new array; rint and the scaling run in place on it
        np.rint(out, out=out)
        out *= self.resolution
        return out


@dataclass(frozen=True)
class FTSample:
    """One transducer reading: wrench [N, N m] in S, raw counts (or WAGO registers), status word."""

    wrench: np.ndarray
    raw: np.ndarray
    status: int


class FTSensor:
    """The SI-660-60 model: `sample(F_S_S_true)` once per sample period -> the delayed `FTSample`.

    Noise: one standard normal draw of 6 per sample, taken from blocks of
    `NOISE_BLOCK` samples drawn at once (NumPy fills an array from the same
    stream in the same order, so sample k gets exactly the values per-sample
    draws would give it; the generator itself runs up to a block ahead).
    """

    NOISE_BLOCK = 256

    def __init__(self, config: FTSensorConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.bias = np.array(config.bias)
        self.noise_std = config.noise_counts * FT_RESOLUTION  # N, N m
        self.gains = np.array(config.wago_gains)
        self._noisy = config.noise_counts > 0
        self._inv_res = 1.0 / FT_RESOLUTION
        self._range = FT_RANGE.tolist()
        self._w, self._c, self._n6 = np.empty(6), np.empty(6), np.empty(6)  # measure's working buffers
        self._buf: list[FTSample] = []
        self._n = config.latency_samples + 1
        self._k = 0

    @property
    def rng(self) -> np.random.Generator:
        return self._rng

    @rng.setter
    def rng(self, rng: np.random.Generator) -> None:
        """A new generator: the noise of the next sample is its first draw (the old block is dropped)."""
        if not isinstance(rng, np.random.Generator):
            raise ConfigError(f"FTSensor needs a numpy Generator, got {type(rng).__name__}")
        self._rng = rng
        self._block = np.empty((0, 6))
        self._bi = 0

    def noise_row(self) -> np.ndarray:
        """The next sample's 6 standard normal draws (a row of the current block)."""
        if self._bi == len(self._block):
            self._block = self._rng.standard_normal((self.NOISE_BLOCK, 6))
            self._bi = 0
        row = self._block[self._bi]
        self._bi += 1
        return row

    def measure(self, wrench) -> FTSample:
        """Bias, noise, saturation and quantization of one true wrench (no latency)."""
        w = np.asarray(wrench, dtype=float)
        if w.shape != (6,):
            raise ShapeError(f"F_S_S must have shape (6,), got {w.shape}")
        w = np.add(w, self.bias, out=self._w)  # working buffer; the returned arrays are new each call
        if self._noisy:
            n = self._n6
            np.multiply(self.noise_row(), self.noise_std, out=n)  # the one draw of 6 per sample
            w += n
        a, b, c, d, e, f = w.tolist()
        ra, rb, rc, rd, re, rf = self._range
        status = 0
        if abs(a) >= ra or abs(b) >= rb or abs(c) >= rc or abs(d) >= rd or abs(e) >= re or abs(f) >= rf:
            sat = np.abs(w) >= FT_RANGE
            w = np.minimum(np.maximum(w, -FT_RANGE), FT_RANGE)
            status = int(np.sum(np.left_shift(1, np.nonzero(sat)[0])))
        if self.config.wago:
            raw = np.asarray(volts_to_register(w / self.gains), dtype=np.int64)
            out = np.asarray(register_to_volts(raw), dtype=float) * self.gains
        else:
            counts = np.multiply(w, self._inv_res, out=self._c)
            np.rint(counts, out=counts)
            raw = counts.astype(np.int64)
            out = counts * FT_RESOLUTION  # = raw * FT_RESOLUTION: the counts are exact integers in float64
        out.setflags(write=False)
        raw.setflags(write=False)
        return FTSample(out, raw, status)

    def sample(self, wrench) -> FTSample:
        """Measure now; return the measurement latency_samples samples old (the oldest one until then)."""
        return self.delay(self.measure(wrench))

    def delay(self, s: FTSample) -> FTSample:
        """The latency line: store measurement `s`, return the one latency_samples samples old."""
        if len(self._buf) < self._n:
            self._buf.append(s)
            return self._buf[0]
        self._buf[self._k] = s
        self._k = (self._k + 1) % self._n
        return self._buf[self._k]

    def reset(self) -> None:
        self._buf.clear()
        self._k = 0
