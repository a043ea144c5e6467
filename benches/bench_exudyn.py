"""Exudyn plant: wall time per simulated second of ExudynPlant.step (SolveSteps continuation,
one call per control period) and its overhead as a ratio to one uninterrupted SolveDynamic of
the same model, step and initial state in the same process; plus the integrator's frequency
error of modes 1-4 at the plant's step sizes, from the free response after a tip impulse."""

import os
import time

os.environ.setdefault("EXUDYN_NO_USER_SETTINGS", "1")

import exudyn as exu
import numpy as np

from plants.beam import Beam
from plants.exudyn import ExudynPlant, modes
from plants.protocol import Impulse, PlantSpec, TipLoad

DURATION = 0.2  # s simulated per timing
CASES = ((5e-5, 50e-6), (5e-5, 25e-6), (1e-4, 20e-6))  # (control period, physics step)


def wall(fn) -> float:
    started = time.perf_counter()
    fn()
    return time.perf_counter() - started


def timings(period: float, step: float) -> tuple[float, float]:
    """Wall seconds per simulated second: plant.step, and one SolveDynamic over the same time."""
    spec = PlantSpec(control_period=period)
    periods = round(DURATION / period)
    plant = ExudynPlant(spec, physics_step=step)
    force = np.ones(1)
    plant.reset(TipLoad())
    t_plant = wall(lambda: [plant.step(force) for _ in range(periods)])
    # the plant's own system and settings (after a fresh reset), integrated in one call
    plant.reset(TipLoad())
    plant._forces[0].SetValue(1.0)
    settings = plant._settings
    settings.timeIntegration.endTime = periods * period
    settings.timeIntegration.numberOfSteps = periods * round(period / step)
    t_dynamic = wall(lambda: exu.MainSolverImplicitSecondOrder().SolveSystem(plant._mbs, settings))
    plant.close()
    return t_plant / DURATION, t_dynamic / DURATION


def peak_frequencies(signal: np.ndarray, dt: float, guesses: np.ndarray) -> np.ndarray:
    """Spectral peak near each guess (Hann window, zero-padded FFT)."""
    padded = 2**22
    spectrum = np.abs(np.fft.rfft((signal - signal.mean()) * np.hanning(signal.size), padded))
    f = np.fft.rfftfreq(padded, dt)
    return np.array([f[np.argmax(spectrum * ((f > 0.97 * g) & (f < 1.03 * g)))] for g in guesses])


def tip_response(spec: PlantSpec, step: float, duration: float) -> np.ndarray:
    plant = ExudynPlant(spec, physics_step=step)
    y = [plant.reset(Impulse(x=spec.beam.length))[0][0]]
    y += [plant.step(np.zeros(1))[0][0] for _ in range(round(duration / spec.control_period))]
    plant.close()
    return np.array(y)


def main() -> None:
    print(
        f"{'control [ms]':>12} {'physics [us]':>12} {'plant.step [s/s]':>17} {'SolveDynamic [s/s]':>19} "
        f"{'overhead ratio':>15}"
    )
    for period, step in CASES:
        t_plant, t_dynamic = timings(period, step)
        print(
            f"{period * 1e3:>12.3g} {step * 1e6:>12.3g} {t_plant:>17.2f} {t_dynamic:>19.2f} {t_plant / t_dynamic:>15.2f}"
        )

    spec = PlantSpec()
    expected = np.array(modes(spec, 4)["hz"])
    duration = 0.2
    reference = peak_frequencies(tip_response(spec, 5e-6, duration), spec.control_period, expected)
    print(f"\nfrequency error of modes 1-4 vs a 5 us run, free response after a tip impulse ({duration:g} s):")
    print(
        f"  eigen [Hz]: {np.array2string(expected, precision=2)}; 5 us run vs eigen [%]: "
        f"{np.array2string(100 * (reference / expected - 1), precision=3)}"
    )
    for step in (50e-6, 25e-6):
        found = peak_frequencies(tip_response(spec, step, duration), spec.control_period, expected)
        print(f"  {step * 1e6:g} us [%]: {np.array2string(100 * (found / reference - 1), precision=3)}")
    print(f"\n(beam: eta = {spec.spin.omega / Beam().frequency_scale:.3g}, 12 ANCF elements)")


if __name__ == "__main__":
    main()
