"""Plant names -> classes, imported on demand so one missing simulator never stops the rest."""

from __future__ import annotations

import importlib

from plants.beam import InputError
from plants.protocol import Plant, PlantSpec

# name -> (module, plant class, module-level modes(spec, count) function)
PLANTS = {
    "fe": ("plants.fe_plant", "FEPlant", "fe_modes"),
    "modal": ("plants.fe_plant", "ModalPlant", "modal_modes"),
    "exudyn": ("plants.exudyn_plant", "ExudynPlant", "modes"),
    "mujoco": ("plants.mujoco_plant", "MuJoCoPlant", "modes"),
}


class PlantUnavailable(RuntimeError):
    """The plant's simulator package failed to import."""


def _member(name: str, which: int):
    if name not in PLANTS:
        raise InputError(f"plant must be one of {', '.join(PLANTS)}, got {name!r}")
    module = PLANTS[name][0]
    try:
        return getattr(importlib.import_module(module), PLANTS[name][which])
    except ImportError as error:
        raise PlantUnavailable(f"{name} plant unavailable: {error}") from error


def make_plant(name: str, spec: PlantSpec, **options) -> Plant:
    return _member(name, 1)(spec, **options)


def plant_modes(name: str, spec: PlantSpec, count: int = 6, **options) -> dict:
    """The plant's own modal analysis: {"lambda": [...], "axial_lambda": [...], ...}."""
    return _member(name, 2)(spec, count, **options)
