"""The loops of one plant at many trial parameter values, for several schemes at once.

A trial is a full set of parameter values. The plant's continuous model (A, B, C) depends on the
plant parameters only and is built once per trial (cached): on the FE plant from the harness's own
builder (harness.sweep.linear.plant_matrices), on a simulator by rebuilding it and taking its own
linearise()'s continuous physics (a ``model`` callable passed in, e.g. a Dask-backed cache). The
loop is closed for each scheme's nominal DigitalController through the exact modified hold. A
loop's spectrum depends on the gains' product only (scaling the controller's state by one gain's
ratio is a similarity), so each (plant, delay, gain product, scheme) is computed once per bench.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controllers.analysis import STABILITY_MARGIN
from plants.beam import InputError
from controllers.scheduling import ScheduledController, controller_for
from harness.closed_loop.delayed import abscissa_and_pole, delayed_hold, delayed_loop
from harness.closed_loop.runner import design_for
from harness.model.scenario import Scenario
from harness.robust.parameters import LOOP_GAINS, PARAMETERS, PLANT_PARAMETERS, perturbed
from plants.fe_model import natural_frequencies

Model = Callable[[Scenario], tuple[np.ndarray, np.ndarray, np.ndarray]]
MODE_LABELS = 12  # bending modes a critical pole is matched against


def fe_model(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from harness.sweep.linear import plant_matrices

    return plant_matrices(scenario)


def nominal_controller(scenario: Scenario):
    """The scheme's DigitalController as designed (a schedule's frozen at its final spin); a foreign
    controller as made (its linear model closes the loops: refused without one)."""
    if scenario.controller:
        from controllers.analysis import required_linear

        controller = scenario.make_controller()
        try:
            required_linear(controller)
        except InputError as error:
            raise InputError(f"{error}; robust's margins need one") from None
        return controller
    controller = controller_for(design_for(scenario), scenario.control_period, scenario.delay_samples)
    if isinstance(controller, ScheduledController):
        return controller.frozen(scenario.nominal_spin().omega)
    return controller


@dataclass(frozen=True)
class Point:
    """One loop's verdict at a trial: abscissa [1/s] and its critical pole."""

    abscissa: float
    pole: complex

    @property
    def stable(self) -> bool:
        return self.abscissa <= STABILITY_MARGIN


class Bench:
    """Trials of one plant for ``schemes`` (all sharing the scenario's beam, spin and layout)."""

    def __init__(self, scenario: Scenario, schemes: tuple[str, ...], model: Model = fe_model, cache: int = 256) -> None:
        self.scenario = scenario
        self.schemes = schemes
        self.period = scenario.control_period
        self.controllers = {s: nominal_controller(perturbed(scenario, {"scheme": s})) for s in schemes}
        self._model = functools.lru_cache(maxsize=cache)(self._build)
        self._model_of = model
        self._hold = functools.lru_cache(maxsize=cache)(self._delayed)
        self._points: dict[tuple, Point] = {}
        self.evaluations = 0

    def _build(self, key: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._model_of(perturbed(self.scenario, dict(key)))

    def _delayed(self, key: tuple, delay: float):
        A, B, C = self._model(key)
        return delayed_hold(A, B, self.period, delay), C

    def values(self, trial: dict[str, float]) -> dict[str, float]:
        """Every parameter's value: the trial's, else the scenario's."""
        return {name: float(trial.get(name, p.nominal(self.scenario))) for name, p in PARAMETERS.items()}

    def evaluate(self, trial: dict[str, float], schemes: tuple[str, ...] | None = None) -> dict[str, Point]:
        """Each scheme's loop at the trial (Scenario refuses an impossible value, InputError)."""
        v = self.values(trial)
        key = tuple((name, v[name]) for name in PLANT_PARAMETERS)
        gain = math.prod(v[g] for g in LOOP_GAINS)
        self.evaluations += 1
        out = {}
        for scheme in schemes or self.schemes:
            loop = (key, v["delay"], gain, scheme)
            if loop not in self._points:
                hold, C = self._hold(key, v["delay"])
                T = delayed_loop(hold, C, self.controllers[scheme], gain)
                self._points[loop] = Point(*abscissa_and_pole(T, self.period))
            out[scheme] = self._points[loop]
        return out

    def abscissa(self, scheme: str, trial: dict[str, float]) -> float:
        return self.evaluate(trial, (scheme,))[scheme].abscissa


@functools.lru_cache(maxsize=16)
def _mode_frequencies(scenario: Scenario) -> np.ndarray:
    spec = scenario.plant_spec()
    lam, _ = natural_frequencies(spec.beam, spec.spin.omega, count=MODE_LABELS)
    return lam * spec.beam.frequency_scale


def describe_pole(scenario: Scenario, pole: complex) -> dict:
    """The critical pole's frequency (the sampled loop's, below Nyquist) and the plant mode whose
    (aliased) frequency is nearest, at the trial's plant."""
    T = scenario.control_period
    omega = abs(math.atan2(pole.imag, pole.real)) / T
    modes = _mode_frequencies(scenario)
    aliased = np.abs((modes * T + np.pi) % (2 * np.pi) - np.pi) / T
    k = int(np.argmin(np.abs(aliased - omega)))
    scale = scenario.design_beam().frequency_scale
    return {"frequency_hz": omega / (2 * math.pi), "lambda": omega / scale, "mode": k + 1,
            "mode_hz": float(modes[k] / (2 * math.pi)), "aliased": bool(modes[k] * T > np.pi)}
