"""The time-domain cross-check of a run's linear verdict: the growth rate of the simulated
residual-mode energy, and the rate below which the run cannot tell growth from its wiggle.

The energy R_r(t) beats at the modes' frequencies and, on plants whose field the design modes
do not span exactly, carries a wiggle of tens of percent; early on it also holds the decaying
forced response to the controlled modes. Its envelope (the maximum over each period of mode 1)
is fitted by log R_r = a + 2 g t from a tenth of the run on, up to where R_r falls to round-off
(ENERGY_FLOOR of its peak); g is an amplitude rate [1/s], comparable with a spectral abscissa.
The run resolves a rate only to ``resolution``: the difference of the rates fitted on the
window's two halves (how far the envelope is from one exponential: close poles beating, modes
decaying at other rates) plus the peak-to-peak misfit of log R_r over twice the span (its
wiggle), and never below ROUND_OFF / span. A longer run resolves smaller rates.

The check is one-sided. No component of a linear loop's response grows faster than its spectral
abscissa sigma, so g > sigma + resolution contradicts the linear verdict (a linearisation that
hides growth). A g below sigma does not: over a finite window the envelope follows whichever
closed-loop modes dominate R_r, and the controlled modes' quasi-static share of it decays at
their rates (-0.4 to -9 1/s here) long before a residual mode growing at +0.004 1/s shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ENERGY_FLOOR = 1e-12  # of the peak: below, the projected energy is round-off (seen near 1e-15)
SKIP = 0.1  # fraction of the run left out at its start (the initial condition's transient)
MIN_POINTS = 4  # envelope points per half-window a fit needs
ROUND_OFF = 1e-9  # relative precision of a projected energy (its log's noise floor)


@dataclass(frozen=True)
class Growth:
    rate: float  # fitted amplitude growth rate [1/s] (NaN: too short a run)
    resolution: float  # smallest |rate - abscissa| the run can tell [1/s] (inf: too short a run)
    span: tuple[float, float]  # fitted time window [s]

    def excess(self, abscissa: float) -> float:
        """How far the simulated growth exceeds the linear verdict, in resolutions (0: it does not)."""
        return max(0.0, (self.rate - abscissa) / self.resolution) if math.isfinite(self.rate) else math.nan

    def disagrees(self, abscissa: float | None) -> bool:
        """The simulation grows faster than the linear verdict allows, beyond what the run resolves."""
        return abscissa is not None and self.excess(abscissa) > 1


def growth_text(rate: float | None, resolution: float | None) -> str:
    """A fitted rate as reports print it: with what the run resolves, since a rate below its
    resolution says nothing (a summary's None: the run resolves none)."""
    return "unresolved" if rate is None else f"{rate:+.3g} +- {resolution:.2g}"


def envelope_growth(time: np.ndarray, energy: np.ndarray, period: float) -> Growth:
    """Fit the envelope growth of ``energy`` (sampled at ``time``) with envelope blocks of ``period`` s."""
    time, energy = np.asarray(time, float), np.asarray(energy, float)
    dt = time[1] - time[0] if len(time) > 1 else period
    width = max(1, round(period / dt))
    start = int(SKIP * len(time))
    blocks = (len(time) - start) // width
    if blocks < MIN_POINTS:
        return Growth(math.nan, math.inf, (float(time[0]), float(time[-1])))
    chunks = energy[start : start + blocks * width].reshape(blocks, width)
    at = time[start : start + blocks * width].reshape(blocks, width)
    peak = chunks.argmax(1)
    t, e = at[np.arange(blocks), peak], chunks[np.arange(blocks), peak]
    above = e > ENERGY_FLOOR * energy.max()
    last = len(above) if above.all() else int(np.argmin(above))  # up to the first block at round-off
    t, e = t[:last], e[:last]
    if len(t) < 2 * MIN_POINTS or not np.all(e > 0):
        return Growth(math.nan, math.inf, (float(time[0]), float(time[-1])))
    log_e, half = np.log(e), len(t) // 2
    slope, offset = np.polyfit(t, log_e, 1)
    first, second = (np.polyfit(t[part], log_e[part], 1)[0] for part in (slice(None, half), slice(half, None)))
    span = float(t[-1] - t[0])
    misfit = np.ptp(log_e - (slope * t + offset)) / (2 * span)
    return Growth(float(slope / 2), float(max(abs(first - second) / 2 + misfit, ROUND_OFF / span)), (float(t[0]), float(t[-1])))
