"""What a run's summary says: the tip-RMS windows, the stability verdict of a spin-up, and the
shared (cached) designs a run is made from; each check shown to be able to fail."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest

import harness.closed_loop.runner as runner
from harness.closed_loop.runner import design_for, mode1_period, run_closed_loop
from harness.model.scenario import Scenario
from plants.fe_model import natural_frequencies
from plants.protocol import PlantDiverged
from plants.registry import make_plant


@cache
def result(**fields):
    return run_closed_loop(Scenario(**fields))


def test_tip_rms_windows_hold_a_period_of_mode_1() -> None:
    """A 0.1 s run's tenth (10 ms) is a third of mode 1's period: its windows are a full period instead,
    and a run shorter than two periods has no first and last RMS (null) rather than phase-dependent ones."""
    s = Scenario(duration=0.1)
    lam = natural_frequencies(s.design_beam(), s.design_spin().omega, count=1)[0][0]
    period = 2 * math.pi / (lam * s.design_beam().frequency_scale)
    summary = result(duration=0.1).summary()
    assert period <= summary.tip_rms_window_s < period + 2 * s.control_period
    tip = result(duration=0.1).tip
    n = round(summary.tip_rms_window_s / s.control_period)
    assert summary.tip_rms_first == pytest.approx(np.sqrt(np.mean(tip[:n] ** 2)), rel=1e-12)
    short = result(duration=0.05).summary()
    assert short.tip_rms_first is None and short.tip_rms_last is None
    # long runs keep the tenth; a spin-up's window is mode 1's period at rest (its lowest rate)
    assert result(duration=0.5).summary().tip_rms_window_s == pytest.approx(0.05, rel=1e-9)
    assert mode1_period(Scenario(spin_up=0.1)) > mode1_period(Scenario())


def test_spin_up_stability_is_not_the_final_spin_abscissa() -> None:
    """A spin-up's loop is time-varying during the ramp: the final-spin abscissa alone would call a run
    whose vibration grows after the ramp stable. Constant spin: the abscissa is the verdict."""
    ramp = result(spin_up=0.05, duration=0.15)
    assert ramp.spectral_abscissa is not None and ramp.spectral_abscissa < 0
    assert ramp.summary().stable
    growing = replace(ramp, vibration_energy=np.exp(20 * ramp.time) * ramp.vibration_energy.max())
    assert not growing.summary().stable
    constant = result(duration=0.1)
    assert replace(constant, vibration_energy=np.exp(20 * constant.time)).summary().stable


def test_run_ending_inside_its_ramp_is_undecided(capsys, tmp_path) -> None:
    """Issue 24 (7): a run that ends inside its spin-up has no verdict (null, "UNDECIDED"), not "NOT
    stable" (which it printed even for the damped beam without control); a diverged one is not stable."""
    from harness.cli import main

    inside = result(spin_up=0.05, duration=0.02, scheme="off", initial="rest")
    assert inside.summary().stable is None
    assert replace(inside, diverged=PlantDiverged("fe", 0.01, "test")).summary().stable is False
    assert main(["run", "--spin-up", "0.05", "--duration", "0.02", "--scheme", "off", "--initial", "rest",
                 "--out", str(tmp_path)]) == 0
    assert "stability UNDECIDED (the run ends inside its 0.05 s spin-up" in capsys.readouterr().out


def test_cached_designs_are_read_only() -> None:
    design = design_for(Scenario())
    for name in ("A_s", "B_s", "C_s", "observer_gain", "controller_gain", "observer_poles", "added_damping"):
        array = getattr(design, name)
        assert not array.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            array[...] = 0.0


def test_a_given_plant_is_the_only_plant(monkeypatch) -> None:
    """run_closed_loop given a plant but no design builds no second plant (nor closes the caller's)."""
    scenario = Scenario(duration=0.01)
    plant = make_plant("fe", scenario.plant_spec())

    def refuse(*args, **kwargs):
        raise AssertionError("a second plant was built")

    monkeypatch.setattr(runner, "make_plant", refuse)
    assert run_closed_loop(scenario, plant=plant).steps == scenario.steps
    plant.reset(Scenario().initial_condition())  # still open: the caller closes it
    plant.close()


def test_the_golden_quantities_and_a_subset_row_name_summary_fields() -> None:
    """The golden values and robust's replay rows name fields of the one run-summary type; a
    misspelt name fails where it is asked for, not as a missing JSON key downstream."""
    from dataclasses import fields

    from harness.closed_loop.runner import RunSummary
    from harness.validation.golden import RUN_KEYS

    assert set(RUN_KEYS) <= {f.name for f in fields(RunSummary)}
    summary = result(duration=0.01).summary()
    assert list(summary.row("stable", "peak_force")) == ["stable", "peak_force"]
    with pytest.raises(KeyError):
        summary.row("tip_rms")
