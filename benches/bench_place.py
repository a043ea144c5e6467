"""`place` on the default grid (every design node for the actuator and the sensor, 13 x 13 on
the paper's beam): wall time against the goal of 30 s on 2 cores, and per layout against the
naive path in the same process (design_controller and the FE plants built again for each layout,
what the shared problem avoids), measured on a few layouts.

    python benches/bench_place.py [--workers N] [--naive K] [--serial]

The machine's load average is printed beside: on a shared machine the wall time is an upper bound;
--serial also gives the CPU time of the whole grid in one process (independent of the load)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from threadpoolctl import threadpool_limits  # noqa: E402

from controllers.analysis import sampled_abscissa, transition_poles  # noqa: E402
from controllers.design import design_controller  # noqa: E402
from controllers.margins import loop_margins  # noqa: E402
from controllers.runtime import DigitalController  # noqa: E402
from harness.model.scenario import Scenario  # noqa: E402
from harness.model.tables import PlacementTable  # noqa: E402
from harness.parallel import machine_cores  # noqa: E402
from harness.placement.advisor import place  # noqa: E402
from harness.placement.evaluate import evaluate  # noqa: E402
from plants.beam import Layout  # noqa: E402
from plants.registry import make_plant  # noqa: E402

GOAL_S = 30.0


def naive_layout(scenario: Scenario, layout: Layout) -> float:
    """One layout the direct way: its own design (design model included) and its own FE plants."""
    controller = DigitalController(design_controller(scenario.scheme, layout=layout), scenario.control_period)
    for damping in (0.0, scenario.damping):
        lin = make_plant("fe", replace(scenario.plant_spec(), layout=layout, damping_ratio=damping)).linearise()
        abscissa = sampled_abscissa(transition_poles(lin.Phi, lin.Gamma, lin.C, controller), scenario.control_period)
    loop_margins(lin.Phi, lin.Gamma, lin.C, controller)
    return abscissa


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=machine_cores())
    parser.add_argument("--naive", type=int, default=4, help="layouts timed on the naive path (0: none)")
    parser.add_argument("--serial", action="store_true", help="also the grid in one process (the ratio of the pool)")
    args = parser.parse_args()
    scenario = Scenario()
    candidates = PlacementTable().candidates(scenario.layout())
    load = os.getloadavg()[0]
    started = time.perf_counter()
    found = place(scenario, candidates, workers=args.workers)
    wall = time.perf_counter() - started
    n = found.evaluated
    print(f"place, default grid ({len(candidates.actuator_x)} x {len(candidates.sensor_x)} = {n} layouts): {wall:.1f} s on "
          f"{args.workers} worker(s) (goal <= {GOAL_S:g} s on 2 cores: {'ok' if wall <= GOAL_S else 'MISSED'}); "
          f"load average {load:.1f} on {os.cpu_count()} cores at the start")
    if args.serial:  # its CPU time is the work itself, whatever the load: on 2 free cores the pool needs about half
        started, cpu = time.perf_counter(), time.process_time()
        place(scenario, candidates, workers=1)
        serial, cpu = time.perf_counter() - started, time.process_time() - cpu
        print(f"  in one process: {serial:.1f} s ({serial / wall:.2f} x the pool's time), {cpu:.1f} s of CPU time "
              f"({cpu / 2:.1f} s a core on 2 cores)")
    if args.naive:  # the same layouts both ways, one BLAS thread, in this process
        designed = [r for r in found.rows if r["status"] == "designed"][: args.naive]
        problem = found.problem
        index = [problem.index_of(Layout(actuator_positions=tuple(r["actuator_x"]), sensor_positions=tuple(r["sensor_x"])))
                 for r in designed]
        with threadpool_limits(limits=1, user_api="blas"):
            started = time.perf_counter()
            for a, s in index:
                evaluate(problem, a, s)
            shared = (time.perf_counter() - started) / len(index)
            started = time.perf_counter()
            for r in designed:
                naive_layout(scenario, Layout(actuator_positions=tuple(r["actuator_x"]), sensor_positions=tuple(r["sensor_x"])))
            naive = (time.perf_counter() - started) / len(index)
        print(f"  per designed layout, one thread: {shared * 1e3:.0f} ms shared problem, {naive * 1e3:.0f} ms naive "
              f"(design model and FE plants per layout): {naive / shared:.1f} x")

if __name__ == "__main__":
    main()
