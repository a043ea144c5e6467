"""`python -m harness validate`: the main job.

Every available plant x schemes rotating, nonrotating, published, off x damping 0 and 2 %, on the
paper's beam at eta = 3, then agreement checks of each plant against the full-order FE plant."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.scenario import SCHEMES
from plants.registry import PLANTS

DEFAULT_PLANTS = ("fe", "modal", "exudyn", "mujoco")
DAMPINGS = (0.0, 0.02)
DURATION = 0.5  # s: about 16 periods of mode 1
QUICK_DURATION = 0.1
REFERENCE = "fe"

# Agreement tolerances against the FE plant, per plant: relative error of lambda_1..4,
# |closed-loop tip-RMS ratio - 1| and |log2 of the final residual-energy ratio| (designed
# schemes, both dampings). lambda: the modal plant is the 12-element mesh (mode 4 +0.05 %),
# Exudyn's ANCF matches the axial-coupled FE to 0.2 % (issue 5), MuJoCo's inextensible chain
# converges from above (+0.3 % on mode 4 at N = 24, no Coriolis stretch). Tip RMS over the run
# is dominated by mode 1 and its phase drift (measured within 0.5 %: 2 % allowed). Residual
# energy (modes 5-6) is a small quantity driven by spillover, mostly forced response: Exudyn
# and MuJoCo match their damping on mode 1 only (Kelvin-Voigt, so modes 5-6 are far more damped
# than the FE plant's 2 %) and their mode-5/6 frequencies differ, so a factor 2 is allowed
# (measured within a factor 1.4); the modal plant differs only by the modes above 6 (1 %).
TOLERANCES = {
    "modal": {"lambda": 1e-3, "tip_rms": 1e-3, "residual_energy": 0.05},
    "exudyn": {"lambda": 2e-3, "tip_rms": 0.02, "residual_energy": 1.0},
    "mujoco": {"lambda": 5e-3, "tip_rms": 0.02, "residual_energy": 1.0},
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_DURATION} s runs instead of {DURATION} s (CI)")
    parser.add_argument("--out", default="logs/validate", help="output folder (default logs/validate)")
    parser.add_argument("--plants", nargs="+", default=list(DEFAULT_PLANTS), help=f"plants to run (default {' '.join(DEFAULT_PLANTS)})")
    parser.add_argument("--strict", action="store_true", help="exit 1 if any agreement check fails")


@dataclass
class Check:
    plant: str
    name: str
    value: float
    tolerance: float

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.value) and abs(self.value) <= self.tolerance)

    def row(self) -> dict:
        return {"plant": self.plant, "check": self.name, "value": self.value, "tolerance": self.tolerance, "pass": self.passed}


def validation(plants: list[str], duration: float, out: Path, progress=None) -> dict:
    """Run everything, write the .rrd files, and return the validation.json payload."""
    from harness.artifacts import save_arrays
    from harness.recording import write_recording
    from harness.runner import design_for, energy_basis, run_closed_loop
    from harness.scenario import Scenario
    from plants.registry import PlantUnavailable, make_plant, plant_modes

    total = len(plants) * len(SCHEMES) * len(DAMPINGS)
    done = 0
    runs, results, unavailable, frequencies = [], {}, {}, {}
    energy_design = energy_basis(Scenario())
    interrupted = False
    try:
        for plant_name in plants:
            try:
                frequencies[plant_name] = plant_modes(plant_name, Scenario(plant=plant_name).plant_spec(), 4)["lambda"][:4]
            except PlantUnavailable as error:
                unavailable[plant_name] = str(error)
                done += len(SCHEMES) * len(DAMPINGS)
                _progress(progress, done, total, f"{plant_name}: unavailable ({error})")
                continue
            for damping in DAMPINGS:
                base = Scenario(plant=plant_name, damping=damping, duration=duration)
                plant = make_plant(plant_name, base.plant_spec())  # one plant per damping, reset per scheme
                for scheme in SCHEMES:
                    scenario = Scenario(plant=plant_name, scheme=scheme, damping=damping, duration=duration)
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
    checks = agreement(results, frequencies)
    return {
        "duration": duration,
        "plants": plants,
        "unavailable": unavailable,
        "frequencies": frequencies,
        "runs": runs,
        "agreement": [c.row() for c in checks],
        "recordings": recordings,
        "interrupted": interrupted,
    }, results


def agreement(results: dict, frequencies: dict) -> list[Check]:
    checks = []
    reference = frequencies.get(REFERENCE)
    for plant, tol in TOLERANCES.items():
        if plant not in frequencies or reference is None:
            continue
        for k, (lam, ref) in enumerate(zip(frequencies[plant], reference)):
            checks.append(Check(plant, f"lambda_{k + 1} relative error", lam / ref - 1, tol["lambda"]))
        for damping in DAMPINGS:
            for scheme in ("rotating", "nonrotating", "published"):
                mine, ref = results.get((plant, scheme, damping)), results.get((REFERENCE, scheme, damping))
                if mine is None or ref is None:
                    continue
                label = f"{scheme} zeta={damping:g}"
                checks.append(Check(plant, f"{label} tip-RMS ratio - 1", _rms(mine) / _rms(ref) - 1, tol["tip_rms"]))
                checks.append(Check(plant, f"{label} log2 final residual-energy ratio",
                                    float(np.log2(_tail(mine.residual_energy) / _tail(ref.residual_energy))),
                                    tol["residual_energy"]))
    return checks


def _rms(result) -> float:
    return float(np.sqrt(np.mean(result.tip**2)))


def _tail(values: np.ndarray) -> float:
    """Mean over the last 10 % of the run (the last sample alone sits on an oscillation)."""
    return float(np.mean(values[-max(1, len(values) // 10):]))


def _progress(stream, done: int, total: int, text: str) -> None:
    if stream is None:
        return
    width = 30
    filled = int(width * done / total) if total else width
    stream.write(f"[{'#' * filled}{'.' * (width - filled)}] {done:>2}/{total} {text}\n")
    stream.flush()


def run(args: argparse.Namespace) -> int:
    from harness.artifacts import output_dir, write_json
    from harness.report import agreement_table, write_report
    from plants.beam import InputError

    unknown = [p for p in args.plants if p not in PLANTS]
    if unknown:
        raise InputError(f"--plants takes {', '.join(PLANTS)}; got {', '.join(unknown)}")
    out = output_dir(args.out)
    duration = QUICK_DURATION if args.quick else DURATION
    payload, results = validation(args.plants, duration, out, progress=sys.stderr)
    write_json(out / "validation.json", payload)
    report = write_report(out, payload, results)
    print(agreement_table(payload["agreement"]))
    for name, reason in payload["unavailable"].items():
        print(f"{name}: {reason}")
    print(f"\nreport: {report}\nsummary: {out / 'validation.json'}")
    for damping, path in payload["recordings"].items():
        print(f"recording (damping {damping}): rerun {path}")
    if payload["interrupted"]:
        print("interrupted: the report, recordings and validation.json hold what ran", file=sys.stderr)
        return 130
    failed = [c for c in payload["agreement"] if not c["pass"]]
    if failed:
        print(f"{len(failed)} agreement check(s) outside tolerance")
    return 1 if (args.strict and failed) else 0
