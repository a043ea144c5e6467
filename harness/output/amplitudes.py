"""The large-deflection section of `validate STUDY.toml`, rendered: markdown tables, the departure
figure and the recordings of its runs (the numbers: harness.study.sections.amplitude_numbers)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from controllers.schemes import OFF  # noqa: E402
from harness.model.defaults import REFERENCE  # noqa: E402
from harness.output.artifacts import save_figure  # noqa: E402
from harness.output.colours import plant_rgb  # noqa: E402

DEPARTURES = ("tip_rms_vs_fe", "waveform_vs_fe", "frequency_vs_fe", "start_force_vs_fe")  # the table's columns, in order


def percent(value) -> str:
    return "" if value is None or not math.isfinite(value) else f"{value * 100:+.2f} %"


def table_row(*cells) -> str:
    """One row of a markdown table."""
    return "| " + " | ".join(map(str, cells)) + " |"


def saturation_text(value: float | None) -> str:
    return "none" if value is None else f"{value:g} N"


def record_amplitudes(out: Path, runs: dict, initials, saturations) -> list[str]:
    """One recording per start and saturation, every plant and scheme in it."""
    from harness.output.recording import write_recording

    recordings = []
    for initial in initials:
        for saturation in saturations:
            chosen = [r for (p, i, s, _), r in runs.items() if i == initial and s == saturation]
            if chosen:
                name = f"amplitude_{initial.replace(':', '_')}_saturation_{saturation_text(saturation).replace(' ', '')}.rrd"
                recordings.append(str(write_recording(out / name, chosen)))
    return recordings


def amplitude_markdown(rows: list[dict], thresholds: list[dict], *, plants, schemes, initials, saturations, damping: float,
                       duration: float, levels: tuple[float, ...], figure: Path, recordings: list[str]) -> str:
    lines = ["## Large deflections: departure from the FE plant against the start amplitude", "",
             f"Starts {', '.join(initials)} (amplitude = tip deflection / L), saturation "
             f"{', '.join(map(saturation_text, saturations))}, damping {damping:g}, {duration:g} s. "
             "The FE plant is linear; Exudyn (ANCF) and MuJoCo (hinge chain) are geometrically exact. 'tip RMS vs FE' is the "
             "ratio of tip RMS over the run minus 1, 'waveform vs FE' the RMS of the tip difference over the FE tip RMS "
             "(phase drift included); 'mode-1 frequency vs FE' compares the open-loop (off) free decay's projected mode-1 "
             "frequency, 'start force vs FE' the tip force holding the start in each plant's own static solution.", "",
             "| plant | scheme | saturation | amplitude | tip RMS [mm] | tip RMS vs FE | waveform vs FE | "
             "mode-1 frequency vs FE | start force vs FE | peak force [N] | stable |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        lines.append(table_row(r["plant"], r["scheme"], saturation_text(r["saturation"]), f"{r['amplitude']:g}",
                               f"{r['tip_rms'] * 1e3:.4f}", *map(percent, (r[k] for k in DEPARTURES)), f"{r['peak_force']:.4g}",
                               f"{'yes' if r['stable'] else '**no**'}{' (diverged)' if r['diverged'] else ''}"))
    lines += ["", "Stability per scheme over the amplitudes (each plant):", "",
              "| scheme | saturation | " + " | ".join(plants) + " |", "|---|---|" + "---|" * len(plants)]
    for saturation in saturations:
        for scheme in schemes:
            if scheme == OFF and saturation is not None:
                continue
            cells = []
            for plant_name in plants:
                mine = [r for r in rows if (r["plant"], r["scheme"], r["saturation"]) == (plant_name, scheme, saturation)]
                unstable = [f"{r['amplitude']:g}" for r in mine if not r["stable"]]
                cells.append("" if not mine else "stable at all" if not unstable else "**unstable at " + ", ".join(unstable) + "**")
            lines.append(f"| {scheme} | {saturation_text(saturation)} | " + " | ".join(cells) + " |")
    lines += ["", "Amplitude (tip deflection / L) where the departure from the FE plant passes "
              + " and ".join(f"{level:.0%}" for level in levels) + ":", "",
              "| plant | scheme | saturation | metric | " + " | ".join(f"passes {level:.0%}" for level in levels) + " |",
              "|---|---|---|---|" + "---|" * len(levels)]
    for t in thresholds:
        lines.append(f"| {t['plant']} | {t['scheme']} | {saturation_text(t['saturation'])} | "
                     f"{t['metric'].replace('_vs_fe', '').replace('_', ' ')} | "
                     + " | ".join(t[f"passes_{level:g}"] for level in levels) + " |")
    lines += ["", f"![departure from FE]({figure.name})", "", "Recordings: " + ", ".join(f"`rerun {p}`" for p in recordings)]
    return "\n".join(lines)


def plot_amplitudes(path: Path, rows: list[dict], schemes: list[str], levels: tuple[float, ...]) -> Path:
    """Each plant's departure from FE against the start amplitude, the levels dashed."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    panels = (("tip_rms_vs_fe", "|tip RMS / FE - 1| [%]", schemes), ("frequency_vs_fe", f"|mode-1 frequency / FE - 1| [%] ({OFF})", [OFF]),
              ("start_force_vs_fe", "|start tip force / FE - 1| [%]", [OFF]))
    for ax, (metric, title, shown) in zip(axes, panels):
        for plant in sorted({r["plant"] for r in rows} - {REFERENCE}):
            for scheme in shown:
                series = [r for r in rows if r["plant"] == plant and r["scheme"] == scheme and r["saturation"] is None
                          and r[metric] is not None]
                if series:
                    ax.plot([r["amplitude"] for r in series], [max(abs(r[metric]) * 100, 1e-4) for r in series], marker="o",
                            label=f"{plant} {scheme}" if len(shown) > 1 else plant,
                            color=plant_rgb(plant) if len(shown) == 1 else None)  # one plant per line: its colour
        for level in levels:
            ax.axhline(level * 100, color="grey", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("start amplitude (tip deflection / L)")
        ax.set_title(title)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)
    return path
