"""The main job's runs: every available plant x scheme x damping of a study (the paper's beam at
eta = 3 by default), recorded, with the agreement checks of each plant against the full-order FE plant."""

from __future__ import annotations

import time
from pathlib import Path

from harness.validation.agreement import agreement

DEFAULT_PLANTS = ("fe", "modal", "exudyn", "mujoco")
DURATION = 0.5  # s: about 16 periods of mode 1
QUICK_DURATION = 0.1


def validation(plants: list[str], duration: float, out: Path, progress=None, study=None) -> dict:
    """Run everything, write the .rrd files, and return the validation.json payload."""
    from harness.output.artifacts import save_arrays
    from harness.output.recording import write_recording
    from harness.closed_loop.runner import design_for, energy_basis, run_closed_loop
    from harness.study.schema import Study
    from plants.registry import PlantUnavailable, make_plant, plant_modes

    study = study or Study()
    schemes, dampings = study.schemes(), study.damping_ratios()
    total = len(plants) * len(schemes) * len(dampings)
    done = 0
    runs, results, unavailable, frequencies = [], {}, {}, {}
    energy_design = energy_basis(study.scenario(duration=duration))
    interrupted = False
    try:
        for plant_name in plants:
            nominal = study.scenario(plant=plant_name)
            try:
                frequencies[plant_name] = plant_modes(plant_name, nominal.plant_spec(), 4, **modes_options(nominal))["lambda"][:4]
            except PlantUnavailable as error:
                unavailable[plant_name] = str(error)
                done += len(schemes) * len(dampings)
                _progress(progress, done, total, f"{plant_name}: unavailable ({error})")
                continue
            for damping in dampings:
                base = study.scenario(plant=plant_name, damping=damping, duration=duration)
                plant = make_plant(plant_name, base.plant_spec(), **base.plant_options())  # one plant per damping, reset per scheme
                for scheme in schemes:
                    scenario = study.scenario(plant=plant_name, scheme=scheme, damping=damping, duration=duration)
                    started = time.perf_counter()
                    result = run_closed_loop(scenario, plant=plant, design=design_for(scenario), energy_design=energy_design)
                    results[(plant_name, scheme, damping)] = result
                    runs.append(result.summary())
                    done += 1
                    _progress(progress, done, total,
                              f"{plant_name:>6} {scheme:>11} zeta={damping:<4g} {time.perf_counter() - started:6.2f} s"
                              + ("  DIVERGED" if result.diverged else ""))
                    if result.interrupted:
                        raise KeyboardInterrupt
                plant.close()
    except KeyboardInterrupt:  # write what ran, then let the caller exit 130
        interrupted = True
    rows = [c.row() for c in agreement(results, frequencies)]
    recordings = {}
    for damping in dampings:
        chosen = [r for (p, s, d), r in results.items() if d == damping]
        if chosen:
            # a row that names its damping goes to that recording only
            shown = [row for row in rows if row.get("damping", damping) == damping]
            path = write_recording(out / f"validation_zeta{damping:g}.rrd", chosen, agreement=shown,
                                   title=f"Validation, material damping {damping:g}")
            recordings[f"{damping:g}"] = str(path)
            for run in runs:
                if run["damping"] == damping:
                    run["rrd"] = str(path)
    if results:
        save_arrays(out / "validation.npz", list(results.values()))
    return {
        "study": study.name or "default",
        "description": study.description,
        "duration": duration,
        "plants": plants,
        "unavailable": unavailable,
        "frequencies": frequencies,
        "runs": runs,
        "agreement": rows,
        "recordings": recordings,
        "interrupted": interrupted,
    }, results


def modes_options(scenario) -> dict:
    """The plant options that its modes() function takes (its discretisation, not its stepping)."""
    return {k: v for k, v in scenario.plant_options().items() if k not in ("physics_step", "integrator")}


def _progress(stream, done: int, total: int, text: str) -> None:
    if stream is None:
        return
    width = 30
    filled = int(width * done / total) if total else width
    stream.write(f"[{'#' * filled}{'.' * (width - filled)}] {done:>2}/{total} {text}\n")
    stream.flush()
