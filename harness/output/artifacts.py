"""Where results go: a writable run folder, compact .npz arrays and JSON summaries."""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from harness.output.provenance import provenance
from plants.beam import InputError

if TYPE_CHECKING:  # the JSON encoder is needed by commands that run no loop
    from harness.closed_loop.runner import RunResult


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


def millimetres(value: float | None, digits: int = 4) -> str:
    """A length in m as mm for a table; "n/a" for a quantity a run does not have (null in JSON)."""
    return "n/a" if value is None else f"{value * 1e3:.{digits}f}"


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
    """``payload`` with its provenance (versions, commit, machine, date) as strict JSON."""
    return write_text(path, json_text(payload | {"provenance": provenance()}, indent=2) + "\n")


def json_text(payload, indent: int | None = None) -> str:
    """Strict JSON (RFC 8259), the one encoder of every JSON the commands write or print: numpy
    values as plain ones, and NaN or an infinity (a diverged run's metrics) as null."""
    return json.dumps(_plain(payload), indent=indent, allow_nan=False)


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
