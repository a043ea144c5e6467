"""`python -m harness run [STUDY.toml]`: one plant against one controller scheme, recorded (a study's values, options overriding them)."""

from __future__ import annotations

import argparse
import sys

from controllers.feedforward import FEEDFORWARDS
from harness import stops
from harness.cli.options import (
    OptionGroups,
    add_controller_argument,
    add_damping_model_argument,
    add_study_argument,
    control_period,
    controller_overrides,
    study_from_args,
)
from harness.model.scenario import ALL_SCHEMES, Scenario
from plants.beam import SPIN_PROFILES, InputError
from plants.protocol import DEFAULT_TIP_LOAD
from plants.registry import PLANTS

MISMATCH = {
    "ei_factor": "plant EI (and EA) / design EI",
    "rho_a_factor": "plant rho A / design rho A",
    "spin_error": "plant spin / design spin - 1",
    "actuator_gain": "force applied / force commanded",
    "sensor_gain": "deflection reported / deflection",
    "delay": "unmodelled input delay [s], any fraction of a period on the fe and modal plants",
    "actuator_offset": "plant actuator position - design position [m]",
    "sensor_offset": "plant sensor position - design position [m]",
}


def delay_seconds(text: str) -> float:
    """--delay in seconds; a whole number >= 1 is the old sample count, refused naming --delay-samples."""
    if text.strip().isdigit() and int(text) >= 1:
        raise argparse.ArgumentTypeError(f"{text!r}: --delay now takes seconds (e.g. 5e-05, one period at 20 kHz); "
                                         f"a count of samples is --delay-samples {text}")
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a delay in seconds") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    groups = OptionGroups(parser)
    study, physics, controller, output = groups.study, groups.physics, groups.controller, groups.output
    add_study_argument(study)
    d = Scenario()  # the defaults are the scenario's own
    study.add_argument("--duration", type=float, help=f"simulated seconds (default {d.duration:g})")
    physics.add_argument("--plant", help=f"{' | '.join(PLANTS)} (default {d.plant})")
    physics.add_argument("--damping", type=float, help=f"plant material damping ratio (default {d.damping:g})")
    add_damping_model_argument(physics, default=None)
    physics.add_argument("--initial", help=f"tip-load[:FORCE_N] | tip-deflection:D[L] | mode:K | impulse:NODE | rest "
                                           f"(default {d.initial}, {DEFAULT_TIP_LOAD:g} N)")
    physics.add_argument("--eta", type=float, help=f"spin eta, the final one of a spin-up (default {d.eta:g})")
    physics.add_argument("--spin-up", type=float, help=f"spin-up from rest over this many seconds (default {d.spin_up:g})")
    physics.add_argument("--spin-profile", help=f"shape of the spin-up: {' | '.join(SPIN_PROFILES)} (default {d.spin_profile})")
    physics.add_argument("--control-rate", type=float,
                         help=f"controller sampling rate [Hz] (default {1.0 / d.control_period:g})")
    physics.add_argument("--physics-step", type=float,
                         help="integration step [s] of the exudyn or mujoco plant (default: the plant's)")
    controller.add_argument("--scheme", help=f"{' | '.join(ALL_SCHEMES)} (default {d.scheme})")
    add_controller_argument(controller)
    controller.add_argument("--delay-samples", type=int,
                            help=f"computation delay the controller knows, in samples, 0 or 1 (default {d.delay_samples})")
    controller.add_argument("--saturation", type=float, help="actuator force limit [N] (default none)")
    controller.add_argument("--feedforward", help=f"{' | '.join(FEEDFORWARDS)}: euler feeds a spin-up's Euler load to the "
                                                  f"designed schemes (observer input and lag-holding force; default {d.feedforward})")
    for name, text in MISMATCH.items():
        groups.mismatch.add_argument(f"--{name.replace('_', '-')}", type=delay_seconds if name == "delay" else float,
                                     help=f"{text} (default {getattr(d, name):g})")
    output.add_argument("--out", default="logs/run", help="output folder (default logs/run)")
    output.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The study's scenario (the paper's without one), with the given options overriding it."""
    given = dict(
        plant=args.plant, scheme=args.scheme, damping=args.damping, duration=args.duration, initial=args.initial,
        eta=args.eta, spin_up=args.spin_up, spin_profile=args.spin_profile,
        control_period=control_period(args.control_rate),
        physics_step=args.physics_step, delay_samples=args.delay_samples, saturation=args.saturation,
        feedforward=args.feedforward, **{name: getattr(args, name) for name in MISMATCH},
        **controller_overrides(args))
    scenario = study_from_args(args, given).scenario(**given)
    refuse_idle_options(args, scenario)
    if args.spin_profile is not None and not scenario.spin_up:
        raise InputError(f"--spin-profile {args.spin_profile} shapes a spin-up, and this run has none; give --spin-up SECONDS "
                         "or drop --spin-profile")
    return scenario


# what only a loop acts on: with scheme off (zero gains, a command of zero) these change nothing
LOOP_OPTIONS = ("actuator_gain", "sensor_gain", "delay", "delay_samples", "saturation", "feedforward", "actuator_offset")


def refuse_idle_options(args: argparse.Namespace, scenario: Scenario) -> None:
    """One line for an option given on the command line that changes nothing in this run."""
    from controllers.schemes import OFF

    for name in LOOP_OPTIONS:
        if getattr(args, name) is not None and scenario.scheme == OFF:
            raise InputError(f"--{name.replace('_', '-')} changes nothing with scheme {OFF}: its command is zero, so "
                             "no force reaches the plant; drop it or give a designed --scheme")
    if args.feedforward not in (None, "none") and not scenario.spin_up:
        raise InputError(f"--feedforward {args.feedforward} changes nothing at a constant spin: it feeds a spin-up's Euler "
                         "load, and this run has none; give --spin-up SECONDS or drop --feedforward")


def verdict(stable: bool | None, scenario: Scenario) -> str:
    if stable is None:
        return f"stability UNDECIDED (the run ends inside its {scenario.spin_up:g} s spin-up: run longer than the ramp)"
    return "stable" if stable else "NOT stable"


def run(args: argparse.Namespace) -> int:
    from harness.closed_loop.growth import growth_text
    from harness.closed_loop.runner import run_closed_loop
    from harness.output.artifacts import json_text, millimetres, output_dir, run_label, save_arrays, write_json
    from harness.output.recording import write_recording

    scenario = scenario_from_args(args)
    out = output_dir(args.out)
    result = run_closed_loop(scenario)
    stops.defer()  # what ran is written whole, a stop signal only noted
    label = run_label(result)
    rrd = write_recording(out / f"{label}.rrd", [result],
                          title=f"Run: {scenario.plant} plant, scheme {scenario.scheme}, damping {scenario.damping:g}")
    save_arrays(out / f"{label}.npz", [result])
    summary = result.summary()
    row = summary.row() | {"rrd": str(rrd)}
    write_json(out / f"{label}.json", row)
    if args.json:
        print(json_text(row))
    else:
        diverged = f", diverged at t = {summary.diverged_at:.4g} s" if summary.diverged else ""
        print(f"{scenario.plant} plant, scheme {scenario.scheme}, damping {scenario.damping:g}: "
              f"tip RMS {millimetres(summary.tip_rms_first)} mm -> {millimetres(summary.tip_rms_last)} mm, "
              f"peak force {summary.peak_force:.3g} N, {verdict(summary.stable, scenario)}{diverged}; "
              f"{summary.sim_s:.3g} s simulated in {summary.wall_s:.2f} s")
        growth = growth_text(summary.growth_rate, summary.growth_resolution) + (" 1/s" if summary.growth_rate is not None else "")
        linear = ("no linear model: the verdict is time-domain only (divergence, residual-energy growth)"
                  if summary.spectral_abscissa is None else
                  f"spectral abscissa {summary.spectral_abscissa:+.6g} 1/s as integrated, {summary.physics_abscissa:+.6g} 1/s physics")
        print(f"{linear}; simulated residual-energy growth {growth}"
              + ("; THE INTEGRATOR DECIDES THE VERDICT" if summary.integrator_decides else "")
              + ("; the simulation DISAGREES with the linear verdict" if summary.verdicts_disagree else ""))
        print(f"recording: {rrd}  (open with: rerun {rrd})")
    if result.interrupted or stops.received():
        print(f"interrupted by {stops.name()}: the recording and summary hold what ran", file=sys.stderr)
        return stops.status()
    return 0
