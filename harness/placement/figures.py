"""Heat maps over actuator position x sensor position, the reference (paper) layout and the best marked.

With several actuators or sensors per layout a cell (x_a, x_s) shows the best value among the
admissible layouts that hold an actuator at x_a and a sensor at x_s. Cells with no admissible
layout are grey, lettered with why (one actuator and sensor): c uncontrollable, o unobservable,
p PBH margin below the threshold, u unstable at the study's damping.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from harness.output.artifacts import save_figure

# file stem -> (title, row -> value, colour map, over every designed layout or the admissible only)
MAPS = {
    "criterion": ("smallest added damping ratio (the criterion)", lambda r: r["min_added_damping"], "viridis", True),
    "abscissa": ("sampled closed-loop abscissa at the study's damping [1/s]", lambda r: r["abscissa"], "coolwarm", False),
    "abscissa_undamped": ("sampled closed-loop abscissa, zero damping [1/s]", lambda r: r["abscissa_undamped"], "coolwarm", False),
    "pbh_margin": ("PBH margin (weakest controlled-mode participation)", lambda r: r["pbh_margin"], "magma", False),
    "gain_margin": ("upward gain margin [dB]", lambda r: r["margins"].get("gain_margin_db", math.nan), "viridis", False),
}


def _letter(row: dict) -> str:
    why = row["excluded"] or ""
    for start, letter in (("uncontrollable", "c"), ("unobservable", "o"), ("PBH", "p"), ("unstable", "u")):
        if why.startswith(start):
            return letter
    return "?"


def grid(rows: list[dict], actuator_x: tuple[float, ...], sensor_x: tuple[float, ...], value, admissible_only: bool):
    """(values (sensors, actuators), letters) of a map: per cell the best value of the layouts holding both positions."""
    values = np.full((len(sensor_x), len(actuator_x)), np.nan)
    letters = {}
    for row in rows:
        v = value(row)
        for xa in row["actuator_x"]:
            for xs in row["sensor_x"]:
                cell = (sensor_x.index(xs), actuator_x.index(xa))
                if row["excluded"] is not None:
                    letters.setdefault(cell, _letter(row))
                if (admissible_only and row["excluded"] is not None) or not math.isfinite(v):
                    continue
                if not (values[cell] >= v):  # NaN or smaller: keep the best
                    values[cell] = v
    if admissible_only:
        letters = {cell: letter for cell, letter in letters.items() if np.isnan(values[cell])}
    return values, letters


def _labels(xs: tuple[float, ...], nodes: list[int | None], length: float) -> list[str]:
    return [f"{n}\n{x / length:.3g}" if n is not None else f"{x / length:.3g}" for x, n in zip(xs, nodes)]


def plot_maps(out: Path, rows: list[dict], actuator_x: tuple[float, ...], sensor_x: tuple[float, ...],
              actuator_nodes: list, sensor_nodes: list, length: float, marks: list[tuple[dict, str]],
              workers: int = 1) -> list[Path]:
    """One PNG per map of MAPS (those with a value), drawn in up to ``workers`` forked processes;
    ``marks``: (row, label) drawn on every map (the best, the reference)."""
    import matplotlib.pyplot  # noqa: F401  (imported once, before the workers fork)

    from harness.parallel import forked_map

    calls = [functools.partial(_plot, out / f"{stem}.png", stem, rows, actuator_x, sensor_x, actuator_nodes, sensor_nodes,
                               length, marks) for stem in MAPS]
    return [path for path in forked_map(calls, workers) if path is not None]


def _plot(path: Path, stem: str, rows: list[dict], actuator_x: tuple[float, ...], sensor_x: tuple[float, ...],
          actuator_nodes: list, sensor_nodes: list, length: float, marks: list[tuple[dict, str]]) -> Path | None:
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    title, value, cmap, admissible_only = MAPS[stem]
    values, letters = grid(rows, actuator_x, sensor_x, value, admissible_only)
    if not np.isfinite(values).any():
        return None
    fig, ax = plt.subplots(figsize=(max(5.5, 1.6 + 0.45 * len(actuator_x)), max(4.0, 1.2 + 0.42 * len(sensor_x))))
    fig.subplots_adjust(left=0.15, right=0.99, bottom=0.14, top=0.93)  # fixed: a layout engine costs more than the plot
    ax.set_facecolor("0.85")
    norm = None
    if stem.startswith("abscissa"):
        norm = TwoSlopeNorm(0.0, min(np.nanmin(values), -1e-12), max(np.nanmax(values), 1e-12))
    image = ax.imshow(np.ma.masked_invalid(values), origin="lower", cmap=cmap, norm=norm, aspect="auto")
    fig.colorbar(image, ax=ax, shrink=0.85, pad=0.02)
    for (i, j), letter in letters.items():
        ax.text(j, i, letter, ha="center", va="center", fontsize=8, color="0.3")
    for row, label in marks:
        if len(row["actuator_x"]) != 1 or len(row["sensor_x"]) != 1 or row["actuator_x"][0] not in actuator_x \
                or row["sensor_x"][0] not in sensor_x:
            continue
        j, i = actuator_x.index(row["actuator_x"][0]), sensor_x.index(row["sensor_x"][0])
        ax.plot(j, i, marker="s", markersize=14, markerfacecolor="none", markeredgecolor="red", markeredgewidth=2)
        ax.annotate(label, (j, i), xytext=(8, -14), textcoords="offset points", color="red", fontsize=8, weight="bold",
                    annotation_clip=False)
    ax.set_xticks(range(len(actuator_x)), _labels(actuator_x, actuator_nodes, length), fontsize=7)
    ax.set_yticks(range(len(sensor_x)), _labels(sensor_x, sensor_nodes, length), fontsize=7)
    ax.set_xlabel("actuator (design node / x/L)")
    ax.set_ylabel("sensor (design node / x/L)")
    ax.set_title(title, fontsize=9)
    save_figure(fig, path)
    return path
