"""`robust`'s tables (markdown), figure (margins as bars around the nominal, schemes side by side) and files."""

from __future__ import annotations

import math
from pathlib import Path

from harness.closed_loop.growth import growth_text
from harness.output.artifacts import save_figure, write_json, write_text
from harness.robust.parameters import PARAMETERS


def _value(name: str, value: float | None) -> str:
    if value is None:
        return "none"
    if name == "delay":
        return f"{value * 1e6:.6g} us"
    if name in ("actuator_offset", "sensor_offset"):
        return f"{value * 1e3:+.6g} mm"
    return f"{value:.6g}"


def _relative(name: str, row: dict, side: str) -> str:
    rel = row.get(f"{side}_relative")
    if rel is None:
        return ""
    if name in ("actuator_gain", "sensor_gain"):
        return f" ({rel:+.2f} dB)"
    if PARAMETERS[name].log:
        return f" (x{rel:.4g})"
    return ""


def _mode(row: dict, side: str) -> str:
    mode = row.get(f"{side}_mode")
    if not mode:
        return ""
    return f"mode {mode['mode']}, {mode['frequency_hz']:.5g} Hz (lambda {mode['lambda']:.4g})"


def margin_table(plant_payload: dict) -> list[str]:
    """One table per scheme: each parameter's nominal, lower and upper limit, in units of its range, the mode."""
    lines = []
    for scheme, row in plant_payload["schemes"].items():
        if not row["stable_at_nominal"]:
            mode = row["nominal_mode"]
            lines += [f"**{plant_payload['plant']} plant, scheme {scheme}** (UNSTABLE at the nominal, abscissa "
                      f"{row['nominal_abscissa']:+.4g} 1/s: mode {mode['mode']} grows, {mode['frequency_hz']:.5g} Hz, "
                      f"lambda {mode['lambda']:.4g}): no stability interval, no worst case", ""]
            continue
        lines += [f"**{plant_payload['plant']} plant, scheme {scheme}** (stable at the nominal, abscissa "
                  f"{row['nominal_abscissa']:+.4g} 1/s)", "",
                  "| parameter | nominal | lower limit | upper limit | range units (lower / upper) | mode going unstable (lower / upper) |",
                  "|---|---|---|---|---|---|"]
        for name, m in row["margins"].items():
            units = " / ".join("none" if m.get(f"{s}_units") is None else f"{m[f'{s}_units']:+.4g}" for s in ("lower", "upper"))
            modes = " / ".join(_mode(m, s) or "-" for s in ("lower", "upper"))
            lines.append(f"| {name} | {_value(name, m['nominal'])} | {_value(name, m['lower'])}{_relative(name, m, 'lower')} "
                         f"| {_value(name, m['upper'])}{_relative(name, m, 'upper')} | {units} | {modes} |")
        lines.append("")
    return lines


def worst_table(plant_payload: dict) -> list[str]:
    lines = ["| scheme | worst-case size [range units] | found by | combination | abscissa just beyond [1/s] | mode | "
             "uniform sample in that box |", "|---|---|---|---|---|---|---|"]
    for scheme, row in plant_payload["schemes"].items():
        w = row.get("worst_case")
        if not row["stable_at_nominal"]:
            lines.append(f"| {scheme} | unstable at the nominal | - | - | {row['nominal_abscissa']:+.3g} | "
                         f"mode {row['nominal_mode']['mode']}, {row['nominal_mode']['frequency_hz']:.5g} Hz | - |")
        if not w:
            continue
        sample = w["sample"]
        stated = (f"{sample['unstable']}/{sample['points']} unstable: unstable fraction < {sample['unstable_fraction_below']:.3g} "
                  f"({sample['confidence']:.0%})")
        if w["size"] is None:
            lines.append(f"| {scheme} | > {w['searched']:.4g} | none found | - | - | - | {stated} |")
            continue
        combination = ", ".join(f"{k} {_value(k, v)}" for k, v in w["combination"].items())
        mode = w["mode"]
        lines.append(f"| {scheme} | {w['size']:.5g} | {w['found_by']} | {combination} | {w['abscissa']:+.3g} | "
                     f"mode {mode['mode']}, {mode['frequency_hz']:.5g} Hz | {stated} |")
    lines.append("")
    replays = [(s, r["worst_case"]["replay"]) for s, r in plant_payload["schemes"].items()
               if r.get("worst_case") and r["worst_case"].get("replay")]
    if replays:
        lines += ["Replays (the combination scaled along its ray to a linear abscissa of about 20/duration, run from a tip load; "
                  "the verdict is each plant's own linearisation's, the simulated growth the residual-mode energy's fitted "
                  "rate with what the run resolves, which says nothing where the rate is within it):", "",
                  "| scheme | size | plant | linear abscissa [1/s] | simulated growth +- resolved [1/s] | diverged | verdict |",
                  "|---|---|---|---|---|---|---|"]
        for scheme, r in replays:
            for plant, run in r["runs"].items():
                if "error" in run:
                    lines.append(f"| {scheme} | {r['size']:.4g} | {plant} | - | - | - | {run['error']} |")
                    continue
                growth = growth_text(run["growth_rate"], run["growth_resolution"])
                lines.append(f"| {scheme} | {r['size']:.4g} | {plant} | {run['spectral_abscissa']:+.4g} | {growth} | "
                             f"{run['diverged']} | {'stable' if run['stable'] else 'unstable'}"
                             f"{'; ' + run['note'] if run.get('note') else ''} |")
        lines.append("")
    return lines


def share_table(shares: dict) -> list[str]:
    lines = ["| plant | mode frequency offsets from FE | static compliance ratio | as EI factor / actuator gain [units] | "
             "share of the margin (per scheme) |", "|---|---|---|---|---|"]
    for plant, share in shares.items():
        offsets = ", ".join(f"{o:+.2e}" for o in share["frequency_offsets"])
        units = " / ".join(f"{share['units'][p]:+.3g}" for p in ("ei_factor", "actuator_gain"))
        per = "; ".join(f"{s}: " + (", ".join(f"{p} {'-' if f is None else f'{f:.2%}'}" for p, f in v["fraction_of_margin"].items())
                                    or "neither varied")
                        + ("" if v["fraction_of_worst_case"] is None else f", worst box {v['fraction_of_worst_case']:.2%}")
                        for s, v in share["schemes"].items())
        lines.append(f"| {plant} | {offsets} | {share['static_compliance_ratio']:.6f} | {units} | {per} |")
    return lines + [""]


def plot_margins(path: Path, plant_payloads: list[dict], names: list[str]) -> Path:
    """Per parameter (rows) the stability interval of each scheme as a bar in range units around the
    nominal (0), one panel per plant; a bar with an arrow has no limit within the search range. A
    scheme unstable at the nominal has no bars (its legend entry says so)."""
    import matplotlib.pyplot as plt

    panels = len(plant_payloads)
    fig, axes = plt.subplots(1, panels, figsize=(6.5 * panels, 0.55 * len(names) + 1.8), squeeze=False, sharey=True)
    for ax, payload in zip(axes[0], plant_payloads):
        schemes = list(payload["schemes"])
        height = 0.8 / max(len(schemes), 1)
        for k, scheme in enumerate(schemes):
            if not payload["schemes"][scheme]["stable_at_nominal"]:
                ax.barh(0, 0, color=f"C{k}", label=f"{scheme}: unstable at the nominal, no interval")
                continue
            for i, name in enumerate(names):
                m = payload["schemes"][scheme]["margins"].get(name, {})
                y = i - 0.4 + (k + 0.5) * height
                for j, (side, sign) in enumerate((("lower", -1), ("upper", 1))):
                    u = m.get(f"{side}_units")
                    cap = u is None
                    searched = (m.get("searched_units") or [100.0, 100.0])[j]
                    extent = min(abs(searched), 100.0) if cap else abs(u)
                    ax.barh(y, sign * extent, height=height * 0.9, color=f"C{k}", alpha=0.45 if cap else 0.9,
                            label=scheme if (i == 0 and side == "upper") else None)
        ax.axvline(0, color="k", lw=0.8)
        ax.axvline(-1, color="0.5", lw=0.6, ls="--")
        ax.axvline(1, color="0.5", lw=0.6, ls="--")
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_xlim(-100, 100)
        ax.set_yticks(range(len(names)), names)
        ax.set_xlabel("stability limit [range units]")
        ax.set_title(f"{payload['plant']} plant: stability interval per parameter (dashed: the stated range, "
                     "faint: no limit up to the search's end)", fontsize=8)
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return save_figure(fig, path)


def markdown(payload: dict) -> str:
    lines = ["# Robustness margins", "", f"Command: `{payload['command']}`", "",
             "Design nominal, plant moved, one parameter at a time (the others nominal); limits where the sampled loop's "
             "spectral abscissa crosses zero, found by a scan and Brent's method. Range units: -1 and +1 are the ends of "
             "each parameter's stated range:", "", "| parameter | what | range (-1 .. +1) | search range |", "|---|---|---|---|"]
    for name, p in payload["parameters"].items():
        lines.append(f"| {name} | {p['text']} | {_value(name, p['range'][0])} .. {_value(name, p['range'][1])} | "
                     f"{_value(name, p['search'][0])} .. {_value(name, p['search'][1])} |")
    lines.append("")
    for plant in payload["plants"].values():
        lines += margin_table(plant)
        if any(r.get("worst_case") for r in plant["schemes"].values()):
            lines += [f"Worst combination on the {plant['plant']} plant:", ""] + worst_table(plant)
    if payload.get("share"):
        lines += ["Simulators inside the margin (their measured difference from FE as an equivalent parameter):", ""]
        lines += share_table(payload["share"])
    if payload.get("figure"):
        lines += [f"![margins]({Path(payload['figure']).name})", ""]
    lines.append(f"Wall time {payload['wall_s']:.1f} s on {payload['workers']} worker(s).")
    return "\n".join(lines) + "\n"


def write(out: Path, payload: dict) -> dict:
    figure = plot_margins(out / "robust_margins.png", list(payload["plants"].values()), list(payload["parameters"]))
    payload["figure"] = str(figure)
    return {"json": write_json(out / "robust.json", payload), "markdown": write_text(out / "robust.md", markdown(payload)),
            "figure": figure}


def json_summary(payload: dict) -> dict:
    """`robust --json`: the first plant's schemes at the top level (the checks read schemes -> name ->
    stable_at_nominal, margins, worst_case), every plant under plants."""
    first = next(iter(payload["plants"].values()))
    return {"plant": first["plant"], "schemes": first["schemes"]} | {k: v for k, v in payload.items() if k != "command"} \
        | {"command": payload["command"]}


def finite(value) -> bool:
    return value is not None and math.isfinite(value)
