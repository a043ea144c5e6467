"""Every stability verdict can fail: the linear verdict from each plant's linearisation, the flag
when the integrator decides it, the time-domain cross-check that catches a linearisation that
is wrong, and the agreement checks on the abscissa."""

from types import SimpleNamespace

import numpy as np
import pytest

from harness.closed_loop.growth import envelope_growth
from harness.closed_loop.runner import run_closed_loop
from harness.model.scenario import Scenario
from harness.validation.agreement import agreement, numerical_damping
from plants.exudyn import analysis, model
from plants.linear import zoh
from plants.protocol import Linearisation
from plants.registry import make_plant


def test_growth_fit_recovers_a_known_rate_and_states_its_resolution():
    t = np.arange(0, 2.0, 5e-5)
    period = 1 / 33
    clean = envelope_growth(t, np.exp(2 * 0.7 * t), period)
    assert clean.rate == pytest.approx(0.7, rel=1e-6) and clean.resolution < 1e-6
    beating = np.exp(2 * -3.0 * t) * (1 + 0.4 * np.cos(2 * np.pi * 1.3 * t))  # two close poles
    fit = envelope_growth(t, beating, period)
    assert abs(fit.rate + 3.0) < fit.resolution < 1.0
    assert np.isnan(envelope_growth(t[:1000], np.ones(1000), period).rate)  # 50 ms: not resolved


class LyingPlant:
    """The modal plant stepped with mode 5 growing at +20 1/s, linearised without that growth."""

    def __init__(self, spec):
        self._plant = make_plant("modal", spec)
        A = self._plant.A.copy()
        A[4, 4] = 2 * 20.0  # velocity row of mode 5: 2 Re(lambda) = +40 1/s instead of -2 zeta omega_5
        self._plant.Phi, self._plant.Gamma = zoh(A, self._plant.B, spec.control_period)
        self._honest = Linearisation(*zoh(self._plant.A, self._plant.B, spec.control_period), self._plant.C)

    def __getattr__(self, name):
        return getattr(self._plant, name)

    def linearise(self):
        return self._honest


def test_cross_check_catches_a_linearisation_that_hides_growth():
    scenario = Scenario(plant="modal", scheme="off", damping=0.02, duration=0.5)
    lying = run_closed_loop(scenario, plant=LyingPlant(scenario.plant_spec())).summary()
    honest = run_closed_loop(scenario).summary()
    assert lying.stable and lying.spectral_abscissa < 0  # what the linearisation claims
    assert lying.growth_rate == pytest.approx(20.0, rel=0.05)
    assert lying.verdicts_disagree and not honest.verdicts_disagree


def test_integrator_damping_that_hides_growth_is_flagged(monkeypatch):
    """Exudyn with spectral radius 0.9 (the earlier default): its integrator damps mode 6 enough to
    call the undamped scheme-1 loop stable, while its physics (and FE) say unstable."""
    analysis._linear.cache_clear()  # the linearisation is cached per plant configuration
    monkeypatch.setattr(model, "SPECTRAL_RADIUS", 0.9)
    try:
        damped = run_closed_loop(Scenario(plant="exudyn", damping=0.0, duration=0.002))
    finally:
        monkeypatch.undo()
        analysis._linear.cache_clear()
    fe = run_closed_loop(Scenario(plant="fe", damping=0.0, duration=0.002))
    summary = damped.summary()
    assert summary.spectral_abscissa < 0 < summary.physics_abscissa
    assert summary.stable and summary.integrator_decides
    flags = numerical_damping({("exudyn", "rotating", 0.0): damped, ("fe", "rotating", 0.0): fe})
    assert flags["exudyn"]["numerically_damped"]
    default = run_closed_loop(Scenario(plant="exudyn", damping=0.0, duration=0.002))
    assert not default.summary().integrator_decides
    assert not numerical_damping({("exudyn", "rotating", 0.0): default, ("fe", "rotating", 0.0): fe})["exudyn"]["numerically_damped"]


def _result(abscissa: float, physics: float | None = None, residual_energy=None) -> SimpleNamespace:
    energy = np.ones(10) if residual_energy is None else residual_energy
    return SimpleNamespace(spectral_abscissa=abscissa, physics_abscissa=abscissa if physics is None else physics,
                           tip=np.ones(energy.size), time=np.linspace(0.0, 0.1, energy.size), residual_energy=energy,
                           growth=SimpleNamespace(rate=np.nan), diverged=None, modal_state=np.ones((energy.size, 4)),
                           scenario=Scenario())


@pytest.mark.parametrize("abscissa, physics, failing", [
    (0.0037, None, set()), (-0.0036, None, {"sign", "relative"}), (0.0025, None, {"relative"}),
    (0.0033, None, {"relative"}),  # -15 %: past the chain's physics floor (6 %) ...
    (0.0033, 0.0038, set()),  # ... unless its own integrator explains it (-13 % of FE's abscissa)
    (0.0015, 0.0039, {"relative"}),  # -62 %, all of it the integrator's: numerically damped, not explained
])
def test_abscissa_checks_fail_on_another_sign_or_size(abscissa, physics, failing):
    table = {"lambda": [1.0] * 6, "zeta": [0.02] * 6}
    modes = {"fe": {0.0: table, 0.02: table}, "mujoco": {0.0: table, 0.02: table}}
    results = {("fe", "rotating", 0.0): _result(0.0039), ("mujoco", "rotating", 0.0): _result(abscissa, physics)}
    checks = [c for c in agreement(results, modes, {}) if "spectral-abscissa" in c.name]
    failed = {("sign" if "sign" in c.name else "relative") for c in checks if not c.passed}
    assert failed == failing


@pytest.mark.parametrize("axial, passes", [(78.9, True), (80.66, False)])
def test_damping_ratio_tolerance_follows_the_axial_mode_offset(axial, passes):
    """robot_link_payload's numbers: FE's mode-1 ratio 2.9e-4 below its inextensible model's, the
    first axial mode at lambda 80.66; a plant 1.46e-5 off passes only if its axial mode's offset explains it."""
    fe = {"lambda": [1.58] * 6, "zeta": [0.02 * (1 - 2.9e-4)] * 6, "axial_lambda": [80.66],
          "zeta_inextensible": [0.02] * 6}
    plant = fe | {"zeta": [0.02 * (1 - 2.9e-4) * (1 - 1.46e-5)] * 6, "axial_lambda": [axial]}
    checks = [c for c in agreement({}, {"fe": {0.02: fe}, "exudyn": {0.02: plant}}, {}) if c.name == "zeta_1 relative difference"]
    assert len(checks) == 1 and checks[0].passed == passes
    assert "axial-mode offset" in checks[0].reason


def test_damping_ratio_tolerance_stays_bounded_near_a_veering():
    """With the axial mode at mode 1's frequency the first-order factor has no bound: the tolerance
    stops at three times FE's whole Coriolis shift, so a plant 1e-3 off still fails."""
    from harness.validation.agreement import coriolis_tolerance

    fe = {"lambda": [80.0], "zeta": [0.02 * (1 - 2.9e-4)], "axial_lambda": [80.66], "zeta_inextensible": [0.02]}
    bound, _ = coriolis_tolerance(fe | {"axial_lambda": [78.9]}, fe, 0, 1e-5)
    assert bound == pytest.approx(3 * 2.9e-4, rel=1e-6) and bound < 1e-3


def test_final_residual_energy_is_read_over_a_mode_1_period():
    """Two plants whose residual energy swings with mode 1 (the quasi-static response to the control
    force) at another phase: over the last mode-1 period their levels agree; the last 10 % reads
    a factor of 1.5 between them."""
    time = np.linspace(0.0, 0.1, 2001)
    omega_1 = 2 * np.pi / 0.03
    swing = [1 + 0.9 * np.sin(omega_1 * time + phase) for phase in (0.0, 2.0)]
    fe, other = (_result(-1.0, residual_energy=e) for e in swing)
    table = {"lambda": [omega_1 / Scenario().design_beam().frequency_scale] * 6, "zeta": [0.02] * 6}
    results = {("fe", "rotating", 0.02): fe, ("exudyn", "rotating", 0.02): other}
    (check,) = [c for c in agreement(results, {"fe": {0.02: table}, "exudyn": {0.02: table}}, {}) if "residual-energy" in c.name]
    assert abs(check.value) < 0.01  # the window's one extra sample
    tail = slice(-200, None)
    assert abs(np.log2(swing[1][tail].mean() / swing[0][tail].mean())) > 0.5


def test_saturated_runs_are_marked_not_linear():
    summary = run_closed_loop(Scenario(saturation=1.0, duration=0.005)).summary()
    assert not summary.linear and np.isfinite(summary.spectral_abscissa)
    assert run_closed_loop(Scenario(duration=0.005)).summary().linear


def test_a_divergence_survives_the_trip_back_from_a_worker_process():
    """validate's workers return diverged runs (the long beam's rotating scheme): the error must unpickle."""
    import pickle

    from plants.protocol import PlantDiverged

    error = pickle.loads(pickle.dumps(PlantDiverged("mujoco", 5.9, "deflection bound")))
    assert (error.plant, error.time, error.reason) == ("mujoco", 5.9, "deflection bound")
