"""`python -m harness validate`: the main job.

Every available plant x schemes rotating, nonrotating, published, off x damping 0 and 2 %, on the
paper's beam at eta = 3, then agreement checks of each plant against the full-order FE plant."""

from __future__ import annotations

import argparse
import sys

from harness.cli.options import add_damping_model_argument
from harness.validation.run import DEFAULT_PLANTS, DURATION, QUICK_DURATION, forked_map, machine_cores, validation
from plants.registry import PLANTS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_DURATION} s runs instead of {DURATION} s (CI)")
    parser.add_argument("--out", default="logs/validate", help="output folder (default logs/validate)")
    parser.add_argument("--plants", nargs="+", default=list(DEFAULT_PLANTS), help=f"plants to run (default {' '.join(DEFAULT_PLANTS)})")
    parser.add_argument("--strict", action="store_true", help="exit 1 if any agreement check fails")
    parser.add_argument("--workers", type=int, help="worker processes (default: one per core; 1 runs in this process)")
    add_damping_model_argument(parser)


def run(args: argparse.Namespace) -> int:
    from harness.output.artifacts import output_dir, write_json
    from harness.validation.report import agreement_table, write_report
    from plants.beam import InputError
    from plants.damping import check_damping_model

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be an integer >= 1, got {args.workers}")
    unknown = [p for p in args.plants if p not in PLANTS]
    if unknown:
        raise InputError(f"--plants takes {', '.join(PLANTS)}; got {', '.join(unknown)}")
    out = output_dir(args.out)
    duration = QUICK_DURATION if args.quick else DURATION
    workers = machine_cores() if args.workers is None else args.workers
    payload, results, loops = validation(args.plants, duration, out, progress=sys.stderr, workers=workers,
                                         damping_model=check_damping_model(args.damping_model))
    write_json(out / "validation.json", payload)
    report = write_report(out, payload, results, loops, run_all=lambda calls: forked_map(calls, workers))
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
