"""Long cross-simulator runs (`make test-long`); CI runs their short forms (`validate --quick`,
the plants' 0.2 s comparisons)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.closed_loop.runner import run_closed_loop
from harness.closed_loop.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.long, pytest.mark.crosssim]


def test_full_validation_passes_every_agreement_check(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-m", "harness", "validate", "--strict", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=1800)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    payload = json.loads((tmp_path / "validation.json").read_text())
    assert payload["duration"] == 0.5 and not payload["unavailable"]


# RMS waveform difference allowed, relative to the FE tip RMS: mostly the phase drift of mode 1,
# whose frequency is 0.03 % low on Exudyn (stretched ANCF) and 0.18 % high on the N = 24 chain.
WAVEFORM_TOLERANCE = {"exudyn": 0.02, "mujoco": 0.06}


@pytest.mark.parametrize("plant", ["exudyn", "mujoco"])
def test_two_second_closed_loop_tracks_the_fe_plant(plant):
    """Scheme 1 with 2 % damping over 2 s (about 65 periods of mode 1): the tip response of each
    independent plant stays close to the FE plant's, and both decay by three orders."""
    results = {name: run_closed_loop(Scenario(plant=name, duration=2.0)) for name in ("fe", plant)}
    fe, other = results["fe"].tip, results[plant].tip
    difference = np.sqrt(np.mean((fe - other) ** 2)) / np.sqrt(np.mean(fe**2))
    print(f"{plant}: RMS tip difference against FE over 2 s = {difference:.4f}")
    assert difference < WAVEFORM_TOLERANCE[plant]
    for r in results.values():
        assert r.summary()["tip_rms_last"] < 1e-3 * r.summary()["tip_rms_first"]


def _validate(study: str, out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-m", "harness", "validate", f"studies/{study}.toml", "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=3600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return json.loads((out / "validation.json").read_text())


def test_spin_up_study_on_every_plant(tmp_path):
    """validate studies/spin_up.toml: every scheme stable on every plant, the plants agree during
    and after the ramp, and only the scheduled scheme keeps its designed margin along the path."""
    payload = _validate("spin_up", tmp_path)
    rows = payload["spin_up"]["rows"]
    assert {r["plant"] for r in rows} == {"fe", "exudyn", "mujoco"} and all(r["stable"] for r in rows)
    for r in rows:
        if r["plant"] != "fe":
            assert abs(r["during_vs_fe"]) < 0.005 and abs(r["after_vs_fe"]) < 0.02, r  # measured 0.18 %, 0.9 %
    worst = {f["scheme"]: max(f["abscissa"]) for f in payload["spin_up"]["frozen_abscissa"]}
    assert worst["scheduled"] < min(worst["rotating"], worst["nonrotating"]) < 0
    after = {(r["plant"], r["scheme"]): r["tip_rms_after"] for r in rows}
    for plant in ("fe", "exudyn", "mujoco"):
        assert after[(plant, "scheduled")] < min(after[(plant, s)] for s in ("off", "nonrotating", "rotating"))


def test_large_deflection_study_departs_from_fe_as_the_amplitude_grows(tmp_path):
    payload = _validate("large_deflection", tmp_path)
    rows = payload["amplitudes"]["rows"]
    for plant in ("exudyn", "mujoco"):
        off = sorted((r for r in rows if r["plant"] == plant and r["scheme"] == "off"), key=lambda r: r["amplitude"])
        assert [round(r["amplitude"], 6) for r in off] == [0.01, 0.05, 0.1, 0.2]
        rms = [abs(r["tip_rms_vs_fe"]) for r in off[1:]]  # at 1 % the discretisation's own offset dominates
        assert rms[0] < rms[1] < rms[2] and rms[2] > 3 * rms[1]  # ~ amplitude^2: measured 0.04, 0.18, 0.72 % (exudyn)
        assert 0.02 < off[-1]["start_force_vs_fe"] < 0.08
    stable = [r["stable"] for r in rows]
    assert all(stable)
    thresholds = {(t["plant"], t["scheme"], t["metric"]): t for t in payload["amplitudes"]["thresholds"]}
    assert thresholds[("exudyn", "off", "start_force_vs_fe")]["passes_0.01"].startswith("0.1")  # measured 0.103


def test_long_beam_spin_up_fe_and_exudyn_agree_on_the_tip_lag(tmp_path):
    """The classic 10 m beam, cycloidal spin-up to 6 rad/s in 15 s, no control: the linear FE plant
    (centrifugal stiffening included) and the geometrically exact ANCF beam agree on the
    rotating-frame tip deflection during the ramp (measured 0.94 % RMS, peak lag 2.10 m against
    2.07 m) and after it (residual vibration, measured 7 % RMS of its 25 mm RMS)."""
    from harness.study.schema import load_study

    study = load_study(ROOT / "studies" / "long_beam_spin_up.toml")
    fe, ex = (run_closed_loop(study.scenario(plant=p, scheme="off")) for p in ("fe", "exudyn"))
    assert fe.summary()["stable"] and ex.summary()["stable"]
    ramp = fe.time <= 15.0

    def rms(a):
        return float(np.sqrt(np.mean(a**2)))

    print(f"during: {rms(fe.tip[ramp] - ex.tip[ramp]) / rms(fe.tip[ramp]):.4f}, "
          f"after: {rms(fe.tip[~ramp] - ex.tip[~ramp]) / rms(fe.tip[~ramp]):.4f}")
    assert rms(fe.tip[ramp] - ex.tip[ramp]) < 0.02 * rms(fe.tip[ramp])
    assert abs(fe.tip.min() / ex.tip.min() - 1) < 0.02
    assert rms(fe.tip[~ramp] - ex.tip[~ramp]) < 0.15 * rms(fe.tip[~ramp])
