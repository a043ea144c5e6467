"""Fast analytic tier for the FE model and its modal reduction (every run)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from plants.beam import Beam, InputError
from plants.fe_model import assemble, damping_matrix, natural_frequencies
from plants.modal import modal_model
from plants.paper_data import TABLE1_ETA0

EXACT_CANTILEVER = np.array([3.5160, 22.0345, 61.6972, 120.902, 199.860])  # (beta_n L)^2, as published


def exact_cantilever(count: int) -> np.ndarray:
    """(beta_n L)^2 from cos(bL) cosh(bL) = -1, to machine precision."""
    roots = [brentq(lambda b: np.cos(b) * np.cosh(b) + 1, (n - 0.5) * np.pi - 0.5, (n - 0.5) * np.pi + 0.5) for n in range(1, count + 1)]
    return np.array(roots) ** 2
BEAM = Beam()
SCALE = BEAM.frequency_scale


def test_default_beam_matches_the_paper():
    assert BEAM.rho_A == pytest.approx(1.0, rel=2e-4)
    assert pytest.approx(55.2, rel=1e-3) == SCALE


def test_published_exact_values():
    np.testing.assert_allclose(exact_cantilever(5), EXACT_CANTILEVER, atol=6e-4)


def test_nonrotating_converges_from_above_like_h4():
    exact = exact_cantilever(4)
    errors = []
    for elements in (4, 8, 16, 32):
        lam, _ = natural_frequencies(BEAM, 0.0, elements=elements, count=4)
        errors.append(lam / exact - 1)
    errors = np.array(errors)
    assert np.all(errors > 0)  # consistent elements bound from above
    order = np.log2(errors[:-1] / errors[1:])  # halving h divides the error by 2^4 once resolved
    assert np.all(np.abs(order[1] - 4) < 0.15), order  # 8 -> 16 elements, modes 1-4
    assert np.all(np.abs(order[2, 1:] - 4) < 0.05), order  # 16 -> 32 (mode 1 is at round-off there)


def test_table1_nonrotating_column_is_24_elements():
    lam24, _ = natural_frequencies(BEAM, 0.0, elements=24, count=10)
    assert np.max(np.abs(lam24 - TABLE1_ETA0)) < 0.002
    lam12, _ = natural_frequencies(BEAM, 0.0, elements=12, count=10)
    assert lam12[9] == pytest.approx(908.34, abs=0.01)  # what the paper's stated 12 elements give


@pytest.mark.parametrize("eta, expected", [(2.0, 4.1373), (4.0, 5.5850), (10.0, 11.2023)])
def test_flapwise_published_values(eta, expected):
    beam = BEAM.with_plane("flapwise")
    lam, _ = natural_frequencies(beam, eta * beam.frequency_scale, elements=48, count=1)
    assert lam[0] == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("eta", [1.0, 3.0, 6.0])
def test_inplane_inextensible_is_flapwise_less_eta_squared(eta):
    omega = eta * SCALE
    flap, _ = natural_frequencies(BEAM, omega, elements=24, axial=False, count=8)
    # flapwise at the same eta: same EI (nondimensional frequencies use the plane's own scale)
    flap_beam = Beam(plane="flapwise", bending_stiffness=BEAM.EI)
    flap, _ = natural_frequencies(flap_beam, omega, elements=24, axial=False, count=8)
    inplane, _ = natural_frequencies(BEAM, omega, elements=24, axial=False, count=8)
    np.testing.assert_allclose(inplane, np.sqrt(flap**2 - eta**2), rtol=1e-9)


def test_axial_coupling_lowers_inplane_and_more_for_slender_beam():
    # Same Omega, same rho A and EA, a quarter of EI: the slenderer beam spins at twice the eta.
    omega = 3 * SCALE
    drop = []
    for beam in (BEAM, Beam(depth=BEAM.depth / 2, thickness=BEAM.thickness * 2)):
        without, _ = natural_frequencies(beam, omega, elements=24, axial=False, count=4)
        with_axial, axial = natural_frequencies(beam, omega, elements=24, axial=True, count=4)
        assert np.all(with_axial < without)
        drop.append(1 - with_axial[0] / without[0])
    assert drop[1] > drop[0] > 0


def test_axial_mode_told_apart_from_bending():
    bending, axial = natural_frequencies(BEAM, 3 * SCALE, elements=12, count=6)
    assert axial[0] == pytest.approx(147.4, abs=0.5)
    assert bending[3] < axial[0] < bending[4]
    assert len(bending) == 6


beams = st.builds(
    Beam,
    length=st.floats(0.2, 5.0),
    youngs_modulus=st.floats(1e9, 4e11),
    density=st.floats(1000, 20000),
    depth=st.floats(0.005, 0.1),
    thickness=st.floats(0.001, 0.05),
    hub_radius=st.floats(0.0, 1.0),
    plane=st.sampled_from(["inplane", "flapwise"]),
)


@settings(max_examples=25, deadline=None)
@given(beam=beams, eta=st.floats(0.0, 5.0), elements=st.integers(1, 10), axial=st.booleans())
def test_matrices_symmetric_positive_definite_and_gyroscopic_skew(beam, eta, elements, axial):
    fe = assemble(beam, eta * beam.frequency_scale, elements, axial=axial)
    for matrix in (fe.M, fe.K):
        np.testing.assert_allclose(matrix, matrix.T, rtol=0, atol=1e-12 * np.abs(matrix).max())
        assert np.linalg.eigvalsh(matrix / np.abs(matrix).max()).min() > 0
    np.testing.assert_allclose(fe.G, -fe.G.T, atol=1e-12 * max(1.0, np.abs(fe.G).max()))


@settings(max_examples=15, deadline=None)
@given(beam=beams, eta=st.floats(0.0, 5.0), elements=st.integers(2, 8))
def test_refining_never_raises_a_bending_frequency(beam, eta, elements):
    omega = eta * beam.frequency_scale
    coarse, _ = natural_frequencies(beam, omega, elements=elements, axial=False, count=elements)
    fine, _ = natural_frequencies(beam, omega, elements=2 * elements, axial=False, count=elements)
    assert np.all(fine <= coarse * (1 + 1e-10))


@pytest.mark.parametrize("method", ["complex", "planar"])
def test_modal_model_mass_normalised_signed_and_exact_frequencies(method):
    fe = assemble(BEAM, 3 * SCALE, 12, axial=True)
    model = modal_model(fe, 6, inputs_x=(1 / 6,), outputs_x=(1.0,), damping=damping_matrix(fe, zeta=0.02), method=method)
    gram = model.shapes.T @ fe.M @ model.shapes
    np.testing.assert_allclose(np.diag(gram), 1.0, atol=1e-3)
    assert np.all(model.shapes[fe.w_dofs[0]] > 0)  # positive near the root
    np.testing.assert_allclose(model.zeta, 0.02, atol=2e-4)
    bending, _ = natural_frequencies(BEAM, 3 * SCALE, elements=12, count=6, axial=(method == "complex"))
    if method == "planar":  # planar modes drop Coriolis: inextensible-like frequencies
        bending, _ = natural_frequencies(BEAM, 3 * SCALE, elements=12, count=6, axial=False)
    np.testing.assert_allclose(model.omega / SCALE, bending, rtol=2e-3)


def test_complex_and_planar_reductions_coincide_without_coriolis():
    fe = assemble(BEAM, 0.0, 12, axial=True)
    D = damping_matrix(fe, zeta=0.02)
    a = modal_model(fe, 6, inputs_x=(1 / 6,), outputs_x=(1.0,), damping=D, method="complex")
    b = modal_model(fe, 6, inputs_x=(1 / 6,), outputs_x=(1.0,), damping=D, method="planar")
    np.testing.assert_allclose(a.A, b.A, rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(a.B, b.B, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(a.C, b.C, rtol=1e-6, atol=1e-9)


def test_partition_keeps_spillover():
    fe = assemble(BEAM, 3 * SCALE, 12)
    part = modal_model(fe, 6, inputs_x=(1 / 6,), outputs_x=(1.0,)).partition(4)
    assert part.A_s.shape == (8, 8) and part.A_r.shape == (4, 4)
    assert np.all(np.abs(part.B_r[:2]) > 0.1)  # control spillover to modes 5, 6
    assert np.all(np.abs(part.C_r[0, 2:]) > 0.1)  # observation spillover


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"length": 0.0}, "length"),
        ({"youngs_modulus": -1.0}, "youngs_modulus"),
        ({"density": 0.0}, "density"),
        ({"depth": -0.01}, "depth"),
        ({"thickness": 0.0}, "thickness"),
        ({"hub_radius": -0.1}, "hub_radius"),
        ({"plane": "sideways"}, "plane"),
    ],
)
def test_bad_beam_values_are_refused(kwargs, message):
    with pytest.raises(InputError, match=message):
        Beam(**kwargs)


def test_bad_counts_are_refused():
    with pytest.raises(InputError, match="element count"):
        assemble(BEAM, 0.0, 0)
    with pytest.raises(InputError, match="count must be an integer in 1..24"):
        natural_frequencies(BEAM, 0.0, elements=12, count=25)
