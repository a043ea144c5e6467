"""Each plant's linearisation (as integrated and physics) on the default beam, cold (every cache
cleared, what the first run of a process pays) and warm, against a baseline in the same process:
simulating 50 ms (1000 control periods) of the same plant without control. The issue's bound:
under 1 s per plant."""

import functools
import time

import numpy as np
from timing import best_of

from plants.exudyn import analysis, model
from plants.protocol import PlantSpec, TipLoad
from plants.registry import make_plant

SPEC = PlantSpec(damping_ratio=0.02)
STEPS = 1000


def clear_caches() -> None:
    for value in (*vars(model).values(), *vars(analysis).values()):
        if isinstance(value, functools._lru_cache_wrapper):
            value.cache_clear()


def cold(name: str) -> tuple[float, float]:
    """(build the plant, then linearise it) from cold caches [s]."""
    clear_caches()
    started = time.perf_counter()
    plant = make_plant(name, SPEC)
    built = time.perf_counter()
    plant.linearise()
    done = time.perf_counter()
    plant.close()
    return built - started, done - built


def simulate(name: str) -> float:
    plant = make_plant(name, SPEC)
    plant.reset(TipLoad())
    started = time.perf_counter()
    for _ in range(STEPS):
        plant.step(np.zeros(1))
    elapsed = time.perf_counter() - started
    plant.close()
    return elapsed


def main() -> None:
    print(f"{'plant':>7} {'build, cold [s]':>16} {'linearise, cold [s]':>20} {'build + linearise':>18} "
          f"{'linearise, warm [s]':>20} {'simulate 50 ms [s]':>19} {'cold total / 50 ms':>19}")
    for name in ("fe", "modal", "mujoco", "exudyn"):
        build, linearise = min((cold(name) for _ in range(3)), key=sum)
        plant = make_plant(name, SPEC)
        warm = best_of(plant.linearise, repeat=3)
        baseline = best_of(lambda n=name: simulate(n), repeat=2)
        print(f"{name:>7} {build:>16.3f} {linearise:>20.3f} {build + linearise:>18.3f} {warm:>20.2e} {baseline:>19.3f} "
              f"{(build + linearise) / baseline:>19.2f}")


if __name__ == "__main__":
    main()
