"""The main job's runs: every available plant x scheme x damping on the paper's beam at eta = 3,
recorded, with the agreement checks of each plant against the full-order FE plant."""

from __future__ import annotations

import time
from pathlib import Path

from harness.closed_loop.scenario import SCHEMES
from harness.validation.agreement import DAMPINGS, MODES, agreement, numerical_damping
from plants.damping import DEFAULT_DAMPING_MODEL

DEFAULT_PLANTS = ("fe", "modal", "exudyn", "mujoco")
DURATION = 0.5  # s: about 16 periods of mode 1
QUICK_DURATION = 0.1


def validation(plants: list[str], duration: float, out: Path, progress=None, damping_model: str = DEFAULT_DAMPING_MODEL) -> dict:
    """Run everything with one damping law on every plant, write the .rrd files, and return the
    validation.json payload, the runs and their loops ((plant, scheme, damping) -> RunResult, Loop)."""
    from harness.output.artifacts import save_arrays
    from harness.output.recording import write_recording
    from harness.closed_loop.runner import design_for, energy_basis, run_closed_loop
    from harness.closed_loop.scenario import Scenario
    from harness.paper.residual import residual_claim
    from harness.validation.loops import loop_of
    from plants.registry import PlantUnavailable, make_plant, plant_modes

    total = len(plants) * len(SCHEMES) * len(DAMPINGS)
    done = 0
    runs, results, unavailable, frequencies, modes, loops = [], {}, {}, {}, {}, {}
    energy_design = energy_basis(Scenario())
    interrupted = False
    try:
        for plant_name in plants:
            try:
                modes[plant_name] = {d: plant_modes(plant_name, Scenario(plant=plant_name, damping=d, damping_model=damping_model)
                                                    .plant_spec(), MODES) for d in DAMPINGS}
                frequencies[plant_name] = modes[plant_name][DAMPINGS[0]]["lambda"][:4]
            except PlantUnavailable as error:
                unavailable[plant_name] = str(error)
                done += len(SCHEMES) * len(DAMPINGS)
                _progress(progress, done, total, f"{plant_name}: unavailable ({error})")
                continue
            for damping in DAMPINGS:
                base = Scenario(plant=plant_name, damping=damping, damping_model=damping_model, duration=duration)
                plant = make_plant(plant_name, base.plant_spec())  # one plant per damping, reset per scheme
                for scheme in SCHEMES:
                    scenario = Scenario(plant=plant_name, scheme=scheme, damping=damping, damping_model=damping_model,
                                        duration=duration)
                    started = time.perf_counter()
                    result = run_closed_loop(scenario, plant=plant, design=design_for(scenario), energy_design=energy_design)
                    results[(plant_name, scheme, damping)] = result
                    loops[(plant_name, scheme, damping)] = loop_of(plant, result)
                    runs.append(result.summary() | loops[(plant_name, scheme, damping)].margins.row())
                    done += 1
                    _progress(progress, done, total,
                              f"{plant_name:>6} {scheme:>11} zeta={damping:<4g} {time.perf_counter() - started:6.2f} s"
                              + ("  DIVERGED" if result.diverged else ""))
                    if result.interrupted:
                        raise KeyboardInterrupt
                plant.close()
    except KeyboardInterrupt:  # write what ran, then let the caller exit 130
        interrupted = True
    recordings = {}
    for damping in DAMPINGS:
        chosen = [r for (p, s, d), r in results.items() if d == damping]
        if chosen:
            path = write_recording(out / f"validation_zeta{damping:g}.rrd", chosen)
            recordings[f"{damping:g}"] = str(path)
            for run in runs:
                if run["damping"] == damping:
                    run["rrd"] = str(path)
    if results:
        save_arrays(out / "validation.npz", list(results.values()))
    checks = agreement(results, modes, {key: loop.margins for key, loop in loops.items()})
    return {
        "duration": duration,
        "damping_model": damping_model,
        "plants": plants,
        "unavailable": unavailable,
        "frequencies": frequencies,
        "modes": {plant: {f"{d:g}": table for d, table in by_damping.items()} for plant, by_damping in modes.items()},
        "runs": runs,
        "agreement": [c.row() for c in checks],
        "numerical_damping": numerical_damping(results),
        "residual_claim": residual_claim(),
        "recordings": recordings,
        "interrupted": interrupted,
    }, results, loops


def _progress(stream, done: int, total: int, text: str) -> None:
    if stream is None:
        return
    width = 30
    filled = int(width * done / total) if total else width
    stream.write(f"[{'#' * filled}{'.' * (width - filled)}] {done:>2}/{total} {text}\n")
    stream.flush()
