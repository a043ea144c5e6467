"""The markdown summary of the paper's reproduction: gains, poles, energy index, and the
paper's statements about Figures 4 to 12 checked one by one."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.output.artifacts import write_text
from harness.paper.reproduce import POLE_CASES, energies, observer_error
from harness.paper.residual import claim_lines, residual_claim
from plants.paper_data import PAPER_DAMPING


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]



def _upper(pairs: list[list[float]]) -> list[complex]:
    return [complex(re, im) for re, im in pairs if im > 0]



def gains_section(reports: dict) -> list[str]:
    from plants.paper_data import TABLE2

    labels = list(POLE_CASES)
    columns = [reports[(label, PAPER_DAMPING)] for label in labels]
    printed2 = TABLE2["nonrotating"]
    lines = ["## Gains (F = -G_c u_hat; state v1..v4 velocities, u1..u4 displacements)", ""]
    for key, title in (("controller_gain", "G_c"), ("observer_gain", "G_e")):
        rows = [
            [f"{'v' if i < 4 else 'u'}{i % 4 + 1}"]
            + [f"{c[key][i]:.5g}" for c in columns]
            + [f"{printed2[key][i]:.5g}"]
            for i in range(8)
        ]
        lines += [f"**{title}**", ""] + _table(["state"] + labels + ["Table 2 scheme 2 (printed)"], rows) + [""]
    rows = [[label] + [f"{z:.4g}" for z in reports[(label, PAPER_DAMPING)]["added_damping"]] for label in labels]
    lines += ["**Damping ratio added by full-state feedback** (design model, per controlled mode)", ""]
    lines += _table(["design", "mode 1", "mode 2", "mode 3", "mode 4"], rows) + [""]
    rows = [
        [label] + [f"{p.real:.4g} {p.imag:+.6g}j" for p in _upper(reports[(label, PAPER_DAMPING)]["observer_poles"])]
        for label in labels
    ]
    lines += ["**Observer poles** eig(A_s - G_e C_s)", ""] + _table(["design", "1", "2", "3", "4"], rows) + [""]
    return lines



def poles_section(reports: dict) -> list[str]:
    rows = []
    for (label, zeta), r in reports.items():
        cont, samp = _upper(r["residual_poles"]), _upper(r["residual_poles_sampled"])
        rows.append(
            [label, f"{zeta:g}", f"{r['max_real_closed_loop']:.4g}", f"{r['max_real_sampled_loop']:.4g}"]
            + [f"{p.real:.3g}" for p in cont]
            + [f"{p.real:.3g}" for p in samp]
        )
    header = [
        "design",
        "plant damping",
        "max Re (continuous)",
        "max Re (sampled)",
        "Re mode 5",
        "Re mode 6",
        "Re mode 5 (sampled)",
        "Re mode 6 (sampled)",
    ]
    return (
        ["## 6-mode closed loop (spillover to modes 5, 6 included), real parts in 1/s", ""]
        + _table(header, rows)
        + [""]
    )



def energy_index_section(period: float) -> list[str]:
    from controllers.analysis import energy_index
    from plants.fe_plant import ModalPlant
    from plants.protocol import PlantSpec, TipLoad

    plant = ModalPlant(PlantSpec(control_period=period))
    mu = energy_index(plant.model, plant.initial_state(TipLoad()))
    rows = [[str(s + 1), f"{m:.3g}"] for s, m in enumerate(mu)]
    return (
        [
            "## Energy index mu_E (eq. 42)",
            "",
            (
                "Time-average kinetic energy of modes s+1..6 over that of modes 1..s, over one period of mode 1, "
                "free undamped response from the tip-load deflection:"
            ),
            "",
        ]
        + _table(["controlled modes s", "mu_E"], rows)
        + [""]
    )



def _relative_rms(a: np.ndarray, b: np.ndarray) -> float:
    """RMS(a - b) / RMS(b)."""
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b**2)))



def _verdict(ok: bool, caveat: str = "") -> str:
    return "reproduces" if ok else "**does not reproduce**" + (f" {caveat}" if caveat else "")



def figures_section(traces: dict, reports: dict, duration: float) -> list[str]:
    ratio = {name: t.rms_ratio() for name, t in traces.items()}
    s1, s2, open2 = traces["scheme 1, 2%"], traces["scheme 2, 2%"], traces["open, 2%"]
    R_s_end, R_s_open_end = energies(s1, 4)[0][-1], energies(open2, 4)[0][-1]
    R_r_undamped = energies(traces["scheme 1, undamped"], 4)[1]
    growth = max(p.real for p in _upper(reports[("scheme 1", 0.0)]["residual_poles_sampled"]))
    stable_2 = all(r["max_real_sampled_loop"] < 0 for (_, zeta), r in reports.items() if zeta > 0)
    error_end = {name: observer_error(traces[name], 4)[1][-1] for name in ("scheme 1, 2%", "scheme 2, 2%")}
    tip_deviation, force_deviation = _relative_rms(s2.tip, s1.tip), _relative_rms(s2.force, s1.force)
    slow = "visibly: mode 6's real part is positive, but far too small to show in a figure" if growth > 0 else ""
    rows = [
        [
            "4",
            "undamped tip response without control keeps its amplitude",
            f"tip RMS last/first tenth {ratio['open, undamped']:.3f}",
            _verdict(abs(ratio["open, undamped"] - 1) < 0.1),
        ],
        ["5", "2% modal damping makes it decay", f"ratio {ratio['open, 2%']:.3g}", _verdict(ratio["open, 2%"] < 0.5)],
        [
            "6",
            "scheme 1 decays faster than damping alone",
            (
                f"ratio {ratio['scheme 1, 2%']:.3g} (Table 2 gains {ratio['Table 2, 2%']:.3g}, "
                f"literal U = 1/2 {ratio['scheme 1 U=1/2, 2%']:.3g})"
            ),
            _verdict(ratio["scheme 1, 2%"] < ratio["open, 2%"]),
        ],
        [
            "7",
            "controlled-mode energy is removed",
            f"R_s at end: {R_s_end:.3g} of its start value ({R_s_open_end:.3g} without control)",
            _verdict(R_s_end < R_s_open_end),
        ],
        [
            "8",
            "2% damping keeps the residual modes stable",
            f"max Re of the sampled loop < 0 for every design: {stable_2}",
            _verdict(stable_2),
        ],
        [
            "9",
            "without damping the controller destabilises a residual mode",
            (
                f"sampled loop, scheme 1: largest residual Re = {growth:.3g} 1/s; "
                f"R_r after {duration:g} s: {R_r_undamped[-1]:.4g} of start"
            ),
            _verdict(growth > 0 and R_r_undamped[-1] > 1.0, slow),
        ],
        [
            "10",
            "scheme 2 deviates from scheme 1",
            f"RMS(tip_2 - tip_1) / RMS(tip_1) = {tip_deviation:.3g}",
            _verdict(tip_deviation > 0.01),
        ],
        [
            "11",
            "the actuator forces of the two schemes differ",
            (
                f"peak force: scheme 1 {np.max(np.abs(s1.force)):.3g} N, scheme 2 {np.max(np.abs(s2.force)):.3g} N; "
                f"RMS(F_2 - F_1) / RMS(F_1) = {force_deviation:.3g}"
            ),
            _verdict(force_deviation > 0.01),
        ],
        [
            "12",
            "the observer of scheme 2 (non-rotating model) does not converge like scheme 1's",
            f"error energy norm at end: scheme 1 {error_end['scheme 1, 2%']:.3g}, scheme 2 {error_end['scheme 2, 2%']:.3g}",
            _verdict(error_end["scheme 2, 2%"] > error_end["scheme 1, 2%"]),
        ],
    ]
    return ["## Figures against the paper's statements", ""] + _table(["fig.", "paper", "here", "verdict"], rows) + [""]



def limits_section(reports: dict, scheme1, plant) -> list[str]:
    """What does not reproduce; ``scheme1`` is its design, ``plant`` the undamped 6-mode model."""
    from controllers.analysis import controller_response
    from plants.beam import Beam

    gain = np.abs(controller_response(scheme1, plant.omega)[:, 0, 0])

    literal, default, table2 = (
        reports[(label, PAPER_DAMPING)] for label in ("scheme 1, U = 1/2", "scheme 1", "Table 2")
    )
    mode6 = {
        label: (
            _upper(reports[(label, 0.0)]["residual_poles"])[-1],
            _upper(reports[(label, 0.0)]["residual_poles_sampled"])[-1],
        )
        for label in ("scheme 1", "Table 2")
    }
    growth = ", ".join(f"{label} {c.real:.2g} (sampled {d.real:.2g})" for label, (c, d) in mode6.items())
    figures = (
        "- The figures themselves are not in the paper's text (captions only), so the comparison is with what the "
        "text states about them, not with their scales."
    )
    gains = (
        "- Table 2 cannot be re-derived from the stated weights E = 1/2 diag(I, M), U = 1/2: in SI units that LQR has "
        f"velocity gains of {literal['controller_gain'][0]:.3g} and adds {literal['added_damping'][0]:.2g} to mode 1's "
        f"damping ratio (Table 2's gains: {table2['added_damping'][0]:.2g}). The default design keeps E and uses "
        f"U = {default['input_weight']:g}, which adds {default['added_damping'][0]:.2g}; the literal U = 1/2 is kept "
        'as a named variant (rows "U = 1/2" above).'
    )
    residual = (
        "- Fig. 9: a residual mode is destabilised without material damping, but only just: mode 6's real part is "
        f"{growth} 1/s, below 1e-6 of its frequency, while mode 5 is slightly damped, so R_r does not visibly grow. "
        "To first order a residual pole moves by b_r c_r H(j omega_r) / (2 j omega_r), H the controller's response "
        f"F/y; scheme 1's |H| is {gain[4]:.3g} and {gain[5]:.3g} N/m at modes 5 and 6 against "
        f"{gain[:4].min():.3g}-{gain[:4].max():.3g} N/m at modes 1-4, and its phase there is near 0, which moves "
        "frequencies rather than damping."
    )
    physics = (
        "- The design models follow the in-plane physics of eq. 12 (spin softening included); the paper's Table 1 "
        f"rotating column is flapwise-like, so mode 1 here is at lambda = {scheme1.omega[0] / Beam().frequency_scale:.3g}, "
        "not 4.6488, and the designed gains differ from Table 2 for that reason too."
    )
    return ["## What does not reproduce, and why", "", figures, gains, residual, physics, ""]



def write_report(path: Path, traces: dict, reports: dict, scheme1, duration: float, period: float, figures: list[str]) -> Path:
    """report.md: the sections above, for runs of ``duration`` s at control period ``period``."""
    text = [
        "# The paper's simulation (section 4, Figures 4-12)",
        "",
        (
            "Plant: 6-mode modal model of the 12-element beam at eta = 3 (modes 5, 6 residual, spillover included), "
            f"exact ZOH at T = {period:g} s; {duration:g} s per run from the static deflection under "
            "a 10 N tip load, observer started at zero. Controllers: DigitalController per scheme "
            "(observer poles mapped z = exp(pT))."
        ),
        "",
        *gains_section(reports),
        *poles_section(reports),
        *energy_index_section(period),
        *figures_section(traces, reports, duration),
        *limits_section(reports, scheme1, traces["scheme 1, undamped"].model),
        *claim_lines(residual_claim()),
        "Figures: " + ", ".join(figures),
        "",
    ]
    write_text(path, "\n".join(text))
    return path
