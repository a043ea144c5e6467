"""`gains`' numbers: a scheme's G_e and G_c, its observer and regulator poles, and the loops it closes
around the paper's 6-mode plant (continuous and sampled), with the design in words."""

from __future__ import annotations

from controllers.analysis import continuous_poles, discrete_poles, equivalent_s, max_real, pairs, residual_poles
from controllers.design import design_controller
from controllers.runtime import DigitalController
from harness.output.designs import design_notes
from plants.beam import DESIGN_ELEMENTS, Beam, Spin
from plants.protocol import DEFAULT_CONTROL_PERIOD, PlantSpec


def gains_report(
    scheme: str,
    *,
    beam: Beam,
    spin: Spin,
    damping: float,
    elements: int = DESIGN_ELEMENTS,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    **design_options,
) -> dict:
    """Design ``scheme`` and close the loop around the 6-mode plant with modal damping ``damping``:
    the gains, the poles of the observer, the regulator and both closed loops, and the design in words."""
    from plants.fe_plant import ModalPlant

    design = design_controller(
        scheme, beam=beam, spin=spin, elements=elements, control_period=control_period, **design_options
    )
    plant = ModalPlant(
        PlantSpec(beam=beam, spin=spin, control_period=control_period, damping_ratio=damping), elements=elements
    )
    poles = continuous_poles(plant.model, design)
    sampled = equivalent_s(
        discrete_poles(plant.model, DigitalController(design, control_period=control_period)), control_period
    )
    scale = beam.frequency_scale
    return {
        "scheme": scheme,
        "eta": spin.omega / scale,
        "damping": damping,
        "input_weight": design.input_weight,
        "observer_gain": design.observer_gain.ravel().tolist(),
        "controller_gain": design.controller_gain.ravel().tolist(),
        "observer_poles": pairs(design.observer_poles),
        "regulator_poles": pairs(design.regulator_poles),
        "added_damping": design.added_damping.tolist(),
        "closed_loop_poles": pairs(poles),
        "max_real_closed_loop": max_real(poles),
        "residual_poles": pairs(residual_poles(plant.model, design.controlled, poles)),
        "control_period": control_period,
        "max_real_sampled_loop": max_real(sampled),
        "residual_poles_sampled": pairs(residual_poles(plant.model, design.controlled, sampled)),
        "notes": design_notes(design),
    }
