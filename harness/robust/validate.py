"""validate's robustness section: `robust` on every plant validate ran that has a continuous
linearisation (FE, Exudyn, MuJoCo), the default schemes and every parameter (`validate --robustness`,
as `make validate` runs it; minutes, so a plain validate names the option instead)."""

from __future__ import annotations

from pathlib import Path

from harness.model.defaults import REFERENCE
from harness.robust.parameters import PARAMETERS
from plants.registry import plants_where

SIMULATED = plants_where(lambda p: p.own_modes)  # the modal plant is the FE plant reduced


def robustness_section(study, plants: list[str], out: Path, *, workers: int | None, skip: str | None = None) -> tuple[str, dict]:
    """(markdown section, its JSON); ``skip``: why it is not run."""
    from harness.robust import report
    from harness.robust.run import default_schemes, robustness

    heading = "## Robustness margins (design nominal, plant moved)"
    chosen = [p for p in SIMULATED if p in plants and REFERENCE in plants]
    why = skip or (None if chosen else "no FE plant among the plants")
    if why:
        return (f"{heading}\n\nNot run ({why}); `validate --robustness` or `python -m harness robust --plant fe exudyn mujoco` "
                "gives them.\n", {"skipped": why})
    scenario = study.scenario(plant=REFERENCE)
    folder = out / "robust"
    folder.mkdir(parents=True, exist_ok=True)
    payload, written = robustness(study, scenario, chosen, default_schemes(scenario), tuple(PARAMETERS), folder,
                                  workers=workers, command=f"python -m harness robust --plant {' '.join(chosen)}")
    text = report.markdown(payload).replace("# Robustness margins", heading, 1)
    text = text.replace(f"![margins]({Path(written['figure']).name})", f"![margins](robust/{Path(written['figure']).name})")
    return text, {k: v for k, v in payload.items() if k != "figure"} | {"figure": str(written["figure"]),
                                                                        "report": str(written["markdown"])}
