"""Exudyn ANCF plant: its eigen analysis against the in-house FE model, the steady-state start,
open-loop agreement with the FE plant, initial conditions, determinism and failure handling."""

import numpy as np
import pytest

pytest.importorskip("exudyn")  # the registry reports the plant unavailable; its tests skip cleanly

from plants.beam import Beam, InputError, Spin  # noqa: E402
from plants.exudyn import ExudynPlant, kelvin_voigt_beta, modes  # noqa: E402
from plants.fe_model import natural_frequencies  # noqa: E402
from plants.fe_plant import FEPlant  # noqa: E402
from plants.protocol import Impulse, ModalDisplacement, PlantDiverged, PlantSpec, TipDeflection, TipLoad, nodal_field  # noqa: E402

BEAM = Beam()
SPIN = Spin(3 * BEAM.frequency_scale)


def tip_history(plant, initial, steps: int, force=lambda k: 0.0) -> np.ndarray:
    y = [plant.reset(initial)[0][0]]
    y += [plant.step(np.array([force(k)]))[0][0] for k in range(steps)]
    return np.array(y)


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2)))


def test_modes_reports_bending_and_axial_modes_apart():
    m = modes(PlantSpec(spin=SPIN), 6)
    lam = np.array(m["lambda"])
    assert lam.size == 6 and np.all(np.diff(lam) > 0)
    # the first axial mode sits between bending modes 4 and 5 and is not counted as bending
    assert lam[3] < m["axial_lambda"][0] < lam[4]
    assert m["axial_lambda"][0] == pytest.approx(147.3, rel=1e-3)


@pytest.mark.parametrize("elements", [12, 24])
def test_nonrotating_modes_match_the_fe_model(elements):
    exudyn = modes(PlantSpec(spin=Spin(0.0)), 4, elements=elements)["lambda"]
    fe, _ = natural_frequencies(BEAM, 0.0, elements=24, axial=True, count=6)
    np.testing.assert_allclose(exudyn, fe[:4], rtol=1e-3)
    # the exact cantilever, (beta_k L)^2 of cos(bL) cosh(bL) = -1, in lambda and in Hz
    exact = np.array([1.87510407, 4.69409113, 7.85475744, 10.99554073]) ** 2
    np.testing.assert_allclose(exudyn, exact, rtol=1e-3)
    hz = modes(PlantSpec(spin=Spin(0.0)), 4, elements=elements)["hz"]
    np.testing.assert_allclose(hz, exact * np.sqrt(BEAM.EI / (BEAM.rho_A * BEAM.length**4)) / (2 * np.pi), rtol=1e-3)


def test_spinning_modes_match_the_fe_model_with_coriolis():
    exudyn = modes(PlantSpec(spin=SPIN), 4)["lambda"]
    fe, _ = natural_frequencies(BEAM, SPIN.omega, elements=24, axial=True, count=6)
    # ANCF is linearised about the stretched (0.34 mm longer) beam, the FE about the reference:
    # they differ by ~0.03 % in every mode
    np.testing.assert_allclose(exudyn, fe[:4], rtol=2e-3)
    assert exudyn[0] == pytest.approx(3.7394, abs=2e-4)


@pytest.mark.crosssim
def test_calibrated_damping_is_the_time_domain_decay():
    """The Kelvin-Voigt calibration's 2 % on mode 1 (set through Exudyn's eigen solver) measured without it: the
    log-decrement of the free tip response integrated by Exudyn (higher modes, 13 % and more, gone
    after 30 ms), against mode 1 of the 48-element FE model. Measured: 0.019994."""
    plant = ExudynPlant(PlantSpec(spin=SPIN, damping_ratio=0.02, damping_model="kelvin-voigt"))
    tip = np.abs(tip_history(plant, TipLoad(), 2400))  # 0.12 s, about 4 periods of mode 1
    plant.close()
    t = np.arange(tip.size) * plant.spec.control_period
    peaks = np.flatnonzero((tip[1:-1] > tip[:-2]) & (tip[1:-1] >= tip[2:])) + 1
    peaks = peaks[t[peaks] > 0.03]
    decay = -np.polyfit(t[peaks], np.log(tip[peaks]), 1)[0]
    omega1 = natural_frequencies(BEAM, SPIN.omega, elements=48, count=1)[0][0] * BEAM.frequency_scale
    assert peaks.size >= 4 and decay / omega1 == pytest.approx(0.02, rel=0.02)


def test_kelvin_voigt_damping_is_calibrated_on_the_first_mode():
    spec = PlantSpec(spin=SPIN, damping_ratio=0.02, damping_model="kelvin-voigt")
    zeta = modes(spec, 4)["zeta"]
    assert zeta[0] == pytest.approx(0.02, rel=2e-3)  # modal ratio; the complex eigenvalue adds Coriolis coupling
    # stiffness-proportional (Kelvin-Voigt) damping grows roughly with frequency: 12.6, 36, 72 %
    assert 0.1 < zeta[1] < zeta[2] < zeta[3] < 1.0
    assert kelvin_voigt_beta(spec) > 0.0
    assert kelvin_voigt_beta(PlantSpec(spin=SPIN, damping_ratio=0.02)) == 0.0  # the modal law acts as forces
    assert modes(PlantSpec(spin=SPIN), 4)["zeta"] == pytest.approx([0.0] * 4, abs=1e-9)


@pytest.mark.crosssim
def test_steady_state_start_has_a_small_transient():
    plant = ExudynPlant(PlantSpec(spin=SPIN))
    tip = tip_history(plant, TipLoad(0.0), 2000)  # 0.1 s, no load, no control
    field = nodal_field(plant)
    plant.close()
    # the numerical transient of the mapped static equilibrium: 1.4 um at 25 us (~h^2)
    assert np.abs(tip).max() < 5e-6
    assert np.abs(field.w).max() < 5e-6 and np.abs(field.w_rate).max() < 5e-3


@pytest.mark.crosssim
def test_tip_load_response_matches_the_fe_plant():
    spec = PlantSpec(spin=SPIN)
    exudyn, fe = ExudynPlant(spec), FEPlant(spec, elements=24)
    steps = round(0.2 / spec.control_period)
    a, b = tip_history(exudyn, TipLoad(), steps), tip_history(fe, TipLoad(), steps)
    exudyn.close()
    assert a[0] == pytest.approx(b[0], rel=1e-3)  # static deflection, ~0.95 mm
    # mode 1 dominates; its 0.03 % frequency offset (stretched geometry) alone drifts the phase
    # by 0.013 rad over 0.2 s, ~0.8 % RMS; measured 0.69 %
    assert rms(a - b) < 0.02 * rms(b)


@pytest.mark.crosssim
def test_spin_up_lag_is_the_quasi_static_euler_force_deflection():
    spin = Spin(SPIN.omega, ramp_time=0.2)  # slow against mode 1 (30 ms): quasi-static
    plant = ExudynPlant(PlantSpec(spin=spin))
    tip = tip_history(plant, TipLoad(0.0), 2000)
    plant.close()
    t = np.arange(tip.size) * plant.spec.control_period
    # Euler force -rho A alpha x on a cantilever: tip deflection 11 q0 L^4 / (120 EI), q0 at the tip
    expected = np.array([-11 * BEAM.rho_A * spin.acceleration(s) * BEAM.length**5 / (120 * BEAM.EI) for s in t])
    late = t >= 0.05
    assert tip[late].mean() == pytest.approx(expected[late].mean(), rel=0.05)


def test_impulse_gives_the_fe_velocity_field():
    spec = PlantSpec(spin=SPIN)
    initial = Impulse(x=BEAM.length / 6, impulse=0.01)
    exudyn, fe = ExudynPlant(spec), FEPlant(spec, elements=12)
    exudyn.reset(initial)
    fe.reset(initial)
    a, b = nodal_field(exudyn), nodal_field(fe)
    exudyn.close()
    # same Hermite transverse mass (ANCF's is M^ (x) I2), so M^-1 J agrees to round-off
    scale = np.abs(b.w_rate).max()
    np.testing.assert_allclose(a.w_rate, b.w_rate, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(a.slope_rate, b.slope_rate, rtol=0, atol=1e-9 * np.abs(b.slope_rate).max())
    assert np.abs(a.w).max() < 1e-12


@pytest.mark.parametrize("elements", [12, 24])
def test_modal_displacement_round_trips_through_the_nodal_field(elements):
    spec = PlantSpec(spin=SPIN)
    x = np.asarray(spec.layout.field_x)
    shape = np.stack([1e-3 * (x**2 - x**3 / 3), 1e-3 * (2 * x - x**2)], -1)  # clamped at x = 0
    plant = ExudynPlant(spec, elements=elements)
    plant.reset(ModalDisplacement(mode=1, shape=shape))
    field = nodal_field(plant)
    plant.close()
    np.testing.assert_allclose(field.w, shape[:, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(field.slope, shape[:, 1], rtol=0, atol=1e-15)
    assert np.abs(field.w_rate).max() < 1e-12 and np.abs(field.slope_rate).max() < 1e-12


@pytest.mark.crosssim
def test_runs_are_bit_identical_and_plants_independent():
    spec = PlantSpec(spin=SPIN, damping_ratio=0.02)
    a, b = ExudynPlant(spec), ExudynPlant(spec)
    force_a, force_b = (lambda k: 5 * np.sin(0.05 * k)), (lambda k: -3.0)
    first = tip_history(a, TipLoad(), 400, force_a)
    again = tip_history(a, TipLoad(), 400, force_a)  # same plant after reset
    # the two plants stepped in turn: their symbolic force values must not mix
    ya, yb = [a.reset(TipLoad())[0][0]], [b.reset(TipLoad())[0][0]]
    for k in range(400):
        ya.append(a.step(np.array([force_a(k)]))[0][0])
        yb.append(b.step(np.array([force_b(k)]))[0][0])
    alone_b = tip_history(ExudynPlant(spec), TipLoad(), 400, force_b)
    a.close()
    b.close()
    assert np.array_equal(first, again)
    assert np.array_equal(first, np.array(ya))
    assert np.array_equal(np.array(yb), alone_b)


@pytest.mark.parametrize("force, reason", [(1e7, "Newton"), (1e6, "beyond the bound")])
def test_absurd_force_raises_plant_diverged_and_reset_recovers(force, reason, capfd):
    plant = ExudynPlant(PlantSpec(spin=SPIN))
    y0, _ = plant.reset(TipLoad())
    with pytest.raises(PlantDiverged, match=reason) as caught:
        for _ in range(100):
            plant.step(np.array([force]))
    assert caught.value.plant == "exudyn" and caught.value.time > 0
    assert np.array_equal(plant.reset(TipLoad())[0], y0)
    plant.close()
    assert capfd.readouterr() == ("", "")  # Exudyn's failure banner is silenced


def test_bad_forces_are_refused():
    plant = ExudynPlant(PlantSpec(spin=SPIN))
    plant.reset(TipLoad())
    with pytest.raises(PlantDiverged, match="non-finite"):
        plant.step(np.array([np.nan]))
    with pytest.raises(InputError, match="actuator forces"):
        plant.step(np.zeros(2))
    plant.close()


@pytest.mark.parametrize("hub_radius", [0.0, 0.2])
def test_flapwise_modes_match_the_fe_flapwise_model(hub_radius):
    """The planar ANCF cable in the plane of beam and spin axis, rotating frame: centrifugal
    stiffening, no softening of the flap co-ordinate, no Coriolis. Its modes are the FE flapwise
    model's (stiffened: 4.797 at eta = 3, against 3.744 in-plane), to the 12-element mesh error."""
    beam = Beam(plane="flapwise", hub_radius=hub_radius)
    spec = PlantSpec(beam=beam, spin=Spin(3 * beam.frequency_scale))
    lam = np.array(modes(spec, 4)["lambda"])
    fe, _ = natural_frequencies(beam, spec.spin.omega, elements=48, axial=True, count=4)
    np.testing.assert_allclose(lam, fe, rtol=6e-4)
    inplane = natural_frequencies(Beam(hub_radius=hub_radius), 3 * Beam().frequency_scale, elements=24, count=1)[0]
    assert lam[0] > inplane[0] + 0.9  # no spin softening of the flap co-ordinate


@pytest.mark.crosssim
def test_flapwise_open_loop_matches_the_fe_plant():
    """Released from a 1 mm flapwise tip deflection (10 N would bend the thin side 7 cm), undamped:
    the two damping laws differ (Kelvin-Voigt on mode 1 damps mode 2 by 16 %, and the start
    excites mode 2), which alone makes 2.7 % of waveform difference at 2 %."""
    beam = BEAM.with_plane("flapwise")
    spec = PlantSpec(beam=beam, spin=Spin(3 * beam.frequency_scale))
    a = tip_history(ExudynPlant(spec), TipDeflection(1e-3), 4000)
    b = tip_history(FEPlant(spec), TipDeflection(1e-3), 4000)
    assert a[0] == pytest.approx(1e-3, rel=1e-8)
    assert rms(a - b) < 2e-3 * rms(b)  # 0.2 s, 0.8 periods of mode 1; measured 2.5e-4 (mesh and step)


def test_flapwise_spin_up_is_refused():
    """In the registry's words, which the study check says before any plant is built."""
    from plants.registry import PLANTS

    beam = BEAM.with_plane("flapwise")
    with pytest.raises(InputError, match="rotating at a constant rate") as refused:
        ExudynPlant(PlantSpec(beam=beam, spin=Spin(10.0, ramp_time=0.5)))
    assert str(refused.value) == PLANTS["exudyn"].refusal(True, "flapwise")
    assert PLANTS["exudyn"].refusal(True, "inplane") is None and PLANTS["exudyn"].refusal(False, "flapwise") is None


def test_physics_step_must_divide_the_control_period():
    with pytest.raises(InputError, match="integer multiple"):
        ExudynPlant(PlantSpec(spin=SPIN), physics_step=2e-5)  # 50 us / 20 us = 2.5
    assert ExudynPlant(PlantSpec(spin=SPIN), physics_step=5e-5).physics_step == 5e-5


def test_writes_no_files_and_prints_nothing(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    spec = PlantSpec(spin=SPIN, damping_ratio=0.013)  # uncached: calibration, static and eigen solves run here
    plant = ExudynPlant(spec)
    plant.reset(TipLoad(7.5))
    for _ in range(10):
        plant.step(np.ones(1))
    modes(spec, 4)
    plant.close()
    assert list(tmp_path.iterdir()) == []
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_ctrl_c_inside_the_solver_reaches_the_harness_as_keyboard_interrupt():
    """Exudyn's C++ solver hands Python's pending KeyboardInterrupt back wrapped in a SystemError."""
    plant = ExudynPlant(PlantSpec())

    def interrupted_solve():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise SystemError("SolveSteps returned a result with an exception set") from None

    with pytest.raises(KeyboardInterrupt):
        plant._run(interrupted_solve, 0.0)


@pytest.mark.parametrize("deflection", [1e-3, 0.2])
def test_tip_deflection_start_is_geometrically_exact(deflection):
    """The start holds the tip where asked; the tip force it needs is the linear FE plant's at
    1 mm (0.05 %) and departs from it by 4 % at 20 % of the length: geometric stiffening, which
    the linear plant lacks (the amplitude studies rest on this difference)."""
    from plants.exudyn.model import _static_state
    from plants.protocol import tip_force_for

    spec = PlantSpec(spin=SPIN)
    y, _ = ExudynPlant(spec).reset(TipDeflection(deflection))
    assert y[0] == pytest.approx(deflection, rel=1e-8)
    fe = FEPlant(spec)
    linear = deflection / fe.tip_deflection(fe.initial_state(TipLoad(1.0)))
    force = tip_force_for(lambda f: _static_state(BEAM, SPIN.omega, 12, f)[-3], deflection, "exudyn")
    departure = force / linear - 1
    assert abs(departure) < 1e-3 if deflection < 0.01 else 0.02 < departure < 0.08


@pytest.mark.crosssim
def test_large_deflection_keeps_the_objective_modal_law_through_the_held_remainder(monkeypatch):
    """At constant spin the modal law is D in the generic object plus the strain-rate remainder
    (second order in the deflection) held over each control period. Released from 0.2 L, 20 ms:
    the 25 us plant's tip is 1.4e-4 (rms over the swing) from the 5 us plant's; without the
    remainder 3.1e-2 (D alone damps the large deflection's rotations and foreshortening)."""
    spec = PlantSpec(spin=SPIN, damping_ratio=0.02)
    reference = tip_history(ExudynPlant(spec, physics_step=5e-6), TipDeflection(0.2), 400)
    swing = rms(reference - reference.mean())
    held = tip_history(ExudynPlant(spec), TipDeflection(0.2), 400)
    monkeypatch.setattr(ExudynPlant, "_strain_remainder", lambda self, q=None, v=None: None)
    linear_only = tip_history(ExudynPlant(spec), TipDeflection(0.2), 400)
    assert rms(held - reference) < 1.5e-3 * swing
    assert rms(linear_only - reference) > 10 * rms(held - reference)
