"""Golden values of `validate --quick`: the regression suite's reference, and its regeneration.

`python -m harness golden` (or `make golden`) reruns `validate --quick` and rewrites
tests/golden/validate_quick.json after an intended change; review its diff before committing."""

from __future__ import annotations

from pathlib import Path

GOLDEN = Path(__file__).resolve().parents[2] / "tests" / "golden" / "validate_quick.json"
RUN_KEYS = ("tip_rms_first", "tip_rms_last", "peak_force", "controlled_energy_last", "residual_energy_last", "stable",
            "spectral_abscissa", "physics_abscissa")
# Relative tolerance per plant, justified by its determinism: the linear plants are exact
# matrix products (round-off); Exudyn and MuJoCo are bitwise repeatable on one machine, and a
# different CPU or library build moves Newton iterates and summation order (stated bound).
RELATIVE = {"fe": 1e-9, "modal": 1e-9, "exudyn": 1e-6, "mujoco": 1e-6}
CROSS_PLATFORM_RELATIVE = {"fe": 1e-7, "modal": 1e-7, "exudyn": 1e-3, "mujoco": 1e-3}
# Absolute floors: values below these are round-off (e.g. residual energy with no control).
# The abscissae are log|z| / T of eigenvalues: round-off ~1e-15 in |z| is ~2e-11 1/s at 20 kHz.
ABSOLUTE = {"tip_rms_first": 1e-13, "tip_rms_last": 1e-13, "peak_force": 1e-9, "controlled_energy_last": 1e-20,
            "residual_energy_last": 1e-22, "lambda": 1e-12, "spectral_abscissa": 1e-8, "physics_abscissa": 1e-8}


def golden_values(payload: dict) -> dict:
    runs = {f"{r['plant']}/{r['scheme']}/zeta{r['damping']:g}": {k: r[k] for k in RUN_KEYS} for r in payload["runs"]}
    return {
        "about": "key scalars of `python -m harness validate --quick`; regenerate with `python -m harness golden`",
        "relative_tolerance": RELATIVE,
        "cross_platform_relative_tolerance": CROSS_PLATFORM_RELATIVE,
        "absolute_tolerance": ABSOLUTE,
        "lambda": payload["frequencies"],
        "runs": runs,
    }


def compare(golden: dict, payload: dict, *, cross_platform: bool = False) -> list[str]:
    """Readable differences between golden values and a new validate --quick payload."""
    now = golden_values(payload)
    relative = golden["cross_platform_relative_tolerance" if cross_platform else "relative_tolerance"]
    absolute = golden["absolute_tolerance"]
    moved = []

    def check(label: str, plant: str, key: str, old, new) -> None:
        if isinstance(old, bool) or isinstance(new, bool):
            if old != new:
                moved.append(f"{label} {key}: golden {old}, now {new}")
            return
        limit = relative[plant] * abs(old) + absolute[key]
        if not abs(new - old) <= limit:
            moved.append(f"{label} {key}: golden {old:.9e}, now {new:.9e} (moved {new - old:+.2e}, allowed {limit:.1e})")

    for plant, lams in golden["lambda"].items():
        if plant not in now["lambda"]:
            moved.append(f"{plant}: no frequencies now (plant unavailable?)")
            continue
        for k, (old, new) in enumerate(zip(lams, now["lambda"][plant])):
            check(f"{plant} lambda_{k + 1}", plant, "lambda", old, new)
    for label, values in golden["runs"].items():
        if label not in now["runs"]:
            moved.append(f"{label}: not run now")
            continue
        for key, old in values.items():
            check(label, label.split("/")[0], key, old, now["runs"][label][key])
    return moved
