"""Closed-loop cost per plant: wall seconds per simulated second, and the harness overhead as
the ratio of a closed-loop run's loop (controller, recording, nodal fields; the fused recurrence
for the linear plants) to the plant alone, in one process. Goal: at most 1.10 for every plant.

The plant alone is, for the linear plants (fe, modal), their bare recurrence x_{k+1} = Phi x_k +
Gamma F_k in a Python loop (what LinearPlant.step computes, without output or checks); for
Exudyn and MuJoCo, plant.step() with zero force (the simulator's steps with the plant's sensor
read-out and divergence check, nothing of the harness). Best of REPEAT, to damp other load.
BLAS on one thread, as validate runs. The simulators' plant alone has a goal of its own under the
default (modal) law, BARE_GOAL seconds per simulated second on the quiet machine (issue 21;
benches/bench_damping.py sets it against the Kelvin-Voigt law's)."""

import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

from harness.closed_loop.runner import run_closed_loop
from harness.model.scenario import Scenario
from plants.protocol import TipLoad
from plants.registry import PlantUnavailable, make_plant

DURATION = 0.5
REPEAT = 3
GOAL = 1.10
BARE_GOAL = {"exudyn": 4.0, "mujoco": 2.0}  # s per simulated second, plant alone


def bare(plant, steps: int) -> float:
    """Seconds for ``steps`` control periods of the plant alone (see the module docstring)."""
    plant.reset(TipLoad())
    zero = np.zeros(len(plant.spec.layout.actuator_x))
    lin = plant.linearise()
    started = time.perf_counter()
    if lin is not None and lin.exact:
        Phi, Gamma, x = lin.Phi, lin.Gamma, plant.snapshot()
        for _ in range(steps):
            x = Phi @ x + Gamma @ zero
    else:
        for _ in range(steps):
            plant.step(zero)
    return time.perf_counter() - started


def overheads(plants: list[str], duration: float = DURATION, repeat: int = REPEAT) -> dict[str, tuple[float, float, float]]:
    """plant -> (closed-loop s/s, bare s/s, ratio), each the best of ``repeat``."""
    out = {}
    for name in plants:
        scenario = Scenario(plant=name, duration=duration)
        try:
            plant = make_plant(name, scenario.plant_spec())
        except PlantUnavailable as error:
            print(f"{name:>7} unavailable: {error}")
            continue
        t_bare = min(bare(plant, scenario.steps) for _ in range(repeat))
        t_loop = min(run_closed_loop(scenario, plant=plant).wall_s for _ in range(repeat))
        plant.close()
        out[name] = (t_loop / duration, t_bare / duration, t_loop / t_bare)
    return out


def main(plants: list[str]) -> None:
    print(f"{'plant':>7} {'closed loop [s/s]':>18} {'plant alone [s/s]':>18} {'overhead ratio':>15}  goal <= {GOAL:.2f}")
    with threadpool_limits(limits=1, user_api="blas"):  # as validate runs: small matrices, no thread contention
        measured = overheads(plants)
    for name, (loop, alone, ratio) in measured.items():
        alone_goal = f"  plant alone goal <= {BARE_GOAL[name]:g} s/s: {'ok' if alone <= BARE_GOAL[name] else 'MISSED'}" \
            if name in BARE_GOAL else ""
        print(f"{name:>7} {loop:>18.3f} {alone:>18.3f} {ratio:>15.3f}  {'ok' if ratio <= GOAL else 'MISSED'}{alone_goal}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["fe", "modal", "exudyn", "mujoco"])
