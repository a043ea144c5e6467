"""Plant names -> classes, imported on demand so one missing simulator never stops the rest."""

from __future__ import annotations

import importlib
import inspect
import re
from dataclasses import dataclass

from plants.beam import InputError
from plants.protocol import Plant, PlantSpec


@dataclass(frozen=True)
class PlantInfo:
    """What the harness knows of a plant without importing its simulator."""

    module: str
    cls: str  # the plant class
    modes: str  # the module-level modes(spec, count, **options) function
    integrators: tuple[str, ...] = ()  # the names its ``integrator`` option takes (none: it has no such option)


PLANTS = {
    "fe": PlantInfo("plants.fe_plant", "FEPlant", "fe_modes"),
    "modal": PlantInfo("plants.fe_plant", "ModalPlant", "modal_modes"),
    "exudyn": PlantInfo("plants.exudyn_plant", "ExudynPlant", "modes"),
    # plants.mujoco_plant.INTEGRATORS maps these to MuJoCo's enums (tests/test_mujoco_plant.py holds them equal)
    "mujoco": PlantInfo("plants.mujoco_plant", "MuJoCoPlant", "modes",
                        integrators=("Euler", "implicitfast", "implicit", "RK4", "discrete")),
}


class PlantUnavailable(RuntimeError):
    """The plant's simulator package failed to import."""


def _member(name: str, which: str):
    if name not in PLANTS:
        raise InputError(f"plant must be one of {', '.join(PLANTS)}, got {name!r}")
    info = PLANTS[name]
    try:
        return getattr(importlib.import_module(info.module), getattr(info, which))
    except ImportError as error:
        raise PlantUnavailable(f"{name} plant unavailable: {error}") from error


def check_available(name: str) -> None:
    """PlantUnavailable when the plant's simulator package cannot be imported."""
    _member(name, "cls")


def make_plant(name: str, spec: PlantSpec, **options) -> Plant:
    return _member(name, "cls")(spec, **options)


def plant_modes(name: str, spec: PlantSpec, count: int = 6, **options) -> dict:
    """The plant's own modal analysis: {"lambda": [...], "axial_lambda": [...], ...}."""
    return _member(name, "modes")(spec, count, **options)


def plant_default(name: str, option: str):
    """The default of one of the plant's keyword options (its constructor's, written once there)."""
    return inspect.signature(_member(name, "cls")).parameters[option].default


def describe(name: str) -> str:
    """What the plant is, in one paragraph (its class docstring's first) with its default
    discretisation filled in, for documents that say what produced a result."""
    cls = _member(name, "cls")
    defaults = {p.name: p.default for p in inspect.signature(cls).parameters.values()
                if p.kind is p.KEYWORD_ONLY and p.default is not None and p.default is not p.empty}
    text = " ".join(inspect.getdoc(cls).split("\n\n")[0].split())
    named = set(re.findall(r"``(\w+)``", text))
    text = re.sub(r"``([\w.]+)``", lambda m: str(defaults.get(m[1], m[1].split(".")[-1].replace("_", " "))), text)
    rest = [f"{k} = {v}" for k, v in defaults.items() if k not in named]
    return text + (f" ({', '.join(rest)})" if rest else "")
