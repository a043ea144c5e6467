"""The validation report: markdown with PNG figures and the agreement table."""

from __future__ import annotations

import functools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import NullLocator  # noqa: E402
import numpy as np  # noqa: E402

from controllers.schemes import DESIGNED_SCHEMES  # noqa: E402
from harness.closed_loop.growth import growth_text  # noqa: E402
from harness.model.defaults import REFERENCE  # noqa: E402
from harness.model.scenario import ALL_SCHEMES  # noqa: E402
from harness.output.artifacts import fixed_margins, millimetres, save_figure, write_text  # noqa: E402
from harness.output.colours import plant_rgb  # noqa: E402
from harness.output.summary import summary_markdown  # noqa: E402
from harness.paper.residual import claim_lines  # noqa: E402
from harness.validation.agreement import MODES, REASONS, THEORY_TOLERANCES, TOLERANCES, controlled_schemes  # noqa: E402
from harness.validation.theory import theory_runs_section  # noqa: E402
from plants.beam import DEFAULT_ETA  # noqa: E402
from plants.protocol import DEFAULT_CONTROL_PERIOD, DEFAULT_TIP_LOAD  # noqa: E402

NYQUIST_VIEW = 3.0  # |L| beyond which the Nyquist plot's radius is log-scaled
ENVELOPE_BINS = 1000  # per curve: about the figures' pixel columns
ENERGY_BINS = 200  # the residual energy's upper envelope: wider bins than a residual mode's beat, a smooth line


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


def _figure_tip(out: Path, results: dict, scheme: str, *, difference: bool = False) -> Path | None:
    """Tip deflection of every plant, or (``difference``) each plant's minus the FE plant's:
    overlaid curves hide differences."""
    dampings = sorted({d for (p, s, d) in results if s == scheme and (p == REFERENCE or not difference)})
    if not dampings:
        return None
    fig, axes = plt.subplots(len(dampings), 1, figsize=(9, 3.2 * len(dampings)), sharex=True, squeeze=False)
    for ax, damping in zip(axes[:, 0], dampings):
        ref = results.get((REFERENCE, scheme, damping))
        for (plant, s, d), r in results.items():
            if s != scheme or d != damping or (difference and plant == REFERENCE):
                continue
            if difference:
                n = min(len(r.tip), len(ref.tip))
                ax.plot(r.time[:n], (r.tip[:n] - ref.tip[:n]) * 1e6, lw=0.9, color=plant_rgb(plant), label=f"{plant} - fe")
            else:
                ax.plot(r.time, r.tip * 1e3, color=plant_rgb(plant), label=plant, **_plant_style(plant))
        ax.set_ylabel("tip difference [µm]" if difference else "tip deflection [mm]")
        ax.set_title(f"scheme {scheme}, material damping {damping * 100:g} %" + (": plant minus FE" if difference else ""))
        if ax.lines:  # a difference panel of the FE plant alone has none
            ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fixed_margins(fig, top=0.35, hspace=0.45)
    path = out / f"tip_{'difference_' if difference else ''}{scheme}.png"
    save_figure(fig, path)
    return path


def _plant_style(plant: str) -> dict:
    """FE wide and faint underneath, the others thin on top (modal dashed: it follows FE closest), so
    plants that agree all stay visible."""
    if plant == REFERENCE:
        return {"lw": 3.0, "alpha": 0.45, "zorder": 1}
    return {"lw": 0.9, "alpha": 0.9, "zorder": 2, "ls": "--" if plant == "modal" else "-"}


def schemes_in(results: dict) -> list[str]:
    """The schemes of (plant, scheme, damping)-keyed runs, the built-in ones in their order, a foreign controller last."""
    return [*(s for s in ALL_SCHEMES if any(k[1] == s for k in results)),
            *dict.fromkeys(k[1] for k in results if k[1] not in ALL_SCHEMES)]


def _figure_energy(out: Path, results: dict, damping: float) -> Path:
    schemes = schemes_in({k: r for k, r in results.items() if k[2] == damping})  # an interrupted run: some lack it
    rows = (len(schemes) + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(10, 3.25 * rows), sharex=True, squeeze=False)
    for ax in axes.ravel()[len(schemes):]:
        ax.set_visible(False)
    for ax, scheme in zip(axes.ravel(), schemes):
        growth = []
        for (plant, s, d), r in results.items():
            if s == scheme and d == damping:
                t, low, high = envelope(r.time, np.maximum(r.residual_energy, 1e-30), ENERGY_BINS)
                if plant == REFERENCE:  # its band faint underneath, every plant's upper envelope as a line
                    ax.fill_between(t, low, high, lw=0, alpha=0.15, color=plant_rgb(plant))
                ax.plot(t, high, color=plant_rgb(plant), label=plant, **_plant_style(plant))
                growth.append((plant, np.nan if r.spectral_abscissa is None else r.spectral_abscissa))
        ax.set_yscale("log")
        ax.yaxis.set_minor_locator(NullLocator())  # 8 a decade over ~10 decades: a smear, and 40 % of the figure's time
        sigma = dict(growth).get(REFERENCE, growth[0][1] if growth else np.nan)
        duration = max(r.time[-1] for k, r in results.items() if k[1] == scheme and k[2] == damping)
        readout = (f"; sigma {sigma:+.2g} 1/s: x{np.exp(2 * sigma * duration):.4g} in {duration:.2g} s"
                   if np.isfinite(sigma) and sigma > 1e-6 else "")
        ax.set_title(f"R_r, {scheme}{readout}", fontsize=10)
        ax.set_ylabel("R_r [kg m²]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes.ravel()[max(0, len(schemes) - 2):len(schemes)]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Residual-mode energy (modes 5-6), material damping {damping * 100:g} %\nlines: the upper envelope over "
                 f"each 1/{ENERGY_BINS} of the run ({REFERENCE}: its range shaded); growth: exp(2 sigma t) of the {REFERENCE} loop",
                 fontsize=10)
    fixed_margins(fig, left=0.85, top=0.75, hspace=0.45, wspace=0.9)
    path = out / f"residual_energy_zeta{damping:g}.png"
    save_figure(fig, path)
    return path


def log_radius(L: np.ndarray) -> np.ndarray:
    """L with its modulus mapped to log10(1 + |L|): the same angle, so encirclements of -1 (now at
    -log10 2) are kept, while undamped resonances (|L| -> infinity) stay on the page."""
    magnitude = np.abs(L)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(magnitude > 0, L / magnitude * np.log10(1 + magnitude), 0)


def _broken(curve: np.ndarray, step: float) -> np.ndarray:
    """The curve with NaN wherever two neighbours lie more than ``step`` apart (either side of an
    undamped pole, where L jumps through infinity): no straight lines the response never draws."""
    jump = np.abs(np.diff(curve)) > step
    return np.insert(curve.astype(complex), np.flatnonzero(jump) + 1, np.nan)


def _figure_loop(out: Path, loops: dict, scheme: str, damping: float) -> Path | None:
    """Bode (|L|, angle L) and Nyquist plots of L = -H P, the loop broken at the actuator, for every
    plant, with the gain margin where the phase crosses -180 deg and the modulus margin 1/max|S| =
    min |1 + L| where L comes closest to -1. An undamped loop's Nyquist plot has a log-scaled radius."""
    chosen = {p: loop for (p, s, d), loop in loops.items() if s == scheme and d == damping}
    if not chosen:
        return None
    fig = plt.figure(figsize=(12, 6.5))
    mag, nyquist = fig.add_subplot(2, 2, 1), fig.add_subplot(1, 2, 2)
    phase = fig.add_subplot(2, 2, 3, sharex=mag)
    reach = max(float(np.max(np.abs(loop.response))) for loop in chosen.values())
    logarithmic = reach > NYQUIST_VIEW  # undamped resonances go to infinity
    shown = log_radius if logarithmic else (lambda L: L)
    for plant, loop in chosen.items():
        hz, L = loop.omega / (2 * np.pi), loop.response
        colour, style = plant_rgb(plant), _plant_style(plant)
        label = f"{plant}: sigma {loop.abscissa:+.3g} 1/s, " + ("stable" if loop.margins.stable else "UNSTABLE")
        mag.semilogx(hz, 20 * np.log10(np.maximum(np.abs(L), 1e-30)), color=colour, label=label, **style)
        phase.semilogx(hz, np.degrees(np.angle(L)), color=colour, **style)
        curve = _broken(shown(L), 0.25 if logarithmic else NYQUIST_VIEW)
        nyquist.plot(curve.real, curve.imag, color=colour, label=plant, **style)
        m = loop.margins
        if np.isfinite(m.phase_crossover_rad_s) and np.isfinite(m.gain_margin_db):
            at = m.phase_crossover_rad_s / (2 * np.pi)
            mag.vlines(at, -m.gain_margin_db, 0, color=colour, lw=0.8, ls=":")
            mag.plot(at, -m.gain_margin_db, "o", ms=4, color=colour)
            if plant == REFERENCE or len(chosen) == 1:
                mag.annotate(f"GM {m.gain_margin_db:.1f} dB at {at:.0f} Hz (phase -180 deg)", (at, -m.gain_margin_db),
                             xytext=(6, -12), textcoords="offset points", fontsize=8)
        if m.stable and np.isfinite(m.stability_margin):
            near = L[np.argmin(np.abs(1 + L))]
            ends = shown(np.array([-1.0 + 0j, near]))
            nyquist.plot(ends.real, ends.imag, color=colour, lw=0.8, ls=":")
            if plant == REFERENCE or len(chosen) == 1:
                nyquist.annotate(f"1/max|S| = min|1 + L| = {m.stability_margin:.3f}", (ends[1].real, ends[1].imag),
                                 xytext=(6, 8), textcoords="offset points", fontsize=8)
    mag.axhline(0, color="grey", lw=0.6)
    mag.set_ylabel("|L| [dB]")
    mag.set_title(f"scheme {scheme}, damping {damping * 100:g} %: L = -H P, loop broken at the actuator", fontsize=10)
    mag.legend(fontsize=8, loc="lower left")
    phase.set_ylabel("angle L [deg]")
    phase.set_xlabel("frequency [Hz]")
    phase.set_yticks([-180, -90, 0, 90, 180])
    critical = shown(np.array([-1.0 + 0j]))
    nyquist.plot(critical.real, critical.imag, "ko", ms=5)
    circle = shown(np.exp(1j * np.linspace(0, 2 * np.pi, 361)))
    nyquist.plot(circle.real, circle.imag, color="grey", lw=0.6, ls="--")
    if logarithmic:
        nyquist.set_title("Nyquist, radius log10(1 + |L|) (o: -1; dashed: |L| = 1);\neach undamped resonance is a straight "
                          "line through infinity,\nso the encirclements of -1 are not defined: sigma gives the verdict", fontsize=9)
        nyquist.set_xlabel("Re L, radius log10(1 + |L|)")
        nyquist.set_ylabel("Im L, radius log10(1 + |L|)")
        top = np.log10(1 + reach) * 1.05
        nyquist.set_xlim(-top, top)
        nyquist.set_ylim(-top, top)
    else:
        nyquist.set_title("Nyquist (o: the critical point -1; dashed: |L| = 1)", fontsize=10)
        nyquist.set_xlabel("Re L")
        nyquist.set_ylabel("Im L")
    nyquist.set_aspect("equal", adjustable="box" if logarithmic else "datalim")  # box: its limits are set
    # the loops' own band (from their lowest pole / 100 up to Nyquist), less its bottom decade and a half
    mag.set_xlim(3 * min(loop.omega[0] for loop in chosen.values()) / (2 * np.pi),
                 max(loop.omega[-1] for loop in chosen.values()) / (2 * np.pi))
    mag.xaxis.set_minor_locator(NullLocator())  # 8 a decade over ~9 decades: a smear (phase shares the axis)
    for ax in (mag, phase, nyquist):
        ax.grid(alpha=0.3)
    fixed_margins(fig, top=0.8 if logarithmic else 0.4, hspace=0.35, wspace=1.7)  # wspace: the GM note runs past |L|'s axes
    path = out / f"loop_{scheme}_zeta{damping:g}.png"
    save_figure(fig, path)
    return path


def _diverged_note(run: dict) -> str:
    return f" (diverged at {run['diverged_at']:.3g} s)" if run["diverged"] else ""


def _number(value, spec: str, missing: str = "-") -> str:
    return missing if value is None or not np.isfinite(value) else format(value, spec)


def _margin(value, spec: str) -> str:
    """A margin: None for a loop unstable at nominal gain, +-inf where no crossing limits it."""
    if value is None or np.isnan(value):
        return "n/a"
    return ("+inf" if value > 0 else "-inf") if np.isinf(value) else format(value, spec)


def modes_section(payload: dict) -> list[str]:
    """lambda and zeta of modes 1-6 per plant, from each plant's own linearisation."""
    tables_of = next(iter(payload["modes"].values()), {})
    damped = max(tables_of, key=float, default="0")  # the study's largest damping; the integrator row at zero
    undamped = "0" if "0" in tables_of else None
    header = "| plant | quantity | " + " | ".join(f"mode {k}" for k in range(1, MODES + 1)) + " |"
    lines = [f"## Modes 1-{MODES} per plant (each plant's own linearisation, {payload['damping_model']} law)", "",
             f"zeta: the damping ratio in the continuous physics at {float(damped):g}; as integrated: the same mode in the plant's "
             "one-step map; integrator: the decay rate its time stepping adds at zeta = 0 (negative: numerical "
             "damping) [1/s].", "", header, "|---|---|" + "---:|" * MODES]
    for plant, tables in payload["modes"].items():
        rows = (("lambda", tables[damped]["lambda"], ".4f"), ("zeta", tables[damped]["zeta"], ".5f"),
                ("zeta as integrated", tables[damped]["zeta_integrated"], ".5f"),
                *((("integrator at zeta = 0 [1/s]", tables[undamped]["integrator_decay_rate"], "+.2e"),) if undamped else ()))
        for name, values, spec in rows:
            lines.append(f"| {plant} | {name} | " + " | ".join(_number(v, spec) for v in values[:MODES]) + " |")
    return lines + [""]


def theory_section(payload: dict) -> list[str]:
    """Each plant's beam theory and, where they differ, the FE model's frequency change between the
    theories per mode: the model mismatch the run checks against the FE plant then include."""
    theories = payload.get("theories", {})
    if len(set(theories.values())) < 2:
        return []
    lines = ["## Beam theories", "", "| plant | theory |", "|---|---|"]
    lines += [f"| {plant} | {theory} |" for plant, theory in theories.items()]
    others = payload.get("theory_difference_runs", {})
    runs = (f"the runs against the {REFERENCE} plant's runs in the plant's theory ({', '.join(f'{REFERENCE} ({t})' for t in others)}: "
            "What the beam theory does to the verdicts and margins, below)" if others else
            f"the runs against the {REFERENCE} plant's runs (the theory difference included: no {REFERENCE} runs in the other theory)")
    lines += ["", f"Frequencies and damping ratios are checked against the FE model of each plant's own theory, {runs}. "
              "The FE model's lambda_k in each other theory over its own, minus 1:", "",
              "| theory | " + " | ".join(f"mode {k}" for k in range(1, MODES + 1)) + " |", "|---|" + "---:|" * MODES]
    lines += [f"| {theory} | " + " | ".join(f"{v:+.3%}" for v in values) + " |"
              for theory, values in payload["theory_difference"].items()]
    return lines + [""]


def verdicts_section(payload: dict) -> list[str]:
    lines = ["## Stability verdicts and margins", "",
             "sigma: spectral abscissa of the sampled loop on the plant's linearisation as integrated and as continuous "
             "physics [1/s]; growth: the simulated residual-mode energy's rate +- what the run resolves; margins of "
             "the loop broken at the actuator (upward gain margin, downward one for a conditionally stable loop, "
             "phase margin, modulus margin 1/max|S| = min |1 + L|, the distance of L from -1; n/a for a loop unstable "
             "at nominal gain, inf where no crossing limits it).", "",
             "| plant | scheme | zeta | stable | sigma integrated | sigma physics | growth | GM up [dB] @ Hz | GM down [dB] "
             "| PM [deg] | 1/max\\|S\\| |", "|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in payload["runs"]:
        growth = growth_text(r["growth_rate"], r["growth_resolution"])
        crossing = _number(None if r["phase_crossover_rad_s"] is None else r["phase_crossover_rad_s"] / (2 * np.pi), ".0f")
        flags = (" (integrator decides)" if r["integrator_decides"] else "") + (" (**simulation disagrees**)"
                                                                                   if r["verdicts_disagree"] else "")
        lines.append(f"| {r['plant']} | {r['scheme']} | {r['damping']:g} | {'yes' if r['stable'] else '**no**'}{flags} | "
                     f"{_number(r['spectral_abscissa'], '+.4e', 'time-domain')} | "
                     f"{_number(r['physics_abscissa'], '+.4e', 'time-domain')} | {growth} | "
                     f"{_margin(r['gain_margin_db'], '.2f')} @ {crossing} | {_margin(r['gain_margin_down_db'], '.2f')} | "
                     f"{_margin(r['phase_margin_deg'], '.1f')} | {_margin(r['stability_margin'] if r['stable'] else None, '.3f')} |")
    disagree = [r for r in payload["runs"] if r["verdicts_disagree"]]
    lines += ["", "Time-domain cross-check: " + (
        "the simulated growth of every run agrees with its linear verdict within what the run resolves."
        if not disagree else "**the simulation disagrees with the linear verdict** in " + ", ".join(
            f"{r['plant']} {r['scheme']} zeta={r['damping']:g}" for r in disagree) + "."), ""]
    return lines


def numerical_damping_section(payload: dict) -> list[str]:
    lines = ["## Numerical damping at zeta = 0", "",
             "Each plant's sampled abscissa at zeta = 0 (as integrated) against the FE plant's, and the shift its "
             "integrator causes (as integrated minus physics). A plant outside the bound is flagged as numerically "
             "damped.", "", "| plant | scheme | sigma integrated | sigma physics | sigma FE | relative to FE | integrator shift | flag |",
             "|---|---|---:|---:|---:|---:|---:|---|"]
    for plant, entry in payload["numerical_damping"].items():
        for scheme, v in entry["schemes"].items():
            against = entry.get("against", REFERENCE)
            plant_cell = plant if against == REFERENCE else f"{plant} (sigma FE: {against})"
            lines.append(f"| {plant_cell} | {scheme} | {v['spectral_abscissa']:+.4e} | {v['physics_abscissa']:+.4e} | "
                         f"{v['fe_spectral_abscissa']:+.4e} | {v['relative_difference']:+.1%} | {v['integrator_shift']:+.2e} | "
                         f"{'**numerically damped**' if entry['numerically_damped'] else 'ok'} (bound {entry['bound']:.0%}) |")
    return lines + [""]


def tolerances_section() -> list[str]:
    lines = ["## Tolerances and why", "", "| check | " + " | ".join(TOLERANCES) + " | reason |",
             "|---|" + "---:|" * len(TOLERANCES) + "---|"]
    for key in next(iter(TOLERANCES.values())):
        lines.append(f"| {key} | " + " | ".join(f"{TOLERANCES[p][key]:g}" for p in TOLERANCES) + f" | {REASONS[key]} |")
    lines.append("| growth | 1 resolution | " + " | ".join("1" for _ in list(TOLERANCES)[1:]) + f" | {REASONS['growth']} |")
    for (plant, theory), rows in THEORY_TOLERANCES.items():
        lines.append(f"| {plant} with {theory} elements | " + " | ".join(
            (", ".join(f"{k} {v:g}" for k, v in rows.items()) if p == plant else "") for p in TOLERANCES)
            + f" | {REASONS['theory']} |")
    return lines + ["", "The sign of the spectral abscissa must be FE's in every designed scheme "
                    f"({', '.join(DESIGNED_SCHEMES)}) at every damping.", ""]


def figure_makers(out: Path, results: dict, loops: dict) -> list:
    """The report's figure makers (zero-argument callables, each returning its PNG's path or None),
    to run where the caller likes (validate runs them in its workers beside the recordings)."""
    schemes = schemes_in(results)
    return ([functools.partial(_figure_tip, out, results, s) for s in schemes]
            + [functools.partial(_figure_tip, out, results, s, difference=True) for s in schemes]
            + [functools.partial(_figure_energy, out, results, d) for d in sorted({k[2] for k in results})]
            + [functools.partial(_figure_loop, out, loops, s, d) for s in controlled_schemes(results)
               for d in sorted({k[2] for k in loops if k[1] == s and loops[k].omega.size})])


def write_report(out: Path, payload: dict, *, setting: str | None = None, sections: tuple[str, ...] = ()) -> Path:
    """report.md beside its figures (payload["figures"], file names in ``out``, made by
    figure_makers). ``setting`` describes the study (default: the paper's), ``sections`` are the
    study's own markdown sections (spin-up comparison, amplitude sweep), placed after the runs."""
    setting = setting or (f"Paper's beam at eta = {DEFAULT_ETA:g}, control at {1 / DEFAULT_CONTROL_PERIOD:.0f} Hz, tip-load start "
                          f"({DEFAULT_TIP_LOAD:g} N released at t = 0)")
    lines = [
        "# Validation: the paper's controller against independent plants",
        "",
        f"{setting}, {payload['duration']:g} s per run, material damping law {payload['damping_model']} on every plant. "
        f"Plants: {', '.join(payload['frequencies'])}.",
        "",
    ]
    lines += summary_markdown(payload)  # the answer first: stable? with what margins? do the plants agree?
    lines += verdicts_section(payload)
    lines += modes_section(payload)
    lines += theory_section(payload)
    lines += theory_runs_section(payload)
    lines += ["## Agreement with the full-order FE plant", "", _markdown_table(payload["agreement"]), ""]
    lines += tolerances_section()
    lines += numerical_damping_section(payload)
    lines += claim_lines(payload["residual_claim"])
    lines += ["## Runs", "",
              "| plant | scheme | damping | stable | tip RMS first [mm] | tip RMS last [mm] | peak force [N] | R_r last | wall [s] |",
              "|---|---|---:|---|---:|---:|---:|---:|---:|"]
    for r in payload["runs"]:
        lines.append(f"| {r['plant']} | {r['scheme']} | {r['damping']:g} | {'yes' if r['stable'] else '**no**'}"
                     f"{_diverged_note(r)} | {millimetres(r['tip_rms_first'])} | "
                     f"{millimetres(r['tip_rms_last'])} | {r['peak_force']:.3g} | {r['residual_energy_last']:.3e} | {r['wall_s']:.2f} |")
    for section in sections:
        lines += ["", section]
    lines += ["", "## Figures", ""] + [f"![{Path(name).stem}]({name})" for name in payload["figures"]]
    lines += ["", "Recordings: " + ", ".join(f"`rerun {p}`" for p in payload["recordings"].values()), ""]
    path = out / "report.md"
    write_text(path, "\n".join(lines))
    return path
