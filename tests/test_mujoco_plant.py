"""MuJoCo hinge-chain plant: frequencies against the FE model, open loop against the FE plant,
hub drive, damping calibration, initial conditions, divergence and the protocol."""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")  # the registry reports the plant unavailable; its tests skip cleanly

from plants.beam import Beam, InputError, Spin  # noqa: E402
from plants.fe_model import (  # noqa: E402
    assemble,
    natural_frequencies,
    natural_modes,  # noqa: E402
)
from plants.mujoco import DEFAULT_SEGMENTS, MuJoCoPlant, chain_modes, modes  # noqa: E402
from plants.protocol import Impulse, ModalDisplacement, Plant, PlantDiverged, PlantSpec, TipLoad, nodal_field  # noqa: E402

BEAM = Beam()
SCALE = BEAM.frequency_scale


def spec_at(eta: float, **kw) -> PlantSpec:
    return PlantSpec(spin=Spin(eta * SCALE), **kw)


def run(plant, initial, seconds: float) -> np.ndarray:
    y0, _ = plant.reset(initial)
    steps = round(seconds / plant.spec.control_period)
    return np.concatenate([y0, [plant.step(np.zeros(1))[0][0] for _ in range(steps)]])


@pytest.mark.parametrize("eta", [0.0, 3.0])
def test_frequencies_match_fe_and_converge(eta):
    """Modes 1-4 within 0.5 % of the inextensible FE model at the default N; the RFE error is
    positive and falls ~4x per doubling of N (second order)."""
    fe, _ = natural_frequencies(BEAM, eta * SCALE, elements=48, axial=False, count=6)
    lam = np.array(modes(spec_at(eta))["lambda"])
    assert np.all(np.abs(lam[:4] / fe[:4] - 1) < 0.005)
    errors = [np.array(modes(spec_at(eta), segments=n)["lambda"][:4]) / fe[:4] - 1 for n in (12, 24, 48)]
    assert np.all(errors[0] > errors[1]) and np.all(errors[1] > errors[2]) and np.all(errors[2] > 0)
    assert np.all(errors[1] / errors[2] > 3.5)


def test_flapwise_and_hub_radius_frequencies():
    """The same chain hinged about the hub's -y axis bends flapwise (stiffening without the
    in-plane -Omega^2 softening); a hub radius adds its centrifugal stiffening."""
    beam = Beam(plane="flapwise", hub_radius=0.2)
    omega = 3.0 * beam.frequency_scale
    fe, _ = natural_frequencies(beam, omega, elements=48, axial=False, count=4)
    lam = np.array(modes(PlantSpec(beam=beam, spin=Spin(omega)), 4)["lambda"])
    assert np.all(np.abs(lam / fe - 1) < 0.005)


def test_modes_keys():
    result = modes(spec_at(3.0), 5)
    assert set(result) >= {"lambda", "axial_lambda", "omega_rad_s", "hz"}
    assert result["axial_lambda"] == []
    assert len(result["lambda"]) == 5 and np.all(np.diff(result["lambda"]) > 0)
    # Hz against the FE model's own frequency at 48 elements (the chain converges to it as 1/N^2)
    fe, _ = natural_frequencies(BEAM, 3.0 * SCALE, elements=48, count=1)
    assert result["hz"][0] == pytest.approx(fe[0] * SCALE / (2 * math.pi), rel=5e-3)
    with pytest.raises(InputError):
        modes(spec_at(3.0), DEFAULT_SEGMENTS + 1)


def test_protocol_and_substep_check():
    spec = spec_at(3.0)
    plant = MuJoCoPlant(spec)
    assert isinstance(plant, Plant) and plant.name == "mujoco"
    assert plant.substeps * plant.physics_step == pytest.approx(spec.control_period)
    with pytest.raises(InputError, match="integer multiple"):
        MuJoCoPlant(spec, physics_step=7e-6)
    with pytest.raises(InputError):
        MuJoCoPlant(spec, integrator="leapfrog")
    plant.reset(TipLoad())
    with pytest.raises(InputError):
        plant.step(np.zeros(2))


def test_default_step_is_stable_and_undamped():
    """MuJoCo's own one-step Jacobian at the default Euler step: on the unit circle (no numerical
    and no hub-drive damping), modes 1-4 within 0.5 % (in fact < 0.01 %) of the linearisation."""
    plant = MuJoCoPlant(spec_at(3.0))
    plant.reset(TipLoad(0.0))
    m, d = plant.model, plant.data
    A = np.zeros((2 * m.nv, 2 * m.nv))
    mujoco.mjd_transitionFD(m, d, 1e-7, True, A, None, None, None)
    z = np.linalg.eigvals(A)
    assert np.max(np.abs(z)) < 1 + 1e-9
    s = np.log(z.astype(complex)) / plant.physics_step
    s = s[s.imag > 1e-6]
    s = s[np.argsort(s.imag)][:6]
    omega = chain_modes(plant.linearisation)[0][:6]
    assert np.all(np.abs(np.abs(s[:4]) / omega[:4] - 1) < 1e-4)
    assert np.all(-s.real / np.abs(s) < 1e-6)


def test_actuator_force_is_transverse_in_rotating_frame():
    """The refsite actuator's generalised force equals the hub-y point Jacobian at x = L/6."""
    plant = MuJoCoPlant(spec_at(3.0))
    plant.reset(TipLoad(5.0))
    plant.data.ctrl[1] = 1.0
    mujoco.mj_forward(plant.model, plant.data)
    np.testing.assert_allclose(
        plant.data.qfrc_actuator[1:], plant._transverse_row(plant.spec.layout.actuator_x[0]), atol=1e-12
    )


def test_tip_load_static_and_nodal_field_match_fe():
    """Static deflection solved on MuJoCo's own forces at spin: tip within 0.3 % of the FE plant
    (chain stiffer by O(1/N^2)); nodal w, w' within 0.3 % of the FE shape; sensor = field tip."""
    from plants.fe_plant import FEPlant

    spec = spec_at(3.0)
    plant, fe = MuJoCoPlant(spec), FEPlant(spec, elements=24)
    y, info = plant.reset(TipLoad(10.0))
    y_fe, _ = fe.reset(TipLoad(10.0))
    assert info == {"time": 0.0, "tip_force": 10.0}
    assert y[0] == pytest.approx(y_fe[0], rel=3e-3)
    field, field_fe = nodal_field(plant), nodal_field(fe)
    assert field.w[-1] == pytest.approx(y[0], rel=1e-12)
    assert field.w[0] == 0.0 and field.slope[0] == 0.0
    assert np.max(np.abs(field.w - field_fe.w)) < 3e-3 * np.max(np.abs(field_fe.w))
    assert np.max(np.abs(field.slope - field_fe.slope)) < 3e-3 * np.max(np.abs(field_fe.slope))
    assert np.all(field.w_rate == 0.0) and np.all(field.slope_rate == 0.0)


def test_modal_displacement_round_trip():
    """A design mode shape (w, w') goes in and comes back out of nodal_field: slope to 0.2 %,
    w to 2 % of its peak for modes 1-3 (the chain's welded root half division)."""
    spec = spec_at(3.0)
    plant = MuJoCoPlant(spec)
    design = assemble(BEAM, spec.spin.omega, spec.layout.design_elements, axial=False)
    _, phi = natural_modes(design)
    for k, tol in enumerate((1e-3, 8e-3, 2e-2)):
        shape = np.zeros((len(spec.layout.field_x), 2))
        shape[1:, 0], shape[1:, 1] = phi[design.w_dofs, k], phi[design.slope_dofs, k]
        shape *= 1e-3 / np.max(np.abs(shape[:, 0]))
        plant.reset(ModalDisplacement(k + 1, shape))
        field = nodal_field(plant)
        assert np.max(np.abs(field.w - shape[:, 0])) < tol * 1e-3
        assert np.max(np.abs(field.slope - shape[:, 1])) < 2e-3 * np.max(np.abs(shape[:, 1]))
        assert np.all(field.w_rate == 0.0)


def test_impulse_modal_velocity_matches_fe():
    """qvel = M^-1 J^T p: the mass-normalised mode-1 and mode-2 velocities equal phi_k(x) p,
    the same as the FE model's, to the chain's discretisation error (1 %)."""
    spec = spec_at(3.0)
    plant = MuJoCoPlant(spec)
    fe = assemble(BEAM, spec.spin.omega, 48, axial=False)
    _, phi_fe = natural_modes(fe)
    _, phi = chain_modes(plant.linearisation)
    for x in (spec.layout.actuator_x[0], BEAM.length):
        plant.reset(Impulse(x, 0.01))
        modal_rate = phi[:, :2].T @ plant.linearisation.M @ plant.data.qvel[1:]
        expected = 0.01 * fe.point_vector(x) @ phi_fe[:, :2]
        np.testing.assert_allclose(np.abs(modal_rate), np.abs(expected), rtol=1e-2)
    assert nodal_field(plant).w_rate[-1] > 0


@pytest.mark.crosssim
def test_open_loop_tip_load_matches_fe_plant():
    """Free response from a 10 N tip load over 0.2 s against FEPlant(elements=24). The chain's
    mode 1 is 0.18 % above the FE plant's (+0.10 % RFE discretisation, +0.08 % because the FE
    plant is extensible with Coriolis coupling); that offset's phase drift alone predicts an
    NRMSE of d_omega T / sqrt(3) = 4.3 %. Assert within 25 % of that prediction (and < 6 %)."""
    from plants.fe_plant import FEPlant

    spec = spec_at(3.0)
    T = 0.2
    plant = MuJoCoPlant(spec)
    y = run(plant, TipLoad(10.0), T)
    y_fe = run(FEPlant(spec, elements=24), TipLoad(10.0), T)
    nrmse = np.sqrt(np.mean((y - y_fe) ** 2)) / np.sqrt(np.mean(y_fe**2))
    lam_fe, _ = natural_frequencies(BEAM, spec.spin.omega, elements=24, axial=True, count=1)
    d_omega = (modes(spec, 1)["lambda"][0] - lam_fe[0]) * SCALE
    predicted = abs(d_omega) * T / math.sqrt(3)
    assert nrmse < 0.06
    assert nrmse == pytest.approx(predicted, rel=0.25)
    assert abs(plant.data.qvel[0] - spec.spin.omega) < 1e-6  # hub held on Omega


@pytest.mark.crosssim
def test_spin_up_tracks_prescribed_hub():
    """Quintic spin-up over 0.05 s (peak 6200 rad/s^2): the hub speed stays within 1e-4 Omega of
    Omega(t - h/2) (Euler's velocity is the half-step one) and settles on Omega after the ramp."""
    spin = Spin(3.0 * SCALE, ramp_time=0.05)
    plant = MuJoCoPlant(PlantSpec(spin=spin))
    h = plant.physics_step
    plant.reset(TipLoad(0.0))
    rate_error = 0.0
    for _ in range(round(0.1 / plant.spec.control_period)):
        _, info = plant.step(np.zeros(1))
        rate_error = max(rate_error, abs(plant.data.qvel[0] - spin.rate(info["time"] - h / 2)))
    assert rate_error < 1e-4 * spin.omega
    assert abs(plant.data.qvel[0] - spin.omega) < 1e-4


def test_kelvin_voigt_damping_matched_on_mode_one():
    """Kelvin-Voigt joint damping hits spec.damping_ratio on mode 1 (exact complex eigenvalue of
    the linearisation); stiffness-proportional, it damps the higher modes more; none at 0."""
    plant = MuJoCoPlant(spec_at(3.0, damping_ratio=0.02, damping_model="kelvin-voigt"))
    lin = plant.linearisation
    n = lin.M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(lin.M, lin.K), -np.linalg.solve(lin.M, lin.C)]])
    s = np.linalg.eigvals(A)
    s = s[s.imag > 0]
    s = s[np.argsort(np.abs(s))]
    zeta = -s.real / np.abs(s)
    assert zeta[0] == pytest.approx(0.02, rel=1e-3)
    assert np.all(np.diff(zeta[:4]) > 0)
    assert plant.model.ntendon == 0 and np.all(plant.model.dof_damping[1:] > 0)
    assert np.all(MuJoCoPlant(spec_at(3.0)).model.dof_damping[1:] == 0.0)
    assert np.array(modes(spec_at(3.0))["zeta"]) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("model", ["modal", "mass"])
def test_matrix_laws_are_the_damping_matrix_in_the_passive_forces(model):
    """The modal and mass laws: MuJoCo's passive forces carry -D qvel exactly (its own inverse
    dynamics, differenced), through the passive-force callback, inside the plant's own calls only."""
    from plants.mujoco.analysis import linearise

    plant = MuJoCoPlant(spec_at(3.0, damping_ratio=0.02, damping_model=model))
    assert plant.model.ntendon == 0 and np.all(plant.model.dof_damping[1:] == 0.0)
    measured = linearise(plant.model, plant.spec.spin.omega, plant._calls).C
    undamped = linearise(MuJoCoPlant(spec_at(3.0)).model, plant.spec.spin.omega).C
    np.testing.assert_allclose(measured - undamped, plant.damping, atol=1e-9 * np.abs(plant.damping).max())


def test_passive_force_callback_is_scoped_to_the_plants_calls():
    """The callback is installed only around the plant's own MuJoCo calls (MuJoCo will not compile a
    model while a Python one is installed), and it damps only inside them: the same model stepped
    outside the plant runs undamped."""
    plant = MuJoCoPlant(spec_at(3.0, damping_ratio=0.02))
    run(plant, TipLoad(10.0), 0.001)
    assert mujoco.get_mjcb_passive() is None
    mujoco.MjModel.from_xml_string("<mujoco/>")
    state = plant.data.qvel.copy()
    inside, outside = mujoco.MjData(plant.model), mujoco.MjData(plant.model)
    for data in (inside, outside):
        data.qvel[:] = state
    with plant._calls:
        mujoco.mj_forward(plant.model, inside)
    mujoco.mj_forward(plant.model, outside)
    np.testing.assert_allclose(inside.qfrc_passive[1:] - outside.qfrc_passive[1:], -plant.damping @ state[1:], rtol=1e-12,
                               atol=1e-12 * np.abs(plant.damping @ state[1:]).max())


def test_damped_plants_in_threads_give_their_serial_runs():
    """A multi-threaded Dask worker steps several damped plants at once and builds others: the
    process-wide callback stays installed while any of them steps (one thread leaving must not
    uninstall it under another's mj_step: that run would go undamped), and each build waits for
    the steps to end (MuJoCo compiles no model while a Python callback is installed)."""
    import threading

    spec = spec_at(3.0, damping_ratio=0.02)
    serial = run(MuJoCoPlant(spec), TipLoad(10.0), 0.01)
    results, errors = [], []

    def stepping() -> None:
        try:
            results.append(run(MuJoCoPlant(spec), TipLoad(10.0), 0.01))
        except Exception as error:  # noqa: BLE001 - reported below
            errors.append(error)

    def building() -> None:
        try:
            for _ in range(3):
                MuJoCoPlant(spec)
        except Exception as error:  # noqa: BLE001
            errors.append(error)

    threads = [threading.Thread(target=stepping) for _ in range(3)] + [threading.Thread(target=building)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(results) == 3
    for result in results:
        np.testing.assert_array_equal(result, serial)
    assert mujoco.get_mjcb_passive() is None


def test_determinism():
    spec = spec_at(3.0)
    a, b = MuJoCoPlant(spec), MuJoCoPlant(spec)
    first = run(a, TipLoad(10.0), 0.01)
    np.testing.assert_array_equal(first, run(b, TipLoad(10.0), 0.01))
    np.testing.assert_array_equal(first, run(a, TipLoad(10.0), 0.01))


def test_divergence_raises_with_time_and_writes_no_log(tmp_path, monkeypatch):
    """10 us Euler steps exceed the N = 24 chain's stability limit (2 / omega_max = 7.1 us)."""
    monkeypatch.chdir(tmp_path)
    plant = MuJoCoPlant(spec_at(3.0), physics_step=1e-5)
    plant.reset(TipLoad(10.0))
    with pytest.raises(PlantDiverged) as caught:
        for _ in range(200):
            plant.step(np.zeros(1))
    assert caught.value.plant == "mujoco"
    assert 0 < caught.value.time <= 200 * plant.spec.control_period
    assert caught.value.time == pytest.approx(plant.time)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("deflection", [1e-3, 0.2])
def test_tip_deflection_start_is_geometrically_exact(deflection):
    """As for Exudyn: the tip where asked; the force the chain's own static balance needs departs
    from the linear FE plant's by 0.15 % at 1 mm (the N = 24 discretisation) and 4 % at 20 %."""
    from plants.fe_plant import FEPlant
    from plants.protocol import TipDeflection, tip_force_for

    plant = MuJoCoPlant(spec_at(3.0))
    y, _ = plant.reset(TipDeflection(deflection))
    assert y[0] == pytest.approx(deflection, rel=1e-8)
    fe = FEPlant(spec_at(3.0))
    linear = deflection / fe.tip_deflection(fe.initial_state(TipLoad(1.0)))
    tip = plant.chain.levers(np.array([BEAM.length]))[0]
    omega = plant.spec.spin.omega
    force = tip_force_for(lambda f: float(tip @ np.sin(np.cumsum(plant._static_deflection(f, omega)))), deflection, "mujoco")
    departure = force / linear - 1
    assert abs(departure) < 3e-3 if deflection < 0.01 else 0.02 < departure < 0.08


def test_registry_names_the_integrators():
    """The study check reads the integrator names from the registry (no MuJoCo import); the plant
    maps each to a distinct MuJoCo integrator, and every MuJoCo integrator has its name."""
    from plants.mujoco import INTEGRATORS
    from plants.registry import PLANTS

    assert tuple(INTEGRATORS) == PLANTS["mujoco"].integrators
    assert sorted(int(v) for v in INTEGRATORS.values()) == sorted(int(v) for v in mujoco.mjtIntegrator.__members__.values())
