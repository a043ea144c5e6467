"""FE and modal plants: exactness of the ZOH stepping, energy, initial conditions."""

import math

import numpy as np
import pytest
from scipy import linalg

from plants.beam import Beam, InputError, Spin
from plants.fe_plant import FEPlant, ModalPlant
from plants.linear import zoh
from plants.protocol import Impulse, ModalDisplacement, PlantSpec, TipDeflection, TipLoad

BEAM = Beam()
SPIN = Spin(3 * BEAM.frequency_scale)


def energy(plant: FEPlant) -> float:
    n = plant.fe.size
    v, e = plant.state[:n], plant.state[n:]
    return 0.5 * (v @ plant.fe.M @ v + e @ plant.fe.K @ e)


def test_zero_control_equals_modal_superposition():
    plant = FEPlant(PlantSpec(spin=SPIN, damping_ratio=0.02))
    plant.reset(TipLoad())
    x0 = plant.state.copy()
    values, vectors = linalg.eig(plant.A)
    coefficients = linalg.solve(vectors, x0)
    steps = 2000
    for _ in range(steps):
        plant.step(np.zeros(1))
    t = steps * plant.spec.control_period
    expected = (vectors @ (np.exp(values * t) * coefficients)).real
    # eigenvector conditioning limits the reference itself to ~1e-8 of the state's size
    np.testing.assert_allclose(plant.state, expected, rtol=0, atol=1e-7 * np.abs(expected).max())


def test_undamped_energy_conserved_to_round_off():
    plant = FEPlant(PlantSpec(spin=SPIN, damping_ratio=0.0))
    plant.reset(TipLoad())
    e0 = energy(plant)
    for _ in range(4000):
        plant.step(np.zeros(1))
    assert energy(plant) == pytest.approx(e0, rel=1e-9)


def test_two_percent_damping_decays_energy_at_the_modal_rate():
    plant = FEPlant(PlantSpec(spin=SPIN, damping_ratio=0.02))
    plant.reset(TipLoad())
    e = [energy(plant)]
    for _ in range(8000):  # 0.4 s, about 13 periods of mode 1
        plant.step(np.zeros(1))
        e.append(energy(plant))
    e = np.array(e)
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    # mode 1 independently of the FE code: the Euler-Bernoulli cantilever's beta_1 L = 1.87510407 with
    # Southwell's in-plane rule omega^2 = omega_0^2 + (K_1 - 1) Omega^2, K_1 = 1.193 (Rayleigh, mode 1):
    # lambda_1 = 3.755 at eta = 3, within 0.4 % of the FE value, far inside the 10 % asked below
    omega1 = math.sqrt(1.87510407**4 + (1.193 - 1) * (SPIN.omega / BEAM.frequency_scale) ** 2) * BEAM.frequency_scale
    # the tip load excites mostly mode 1: energy ~ exp(-2 zeta omega t)
    assert e[-1] / e[0] == pytest.approx(np.exp(-2 * 0.02 * omega1 * 0.4), rel=0.1)


def test_tip_load_static_deflection():
    spec = PlantSpec(spin=Spin(0.0))
    y, info = FEPlant(spec).reset(TipLoad(10.0))
    assert info["time"] == 0.0
    # Hermite elements are exact for a static tip load: P L^3 / 3 EI, to the conditioning of A
    assert y[0] == pytest.approx(10.0 / (3 * BEAM.EI), rel=1e-7)


def test_impulse_gives_momentum():
    plant = FEPlant(PlantSpec(spin=SPIN))
    plant.reset(Impulse(x=1.0, impulse=0.01))
    n = plant.fe.size
    # linear momentum of the transverse motion equals the impulse: rho A int w_dot dx
    ones = np.zeros(n)
    ones[plant.fe.w_dofs] = 1.0  # rigid transverse translation field
    assert ones @ plant.fe.M @ plant.state[:n] == pytest.approx(0.01, rel=1e-9)


def test_modal_displacement_round_trip():
    spec = PlantSpec(spin=SPIN)
    plant = ModalPlant(spec)
    shape = np.zeros((13, 2))
    phi = plant.model.shapes[:, 1]
    shape[1:, 0], shape[1:, 1] = phi[plant._fe.w_dofs], phi[plant._fe.slope_dofs]
    plant.reset(ModalDisplacement(mode=2, shape=shape))
    np.testing.assert_allclose(plant.state[6:], [0, 1, 0, 0, 0, 0], atol=2e-3)


def test_modal_plant_matches_fe_plant_on_low_modes():
    spec = PlantSpec(spin=SPIN, damping_ratio=0.02)
    fe, modal = FEPlant(spec), ModalPlant(spec)
    y_fe, y_modal = [fe.reset(TipLoad())[0][0]], [modal.reset(TipLoad())[0][0]]
    for _ in range(2000):
        y_fe.append(fe.step(np.zeros(1))[0][0])
        y_modal.append(modal.step(np.zeros(1))[0][0])
    y_fe, y_modal = np.array(y_fe), np.array(y_modal)
    assert np.sqrt(np.mean((y_fe - y_modal) ** 2)) < 0.01 * np.sqrt(np.mean(y_fe**2))


def test_zoh_matches_integral():
    A = np.array([[0.0, 1.0], [-4.0, -0.1]])
    B = np.array([[0.0], [1.0]])
    Phi, Gamma = zoh(A, B, 0.01)
    np.testing.assert_allclose(Phi, linalg.expm(A * 0.01))
    np.testing.assert_allclose(Gamma, linalg.solve(A, (Phi - np.eye(2)) @ B), rtol=1e-12)  # int_0^T e^(A t) B dt


def test_spin_up_path_reaches_the_constant_spin_equilibrium():
    """Quintic spin-up from rest: the tip lags during the ramp, then oscillates about the
    straight stretched state; the axial tip stretch approaches rho Omega^2 L^3 / 3E-like value
    of the constant-spin model."""
    spec = PlantSpec(spin=Spin(SPIN.omega, ramp_time=0.3), damping_ratio=0.05, control_period=2e-4)
    plant = FEPlant(spec, elements=6, spinup_substeps=2)
    plant.reset(TipLoad(0.0))
    lag = []
    for _ in range(2500):
        y, _ = plant.step(np.zeros(1))
        lag.append(y[0])
    lag = np.array(lag)
    assert lag[:1500].min() < -1e-3  # the Euler force bends the beam back during the ramp
    assert np.abs(lag[-500:]).max() < 0.05 * np.abs(lag).max()  # and it settles after it
    n = plant.fe.size
    static = linalg.solve(plant.fe.K, plant._spinup.f_centrifugal * SPIN.omega**2)
    u_tip = plant.fe.u_dofs[-1]
    assert plant.state[n + u_tip] == pytest.approx(static[u_tip], rel=0.05)


def spin_up_tip(spec: PlantSpec, steps: int, substeps: int, force: float = 0.0) -> np.ndarray:
    plant = FEPlant(spec, elements=6, spinup_substeps=substeps)
    plant.reset(TipLoad(0.0))
    return np.array([plant.step(np.array([force if k > steps // 3 else 0.0]))[0][0] for k in range(steps)])


def test_spin_up_integrator_is_second_order_and_exact_after_the_ramp():
    """Against 16 substeps per period: halving the step quarters the error; after the ramp the
    step is the constant-spin plant's exact ZOH plus the centrifugal load."""
    spec = PlantSpec(spin=Spin(SPIN.omega, ramp_time=0.1), damping_ratio=0.02, control_period=1e-4)
    reference = spin_up_tip(spec, 1200, 16, force=20.0)
    errors = [np.abs(spin_up_tip(spec, 1200, n, force=20.0) - reference).max() for n in (1, 2)]
    print(f"max error, 1 and 2 substeps: {errors[0] / np.abs(reference).max():.2e}, {errors[1] / np.abs(reference).max():.2e}")
    assert 3.2 < errors[0] / errors[1] < 4.8
    assert errors[0] < 1e-3 * np.abs(reference).max()
    plant = FEPlant(spec, elements=6)
    plant.reset(TipLoad(0.0))
    for _ in range(1020):  # past the ramp
        plant.step(np.zeros(1))
    x = plant.state.copy()
    plant.step(np.array([3.0]))
    stretch = plant._spinup.static(SPIN.omega, np.zeros(plant.fe.size))
    equilibrium = np.concatenate([np.zeros(plant.fe.size), stretch])
    np.testing.assert_array_equal(plant.state, equilibrium + plant.Phi @ (x - equilibrium) + plant.Gamma @ np.array([3.0]))


def test_flapwise_spin_up_has_no_euler_force():
    """The Euler force acts in the plane of rotation: a flapwise spin-up from rest only stretches
    the beam, its flap deflection stays zero."""
    beam = Beam(plane="flapwise")
    spec = PlantSpec(beam=beam, spin=Spin(3 * beam.frequency_scale, ramp_time=0.05), control_period=2e-4)
    tip = spin_up_tip(spec, 400, 1)
    assert np.abs(tip).max() == 0.0
    inplane = spin_up_tip(PlantSpec(spin=Spin(3 * BEAM.frequency_scale, ramp_time=0.05), control_period=2e-4), 400, 1)
    assert np.abs(inplane).max() > 1e-3


def test_spin_up_from_a_table_starts_on_its_first_rate_equilibrium():
    spin = Spin(SPIN.omega, ramp_time=0.1, profile="table", table=((0.0, 0.5), (1.0, 1.0)))
    plant = FEPlant(PlantSpec(spin=spin), elements=6)
    plant.reset(TipLoad(0.0))
    start = plant.state.copy()
    steady = FEPlant(PlantSpec(spin=Spin(0.5 * SPIN.omega)), elements=6)
    u_tip = plant.fe.u_dofs[-1]
    n = plant.fe.size
    expected = linalg.solve(steady.fe.K, plant._spinup.f_centrifugal * (0.5 * SPIN.omega) ** 2)
    assert start[n + u_tip] == pytest.approx(expected[u_tip], rel=1e-9)
    assert np.all(start[:n] == 0.0)


def test_modal_plant_refuses_a_spin_up():
    from plants.registry import PLANTS

    with pytest.raises(InputError, match="cannot follow a spin-up") as refused:
        ModalPlant(PlantSpec(spin=Spin(SPIN.omega, ramp_time=0.1)))
    assert str(refused.value) == PLANTS["modal"].refusal(True, "flapwise") == PLANTS["modal"].refusal(True, "inplane")
    assert PLANTS["fe"].refusal(True, "flapwise") is None


@pytest.mark.parametrize("cls", [FEPlant, ModalPlant])
@pytest.mark.parametrize("deflection", [1e-3, -0.2])
def test_tip_deflection_start(cls, deflection):
    """The start holds the tip at the asked deflection; the linear plants' force is linear in it."""
    plant = cls(PlantSpec(spin=SPIN))
    plant.reset(TipDeflection(deflection))
    assert plant.tip_deflection(plant.state) == pytest.approx(deflection, rel=1e-9)
    np.testing.assert_allclose(plant.state, plant.initial_state(TipLoad(1.0)) * deflection / plant.tip_deflection(
        plant.initial_state(TipLoad(1.0))), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("bad, reason", [([0.1, np.nan], "non-finite state"), ([np.inf, 0.0], "non-finite state"),
                                         ([0.0, -np.inf], "non-finite state"), ([0.2, -0.6], "deflection 0.6 m beyond"),
                                         ([[0.0], [0.51]], "deflection 0.51 m beyond")])
def test_the_divergence_check_catches_nan_inf_and_either_sign_beyond_the_bound(bad, reason):
    """protocol.check_finite's fast path (Python floats) lets through only finite values within the bound."""
    from plants.protocol import PlantDiverged, check_finite

    check_finite("fe", 0.1, np.array([0.5, -0.5, 0.0]), 0.5)  # the bound itself passes
    with pytest.raises(PlantDiverged, match=reason):
        check_finite("fe", 0.1, np.array(bad), 0.5)
