"""Sweep throughput on the FE plant: a plain serial loop against the LocalCluster, and the
vectorised stability path against time simulation.

    python benches/bench_sweep.py [--workers N] [--map-points N] [--duration S]

BLAS is pinned to one thread here, as the Dask nanny pins it in every worker, so the serial and
parallel figures compare like with like (threaded BLAS on these small matrices is slower anyway)."""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from harness.closed_loop.runner import run_closed_loop  # noqa: E402
from harness.model.scenario import Scenario  # noqa: E402
from harness.sweep.execute import Dataset, dask_client, machine_cores, run_sweep, simulate_point  # noqa: E402
from harness.sweep.linear import stability_rows  # noqa: E402
from harness.sweep.spec import Point, Section, SweepSpec  # noqa: E402


def spec_of(points: list[Point], name: str) -> SweepSpec:
    section = Section(name="simulate" if points[0].method == "simulate" else "stability", points=tuple(points), varying=())
    return SweepSpec(name=name, path=Path(name), per_point_limit=600.0, sections=(section,))


def timed(fn) -> float:
    started = time.perf_counter()
    fn()
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=machine_cores())
    parser.add_argument("--duration", type=float, default=0.1, help="simulated seconds per time-simulated point")
    parser.add_argument("--sim-points", type=int, default=48, help="time-simulated FE points (2 schemes x eta)")
    parser.add_argument("--map-points", type=int, default=2000, help="FE stability-map points (2 schemes x eta x EI)")
    args = parser.parse_args()

    etas = np.linspace(0.0, 10.0, max(1, args.sim_points // 2))
    simulated = [Point(Scenario(scheme=s, eta=round(float(e), 9), duration=args.duration), "simulate")
                 for e in etas for s in ("rotating", "nonrotating")]
    side = max(1, int(np.sqrt(args.map_points / 2)))
    grid = [Point(Scenario(scheme=s, eta=round(float(e), 9), ei_factor=round(float(f), 9)), "continuous")
            for e in np.linspace(0, 10, side) for f in np.linspace(0.8, 1.2, side) for s in ("rotating", "nonrotating")]
    print(f"FE plant, {len(simulated)} time-simulated points of {args.duration:g} s, {len(grid)} stability-map points, "
          f"{args.workers} worker(s) x 1 thread, {machine_cores()} core(s)")

    plain = timed(lambda: [run_closed_loop(p.scenario) for p in simulated])
    cached = timed(lambda: [simulate_point(p, 600.0) for p in simulated])
    vector_serial = timed(lambda: [stability_rows(grid[i:i + 128]) for i in range(0, len(grid), 128)])
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        with dask_client(workers=args.workers) as client:
            client.run(importlib.import_module, "harness.sweep.execute")  # imports are start-up, not throughput
            startup = time.perf_counter() - started
            sim_cluster = run_sweep(spec_of(simulated, "sim"), Dataset(Path(tmp) / "sim"), client, progress=None)
            map_cluster = run_sweep(spec_of(grid, "map"), Dataset(Path(tmp) / "map"), client, progress=None)
    n_sim, n_map = len(simulated), len(grid)
    rates = {
        "time simulation, plain serial loop (run_closed_loop per point)": n_sim / plain,
        "time simulation, serial with the sweep's per-process caches": n_sim / cached,
        f"time simulation, LocalCluster ({args.workers} workers)": sim_cluster.points_per_s,
        "vectorised stability, serial (one process)": n_map / vector_serial,
        f"vectorised stability, LocalCluster ({args.workers} workers)": map_cluster.points_per_s,
    }
    for name, rate in rates.items():
        print(f"  {name:<66s} {rate:9.2f} points/s")
    print(f"  LocalCluster start-up {startup:.1f} s (not counted above)")
    print(f"ratio cluster / plain serial loop (time simulation):     {sim_cluster.points_per_s / (n_sim / plain):6.2f}x")
    print(f"ratio cluster / cached serial loop (time simulation):    {sim_cluster.points_per_s / (n_sim / cached):6.2f}x")
    print(f"ratio vectorised / time simulation, serial:              {(n_map / vector_serial) / (n_sim / cached):6.1f}x")
    vector_gain = map_cluster.points_per_s / sim_cluster.points_per_s
    print(f"ratio vectorised / time simulation, cluster:             {vector_gain:6.1f}x")
    print(f"10,000-point FE stability map: {10000 / map_cluster.points_per_s:.0f} s on the cluster, "
          f"{10000 / (n_map / vector_serial):.0f} s serial; by time simulation "
          f"{10000 / sim_cluster.points_per_s / 60:.0f} min on the cluster ({args.duration:g} s runs)")


if __name__ == "__main__":
    main()
