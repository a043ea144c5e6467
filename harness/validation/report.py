"""The validation report: markdown with PNG figures and the agreement table."""

from __future__ import annotations

import functools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from harness.closed_loop.scenario import ALL_SCHEMES  # noqa: E402
from harness.output.artifacts import millimetres  # noqa: E402
from plants.beam import DEFAULT_ETA  # noqa: E402
from plants.protocol import DEFAULT_CONTROL_PERIOD, DEFAULT_TIP_LOAD  # noqa: E402

PLANT_COLOURS = {"fe": "black", "modal": "tab:blue", "exudyn": "tab:red", "mujoco": "tab:green"}
ENVELOPE_BINS = 1000  # per curve: about the figures' pixel columns


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(bin mid-times, minima, maxima) of y over ``bins`` equal bins: drawn as a band, the residual
    energy (oscillating over decades within a pixel column) looks as its full curve does, and Agg
    fills the band ~4x faster than it strokes that curve (measured: 1.3 s against 5.9 s, 4 curves)."""
    width = max(1, len(t) // bins)
    count = len(t) // width
    rows, times = y[: count * width].reshape(count, width), t[: count * width].reshape(count, width)
    return times.mean(1), rows.min(1), rows.max(1)


def agreement_table(rows: list[dict]) -> str:
    if not rows:
        return "no agreement checks (the FE plant and at least one other plant must run)"
    lines = [f"{'plant':<7} {'check':<48} {'value':>12} {'tolerance':>10}  result", "-" * 90]
    for r in rows:
        lines.append(f"{r['plant']:<7} {r['check']:<48} {r['value']:>+12.3e} {r['tolerance']:>10.1e}  {'pass' if r['pass'] else 'FAIL'}")
    return "\n".join(lines)


def _markdown_table(rows: list[dict]) -> str:
    lines = ["| plant | check | value | tolerance | result |", "|---|---|---:|---:|---|"]
    for r in rows:
        lines.append(f"| {r['plant']} | {r['check']} | {r['value']:+.3e} | {r['tolerance']:.1e} | {'pass' if r['pass'] else '**FAIL**'} |")
    return "\n".join(lines)


def _figure_tip(out: Path, results: dict, scheme: str) -> Path:
    dampings = sorted({d for (_, s, d) in results if s == scheme})
    fig, axes = plt.subplots(len(dampings), 1, figsize=(9, 3.2 * len(dampings)), sharex=True, squeeze=False)
    for ax, damping in zip(axes[:, 0], dampings):
        for (plant, s, d), r in results.items():
            if s == scheme and d == damping:
                ax.plot(r.time, r.tip * 1e3, lw=0.9, color=PLANT_COLOURS.get(plant), label=plant)
        ax.set_ylabel("tip deflection [mm]")
        ax.set_title(f"scheme {scheme}, material damping {damping * 100:g} %")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    path = out / f"tip_{scheme}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _figure_energy(out: Path, results: dict, damping: float) -> Path:
    schemes = [s for s in ALL_SCHEMES if any(k[1] == s for k in results)]
    rows = (len(schemes) + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(10, 3.25 * rows), sharex=True, squeeze=False)
    for ax in axes.ravel()[len(schemes):]:
        ax.set_visible(False)
    for ax, scheme in zip(axes.ravel(), schemes):
        for (plant, s, d), r in results.items():
            if s == scheme and d == damping:
                ax.fill_between(*envelope(r.time, np.maximum(r.residual_energy, 1e-30)), lw=0, alpha=0.6,
                                color=PLANT_COLOURS.get(plant), label=plant)
        ax.set_yscale("log")
        ax.set_title(f"R_r, scheme {scheme}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes.ravel()[max(0, len(schemes) - 2):len(schemes)]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Residual-mode energy (modes 5-6), material damping {damping * 100:g} % "
                 f"(band: its range over each 1/{ENVELOPE_BINS} of the run)")
    fig.tight_layout()
    path = out / f"residual_energy_zeta{damping:g}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _diverged_note(run: dict) -> str:
    return f" (diverged at {run['diverged_at']:.3g} s)" if run["diverged"] else ""


def write_report(out: Path, payload: dict, results: dict, run_all=lambda calls: [call() for call in calls], *,
                 setting: str | None = None, sections: tuple[str, ...] = ()) -> Path:
    """report.md with its figures; ``run_all`` runs the figure makers (zero-argument callables) and
    returns their paths in order, e.g. in parallel processes. ``setting`` describes the study
    (default: the paper's), ``sections`` are the study's own markdown sections (spin-up
    comparison, amplitude sweep), placed after the runs."""
    figures = run_all([functools.partial(_figure_tip, out, results, s) for s in ALL_SCHEMES if any(k[1] == s for k in results)]
                      + [functools.partial(_figure_energy, out, results, d) for d in sorted({k[2] for k in results})])
    setting = setting or (f"Paper's beam at eta = {DEFAULT_ETA:g}, control at {1 / DEFAULT_CONTROL_PERIOD:.0f} Hz, tip-load start "
                          f"({DEFAULT_TIP_LOAD:g} N released at t = 0)")
    lines = [
        "# Validation: the paper's controller against independent plants",
        "",
        f"{setting}, {payload['duration']:g} s per run. Plants: {', '.join(payload['frequencies'])}.",
        "",
    ]
    if payload["unavailable"]:
        lines += ["Unavailable plants:", ""] + [f"- {k}: {v}" for k, v in payload["unavailable"].items()] + [""]
    lines += ["## Open-loop frequencies (lambda)", "", "| plant | " + " | ".join(f"lambda_{k}" for k in range(1, 5)) + " |",
              "|---|" + "---:|" * 4]
    for plant, lam in payload["frequencies"].items():
        lines.append(f"| {plant} | " + " | ".join(f"{v:.4f}" for v in lam) + " |")
    lines += ["", "## Agreement with the full-order FE plant", "", _markdown_table(payload["agreement"]), "", "## Runs", "",
              "| plant | scheme | damping | stable | tip RMS first [mm] | tip RMS last [mm] | peak force [N] | R_r last | wall [s] |",
              "|---|---|---:|---|---:|---:|---:|---:|---:|"]
    for r in payload["runs"]:
        lines.append(f"| {r['plant']} | {r['scheme']} | {r['damping']:g} | {'yes' if r['stable'] else '**no**'}"
                     f"{_diverged_note(r)} | {millimetres(r['tip_rms_first'])} | "
                     f"{millimetres(r['tip_rms_last'])} | {r['peak_force']:.3g} | {r['residual_energy_last']:.3e} | {r['wall_s']:.2f} |")
    for section in sections:
        lines += ["", section]
    lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figures]
    lines += ["", "Recordings: " + ", ".join(f"`rerun {p}`" for p in payload["recordings"].values()), ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
