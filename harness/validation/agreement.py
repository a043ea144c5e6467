"""Agreement checks of each plant against the full-order FE plant, with their tolerances."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DAMPINGS = (0.0, 0.02)
REFERENCE = "fe"
DESIGNED_SCHEMES = ("rotating", "nonrotating", "published", "scheduled")  # the schemes with a controller


# Agreement tolerances against the FE plant, per plant: relative error of lambda_1..4,
# |closed-loop tip-RMS ratio - 1| and |log2 of the final residual-energy ratio| (designed
# schemes, both dampings). lambda: the modal plant is the 12-element mesh (mode 4 +0.05 %),
# Exudyn's ANCF matches the axial-coupled FE to 0.2 % (issue 5), MuJoCo's inextensible chain
# converges from above (+0.3 % on mode 4 at N = 24, no Coriolis stretch). Tip RMS over the run
# is dominated by mode 1 and its phase drift (measured within 0.5 %: 2 % allowed). Residual
# energy (modes 5-6) is a small quantity driven by spillover, mostly forced response: Exudyn
# and MuJoCo match their damping on mode 1 only (Kelvin-Voigt, so modes 5-6 are far more damped
# than the FE plant's 2 %) and their mode-5/6 frequencies differ, so a factor 2 is allowed
# (measured within a factor 1.4); the modal plant differs only by the modes above 6 (1 %).
TOLERANCES = {
    "modal": {"lambda": 1e-3, "tip_rms": 1e-3, "residual_energy": 0.05},
    "exudyn": {"lambda": 2e-3, "tip_rms": 0.02, "residual_energy": 1.0},
    "mujoco": {"lambda": 5e-3, "tip_rms": 0.02, "residual_energy": 1.0},
}



@dataclass
class Check:
    plant: str
    name: str
    value: float
    tolerance: float

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.value) and abs(self.value) <= self.tolerance)

    def row(self) -> dict:
        return {"plant": self.plant, "check": self.name, "value": self.value, "tolerance": self.tolerance, "pass": self.passed}



def checked_plants(plants) -> list[str]:
    """The plants agreement() checks against the reference when these run (none without it)."""
    return [p for p in TOLERANCES if p in plants] if REFERENCE in plants else []


def agreement(results: dict, frequencies: dict) -> list[Check]:
    checks = []
    reference = frequencies.get(REFERENCE)
    for plant, tol in TOLERANCES.items():
        if plant not in frequencies or reference is None:
            continue
        for k, (lam, ref) in enumerate(zip(frequencies[plant], reference)):
            checks.append(Check(plant, f"lambda_{k + 1} relative error", lam / ref - 1, tol["lambda"]))
        for damping in sorted({d for (_, _, d) in results}):
            for scheme in DESIGNED_SCHEMES:
                mine, ref = results.get((plant, scheme, damping)), results.get((REFERENCE, scheme, damping))
                if mine is None or ref is None:
                    continue
                label = f"{scheme} zeta={damping:g}"
                checks.append(Check(plant, f"{label} tip-RMS ratio - 1", _rms(mine) / _rms(ref) - 1, tol["tip_rms"]))
                checks.append(Check(plant, f"{label} log2 final residual-energy ratio",
                                    float(np.log2(_tail(mine.residual_energy) / _tail(ref.residual_energy))),
                                    tol["residual_energy"]))
    return checks



def _rms(result) -> float:
    return float(np.sqrt(np.mean(result.tip**2)))



def _tail(values: np.ndarray) -> float:
    """Mean over the last 10 % of the run (the last sample alone sits on an oscillation)."""
    return float(np.mean(values[-max(1, len(values) // 10):]))
