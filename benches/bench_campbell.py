"""`campbell` on each plant: 13 rates (eta 0..12, in-plane, 2 % damping), open loop and with the
scheduled scheme's loop, against a baseline in the same process: one plant built and linearised
at one rate (what each rate costs at least). The issue's bound: 13 rates on one plant in 60 s on 2 cores."""

import time

from timing import best_of

from harness.campbell.compute import campbell
from harness.model.scenario import Scenario
from harness.model.study import Study
from plants.registry import make_plant

ETAS = [float(e) for e in range(13)]


def one_rate(name: str) -> None:
    scenario = Scenario(plant=name, eta=6.0)
    plant = make_plant(name, scenario.plant_spec())
    plant.linearise()
    plant.close()


if __name__ == "__main__":
    for name in ("fe", "modal", "exudyn", "mujoco"):
        base = best_of(lambda name=name: one_rate(name), 3)
        started = time.perf_counter()
        campbell(Study(), name, ETAS)
        open_loop = time.perf_counter() - started
        started = time.perf_counter()
        campbell(Study(), name, ETAS, schemes=("scheduled",))
        closed = time.perf_counter() - started
        print(f"{name:7s} one rate {base:.3f} s; 13 rates open loop {open_loop:.2f} s ({open_loop / base:.0f}x), "
              f"with the scheduled loop {closed:.2f} s ({closed / base:.0f}x)")
