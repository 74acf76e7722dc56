"""The force sensor: what the controllers and the policy see of the contact.

The true normal contact force f of every tick passes, in order, through

1. **bias and noise**: f + b + σ·w, w ~ N(0, 1) drawn from the env's generator (one draw per
   tick, only when σ > 0);
2. **a first-order low-pass filter** with cut-off f_c (Hz): y_k = y_{k−1} + a (x_k − y_{k−1}),
   a = 1 − exp(−2π f_c Δt), started at the first sample (no filter when f_c is None);
3. **sampling** at ``rate`` (Hz): the output is updated every round(1/(rate·Δt)) ticks and
   held in between (every tick when None);
4. **a delay** of ``delay`` ticks (transport; zeros before the first sample arrives).

The metrics and the reward never see the sensor: they use the true force. The same
filter/sampling/delay chain (without bias and noise) is applied to the observed contact
wrench when the env observes it. Defaults give today's sensor exactly: f + b + σw.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorConfig:
    """The sensor model's parameters (N, N, Hz or None, ticks, Hz or None)."""

    noise_std: float = 0.0
    bias: float = 0.0
    cutoff: float | None = None
    delay: int = 0
    rate: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0):
            raise ValueError(f"force_noise_std must be ≥ 0 (N), got {self.noise_std!r}")
        if not math.isfinite(self.bias):
            raise ValueError(f"force_bias must be finite (N), got {self.bias!r}")
        for name, value in (("sensor_cutoff", self.cutoff), ("sensor_rate", self.rate)):
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0 (Hz) or None, got {value!r}")
        if isinstance(self.delay, bool) or not isinstance(self.delay, int) or self.delay < 0:
            raise ValueError(f"sensor_delay must be an integer ≥ 0 (ticks), got {self.delay!r}")

    @property
    def shapes_signal(self) -> bool:
        """Whether the filter, the sampling or the delay changes the signal."""
        return self.cutoff is not None or self.delay > 0 or self.rate is not None


class SignalChain:
    """Low-pass filter, sample-and-hold and delay (steps 2–4) on a signal of any shape."""

    def __init__(self, config: SensorConfig, time_step: float) -> None:
        self._config = config
        cutoff = config.cutoff
        self._gain = 1.0 if cutoff is None else 1.0 - math.exp(-2.0 * math.pi * cutoff * time_step)
        rate = config.rate
        self._hold_ticks = 1 if rate is None else max(1, round(1.0 / (rate * time_step)))
        self.reset()

    def reset(self) -> None:
        """Forget the past (a new episode)."""
        self._filtered: np.ndarray | float | None = None
        self._held: np.ndarray | float | None = None
        self._ticks = 0
        self._line: deque[np.ndarray | float] = deque()

    def push(self, value: np.ndarray | float) -> np.ndarray | float:
        """The chain's output for this tick's input ``value``."""
        if self._filtered is None or self._gain == 1.0:
            self._filtered = value
        else:
            self._filtered = self._filtered + self._gain * (value - self._filtered)
        if self._held is None or self._ticks % self._hold_ticks == 0:
            self._held = self._filtered
        self._ticks += 1
        delay = self._config.delay
        if delay == 0:
            return self._held
        self._line.append(self._held)
        if len(self._line) > delay:
            return self._line.popleft()
        return 0.0 * np.asarray(self._held) if isinstance(self._held, np.ndarray) else 0.0


class ForceSensor:
    """The normal-force sensor (steps 1–4 of the module docstring)."""

    def __init__(self, config: SensorConfig, time_step: float) -> None:
        self.config = config
        self._chain = SignalChain(config, time_step) if config.shapes_signal else None

    def reset(self) -> None:
        """A new episode."""
        if self._chain is not None:
            self._chain.reset()

    def read(self, true_force: float, rng: np.random.Generator) -> float:
        """The reading of this tick for the true normal force ``true_force`` (N)."""
        f = true_force + self.config.bias
        if self.config.noise_std > 0.0:
            f += self.config.noise_std * float(rng.standard_normal())
        if self._chain is None:
            return f
        return float(self._chain.push(f))
