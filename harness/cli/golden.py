"""`python -m harness golden`: rerun `validate --quick` and rewrite tests/golden/validate_quick.json
after an intended change; review its diff before committing."""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from harness.cli.options import check_plants
from harness.validation.golden import GOLDEN, compare, golden_values
from plants.beam import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--plants", nargs="+", default=None, help="plants to include (default: validate's)")


def run(args: argparse.Namespace) -> int:
    from harness.validation.run import DEFAULT_PLANTS, QUICK_DURATION, validation

    missing = [p for p in DEFAULT_PLANTS if p not in check_plants("--plants", args.plants or list(DEFAULT_PLANTS))]
    if missing:  # the golden file is the whole `validate --quick`: a subset would drop the others' values
        raise InputError(f"--plants must include every plant of validate --quick ({' '.join(DEFAULT_PLANTS)}); "
                         f"missing {' '.join(missing)}")
    with tempfile.TemporaryDirectory() as tmp:
        payload, _, _ = validation(list(args.plants or DEFAULT_PLANTS), QUICK_DURATION, Path(tmp))
    if payload["unavailable"]:
        print("refusing to write golden values with plants unavailable: " + ", ".join(payload["unavailable"]))
        return 1
    old = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else None
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN.write_text(json.dumps(golden_values(payload), indent=1) + "\n")
    if old is not None:
        moved = compare(old, payload)
        print("\n".join(moved) if moved else "no golden value moved")
    print(f"wrote {GOLDEN}")
    return 0
