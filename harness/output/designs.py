"""A design in words: what it was made from and what it does, for the `gains` report."""

from __future__ import annotations

import numpy as np

from controllers.schemes import SCHEME_TABLE

WEAK_DESIGN = 1e-3  # added damping ratio of mode 1 below which a designed scheme is called weak


def design_notes(design) -> list[str]:
    """The lines `gains` prints under a controllers.design.Design: its model, the sampled loop's
    aliasing, where its gains come from (LQR and observer, Table 2, none) and the damping they add."""
    model, settings = design.model, design.settings
    fe, period = model.fe, settings["control_period"]
    notes = [
        f"design model: {model.modes} modes of the {fe.elements}-element beam at Omega = {fe.omega:.4g} rad/s "
        f"(eta = {fe.omega / fe.beam.frequency_scale:.4g}), modal damping {settings['design_damping']:g}; "
        f"controlled modes 1..{design.controlled}"
    ]
    if np.pi / period <= model.omega[-1]:
        notes.append(f"plant modes above Nyquist ({np.pi / period / (2 * np.pi):.0f} Hz) alias in the sampled loop")
    if SCHEME_TABLE[design.scheme].gains == "published":
        notes.append("gains: Table 2 scheme 1 as printed (mass-normalised modes signed positive near the root, SI units)")
        if not settings["paper_setup"]:
            notes.append("Table 2 belongs to the default beam, layout and mesh at eta = 3; used here as printed")
    elif not SCHEME_TABLE[design.scheme].controlled:
        notes.append("no control: zero gains")
    else:
        chosen = " (the default: scheme 1 then damps mode 1 at least as much as Table 2)" if settings["input_weight_default"] else ""
        energy = "M_modal" if settings["weighting"] == "kinetic" else "Lambda"
        notes.append(f"LQR ({settings['lqr_method']}): E = 1/2 diag(I, {energy}) ({settings['weighting']} energy), "
                     f"U = {design.input_weight:g}{chosen}")
        if settings["observer"] == "placement":
            notes.append(f"observer (eq. 34): pole placement, each open-loop pole shifted {-settings['observer_abscissa']:g} 1/s left")
        else:
            notes.append(f"observer (eq. 34): steady-state Kalman filter, modal-force noise {settings['process_noise']:g}, "
                         f"sensor noise {settings['sensor_noise']:g}")
    notes.append("added damping ratio per controlled mode: " + ", ".join(f"{z:.4g}" for z in design.added_damping))
    if design.input_weight is not None and design.added_damping[0] < WEAK_DESIGN:
        notes.append(f"weak design: mode 1 gains less than {WEAK_DESIGN:g} of damping ratio (the literal U = 1/2 in SI does this)")
    return notes
