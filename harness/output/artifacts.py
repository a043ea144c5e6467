"""Where results go: a writable run folder, compact .npz arrays and JSON summaries."""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from harness.closed_loop.runner import RunResult
from harness.output.provenance import provenance
from plants.beam import InputError


def output_dir(path: str | Path) -> Path:
    """Create ``path`` if needed and check it can be written; InputError otherwise."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"output folder {str(path)!r} cannot be created: {error.strerror}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise InputError(f"output folder {str(path)!r} is not writable")
    return path


def run_label(result: RunResult) -> str:
    s = result.scenario
    return f"{s.plant}_{s.scheme}_zeta{s.damping:g}"


def save_arrays(path: Path, results: list[RunResult]) -> Path:
    """Every run's per-step arrays in one compressed .npz, keyed '<label>/<array>'."""
    arrays = {}
    for r in results:
        label = run_label(r)
        for name in ("time", "tip", "force", "estimate", "observer_error", "modal_state", "controlled_energy",
                     "residual_energy", "vibration_energy"):
            arrays[f"{label}/{name}"] = getattr(r, name)
    np.savez_compressed(path, **arrays)
    return path


@contextlib.contextmanager
def replaced_atomically(path: Path) -> Iterator[Path]:
    """A hidden temporary path beside ``path`` to write to; renamed onto ``path`` when the block
    ends without error, removed otherwise: an interrupted write never leaves a torn file."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.tmp{path.suffix}")  # same suffix: writers that read it (savefig) agree
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def write_text(path: Path, text: str) -> Path:
    with replaced_atomically(path) as temporary:
        temporary.write_text(text)
    return path


def write_json(path: Path, payload: dict) -> Path:
    """``payload`` with its provenance (versions, commit, machine, date) as JSON."""
    return write_text(path, json.dumps(payload | {"provenance": provenance()}, indent=2, default=_plain) + "\n")


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
