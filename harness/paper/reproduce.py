"""`python -m harness paper`: the paper's own simulation (section 4), Figures 4-12 and a summary.

Plant: the 6-mode modal model of the 12-element beam at eta = 3 (ModalPlant), so modes 5 and 6
are residual modes with control and observation spillover, stepped by exact ZOH at the control
period. Initial condition: the static deflection under a 10 N tip load, released at t = 0 (the
figures show a free decay from a deflected tip, as the paper's do), observer started at zero.
Controllers: the DigitalController of each scheme, one measurement in and one force out per period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plants.paper_data import PAPER_DAMPING


@dataclass
class Trace:
    """One closed-loop run: samples k = 0..n at t_k; force[k] is held over [t_k, t_k+1]."""

    time: np.ndarray
    tip: np.ndarray
    force: np.ndarray
    state: np.ndarray  # plant modal state [velocities; displacements] of the 6 rotating modes
    model: object  # the ModalModel whose co-ordinates ``state`` is in
    error: np.ndarray  # observer error (eq. 35): true controlled state in the design's co-ordinates - estimate
    error_omega: np.ndarray  # the design's controlled-mode frequencies (to weight ``error``)

    def rms_ratio(self) -> float:
        """Tip RMS over the last tenth of the run over that of the first tenth."""
        tenth = max(1, len(self.tip) // 10)
        return float(np.sqrt(np.mean(self.tip[-tenth:] ** 2) / np.mean(self.tip[:tenth] ** 2)))



def simulate(design, damping: float, duration: float, period: float) -> Trace:
    """Run ``design``'s DigitalController against the 6-mode plant from the tip-load deflection,
    through the harness's runner (the same loop, projection and observer error as every plant)."""
    from harness.closed_loop.runner import energy_basis, run_closed_loop
    from harness.model.scenario import Scenario

    scenario = Scenario(plant="modal", scheme=design.scheme, damping=damping, duration=duration, control_period=period)
    basis = energy_basis(scenario)
    r = run_closed_loop(scenario, design=design, energy_design=basis)
    return Trace(r.time, r.tip, r.force[:, 0], r.modal_state, basis.model, r.observer_error,
                 design.model.omega[: design.controlled])



def designs() -> dict:
    from controllers.design import PAPER_INPUT_WEIGHT, design_controller

    return {
        "scheme 1": design_controller("rotating"),
        "scheme 2": design_controller("nonrotating"),
        "Table 2": design_controller("published"),
        "scheme 1, U = 1/2": design_controller("rotating", input_weight=PAPER_INPUT_WEIGHT),
        "off": design_controller("off"),
    }



# run name -> (design name, plant damping)
RUNS = {
    "open, undamped": ("off", 0.0),
    "open, 2%": ("off", PAPER_DAMPING),
    "scheme 1, 2%": ("scheme 1", PAPER_DAMPING),
    "scheme 1, undamped": ("scheme 1", 0.0),
    "scheme 2, 2%": ("scheme 2", PAPER_DAMPING),
    "Table 2, 2%": ("Table 2", PAPER_DAMPING),
    "scheme 1 U=1/2, 2%": ("scheme 1, U = 1/2", PAPER_DAMPING),
}



def run_all(found: dict, duration: float, period: float) -> dict:
    return {name: simulate(found[design], zeta, duration, period) for name, (design, zeta) in RUNS.items()}



def energies(trace: Trace, controlled: int) -> tuple[np.ndarray, np.ndarray]:
    """R_s, R_r (eqs. 44-45), each divided by its value at t = 0: for an undamped free mode the
    energy term is constant, so this is the paper's ratio to the undamped mode's energy."""
    from controllers.analysis import energy_parameters

    R_s, R_r = energy_parameters(trace.model, trace.state, controlled)
    return R_s / R_s[0], R_r / R_r[0]



def observer_error(trace: Trace, controlled: int) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 35 in the design's own modal co-ordinates: mode-1 displacement error and the energy
    norm sqrt(sum (omega^2 e_u^2 + e_v^2) / omega^2) of the whole error."""
    error, omega = trace.error, trace.error_omega
    norm = np.sqrt(np.sum(error[:, controlled:] ** 2 + error[:, :controlled] ** 2 / omega**2, axis=1))
    return error[:, controlled], norm



# label -> (scheme, input weight or None for the default)
POLE_CASES = {
    "scheme 1": ("rotating", None),
    "scheme 1, U = 1/2": ("rotating", 0.5),
    "scheme 2": ("nonrotating", None),
    "scheme 2, U = 1/2": ("nonrotating", 0.5),
    "Table 2": ("published", None),
}



def pole_reports(period: float) -> dict:
    """gains_report of every case at 0 and 2% plant damping: {(label, damping): report}."""
    from harness.paper.gains import gains_report
    from plants.beam import Beam, spin_from

    beam = Beam()
    spin = spin_from(beam)
    return {
        (label, zeta): gains_report(
            scheme, beam=beam, spin=spin, damping=zeta, control_period=period, input_weight=weight
        )
        for label, (scheme, weight) in POLE_CASES.items()
        for zeta in (0.0, PAPER_DAMPING)
    }
