"""Closed-loop cost per plant: wall seconds per simulated second, and the harness overhead as
the ratio of a closed-loop run (controller, projection buffers) to the same plant stepped with
zero force and no controller or logging, in one process."""

import sys
import time

import numpy as np

from harness.closed_loop.runner import run_closed_loop
from harness.closed_loop.scenario import Scenario
from plants.protocol import TipLoad
from plants.registry import PlantUnavailable, make_plant

DURATION = 0.5


def bare(plant, steps: int) -> float:
    plant.reset(TipLoad())
    zero = np.zeros(1)
    started = time.perf_counter()
    for _ in range(steps):
        plant.step(zero)
    return time.perf_counter() - started


def main(plants: list[str]) -> None:
    print(f"{'plant':>7} {'physics step [us]':>18} {'closed loop [s/s]':>18} {'bare steps [s/s]':>17} {'overhead ratio':>15}")
    for name in plants:
        scenario = Scenario(plant=name, duration=DURATION)
        try:
            plant = make_plant(name, scenario.plant_spec())
        except PlantUnavailable as error:
            print(f"{name:>7} unavailable: {error}")
            continue
        t_bare = bare(plant, scenario.steps)
        result = run_closed_loop(scenario, plant=plant)
        print(f"{name:>7} {plant.physics_step * 1e6:>18.1f} {result.wall_s / DURATION:>18.2f} {t_bare / DURATION:>17.2f} "
              f"{result.wall_s / t_bare:>15.2f}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["fe", "modal", "exudyn", "mujoco"])
