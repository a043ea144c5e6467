"""Command-line options shared by several commands, and their conversion to model objects."""

from __future__ import annotations

import argparse

import msgspec

from plants.beam import DEFAULT_ETA, DESIGN_ELEMENTS, PLANES, Beam, InputError, Spin, spin_from
from plants.damping import DAMPING_MODELS, DEFAULT_DAMPING_MODEL

# Beam field -> help; the defaults are the Beam dataclass's own (the paper's beam).
BEAM_OPTIONS = {
    "length": "beam length [m]",
    "youngs_modulus": "E [Pa]",
    "density": "rho [kg/m^3]",
    "depth": "section depth in the plane of rotation [m]",
    "thickness": "section thickness along the spin axis [m]",
    "hub_radius": "hub radius r >= 0 [m]",
}


def add_beam_arguments(parser: argparse.ArgumentParser, *, elements: int = DESIGN_ELEMENTS) -> None:
    default = Beam()
    group = parser.add_argument_group(f"beam and spin (default: the paper's beam at eta = {DEFAULT_ETA:g})")
    group.add_argument("--elements", type=int, default=elements, help=f"number of equal elements (default {elements})")
    spin = group.add_mutually_exclusive_group()
    spin.add_argument("--eta", type=float, help=f"spin Omega / sqrt(EI/(rho A L^4)) (default {DEFAULT_ETA:g})")
    spin.add_argument("--rpm", type=float, help="spin in revolutions per minute")
    spin.add_argument("--omega", type=float, help="spin in rad/s")
    group.add_argument("--plane", default=default.plane, help=f"bending plane: {' | '.join(PLANES)} (default {default.plane})")
    for name, text in BEAM_OPTIONS.items():
        value = getattr(default, name)
        group.add_argument(f"--{name.replace('_', '-')}", type=float, default=value, help=f"{text} (default {value:g})")


def add_damping_model_argument(parser: argparse.ArgumentParser, default: str | None = DEFAULT_DAMPING_MODEL) -> None:
    """--damping-model; default None where a study file may set it (the study's, else the default)."""
    parser.add_argument("--damping-model", default=default,
                        help=f"material damping law, the same on every plant: {' | '.join(DAMPING_MODELS)} "
                             f"(default {DEFAULT_DAMPING_MODEL}: the ratio in every mode, as in the paper)")


def beam_from_args(args: argparse.Namespace) -> Beam:
    return Beam(plane=args.plane, **{name: getattr(args, name) for name in BEAM_OPTIONS})


def spin_from_args(beam: Beam, args: argparse.Namespace) -> Spin:
    return spin_from(beam, eta=args.eta, rpm=args.rpm, omega=args.omega)


def check_elements(value: int) -> int:
    if value < 1:
        raise InputError(f"--elements must be an integer >= 1, got {value}")
    return value


def is_default_beam(beam: Beam) -> bool:
    return beam == Beam()


def add_study_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study", nargs="?", metavar="STUDY.toml",
                        help="study file (examples in studies/): beam, spin, layout, design, plants; options override "
                             "its single values (default: the paper's beam and controller)")


def study_from_args(args: argparse.Namespace):
    """The study named on the command line, validated; the default study without one."""
    from harness.study.schema import Study, load_study

    study = load_study(args.study) if args.study else Study()
    if getattr(args, "damping_model", None) is not None:  # the command line's law replaces the study's
        study = msgspec.structs.replace(study, damping=msgspec.structs.replace(study.damping, model=args.damping_model))
    return study
