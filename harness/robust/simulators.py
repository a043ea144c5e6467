"""A simulator's continuous model at a trial: rebuilt at the perturbed parameters and linearised by
the plant's own linearise() (its continuous physics, x' = A x + B F, y = C x), cached on disk by
trial so that a rerun (or another scheme's search) does not repeat it."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from harness.model.scenario import Scenario


class TrialCache:
    """(A, B, C) per trial in ``folder`` (one .npz each, written to a temporary name and renamed)."""

    def __init__(self, folder: Path | None) -> None:
        self.folder = folder
        self.built = 0  # trials this process built (not read from the cache)

    def key(self, scenario: Scenario) -> str:
        spec = scenario.plant_spec()
        text = json.dumps({"plant": scenario.plant, "spec": repr(spec), "options": repr(sorted(scenario.plant_options().items()))})
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    def __call__(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        path = None if self.folder is None else self.folder / f"{scenario.plant}-{self.key(scenario)}.npz"
        if path is not None and path.exists():
            try:
                with np.load(path) as data:
                    return data["A"], data["B"], data["C"]
            except (OSError, ValueError, KeyError):  # a damaged entry is rebuilt
                pass
        A, B, C = linearised(scenario)
        self.built += 1
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            with open(temporary, "wb") as handle:
                np.savez(handle, A=A, B=B, C=C)
            os.replace(temporary, path)
        return A, B, C


def linearised(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from plants.registry import make_plant

    plant = make_plant(scenario.plant, scenario.plant_spec(), **scenario.plant_options())
    try:
        lin = plant.linearise()
    finally:
        plant.close()
    if lin.A is None:
        raise ValueError(f"the {scenario.plant} plant's linearisation has no continuous physics")
    return lin.A, lin.B, lin.output_physics
