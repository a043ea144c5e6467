"""The scheduled scheme: its grid of designs, sign continuity, the interpolating runtime
controller, and the frozen-spin loop along a spin-up (the check that tells the schemes apart)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controllers.design import design_controller
from controllers.runtime import DigitalController
from controllers.scheduling import Schedule, ScheduledController, _continue_signs, flip_modes, schedule
from harness.closed_loop.runner import run_closed_loop
from harness.model.scenario import Scenario
from harness.model.study import load_study
from harness.study.sections import frozen_spin_path
from plants.beam import Beam, InputError, Spin

BEAM = Beam()
OMEGA = 3 * BEAM.frequency_scale
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def grid() -> Schedule:
    return schedule(BEAM, Spin(OMEGA, ramp_time=0.3), points=5)


def test_grid_spans_the_profile_evenly_in_omega_squared(grid):
    np.testing.assert_allclose(grid.rates**2, np.linspace(0.0, OMEGA**2, 5), rtol=1e-12, atol=1e-9)
    assert grid.final is grid.designs[-1] and grid.model is grid.designs[-1].model


def test_modes_keep_their_signs_along_the_grid(grid):
    fe = grid.designs[0].model.fe
    t = fe.transverse_dofs
    for a, b in zip(grid.designs, grid.designs[1:]):
        overlap = a.model.shapes[t].T @ fe.M[np.ix_(t, t)] @ b.model.shapes[t]
        assert np.all(np.diag(overlap) > 0.99)


def test_a_flipped_grid_design_is_flipped_back_and_a_reordered_one_refused(grid):
    previous, design = grid.designs[1], grid.designs[2]
    signs = np.array([1.0, -1.0, 1.0, -1.0, 1.0, 1.0])
    flipped = flip_modes(design, signs)
    assert not np.allclose(flipped.controller_gain, design.controller_gain)
    restored = _continue_signs(previous, flipped, float(grid.rates[2]))
    np.testing.assert_array_equal(restored.controller_gain, design.controller_gain)
    np.testing.assert_array_equal(restored.model.shapes, design.model.shapes)
    swapped = replace(design, model=replace(design.model, shapes=design.model.shapes[:, [1, 0, 2, 3, 4, 5]]))
    with pytest.raises(InputError, match="does not continue mode 1"):
        _continue_signs(previous, swapped, float(grid.rates[2]))


def test_flipping_the_modes_does_not_change_the_loop():
    """The sign of a modal co-ordinate is a convention: the forces a design computes do not depend on it."""
    scenario = Scenario(duration=0.02)
    design = design_controller("rotating")
    flipped = flip_modes(design, np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]))
    a, b = (run_closed_loop(scenario, design=d) for d in (design, flipped))
    np.testing.assert_allclose(a.force, b.force, rtol=1e-9, atol=1e-12 * np.abs(a.force).max())


def test_weights_are_linear_in_omega_squared_and_held_at_the_ends(grid):
    middle = np.sqrt(0.5 * (grid.rates[1] ** 2 + grid.rates[2] ** 2))
    w = grid.weights(np.array([0.0, middle, OMEGA, 2 * OMEGA]))
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    assert w[0, 0] == 1.0 and w[2, -1] == 1.0
    np.testing.assert_array_equal(w[2], w[3])  # held beyond the grid
    np.testing.assert_allclose(w[1, 1:3], [0.5, 0.5])


def test_controller_at_a_grid_rate_is_that_designs_controller(grid):
    controller = ScheduledController(grid, 5e-5)
    for k in (0, 2, 4):
        own = DigitalController(grid.designs[k], 5e-5)
        frozen = controller.frozen(float(grid.rates[k]))
        for name in ("Ad", "Bd", "Ld", "C", "K"):
            np.testing.assert_allclose(getattr(frozen, name), getattr(own, name), rtol=1e-12, atol=0)
        assert type(frozen) is DigitalController


def test_at_constant_spin_scheduled_is_the_rotating_scheme():
    a = run_closed_loop(Scenario(scheme="rotating", duration=0.02))
    b = run_closed_loop(Scenario(scheme="scheduled", duration=0.02))
    np.testing.assert_array_equal(a.force, b.force)
    np.testing.assert_array_equal(a.tip, b.tip)


def test_scheduled_controller_retunes_along_the_ramp(grid):
    controller = ScheduledController(grid, 5e-5)
    controller.reset()
    gains = []
    for _ in range(2000):  # 0.1 s
        controller.step(np.array([1e-3]))
        gains.append(controller.K.copy())
    assert not np.allclose(gains[0], gains[-1])  # the spin rose: the gain moved
    controller.reset()
    controller.step(np.array([1e-3]))
    np.testing.assert_array_equal(controller.K, gains[0])


def test_frozen_spin_abscissa_tells_the_schemes_apart():
    """The long beam (1.9 rad/s at rest, 6 rad/s final): the design at the final spin
    destabilises the slowly spinning beam (it diverges in the spin-up), the scheduled one holds
    every rate of the path, the one at rest every rate too; all of them lag more than the open beam."""
    study = load_study(ROOT / "studies" / "long_beam_spin_up.toml")
    rates = np.array([0.5, 3.0, 6.0])
    (rotating, _), (scheduled, lag), (nonrotating, _), (off, no_lag) = frozen_spin_path(
        [study.scenario(scheme=s) for s in ("rotating", "scheduled", "nonrotating", "off")], rates)
    assert rotating[0] > 0 and rotating[-1] < 0
    assert np.all(scheduled < 0) and np.all(nonrotating < 0) and np.all(off < 0)
    # and the static test that can fail: on this slow beam the designed loop softens it against the
    # Euler load (measured: the steady lag 2.2 times the open plant's at 3 rad/s), without control it is 1
    np.testing.assert_allclose(no_lag, 1.0, rtol=1e-9)
    assert np.all(lag > 1.5)


def test_scheduled_spin_up_on_the_fe_plant_holds_the_vibration_down():
    study = load_study(ROOT / "studies" / "spin_up.toml")
    off, on = (run_closed_loop(study.scenario(scheme=s, spin_up=0.1, duration=0.35)) for s in ("off", "scheduled"))
    late = off.time > 0.25
    assert on.summary().stable
    assert np.sqrt(np.mean(on.tip[late] ** 2)) < 0.75 * np.sqrt(np.mean(off.tip[late] ** 2))
