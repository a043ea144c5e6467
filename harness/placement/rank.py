"""The placement criterion, the ranking and what the best layout gains over the reference.

Default criterion: the largest smallest-added-damping (the least damping ratio the regulator adds
to any controlled mode) among the admissible layouts: designed (every controlled mode
controllable and observable), PBH margin at or above the threshold, and a sampled closed loop on
the plant whose spectral abscissa at the study's damping is negative beyond round-off
(< -STABILITY_MARGIN). The added damping is the regulator's (full-state feedback): it depends on
the actuators only, so every sensor of one actuator set ties on it exactly; ties go to the more
negative abscissa (the observer-based loop with spillover, where the sensor shows), then to the
layout listed first (candidate order), so the ranking is a pure function of the evaluated figures.
"""

from __future__ import annotations

import math

from controllers.analysis import STABILITY_MARGIN

CRITERION = ("largest smallest-added-damping (the least damping ratio the LQR adds to a controlled mode) among layouts "
             "whose sampled closed-loop abscissa on the plant at the study's damping is negative and whose PBH margin "
             "is at or above the threshold; ties (the added damping depends on the actuators only) to the more negative "
             "abscissa")


def exclusion(row: dict, min_pbh: float) -> str | None:
    """Why a layout is not admissible (None: it is)."""
    if row["status"] != "designed":
        return row["status"]
    if row["pbh_margin"] < min_pbh:
        return f"PBH margin {row['pbh_margin']:.3g} below the threshold {min_pbh:g}"
    if not row["abscissa"] < -STABILITY_MARGIN:
        return f"unstable: abscissa {row['abscissa']:+.3g} 1/s at the study's damping"
    return None


def rank(rows: list[dict], min_pbh: float) -> list[dict]:
    """The rows with "rank" (1 = best; None where excluded) and "excluded" (the reason), sorted:
    admissible by the criterion, then the excluded in their given order."""
    marked = [row | {"excluded": exclusion(row, min_pbh), "rank": None} for row in rows]
    admissible = sorted((i for i, row in enumerate(marked) if row["excluded"] is None),
                        key=lambda i: (_key(marked[i]), i))
    for place, i in enumerate(admissible, 1):
        marked[i]["rank"] = place
    return [marked[i] for i in admissible] + [row for row in marked if row["excluded"] is not None]


def _key(row: dict) -> tuple[float, float]:
    return -row["min_added_damping"], row["abscissa"]


def rank_of(ranked: list[dict], row: dict, min_pbh: float) -> int | None:
    """Where ``row`` (evaluated apart, not among ``ranked``) would rank; None if excluded."""
    if exclusion(row, min_pbh) is not None:
        return None
    return 1 + sum(1 for r in ranked if r["rank"] is not None and _key(r) < _key(row))


def gains(best: dict, reference: dict) -> dict:
    """best minus reference, per figure (NaN where either has none): the smallest added damping,
    the abscissae (negative: more stable) and the margins."""
    def diff(a: float, b: float) -> float:
        return a - b if math.isfinite(a) and math.isfinite(b) else math.nan

    out = {key: diff(best[key], reference[key]) for key in ("min_added_damping", "abscissa", "abscissa_undamped", "pbh_margin")}
    for key in (k for k in best["margins"] if k in reference["margins"]):
        out[key] = diff(best["margins"][key], reference["margins"][key])
    return out
