"""Golden values of `validate --quick`: the regression suite's reference, its tolerances and its regeneration.

`python -m harness golden` (or `make golden`) reruns `validate --quick` and rewrites
tests/golden/validate_quick.json after an intended change; review its diff before committing.
`python -m harness golden --spread` reruns it under every OpenBLAS kernel this CPU runs and 1 and 2
BLAS threads and rewrites tests/golden/spread.json, the measured spread the tolerances are made of
(tests/golden/README says how, with the table).

The tolerance rule, in one place (`tolerance`): a quantity of a plant may move by
MARGIN x its measured relative spread (at least ROUND_OFF) times its golden value, plus the
quantity's ABSOLUTE floor. Every quantity of the golden file needs a measured spread: a new one
without fails the comparison until `golden --spread` has measured it.
"""

from __future__ import annotations

import math
from pathlib import Path

GOLDEN = Path(__file__).resolve().parents[2] / "tests" / "golden" / "validate_quick.json"
SPREAD = GOLDEN.with_name("spread.json")
RUN_KEYS = ("tip_rms_first", "tip_rms_last", "peak_force", "controlled_energy_last", "residual_energy_last", "stable",
            "spectral_abscissa", "physics_abscissa")

# The distinct OpenBLAS kernels an x86-64 CPU with AVX-512 runs (numpy, scipy and slycot each
# bundle a DYNAMIC_ARCH OpenBLAS; OPENBLAS_CORETYPE picks the kernel: Zen runs Haswell's, Core2
# Prescott's, Cooperlake and SapphireRapids fall back to SkylakeX without AVX512-BF16) and thread counts.
KERNELS = ("SkylakeX", "Haswell", "Sandybridge", "Nehalem", "Prescott")
THREADS = (1, 2)
# The measured spread comes from one machine's five kernels; another CPU or a simulator build for
# it moves summation order further, so a tolerance is ten times the largest spread seen.
MARGIN = 10.0
# No relative tolerance below ~450 eps, so a quantity that no kernel moved still has room for the
# round-off of the few hundred operations behind it.
ROUND_OFF = 1e-13
# Absolute floors: values below these are round-off (e.g. residual energy with no control); the
# relative spread of a value is measured against max(|value|, floor).
# The abscissae are log|z| / T of eigenvalues: round-off ~1e-15 in |z| is ~2e-11 1/s at 20 kHz.
ABSOLUTE = {"tip_rms_first": 1e-13, "tip_rms_last": 1e-13, "peak_force": 1e-9, "controlled_energy_last": 1e-20,
            "residual_energy_last": 1e-22, "lambda": 1e-12, "spectral_abscissa": 1e-8, "physics_abscissa": 1e-8}


def golden_values(payload: dict) -> dict:
    runs = {f"{r['plant']}/{r['scheme']}/zeta{r['damping']:g}": {k: r[k] for k in RUN_KEYS} for r in payload["runs"]}
    return {
        "about": "key scalars of `python -m harness validate --quick`; regenerate with `python -m harness golden`, "
                 "tolerances from spread.json (see README)",
        "lambda": payload["frequencies"],
        "runs": runs,
    }


def quantities(values: dict) -> dict[str, tuple[str, str, float | bool]]:
    """Every golden scalar as {name: (plant, quantity, value)}, e.g. "fe lambda_1" and
    "fe/rotating/zeta0 tip_rms_first"; whatever keys the runs carry."""
    flat = {}
    for plant, lams in values["lambda"].items():
        for k, lam in enumerate(lams):
            flat[f"{plant} lambda_{k + 1}"] = (plant, "lambda", lam)
    for label, run in values["runs"].items():
        for key, value in run.items():
            flat[f"{label} {key}"] = (label.split("/")[0], key, value)
    return flat


def measure_spread(samples: dict[str, dict]) -> dict:
    """{plant: {quantity: {"relative", "absolute", "largest_in", "flips"}}} between the golden values
    ``samples`` ({environment: values}) and the first: "absolute" is the largest move |d| of the
    quantity, "relative" the smallest r with r |value| + floor / MARGIN >= |d| for every move (the
    part of the spread that the quantity's ABSOLUTE floor does not cover, so that `tolerance` is at
    least MARGIN times every measured move), "largest_in" the environment that sets r, "flips" the
    booleans (verdicts, undefined values) that differ."""
    (_, first), *others = samples.items()
    reference, others = quantities(first), [(label, quantities(values)) for label, values in others]
    spread: dict = {}
    for name, (plant, quantity, value) in reference.items():
        entry = spread.setdefault(plant, {}).setdefault(quantity, {"relative": 0.0, "absolute": 0.0, "largest_in": None,
                                                                   "flips": 0})
        for label, sample in others:
            if name not in sample:
                raise ValueError(f"{name}: not in the run of {label}")
            other = sample[name][2]
            if isinstance(value, bool) or value is None or other is None:
                entry["flips"] += other != value
                continue
            moved = abs(other - value)
            beyond = max(0.0, moved - ABSOLUTE.get(quantity, 0.0) / MARGIN)
            if beyond and not value:
                raise ValueError(f"{name}: 0 in {next(iter(samples))} but {other} in {label}, beyond its floor: raise the floor")
            relative = beyond / abs(value) if value else 0.0
            entry["absolute"] = max(entry["absolute"], moved)
            if relative > entry["relative"]:
                entry["relative"], entry["largest_in"] = relative, label
    return spread


def tolerance(spread: dict, plant: str, quantity: str) -> tuple[float, float] | None:
    """(relative, absolute) allowed move of ``quantity`` of ``plant``; None when not measured."""
    measured = spread.get(plant, {}).get(quantity)
    if measured is None:
        return None
    return MARGIN * max(measured["relative"], ROUND_OFF), ABSOLUTE.get(quantity, 0.0)


def compare(golden: dict, payload: dict, spread: dict) -> list[str]:
    """Readable differences between golden values and a new validate --quick payload, each
    quantity within its `tolerance` from ``spread`` (the "spread" of tests/golden/spread.json)."""
    old, now = quantities(golden), quantities(golden_values(payload))
    moved = []
    for name, (plant, quantity, value) in old.items():
        if name not in now:
            moved.append(f"{name}: not computed now (plant unavailable, or fewer modes or runs)")
            continue
        new = now[name][2]
        if isinstance(value, bool) or isinstance(new, bool) or value is None or new is None:  # verdicts, "not defined"
            if new != value:
                moved.append(f"{name}: golden {value}, now {new}")
            continue
        allowed = tolerance(spread, plant, quantity)
        if allowed is None:
            moved.append(f"{name}: no measured spread for {plant} {quantity} (run `python -m harness golden --spread`)")
            continue
        limit = allowed[0] * abs(value) + allowed[1]
        if not (math.isfinite(new) and abs(new - value) <= limit):
            moved.append(f"{name}: golden {value:.9e}, now {new:.9e} (moved {new - value:+.2e}, allowed {limit:.1e})")
    moved += [f"{name}: computed now but not in the golden file (regenerate it)" for name in now.keys() - old.keys()]
    return moved


def spread_table(spread: dict) -> str:
    """The measured spread and the tolerance it gives, as a markdown table (for tests/golden/README)."""
    lines = ["| plant | quantity | relative spread beyond floor/10 | largest in | largest move | relative tolerance | absolute floor |",
             "|---|---|---|---|---|---|---|"]
    for plant, entries in spread.items():
        for quantity, measured in entries.items():
            if measured["largest_in"] is None and measured["absolute"] == 0.0:  # a boolean, or nothing moved
                kind = f"{measured['flips']} flips" if quantity == "stable" else "none"
                lines.append(f"| {plant} | {quantity} | {kind} | | | {'equal' if quantity == 'stable' else ''} | |")
                continue
            relative, absolute = tolerance(spread, plant, quantity)
            lines.append(f"| {plant} | {quantity} | {measured['relative']:.1e} | {measured['largest_in']} | "
                         f"{measured['absolute']:.1e} | {relative:.1e} | {absolute:.0e} |")
    return "\n".join(lines)
