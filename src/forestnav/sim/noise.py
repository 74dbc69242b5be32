"""Noise sources for the sensor models, all driven by a passed-in numpy Generator.

Draws are made in blocks: one call into numpy per few thousand samples keeps the
simulator fast without changing the statistics.
"""

from __future__ import annotations

import math

import numpy as np

_BLOCK = 4096


class Gaussian:
    """Standard normal samples from a block buffer."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._buf: list[float] = []
        self._i = 0

    def __call__(self) -> float:
        if self._i >= len(self._buf):
            self._buf = self._rng.standard_normal(_BLOCK).tolist()
            self._i = 0
        v = self._buf[self._i]
        self._i += 1
        return v


class GaussianRows:
    """Rows of `width` independent standard normals, drawn a block at a time."""

    def __init__(self, rng: np.random.Generator, width: int) -> None:
        self._rng = rng
        self.width = width
        self._rows: list[list[float]] = []
        self._i = 0

    def __call__(self) -> list[float]:
        if self._i >= len(self._rows):
            self._rows = self._rng.standard_normal((_BLOCK // 4, self.width)).tolist()
            self._i = 0
        row = self._rows[self._i]
        self._i += 1
        return row


class GaussMarkov:
    """First-order Gauss-Markov (discrete Ornstein-Uhlenbeck) process with stationary sigma and time constant."""

    def __init__(self, gauss: Gaussian, sigma: float, tau_s: float, initial: float | None = None) -> None:
        self._g = gauss
        self.sigma = sigma
        self.tau_s = tau_s
        self.value = sigma * gauss() if initial is None else initial
        self._dt = -1.0
        self._phi = 0.0
        self._scale = 0.0

    def step(self, dt_s: float) -> float:
        if dt_s != self._dt:  # the coefficients depend only on the (fixed) sample period
            self._dt = dt_s
            self._phi = math.exp(-dt_s / self.tau_s)
            self._scale = self.sigma * math.sqrt(1.0 - self._phi * self._phi)
        self.value = self._phi * self.value + self._scale * self._g()
        return self.value


class PinkNoise:
    """Approximate 1/f noise on `axes` independent axes: per axis, a sum of Gauss-Markov
    processes with octave-spaced time constants and equal variance.

    Equal variance per octave gives a 1/f power spectrum between 1/(2*pi*tau_max) and
    1/(2*pi*tau_min) (Keshner 1982's superposition of relaxation processes).
    """

    def __init__(
        self, rng: np.random.Generator, sigma: float, axes: int = 3, tau_min_s: float = 0.1, octaves: int = 8
    ) -> None:
        self._rng = rng
        self._tau = tau_min_s * 2.0 ** np.arange(octaves)
        self._per = sigma / math.sqrt(octaves)
        self._state = self._per * rng.standard_normal((axes, octaves))
        self._dt = -1.0
        self._phi = np.zeros(octaves)
        self._scale = np.zeros(octaves)
        self._noise = np.zeros((0, axes, octaves))
        self._states = np.zeros((0, axes, octaves))
        self._out: list[list[float]] = []
        self._i = 0

    def _run_block(self, start: int) -> None:
        """Advance the processes over noise rows start.. of the block and keep each row's per-axis sums."""
        state = self._state if start == 0 else self._states[start - 1]
        phi, scale, noise, states = self._phi, self._scale, self._noise, self._states
        for k in range(start, len(noise)):
            state = phi * state + scale * noise[k]
            states[k] = state
        self._out[start:] = states[start:].sum(axis=2).tolist()

    def step(self, dt_s: float) -> list[float]:
        if self._i >= len(self._noise):  # a new block: one draw, one pass, then plain list reads
            if len(self._states):
                self._state = self._states[-1].copy()
            self._noise = self._rng.standard_normal((256, *self._state.shape))
            self._states = np.empty_like(self._noise)
            self._out = []
            self._i = 0
            self._dt = -1.0
        if dt_s != self._dt:  # (re)compute the rest of the block with this period's coefficients
            self._dt = dt_s
            self._phi = np.exp(-dt_s / self._tau)
            self._scale = self._per * np.sqrt(1.0 - self._phi**2)
            self._run_block(self._i)
        out = self._out[self._i]
        self._i += 1
        return out
