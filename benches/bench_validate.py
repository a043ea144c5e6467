"""Wall time of `make validate` (`python -m harness validate --robustness`), as users wait for it.

    python benches/bench_validate.py [--quick] [--workers N] [--breakdown]

The command is run twice in one fresh folder: first with the simulators' trial cache cold (a
fresh clone's first run), then again (a rerun after a change to a study: the cache warm). Goal:
at most 30 s on the quiet 2-core machine. Printed beside it, for its runs (every plant x scheme x
damping): the sum of their bare plant-stepping times (bench_harness.bare: the linear plants'
recurrence, the simulators' plant.step with zero force; measured here, one plant at a time, on
one core), the least CPU time the runs can take, and of their own wall times (validation.json's
wall_s: the closed loops with their harness). --breakdown adds the CPU seconds of validate's
writes after the runs (recordings, arrays, each kind of report figure), timed one by one in this
process, and the stage table of the robustness section (`robust --plant PLANTS`, run here on its
default workers, its trial cache cold): per stage its tasks, when its first started and its last
ended (seconds from the command's start), their CPU seconds summed, and the loops' eigenvalue
problems they solved with those problems' CPU seconds (the searches fix how many: a scan point,
a Brent step, a direction, a sample point each one per scheme); "idle" is the cores' time no task
used between the first task's start and the last one's end."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_harness import bare  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from harness.model.defaults import (  # noqa: E402
    DAMPINGS,  # noqa: E402
    DURATION,
    QUICK_DURATION,
)
from harness.model.scenario import SCHEMES, Scenario  # noqa: E402
from harness.parallel import machine_cores  # noqa: E402
from harness.validation.run import DEFAULT_PLANTS  # noqa: E402
from plants.registry import make_plant  # noqa: E402

GOAL = 30.0  # s, make validate on the quiet 2-core machine
ROOT = Path(__file__).resolve().parents[1]


def bare_total(duration: float) -> float:
    """Sum over validate's runs of the plant stepped alone (each (plant, damping) measured once,
    the same for each of its schemes), BLAS on one thread as in validate."""
    total = 0.0
    with threadpool_limits(limits=1, user_api="blas"):
        for name in DEFAULT_PLANTS:
            for damping in DAMPINGS:
                scenario = Scenario(plant=name, damping=damping, duration=duration)
                plant = make_plant(name, scenario.plant_spec())
                total += len(SCHEMES) * bare(plant, scenario.steps)
                plant.close()
    return total


def validate_walls(quick: bool, workers: int) -> tuple[float, float, float]:
    """(the first run's wall s, the rerun's, the rerun's runs' own wall times summed)."""
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "harness", "validate", "--robustness", "--out", out, "--workers", str(workers)] \
            + (["--quick"] if quick else [])
        walls = []
        for _ in range(2):
            started = time.perf_counter()
            subprocess.run(command, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            walls.append(time.perf_counter() - started)
        runs = json.loads((Path(out) / "validation.json").read_text())["runs"]
        return walls[0], walls[1], sum(run["wall_s"] for run in runs)


def writes_breakdown(quick: bool) -> dict[str, float]:
    """CPU seconds per kind of validate's writes after the runs (its forked batch, run here one
    call at a time), the runs themselves on the default workers."""
    from harness.model.study import Study
    from harness.validation import run

    seconds: dict[str, float] = {}

    def timed(calls, workers):
        done = []
        for call in calls:
            started = time.process_time()
            done.append(call())
            name = getattr(call, "func", call).__name__
            seconds[name] = seconds.get(name, 0.0) + time.process_time() - started
        return done

    run.forked_map = timed  # the batch only: the runs keep their workers
    with tempfile.TemporaryDirectory() as out:
        run.validation(list(run.DEFAULT_PLANTS), QUICK_DURATION if quick else DURATION, Path(out), study=Study())
    return seconds


STAGES = ("nominal_task", "margins_task", "scores_task", "worst_task", "sample_task", "replay_scale_task", "replay_task",
          "share_task")


def _timed(task):
    """The task, returning (its result, name, start, end, CPU s, the loops' eigenvalue problems it
    solved (harness.robust.bench's abscissa_and_pole), their CPU s): run in the workers (pickled by
    value from here; each worker a single-threaded process)."""

    def timed(*args):
        from harness.robust import bench

        solve, loops = bench.abscissa_and_pole, [0, 0.0]

        def counted(T, period):
            cpu = time.process_time()
            try:
                return solve(T, period)
            finally:
                loops[0] += 1
                loops[1] += time.process_time() - cpu

        bench.abscissa_and_pole = counted
        started, cpu = time.time(), time.process_time()
        try:
            result = task(*args)
        finally:
            bench.abscissa_and_pole = solve
        return result, task.__name__, started, time.time(), time.process_time() - cpu, *loops

    return timed


def robust_breakdown(plants: list[str]) -> tuple[float, list[tuple]]:
    """(the section's wall s, rows (stage, tasks, first start, last end, CPU s)) of `robust --plant PLANTS`."""
    from harness.model.study import Study
    from harness.robust import analysis
    from harness.robust.parameters import PARAMETERS
    from harness.robust.run import default_schemes, robustness

    records = []
    submit, gather = analysis.Runner.submit, analysis.Runner.gather
    analysis.Runner.submit = lambda self, calls: submit(self, [(_timed(f) if f.__name__ in STAGES else f, *a) for f, *a in calls])

    def gathered(self, submitted):
        out = []
        for value in gather(self, submitted):
            if isinstance(value, tuple) and len(value) == 7 and value[1] in STAGES:
                records.append(value[1:])
                value = value[0]
            out.append(value)
        return out

    analysis.Runner.gather = gathered
    study = Study()
    scenario = study.scenario()
    started = time.time()
    with tempfile.TemporaryDirectory() as out:
        robustness(study, scenario, plants, default_schemes(scenario), tuple(PARAMETERS), Path(out))
    wall = time.time() - started
    analysis.Runner.submit, analysis.Runner.gather = submit, gather
    rows = []
    for stage in STAGES:
        mine = [r for r in records if r[0] == stage]
        if mine:
            rows.append((stage.removesuffix("_task"), len(mine), min(r[1] for r in mine) - started,
                         max(r[2] for r in mine) - started, sum(r[3] for r in mine), sum(r[4] for r in mine),
                         sum(r[5] for r in mine)))
    return wall, rows


def print_robust_breakdown(plants: list[str]) -> None:
    wall, rows = robust_breakdown(plants)
    cores = machine_cores()
    first, last = min(r[2] for r in rows), max(r[3] for r in rows)
    busy = sum(r[4] for r in rows)
    print(f"robust --plant {' '.join(plants)}: {wall:.1f} s wall on {cores} core(s); tasks from {first:.1f} s to {last:.1f} s, "
          f"{busy:.1f} CPU s, idle {cores * (last - first) - busy:.1f} core-s; after the tasks {wall - last:.1f} s")
    print(f"{'stage':<12} {'tasks':>5} {'from [s]':>9} {'to [s]':>8} {'CPU [s]':>8} {'loops':>6} {'their CPU [s]':>13}")
    for stage, tasks, begin, end, cpu, loops, loops_cpu in rows:
        print(f"{stage:<12} {tasks:>5} {begin:>9.1f} {end:>8.1f} {cpu:>8.1f} {loops:>6} {loops_cpu:>13.1f}")
    loops, loops_cpu = sum(r[5] for r in rows), sum(r[6] for r in rows)
    if loops:
        print(f"loops' eigenvalue problems: {loops}, {loops_cpu:.1f} CPU s ({1e3 * loops_cpu / loops:.1f} ms each), "
              f"{loops_cpu / cores:.1f} s on {cores} core(s) however they are packed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="validate --quick (0.1 s runs)")
    parser.add_argument("--workers", type=int, help="validate's worker processes (default: one per core)")
    parser.add_argument("--breakdown", action="store_true", help="also time validate's writes after the runs, one by one, "
                        "and the robustness section's stages")
    parser.add_argument("--robust-plants", nargs="+", default=["fe", "exudyn", "mujoco"],
                        help="the plants of the robustness stage table (default: validate's section's)")
    parser.add_argument("--robust-only", action="store_true", help="only the robustness stage table")
    args = parser.parse_args()
    if args.robust_only:
        print_robust_breakdown(args.robust_plants)
        return
    cores = args.workers or machine_cores()
    first, rerun, runs = validate_walls(args.quick, cores)
    stepping = bare_total(QUICK_DURATION if args.quick else DURATION)
    print(f"make validate (validate --robustness{' --quick' if args.quick else ''}): first run {first:.1f} s, rerun "
          f"{rerun:.1f} s wall on {cores} core(s) (goal <= {GOAL:g} s: {'ok' if max(first, rerun) <= GOAL else 'MISSED'}); "
          f"its runs: bare plant stepping {stepping:.1f} s summed ({stepping / cores:.1f} s per core), their own wall "
          f"{runs:.1f} s summed")
    if args.breakdown:
        seconds = writes_breakdown(args.quick)
        print(f"writes after the runs, CPU s: {sum(seconds.values()):.2f} (" + ", ".join(f"{k} {v:.2f}" for k, v in seconds.items()) + ")")
        print_robust_breakdown(args.robust_plants)


if __name__ == "__main__":
    main()
