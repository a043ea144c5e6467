"""Closed-loop runner: one plant x one controller for a duration, buffered per step.

The runner knows the plant only through the protocol and the controller only through
reset/step. A divergence (PlantDiverged) ends the run early; what ran is kept and marked."""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from controllers.design import Design, design_controller
from controllers.runtime import DigitalController
from controllers.analysis import energy_parameters, sampled_abscissa, transition_poles
from controllers.scheduling import SCHEDULED, Schedule, controller_for, schedule
from harness.closed_loop.projection import ModalProjector
from harness.closed_loop.scenario import Scenario
from plants.beam import Beam, Layout, Spin
from plants.protocol import Plant, PlantDiverged
from plants.registry import make_plant


STABILITY_MARGIN = 1e-8  # 1/s: log|z|/T of the sampled loop is exact to ~1e-11 here
ENERGY_GROWTH = 1.01  # tolerated growth of the mean vibration energy, first to last 10 %


@dataclass
class RunResult:
    scenario: Scenario
    time: np.ndarray  # (n+1,)
    tip: np.ndarray  # (n+1,) first sensor
    force: np.ndarray  # (n+1, n_act); force[k] acts over [t_k, t_k+1]
    estimate: np.ndarray  # (n+1, 2s) observer state in the design's own modal co-ordinates
    observer_error: np.ndarray  # (n+1, 2s) projected true state minus estimate
    modal_state: np.ndarray  # (n+1, 2m) plant field projected on the rotating design modes
    controlled_energy: np.ndarray  # R_s
    residual_energy: np.ndarray  # R_r
    vibration_energy: np.ndarray  # J
    field: np.ndarray  # (n+1, 4, n_nodes) nodal field
    wall_s: float
    diverged: PlantDiverged | None = None
    interrupted: bool = False
    physics_step: float = 0.0
    spectral_abscissa: float | None = None  # of the sampled closed loop, linear plants only [1/s]

    @property
    def steps(self) -> int:
        return len(self.time) - 1

    def summary(self) -> dict:
        tenth = max(1, len(self.tip) // 10)
        rms_first, rms_last = (float(np.sqrt(np.mean(part**2))) for part in (self.tip[:tenth], self.tip[-tenth:]))
        finished = self.diverged is None and not self.interrupted
        if self.spectral_abscissa is not None:
            stable = finished and self.spectral_abscissa <= STABILITY_MARGIN
        else:  # nonlinear plants: the vibration energy must not grow over the run (after a spin-up's ramp)
            energy = self.vibration_energy[self.time > self.scenario.spin_up] if self.scenario.spin_up else self.vibration_energy
            window = max(1, len(energy) // 10)
            stable = finished and energy.size > 0 and np.mean(energy[-window:]) <= ENERGY_GROWTH * np.mean(energy[:window])
        s = self.scenario
        return {
            "plant": s.plant,
            "scheme": s.scheme,
            "damping": s.damping,
            "initial": s.initial,
            "eta": s.eta,
            "stable": bool(stable),
            "spectral_abscissa": self.spectral_abscissa,
            "diverged": self.diverged is not None,
            "interrupted": self.interrupted,
            "diverged_at": None if self.diverged is None else self.diverged.time,
            "error": None if self.diverged is None else str(self.diverged),
            "tip_rms_first": rms_first,
            "tip_rms_last": rms_last,
            "peak_force": float(np.max(np.abs(self.force))) if self.force.size else 0.0,
            "residual_energy_last": float(self.residual_energy[-1]),
            "controlled_energy_last": float(self.controlled_energy[-1]),
            "sim_s": float(self.time[-1]),
            "wall_s": self.wall_s,
            "physics_step": self.physics_step,
            "control_period": s.control_period,
        }


@functools.lru_cache(maxsize=64)
def _design(scheme: str, beam: Beam, spin: Spin, period: float, layout: Layout, options: tuple,
            points: int | None = None) -> Design | Schedule:
    if scheme == SCHEDULED:
        return schedule(beam, spin, layout=layout, control_period=period, **dict(options), **({"points": points} if points else {}))
    return design_controller(scheme, beam=beam, spin=spin, layout=layout, control_period=period, **dict(options))


def design_for(scenario: Scenario, scheme: str | None = None) -> Design | Schedule:
    """The scheme's design on the nominal beam at the scenario's spin (the scheduled scheme's
    designs along its spin profile), made once per process (designs are read-only: runs,
    validation and sweep workers share them)."""
    scheme = scheme or scenario.scheme
    if scheme == SCHEDULED:
        return _design(scheme, scenario.design_beam(), scenario.nominal_spin(), scenario.control_period, scenario.layout(),
                       scenario.design_options(), scenario.schedule_points)
    return _design(scheme, scenario.design_beam(), scenario.design_spin(), scenario.control_period, scenario.layout(),
                   scenario.design_options())


def energy_basis(scenario: Scenario) -> Design:
    """The rotating design (scheme 1 model): one modal basis for R_s, R_r across all plants."""
    return design_for(scenario, "rotating")


def sampled_loop_abscissa(scenario: Scenario, plant: Plant, controller: DigitalController) -> float | None:
    """Spectral abscissa [1/s] of the plant's linearisation closed by the digital controller, with
    the gain mismatches; None for a saturated loop (not linear) or a plant without a linear model."""
    if scenario.saturation is not None:
        return None
    lin = plant.linearise()
    if lin is None:
        return None
    z = transition_poles(lin.Phi, lin.Gamma * scenario.actuator_gain, scenario.sensor_gain * lin.C, controller)
    return sampled_abscissa(z, scenario.control_period)


def run_closed_loop(scenario: Scenario, *, plant: Plant | None = None, design: Design | None = None,
                    energy_design: Design | None = None) -> RunResult:
    """Run ``scenario``; a plant and designs may be passed in to reuse them across runs (the
    caller then closes the plant)."""
    owns_plant = plant is None
    if plant is None:
        plant = make_plant(scenario.plant, scenario.plant_spec(), **scenario.plant_options())
    design = design or design_for(scenario)
    controller = controller_for(design, scenario.control_period, scenario.delay_samples, scenario.saturation)
    energy_design = energy_design or (design if scenario.scheme in ("rotating", "published") else energy_basis(scenario))
    energy_projector = ModalProjector.for_model(energy_design.model)

    n = scenario.steps
    n_nodes = len(plant.spec.layout.field_x)
    times = np.zeros(n + 1)
    tips = np.zeros(n + 1)
    forces = np.zeros((n + 1, len(plant.spec.layout.actuator_x)))
    estimates = np.zeros((n + 1, 2 * design.controlled))
    fields = np.zeros((n + 1, 4, n_nodes))
    rng = np.random.default_rng(scenario.seed)
    noise = scenario.sensor_noise * rng.standard_normal((n + 1, len(plant.spec.layout.sensor_x)))

    abscissa = sampled_loop_abscissa(scenario, plant, controller)  # before the run: the steady state
    started = time.perf_counter()
    diverged = None
    interrupted = False
    complete = 0  # rows fully recorded: a divergence or Ctrl-C keeps exactly these
    sensor_gain, actuator_gain = scenario.sensor_gain, scenario.actuator_gain
    y, info = plant.reset(scenario.initial_condition(), seed=scenario.seed)
    controller.reset()
    try:
        for k in range(n + 1):
            times[k], tips[k] = info["time"], y[0]
            f = plant.nodal_field()
            row = fields[k]
            row[0], row[1], row[2], row[3] = f.w, f.slope, f.w_rate, f.slope_rate
            force = controller.step(sensor_gain * y + noise[k])
            estimates[k] = controller.estimate
            forces[k] = force
            complete = k + 1
            if k < n:
                y, info = plant.step(actuator_gain * force)
    except PlantDiverged as error:
        diverged = error
    except KeyboardInterrupt:  # keep what ran; the caller writes it and exits 130
        interrupted = True
    finally:
        wall = time.perf_counter() - started
        if owns_plant:
            plant.close()
    kept = max(complete, 1)
    fields = fields[:kept]
    modal = energy_projector.modal_state(*fields.transpose(1, 0, 2))
    controlled, residual = energy_parameters(energy_design.model, modal, energy_design.controlled)
    true_own = _own_modal_state(design, times[:kept], fields)
    return RunResult(
        scenario=scenario,
        time=times[:kept],
        tip=tips[:kept],
        force=forces[:kept],
        estimate=estimates[:kept],
        observer_error=true_own - estimates[:kept],
        modal_state=modal,
        controlled_energy=controlled,
        residual_energy=residual,
        vibration_energy=energy_projector.vibration_energy(*fields.transpose(1, 0, 2)),
        field=fields,
        wall_s=wall,
        diverged=diverged,
        interrupted=interrupted,
        physics_step=plant.physics_step,
        spectral_abscissa=abscissa,
    )


def _own_modal_state(design: Design | Schedule, times: np.ndarray, fields: np.ndarray) -> np.ndarray:
    """The plant's controlled-mode state in the design's own modal co-ordinates (a schedule's
    interpolated between its grid designs at the commanded spin rate, as its observer is)."""
    designs, weights = (design.designs, design.weights(np.array([design.spin.rate(t) for t in times]))) \
        if isinstance(design, Schedule) else ((design,), np.ones((len(times), 1)))
    state = 0.0
    for d, w in zip(designs, weights.T):
        projected = ModalProjector.for_model(d.model).modal_state(*fields.transpose(1, 0, 2))
        state = state + w[:, None] * projected[:, d.model.indices(range(d.controlled))]
    return state
