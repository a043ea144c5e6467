"""The FE stability map of sweeps/spin_rate.toml (its [stability] section): wall time on a
LocalCluster, against the goal of 10 s on 2 cores; with --verify, the reduced plant's abscissa
error against the full-order map on every point (the figure the sweep file states).

    python benches/bench_stability_map.py [--workers N] [--verify]

Times are from the first task submitted to the last row on disk (Parquet included); the
cluster's start-up (worker processes, imports) is printed apart."""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from harness.parallel import machine_cores  # noqa: E402
from harness.sweep.execute import Dataset, dask_client, run_sweep  # noqa: E402
from harness.sweep.spec import Section, SweepSpec, load_sweep  # noqa: E402

GOAL_S = 10.0
GOAL_ERROR = 1e-3  # 1/s
SWEEP = Path(__file__).resolve().parents[1] / "sweeps" / "spin_rate.toml"


def stability_spec(full_order: bool = False) -> SweepSpec:
    spec = load_sweep(SWEEP)
    section = next(s for s in spec.sections if s.name == "stability")
    points = tuple(replace(p, plant_modes=None) for p in section.points) if full_order else section.points
    return SweepSpec(name="map", path=SWEEP, per_point_limit=spec.per_point_limit,
                     sections=(Section(name="stability", points=points, varying=section.varying),))


def timed_map(client, spec: SweepSpec) -> tuple[float, dict[str, float]]:
    """(wall s, key -> abscissa) of one fresh evaluation of ``spec`` on ``client``."""
    with tempfile.TemporaryDirectory() as tmp:
        dataset = Dataset(Path(tmp))
        started = time.perf_counter()
        run_sweep(spec, dataset, client, progress=None)
        wall = time.perf_counter() - started
        return wall, {r["key"]: r["spectral_abscissa"] for r in dataset.rows()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=machine_cores())
    parser.add_argument("--verify", action="store_true", help="also the full-order map, and the largest abscissa error")
    args = parser.parse_args()
    reduced = stability_spec()
    modes = reduced.points[0].plant_modes
    started = time.perf_counter()
    with dask_client(workers=args.workers) as client:
        client.run(importlib.import_module, "harness.sweep.execute")
        startup = time.perf_counter() - started
        wall, values = timed_map(client, reduced)
        print(f"FE stability map, {len(reduced.points)} points ({modes or 'all'} planar modes): {wall:.1f} s on "
              f"{args.workers} worker(s) (goal <= {GOAL_S:g} s on 2 cores: {'ok' if wall <= GOAL_S else 'MISSED'}); "
              f"cluster start-up {startup:.1f} s apart")
        if args.verify:
            full = stability_spec(full_order=True)
            wall_full, exact = timed_map(client, full)
            errors = np.array([abs(values[r.key] - exact[f.key]) for r, f in zip(reduced.points, full.points, strict=True)])
            worst = reduced.points[int(np.argmax(errors))].scenario
            print(f"full-order map: {wall_full:.1f} s; largest abscissa error of the reduced map {errors.max():.2e} 1/s "
                  f"(goal < {GOAL_ERROR:g}: {'ok' if errors.max() < GOAL_ERROR else 'MISSED'}) at eta = {worst.eta:g}, "
                  f"EI x {worst.ei_factor:g}, damping {worst.damping:g}, scheme {worst.scheme}; median {np.median(errors):.1e}")


if __name__ == "__main__":
    main()
