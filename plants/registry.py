"""Plant names -> classes, imported on demand so one missing simulator never stops the rest."""

from __future__ import annotations

import importlib

from plants.beam import InputError
from plants.protocol import Plant, PlantSpec

PLANTS = {
    "fe": ("plants.fe_plant", "FEPlant"),
    "modal": ("plants.fe_plant", "ModalPlant"),
    "exudyn": ("plants.exudyn_plant", "ExudynPlant"),
    "mujoco": ("plants.mujoco_plant", "MuJoCoPlant"),
}


class PlantUnavailable(RuntimeError):
    """The plant's simulator package failed to import."""


def plant_class(name: str) -> type:
    if name not in PLANTS:
        raise InputError(f"plant must be one of {', '.join(PLANTS)}, got {name!r}")
    module, cls = PLANTS[name]
    try:
        return getattr(importlib.import_module(module), cls)
    except ImportError as error:
        raise PlantUnavailable(f"{name} plant unavailable: {error}") from error


def make_plant(name: str, spec: PlantSpec, **options) -> Plant:
    return plant_class(name)(spec, **options)
