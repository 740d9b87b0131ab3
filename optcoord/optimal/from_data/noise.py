"""Measurement noise on a record's states: its level, and the smoothing that learning applies.

The noise model is white measurement noise on the recorded states, independent between state
columns (each its own standard deviation), with exact inputs: a sensor's error, not a
disturbance of the dynamics.

**Its level.** Given (``--state-noise SIGMA``), or estimated per column from the record: within
each episode the k-th differences of white noise have variance ``C(2k, k) sigma^2``, while
those of a smooth trajectory are ``O((h w)^k)`` for its frequencies ``w``; each order gives the
normalised median absolute deviation of its differences over ``sqrt(C(2k, k))`` (robust to the
few spikes of a real log), and the estimate is the smallest of orders 4, 6 and 8 (the
signal's share falls with the order, the noise's does not).  A column counts as noisy when its
estimate exceeds :data:`NOISE_FLOOR` times its standard deviation; below it the corrections are
smaller than the quadrature's error.

**The smoothing.** Every state column *and every input* goes through the same cubic
Savitzky-Golay filter (``scipy.signal.savgol_coeffs``), per episode, keeping only the
samples where the whole window fits (the half window at each end of an episode is dropped).
The same linear time-invariant filter on x and u keeps a trajectory a trajectory: for
``x' = A x + B u``, ``(h * x)' = A (h * x) + B (h * u)`` exactly, so for linear agents the
smoothed record satisfies the same integral equations and the filter adds no bias.  For
nonlinear agents its bias is that of the cubic fit over the window, ``O(window^4 x'''')``.
What the filter leaves of the noise has, at each sample, the variance
``sigma^2 sum_k h_k^2`` (``Smoother.variance_factor``) and, between samples ``d`` apart,
the autocorrelation ``sigma^2 sum_k h_k h_{k+d}`` (``Smoother.autocorrelation``): the
corrections of :mod:`optcoord.optimal.from_data.errors_in_variables` use both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import comb

import numpy as np
from numpy.typing import NDArray
from scipy.signal import convolve, savgol_coeffs

from optcoord.errors import SpecError
from optcoord.model.records import Record

__all__ = ["NOISE_FLOOR", "Smoother", "estimate_noise", "noisy_columns", "uniform_step"]

FloatArray = NDArray[np.float64]

NOISE_FLOOR = 1e-5
"""A column's estimated noise below this fraction of its standard deviation counts as none."""

ORDER = 3
"""Degree of the Savitzky-Golay fit."""

ORDERS = (4, 6, 8)
"""Orders of the differences the noise is estimated from."""


def estimate_noise(states: FloatArray, parts: list[slice]) -> FloatArray:
    """The standard deviation of white noise on each column of ``states`` (T, S), from the
    differences within the episodes ``parts`` (module docstring).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> t = np.linspace(0.0, 10.0, 5001)
    >>> y = np.sin(t)[:, None] + 0.01 * rng.standard_normal((t.size, 1))
    >>> round(float(estimate_noise(y, [slice(0, t.size)])[0]), 3)
    0.01
    """
    estimates = [np.full(states.shape[1], np.inf)]
    for order in ORDERS:
        differences = [
            np.diff(states[p], n=order, axis=0) for p in parts if p.stop - p.start > order
        ]
        if not differences:
            continue
        d = np.concatenate(differences)
        spread = 1.482602218505602 * np.median(np.abs(d - np.median(d, axis=0)), axis=0)
        estimates.append(spread / np.sqrt(comb(2 * order, order)))
    low = np.min(np.stack(estimates), axis=0)
    return np.asarray(np.where(np.isfinite(low), low, 0.0), dtype=np.float64)


def noisy_columns(sigma: FloatArray, states: FloatArray) -> bool:
    """Whether any column's noise ``sigma`` exceeds :data:`NOISE_FLOOR` of its spread."""
    spread = np.maximum(states.std(axis=0), 1e-300)
    return bool(np.any(sigma > NOISE_FLOOR * spread))


def uniform_step(record: Record) -> float:
    """The sampling step of ``record``, refused unless every episode is uniformly sampled (to
    1e-6 relative): a filter of samples is a filter in time only then.

    Raises
    ------
    SpecError
        On the record's ``t``, naming the episode and the steps found.
    """
    steps = np.concatenate([np.diff(record.t[p]) for p in record.episodes()])
    step = float(np.median(steps))
    for number, part in enumerate(record.episodes()):
        local = np.diff(record.t[part])
        if local.size and np.abs(local - step).max() > 1e-6 * step:
            raise SpecError(
                record.source,
                "t",
                f"episode {number + 1} is not uniformly sampled (steps "
                f"{local.min():g}..{local.max():g} s): learning from a noisy record smooths it, "
                "which needs one step; resample it (a robot log's mapping sets dt)",
            )
    return step


@dataclass(frozen=True)
class Smoother:
    """The cubic Savitzky-Golay filter of ``window`` samples (odd), applied as in the module
    docstring.

    Attributes
    ----------
    window : int
    coefficients : (window,) ndarray
        The filter's weights (symmetric).
    variance_factor : float
        ``sum_k h_k^2``: the noise variance left at a sample, per unit of ``sigma^2``.
    autocorrelation : (2 window - 1,) ndarray
        ``sum_k h_k h_{k+d}`` for ``d = -(window - 1) .. window - 1``.
    """

    window: int
    coefficients: FloatArray = field(init=False, repr=False)
    variance_factor: float = field(init=False)
    autocorrelation: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.window < ORDER + 2 or self.window % 2 == 0:
            raise ValueError(f"window: expected an odd number >= {ORDER + 2}, got {self.window}")
        h = np.asarray(savgol_coeffs(self.window, ORDER), dtype=np.float64)
        object.__setattr__(self, "coefficients", h)
        object.__setattr__(self, "variance_factor", float(h @ h))
        object.__setattr__(self, "autocorrelation", np.correlate(h, h, mode="full"))

    def fits(self, record: Record, samples: int) -> bool:
        """Whether every episode keeps at least ``samples`` samples after smoothing."""
        return all(p.stop - p.start - self.window + 1 >= samples for p in record.episodes())

    def apply(self, record: Record) -> Record:
        """The smoothed record: states, inputs and a moving leader's states filtered alike,
        times and episodes trimmed by half a window at each episode's ends."""
        half = self.window // 2
        kernel = self.coefficients[::-1]

        def filtered(values: FloatArray) -> FloatArray:
            flat = values.reshape(values.shape[0], -1)
            out = [
                convolve(flat[p], kernel[:, None], mode="valid", method="auto")
                for p in record.episodes()
            ]
            return np.concatenate(out).reshape(-1, *values.shape[1:])

        keep = np.concatenate([np.arange(p.start + half, p.stop - half) for p in record.episodes()])
        return Record.from_arrays(
            record.t[keep],
            filtered(record.x),
            filtered(record.u),
            record.episode[keep],
            None if record.leader is None else filtered(record.leader),
            source=record.source,
        )
