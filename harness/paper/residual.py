"""The paper's residual-mode claim with numbers: without material damping, scheme 1 destabilises a
residual mode of the 6-mode plant (section 4, Fig. 9).

On the undamped 6-mode modal plant of a study's beam (the paper's by default; exact ZOH, at the
study's final spin): the growth rate of mode 6 in the continuous design loop (eq. 34) and in the
sampled loop of the DigitalController at the study's control period, twice it, a half and a
quarter of it, how it scales with the period (mode 6 sees the sample-and-hold lag omega_6 T / 2
plus the observer's one-step prediction), and the smallest damping ratio of mode 6 alone that
makes each loop stable.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace

import numpy as np
from scipy import linalg
from scipy.optimize import brentq

from controllers.analysis import continuous_closed_loop, discrete_closed_loop, sampled_abscissa
from controllers.runtime import DigitalController
from plants.paper_data import PAPER_MODES

PERIOD_FACTORS = (2.0, 1.0, 0.5, 0.25)  # of the study's control period (the default's: 10, 20, 40 and 80 kHz)
ZETA6_SEARCHED = 0.05  # the stabilising mode-6 ratio is looked for below this (nan beyond)
SCHEME = "rotating"
RESIDUAL_MODE = PAPER_MODES  # the last of the paper's six


def _with_mode_damping(model, zeta: float) -> SimpleNamespace:
    """The modal plant with damping ratio zeta on mode 6 only (its velocity row: -2 zeta omega_6)."""
    A = model.A.copy()
    k = RESIDUAL_MODE - 1
    A[k, k] -= 2 * zeta * model.omega[k]
    return SimpleNamespace(A=A, B=model.B, C=model.C)


def _continuous(model, design) -> float:
    return float(np.max(linalg.eigvals(continuous_closed_loop(model, design)).real))


def _sampled(model, controller: DigitalController) -> float:
    return sampled_abscissa(linalg.eigvals(discrete_closed_loop(model, controller)), controller.control_period)


def _unstable_hz(model, controller: DigitalController) -> list[float]:
    """Frequencies [Hz] of the sampled loop's growing poles (one of each pair)."""
    s = np.log(linalg.eigvals(discrete_closed_loop(model, controller)).astype(complex)) / controller.control_period
    return sorted(float(abs(x.imag) / (2 * np.pi)) for x in s if x.real > 0 and x.imag >= 0)


def _stabilising(abscissa) -> float:
    """Smallest mode-6 damping ratio with abscissa(zeta) <= 0 (the abscissa falls with it)."""
    if abscissa(0.0) <= 0:
        return 0.0
    if abscissa(ZETA6_SEARCHED) > 0:
        return float("nan")
    return float(brentq(abscissa, 0.0, ZETA6_SEARCHED, xtol=1e-12))


@functools.cache
def residual_claim(scenario=None) -> dict:
    """The claim on ``scenario``'s beam, layout, design and control period (a Scenario; None: the paper's)."""
    from dataclasses import replace

    from harness.closed_loop.runner import design_for
    from harness.model.scenario import Scenario
    from plants.fe_plant import ModalPlant

    scenario = replace(Scenario() if scenario is None else scenario, damping=0.0, spin_up=0.0, spin_profile=Scenario.spin_profile)
    spec = scenario.plant_spec()
    model = ModalPlant(replace(spec, beam=scenario.design_beam())).model
    design = design_for(scenario, SCHEME)
    default_period = scenario.control_period
    periods = tuple(default_period * f for f in PERIOD_FACTORS)
    omega_6 = float(model.omega[RESIDUAL_MODE - 1])
    sampled = {}
    for period in periods:
        controller = DigitalController(design, control_period=period)
        sampled[period] = {
            "abscissa": _sampled(model, controller),
            "mode6_phase_per_period_rad": omega_6 * period,
            "stabilising_zeta6": _stabilising(lambda z, c=controller: _sampled(_with_mode_damping(model, z), c)),
        }
    unstable = _unstable_hz(model, DigitalController(design, control_period=default_period))
    continuous = _continuous(model, design)
    excess = np.array([sampled[p]["abscissa"] - continuous for p in periods])
    exponent = float(np.polyfit(np.log(periods), np.log(excess), 1)[0]) if np.all(excess > 0) else float("nan")
    return {
        "scheme": SCHEME,
        "plant": "modal, 6 modes, undamped",
        "mode6_hz": omega_6 / (2 * np.pi),
        "unstable_hz": unstable,  # the sampled loop's growing poles at the study's period
        "continuous_abscissa": continuous,
        "continuous_stabilising_zeta6": _stabilising(lambda z: _continuous(_with_mode_damping(model, z), design)),
        "sampled": [{"control_period": p, "rate_hz": 1 / p} | v for p, v in sampled.items()],
        "control_period": default_period,
        "sampled_default": sampled[default_period]["abscissa"],
        "stabilising_zeta6": sampled[default_period]["stabilising_zeta6"],
        "excess_growth_exponent": exponent,  # (sampled - continuous) ~ T^exponent
    }


def claim_lines(claim: dict) -> list[str]:
    """The claim as markdown (the validate report and the paper summary)."""
    def zeta(value: float) -> str:
        return f"{value:.2e}" if np.isfinite(value) else f"none below {ZETA6_SEARCHED:g}"

    rows = [f"| {1 / r['control_period'] / 1e3:g} kHz | {r['abscissa']:+.3e} | {r['mode6_phase_per_period_rad']:.3f} | "
            f"{zeta(r['stabilising_zeta6'])} |" for r in claim["sampled"]]
    default = 1 / claim["control_period"] / 1e3
    table = ["| control rate | mode-6 growth [1/s] | omega_6 T [rad] | stabilising zeta_6 |", "|---:|---:|---:|---:|", *rows, ""]
    if claim["continuous_abscissa"] <= 0 or claim["sampled_default"] <= 0:  # the claim is the paper's beam's, not every beam's
        return ["## The residual-mode claim, with numbers", "",
                f"Scheme 1 on the study's undamped plant ({claim['plant']}): the paper's claim does not hold on this "
                f"beam. The continuous design loop's spectral abscissa is {claim['continuous_abscissa']:+.2e} 1/s, the "
                f"{default:g} kHz sampled loop's {claim['sampled_default']:+.2e} 1/s (mode 6 at {claim['mode6_hz']:.0f} Hz).",
                "", *table]
    scaling = (f"The excess over the continuous rate scales as T^{claim['excess_growth_exponent']:.2f} with the control "
               "period T. " if np.isfinite(claim["excess_growth_exponent"]) else
               "The sampled loop does not grow faster than the continuous one at every period, so the excess has no "
               "power law in T here. ")
    only = (f"mode 6 ({claim['mode6_hz']:.0f} Hz) is the only unstable pole" if len(claim["unstable_hz"]) == 1 else
            f"mode 6 is at {claim['mode6_hz']:.0f} Hz; the sampled loop's unstable poles are at "
            f"{', '.join(f'{f:.0f}' for f in claim['unstable_hz'])} Hz")
    stabilising = (f"The smallest damping ratio of mode 6 alone that makes the {default:g} kHz loop stable is "
                   f"{claim['stabilising_zeta6']:.2e} ({zeta(claim['continuous_stabilising_zeta6'])} for the continuous "
                   "loop): far below the paper's 2 %, so any material damping removes the instability, and an "
                   "integrator's numerical damping can too." if np.isfinite(claim["stabilising_zeta6"]) else
                   f"No damping ratio of mode 6 alone below {ZETA6_SEARCHED:g} makes the {default:g} kHz loop stable: "
                   "another pole grows too.")
    ratio = claim["sampled_default"] / claim["continuous_abscissa"]
    lag = ("the sampled loop's phase lag at mode 6 dominates the growth" if ratio > 1 else
           "the sampling does not add to the growth here")
    return [
        "## The residual-mode claim, with numbers",
        "",
        f"Scheme 1 on the study's undamped plant ({claim['plant']}): {only}. In the continuous design loop the "
        f"abscissa is {claim['continuous_abscissa']:+.2e} 1/s; sampled at {default:g} kHz it is "
        f"{claim['sampled_default']:+.2e} 1/s, {ratio:.2g} times the continuous rate: {lag}. "
        f"{scaling}{stabilising}",
        "",
        *table,
    ]
