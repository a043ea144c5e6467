"""Command-line options shared by several commands, and their conversion to model objects."""

from __future__ import annotations

import argparse

from plants.beam import PLANES, Beam, InputError, Spin, spin_from


def add_beam_arguments(parser: argparse.ArgumentParser, *, elements: int = 12) -> None:
    group = parser.add_argument_group("beam and spin (default: the paper's beam at eta = 3)")
    group.add_argument("--elements", type=int, default=elements, help=f"number of equal elements (default {elements})")
    spin = group.add_mutually_exclusive_group()
    spin.add_argument("--eta", type=float, help="spin Omega / sqrt(EI/(rho A L^4)) (default 3)")
    spin.add_argument("--rpm", type=float, help="spin in revolutions per minute")
    spin.add_argument("--omega", type=float, help="spin in rad/s")
    group.add_argument("--plane", default="inplane", help=f"bending plane: {' | '.join(PLANES)} (default inplane)")
    group.add_argument("--hub-radius", type=float, default=0.0, help="hub radius r >= 0 [m] (default 0)")
    group.add_argument("--length", type=float, default=1.0, help="beam length [m] (default 1)")
    group.add_argument("--youngs-modulus", type=float, default=210e9, help="E [Pa] (default 210e9)")
    group.add_argument("--density", type=float, default=7850.0, help="rho [kg/m^3] (default 7850)")
    group.add_argument("--depth", type=float, default=0.03696, help="section depth in the plane of rotation [m]")
    group.add_argument("--thickness", type=float, default=0.003447, help="section thickness along the spin axis [m]")


def beam_from_args(args: argparse.Namespace) -> Beam:
    return Beam(
        length=args.length,
        youngs_modulus=args.youngs_modulus,
        density=args.density,
        depth=args.depth,
        thickness=args.thickness,
        hub_radius=args.hub_radius,
        plane=args.plane,
    )


def spin_from_args(beam: Beam, args: argparse.Namespace) -> Spin:
    return spin_from(beam, eta=args.eta, rpm=args.rpm, omega=args.omega)


def check_elements(value: int) -> int:
    if value < 1:
        raise InputError(f"--elements must be an integer >= 1, got {value}")
    return value


def is_default_beam(beam: Beam) -> bool:
    return beam == Beam()
