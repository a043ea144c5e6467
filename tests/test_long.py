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
