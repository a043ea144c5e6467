"""`python -m harness modes`: natural frequencies, nondimensional, bending and axial told apart."""

from __future__ import annotations

import argparse

import numpy as np

from harness.cli.options import (add_beam_arguments, beam_from_args, check_elements, is_default_beam, refuse_inapplicable,
                                 spin_from_args)
from harness.output.artifacts import json_text
from plants.beam import DESIGN_ELEMENTS, InputError
from plants.paper_data import TABLE1_ETA0, TABLE1_ETA3

PLANTS = ("fe", "exudyn", "mujoco")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--plant", default="fe", help=f"which model: {' | '.join(PLANTS)} (default fe)")
    add_beam_arguments(parser, elements=None)
    parser.add_argument("--segments", type=int, help="mujoco only: rigid segments of the chain (default: the plant's, 24)")
    parser.add_argument("--axial", action=argparse.BooleanOptionalAction, help="fe only: keep the axial DOFs (default on)")
    parser.add_argument("--count", type=int, default=10, help="bending modes to list (default 10)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def frequencies(args: argparse.Namespace) -> dict:
    if args.plant not in PLANTS:
        raise InputError(f"--plant must be one of {', '.join(PLANTS)}, got {args.plant!r}")
    refuse_inapplicable(args.plant, "plant", {"--elements": (args.elements, ("fe", "exudyn")),
                                              "--segments": (args.segments, ("mujoco",)),
                                              "--axial/--no-axial": (args.axial, ("fe",))})
    beam = beam_from_args(args)
    spin = spin_from_args(beam, args)
    if args.elements is not None:
        check_elements(args.elements)
    if args.count < 1:
        raise InputError(f"--count must be an integer >= 1, got {args.count}")
    if args.plant == "fe":
        from plants.fe_model import natural_frequencies

        elements = DESIGN_ELEMENTS if args.elements is None else args.elements
        axial_flag = args.axial is not False
        bending, axial = natural_frequencies(beam, spin.omega, elements=elements, axial=axial_flag, count=args.count)
    else:
        from plants.protocol import PlantSpec
        from plants.registry import plant_default, plant_modes

        name = "elements" if args.plant == "exudyn" else "segments"
        elements = plant_default(args.plant, name) if getattr(args, name) is None else getattr(args, name)
        result = plant_modes(args.plant, PlantSpec(beam=beam, spin=spin), args.count, **{name: elements})
        bending, axial = np.asarray(result["lambda"]), np.asarray(result["axial_lambda"])
        axial_flag = args.plant == "exudyn"
    scale = beam.frequency_scale
    omega = bending * scale
    return {
        "plant": args.plant,
        "lambda": bending.tolist(),
        "axial_lambda": axial.tolist(),
        "omega_rad_s": omega.tolist(),
        "hz": (omega / (2 * np.pi)).tolist(),
        "eta": spin.omega / scale,
        "omega_spin_rad_s": spin.omega,
        "elements": elements,  # FE and Exudyn elements, MuJoCo segments
        "plane": beam.plane,
        "axial": axial_flag,
    }


def _flapwise_reference(beam, eta: float, elements: int, count: int) -> np.ndarray:
    """Flapwise bending (stiffening only) at the same eta, for comparison with Table 1's column."""
    from plants.fe_model import natural_frequencies

    flap = beam.with_plane("flapwise")
    return natural_frequencies(flap, eta * flap.frequency_scale, elements=elements, axial=False, count=count)[0]


def run(args: argparse.Namespace) -> int:
    result = frequencies(args)
    if args.json:
        print(json_text(result))
        return 0
    print(
        f"{result['plant']} model, {result['plane']} bending, "
        f"{result['elements']} {'segments' if result['plant'] == 'mujoco' else 'elements'}, "
        f"axial DOFs {'on' if result['axial'] else 'off'}, eta = {result['eta']:.4f} "
        f"(Omega = {result['omega_spin_rad_s']:.2f} rad/s, {result['omega_spin_rad_s'] * 30 / np.pi:.0f} rpm)"
    )
    beam = beam_from_args(args)
    paper = None
    if is_default_beam(beam.with_plane("inplane")) and abs(result["eta"]) < 1e-12:
        paper = ("Table 1, eta = 0", TABLE1_ETA0)
    elif is_default_beam(beam.with_plane("inplane")) and abs(result["eta"] - 3.0) < 1e-9:
        paper = ("Table 1, eta = 3", TABLE1_ETA3)
    rotating_paper = paper is not None and paper[1] is TABLE1_ETA3 and beam.plane == "inplane"
    flapwise = _flapwise_reference(beam, result["eta"], result["elements"], len(result["lambda"])) if rotating_paper else None
    header = f"{'mode':>4} {'lambda':>11} {'omega [rad/s]':>14} {'f [Hz]':>11}"
    if paper:
        header += f" {paper[0]:>17} {'difference':>11}"
    if flapwise is not None:
        header += f" {'flapwise, same eta':>19}"
    print(header)
    for k, (lam, om, hz) in enumerate(zip(result["lambda"], result["omega_rad_s"], result["hz"])):
        line = f"{k + 1:>4} {lam:>11.4f} {om:>14.2f} {hz:>11.2f}"
        if paper and k < len(paper[1]):
            line += f" {paper[1][k]:>17.4f} {lam - paper[1][k]:>+11.4f}"
        if flapwise is not None:
            line += f" {flapwise[k]:>19.4f}"
        print(line)
    if result["axial_lambda"]:
        print("axial modes (not counted): " + ", ".join(f"{a:.2f}" for a in result["axial_lambda"][:3]))
    if rotating_paper:
        print(
            "note: the paper's rotating column matches flapwise stiffening without spin softening for modes 3-10;\n"
            "      its mode 1 (4.6488) is not in-plane physics, which gives the lower value above "
            "(compare --plane flapwise)."
        )
    return 0
