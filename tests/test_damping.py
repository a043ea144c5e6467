"""Damping laws (plants.damping) against the analytic zeta(omega), on every plant, and the
agreement check that catches a plant with another law."""

import numpy as np
import pytest

from plants.beam import Beam, InputError, Spin
from plants.damping import DAMPING_MODELS, damping_matrix, law_ratios, modal_ratios, proportional_factor
from plants.fe_model import assemble
from plants.protocol import PlantSpec
from plants.registry import plant_modes

BEAM = Beam()
ZETA = 0.02


@pytest.mark.parametrize("model", DAMPING_MODELS)
def test_laws_give_the_analytic_ratios_on_a_beam_at_rest(model):
    """At rest the stiffness is all material: modal zeta, Kelvin-Voigt zeta omega / omega_1 and
    mass-proportional zeta omega_1 / omega, in every planar mode (axial ones included)."""
    fe = assemble(BEAM, 0.0, 12)
    D = damping_matrix(model, ZETA, fe.M, fe.K, fe.K_elastic)
    omega = np.sqrt(np.linalg.eigvals(np.linalg.solve(fe.M, fe.K)).real)
    omega.sort()
    np.testing.assert_allclose(modal_ratios(fe.M, fe.K, D), law_ratios(model, ZETA, omega), rtol=1e-8)


def test_proportional_factors_are_the_classical_ones():
    fe = assemble(BEAM, 0.0, 12)
    omega_1 = np.sqrt(np.min(np.linalg.eigvals(np.linalg.solve(fe.M, fe.K)).real))
    assert proportional_factor("mass", ZETA, fe.M, fe.K) == pytest.approx(2 * ZETA * omega_1, rel=1e-9)
    assert proportional_factor("kelvin-voigt", ZETA, fe.M, fe.K, fe.K_elastic) == pytest.approx(2 * ZETA / omega_1, rel=1e-9)


def test_kelvin_voigt_at_spin_damps_the_strain_not_the_centrifugal_stiffness():
    """At eta = 3 mode 1 gets zeta exactly (its calibration). The centrifugal share of the
    stiffness is undamped, and it is largest in mode 1, so beta is above 2 zeta / omega_1 and the
    higher modes, stiffened mostly by strain, get more than zeta omega / omega_1."""
    fe = assemble(BEAM, 3 * BEAM.frequency_scale, 12)
    D = damping_matrix("kelvin-voigt", ZETA, fe.M, fe.K, fe.K_elastic)
    zeta = modal_ratios(fe.M, fe.K, D)
    omega = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(fe.M, fe.K)).real))
    assert zeta[0] == pytest.approx(ZETA, rel=1e-9)
    assert np.all(zeta[1:8] > law_ratios("kelvin-voigt", ZETA, omega)[1:8])


# Each plant's own measurement (complex eigenvalues of its linearisation) against zeta(omega) at
# rest: the plant's frequencies, the analytic law. Tolerance: modal ratio against complex
# eigenvalue for proportional damping is exact; 1e-6 covers round-off of Exudyn's finite differences.
@pytest.mark.parametrize("plant", ["fe", "exudyn", "mujoco"])
@pytest.mark.parametrize("model", DAMPING_MODELS)
def test_each_plant_measures_the_law_in_its_own_physics(plant, model):
    spec = PlantSpec(spin=Spin(0.0), damping_ratio=ZETA, damping_model=model)
    table = plant_modes(plant, spec, 6)
    expected = law_ratios(model, ZETA, np.array(table["omega_rad_s"]))
    oscillating = expected < 0.9  # Kelvin-Voigt overdamps modes 5-6 (reported as 1.0)
    np.testing.assert_allclose(np.array(table["zeta"])[oscillating], expected[oscillating], rtol=1e-6)
    assert np.all(np.array(table["zeta"])[~oscillating] == 1.0)


@pytest.mark.parametrize("plant", ["exudyn", "mujoco"])
def test_modal_law_at_spin_is_within_the_issue_bound_on_every_plant(plant):
    """`modes --damping-model modal` at 2 %: modes 1-6 within 10 % of 0.02 (measured within 0.1 %)."""
    zeta = np.array(plant_modes(plant, PlantSpec(damping_ratio=ZETA, damping_model="modal"), 6)["zeta"])
    np.testing.assert_allclose(zeta, ZETA, rtol=1e-3)


def test_zeta_check_catches_a_plant_with_another_damping_law():
    """Every verdict can fail: the per-mode zeta check fails on modes 2-6 when the independent
    plant damps by Kelvin-Voigt while FE damps modally, and passes when both use the same law."""
    from harness.validation.agreement import agreement

    def tables(plant, model):
        return {d: plant_modes(plant, PlantSpec(damping_ratio=d, damping_model=model), 6) for d in (0.0, ZETA)}

    fe = tables("fe", "modal")
    for model, failing in (("modal", set()), ("kelvin-voigt", {2, 3, 4, 5, 6})):
        checks = agreement({}, {"fe": fe, "mujoco": tables("mujoco", model)}, {})
        zeta = {int(c.name.split()[0].split("_")[1]): c.passed for c in checks if c.name.startswith("zeta_")}
        assert {k for k, ok in zeta.items() if not ok} == failing, model


def test_bad_law_and_ratio_are_refused():
    fe = assemble(BEAM, 0.0, 4)
    with pytest.raises(InputError, match="damping model must be one of modal, kelvin-voigt, mass"):
        damping_matrix("rayleigh", ZETA, fe.M, fe.K)
    with pytest.raises(InputError, match="damping ratio must be in"):
        damping_matrix("modal", -0.1, fe.M, fe.K)
    with pytest.raises(InputError, match="damping model"):
        PlantSpec(damping_model="viscous")


@pytest.mark.parametrize("law_name", ["modal", "mass"])
def test_strain_rate_damping_is_the_law_in_the_linearisation_and_zero_for_any_rigid_motion(law_name):
    """plants/damping_strain.py on Exudyn's cable: G0^T C G0 = D on the free co-ordinates, no force
    for a rigid rotation plus translation of a deformed beam (in any frame), and the force is
    -G^T C G q' (its velocity Jacobian)."""
    from plants.damping_strain import StrainRateDamping
    from plants.exudyn import analysis, model

    beam, elements = Beam(length=0.6, hub_radius=0.15), 6
    omega = 4 * beam.frequency_scale
    _, D = analysis._law(beam, omega, elements, law_name, 0.02)
    steady = model._static_state(beam, omega, elements, 0.0)
    law = StrainRateDamping(D, steady, elements, beam.length, model.CLAMP)
    free = analysis._free(elements)
    G0 = law.strain_operator(steady)[:, free]
    assert np.allclose(G0.T @ law.C @ G0, D[np.ix_(free, free)], rtol=0, atol=1e-12 * np.abs(D).max())
    rng = np.random.default_rng(1)
    q = steady + 0.1 * rng.standard_normal(steady.size)  # a large deformation
    rigid = 7.0 * model._skew(q.size) @ q + np.tile([0.4, -0.3, 0.0, 0.0], elements + 1)
    scale = np.abs(law.force(q, rng.standard_normal(q.size))).max()
    assert np.abs(law.force(q, rigid)).max() < 1e-12 * scale
    rate = rng.standard_normal(q.size)
    assert np.allclose(law.force(q, rate), -law.velocity_jacobian(q) @ rate, rtol=1e-12, atol=1e-12 * scale)
