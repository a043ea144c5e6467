"""`campbell`: branches against the published rotating-cantilever table (Wright et al. 1982), the
axial mode followed through its crossings, closed loops against the runner's own loop, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.campbell.compute import campbell
from harness.cli import main
from harness.model.study import Study

ROOT = Path(__file__).resolve().parents[1]
# Wright, Smith, Thresher and Wang (1982) as tabulated in Bir (2009), Table 3a (shared/notes/references.md):
# flapwise, hub radius 0, lambda_1..3 at eta = 0..12. Rows with 3 decimals carry up to 1.04e-4 of rounding.
WRIGHT = np.array([
    [3.5160, 22.0345, 61.6972], [3.6816, 22.1810, 61.8418], [4.1373, 22.6149, 62.2732], [4.797, 23.320, 62.985],
    [5.5850, 24.2734, 63.9668], [6.450, 25.446, 65.205], [7.3604, 26.8091, 66.6840], [8.300, 28.334, 68.386],
    [9.257, 29.995, 70.293], [10.226, 31.771, 72.387], [11.2023, 33.6404, 74.6493], [12.184, 35.589, 77.064],
    [13.1702, 37.6031, 79.6145]])
# Largest relative difference measured (24 FE elements, 12 ANCF elements, 24 MuJoCo segments; the
# same under OPENBLAS_CORETYPE=Haswell, 1 thread): fe 7.0e-5 (the table's own rounding), exudyn
# 1.25e-4 (mode 3 at rest: 12 elements), mujoco 4.4e-3 (the chain's 1/N^2 error, mode 3 at eta 12).
# The limits hold them with a margin of 1.4, 4 and 2.3.
LIMITS = {"fe": 1e-4, "exudyn": 5e-4, "mujoco": 1e-2}


def _env() -> dict:
    return os.environ | {"PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}


@pytest.fixture(scope="module")
def flapwise(tmp_path_factory) -> dict:
    """The command as users run it: three plants, flapwise, eta 0..12 (the default rates)."""
    out = tmp_path_factory.mktemp("campbell")
    done = subprocess.run([sys.executable, "-m", "harness", "campbell", "--plant", "fe", "exudyn", "mujoco", "--plane",
                           "flapwise", "--scheme", "rotating", "--out", str(out), "--json"],
                          capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    return {"json": json.loads(done.stdout), "out": out}


@pytest.mark.parametrize("plant", LIMITS)
def test_flapwise_branches_reproduce_wright(flapwise, plant):
    result = flapwise["json"]["plants"][plant]
    assert result["eta"] == list(range(13)) and result["plane"] == "flapwise"
    bending = [b for b in result["branches"] if b["kind"] == "bending"]
    lam = np.array([b["lambda"] for b in bending[:3]]).T
    error = np.abs(lam / WRIGHT - 1)
    assert error.max() < LIMITS[plant], (plant, error.max(), np.unravel_index(error.argmax(), error.shape))
    assert [b["kind"] for b in result["branches"][:3]] == ["bending"] * 3  # in order of frequency at eta 0


def test_interface_and_outputs(flapwise):
    payload, out = flapwise["json"], flapwise["out"]
    assert payload["plant"] == "fe" and payload["eta"] == payload["plants"]["fe"]["eta"]
    closed = payload["closed_loop"]["rotating"]["branches"]
    assert len(closed) == len(payload["branches"])
    assert all(len(b["lambda"]) == len(b["zeta"]) == 13 for b in closed)
    assert [b["role"] for b in closed[:5]] == ["controlled"] * 4 + ["residual"]
    for b_open, b_closed in zip(payload["branches"][:4], closed[:4]):  # scheme 1 damps each controlled mode more
        assert np.all(np.array(b_closed["zeta"]) > np.array(b_open["zeta"]))
    for name in ("campbell.json", "campbell.md", "campbell.png", "campbell_rotating.png", "campbell.rrd"):
        assert (out / name).stat().st_size > 0
    assert not list(out.glob(".*tmp*"))  # written atomically
    from harness.output.recording import read_scalars

    eta, lam = read_scalars(out / "campbell.rrd", "/rotating/lambda/mujoco/branch1_bending", "eta")  # read back as the viewer does
    closed_mujoco = payload["plants"]["mujoco"]["closed_loop"]["rotating"]["branches"][0]["lambda"]
    assert np.allclose(eta / 1e9, range(13)) and np.array_equal(lam[:, 0], closed_mujoco)
    # the excitation lines: lambda_1 = 2 eta near eta 2.1 (flapwise mode 1 never meets 1P: lambda_1 > eta)
    twice = [c for c in payload["excitation"]["crossings"] if c["branch"] == 0 and c["order"] == 2]
    assert len(twice) == 1 and 2.0 < twice[0]["eta"] < 2.2
    assert not [c for c in payload["excitation"]["crossings"] if c["branch"] == 0 and c["order"] == 1]


COARSE = [float(e) for e in range(0, 41, 2)]
FINE = [round(14 + 0.1 * i, 2) for i in range(31)]  # through the veering near eta 15 at a tenth of its step


@pytest.mark.parametrize("plant, etas", [("fe", COARSE), ("fe", FINE), ("exudyn", COARSE)], ids=["fe-coarse", "fe-fine", "exudyn-coarse"])
def test_axial_mode_followed_through_bending_modes(plant, etas):
    """In the plane of rotation the first axial mode (lambda 147 at rest) meets bending mode 4 near
    eta 15 (Coriolis-coupled: a veering with a 0.6 % gap, where the shapes exchange) and bending
    mode 3 near eta 38; the branch that is axial at the first rate is the most axial mode at every
    rate, whatever the step, and the bending branches keep their order among themselves."""
    result = campbell(Study(), plant, etas)
    kinds = [b["kind"] for b in result["branches"]]
    axial = kinds.index("axial")
    share = np.array([b["axial_share"] for b in result["branches"]])
    assert np.all(np.argmax(share, axis=0) == axial)
    lam = np.array([b["lambda"] for b in result["branches"]])
    bending = lam[[k for k, kind in enumerate(kinds) if kind == "bending"]]
    assert np.all(np.diff(bending, axis=0) > 0)  # bending modes do not cross each other
    met = {tuple(c["branches"]): c["eta"] for c in result["crossings"]}
    assert 14.5 < met[(3, axial)] < 15.5
    if etas[-1] >= 40:
        assert 37 < met[(2, axial)] < 39.5


def test_closed_loop_matches_the_runner_loop():
    """At the paper's spin the scheme-1 loop assembled here has the runner's abscissa (the same loop
    reached by the other path), and scheme off is the open loop."""
    from controllers.scheduling import controller_for
    from harness.closed_loop.runner import design_for, loop_abscissae
    from harness.model.scenario import Scenario
    from plants.registry import make_plant

    result = campbell(Study(), "fe", [0.0, 3.0], schemes=("rotating", "off"))
    scenario = Scenario(eta=3.0)
    plant = make_plant("fe", scenario.plant_spec())
    physics = loop_abscissae(scenario, plant.linearise(), controller_for(design_for(scenario), scenario.control_period))[1]
    assert result["closed_loop"]["rotating"]["abscissa"][1] == pytest.approx(physics, rel=1e-9, abs=1e-9)
    off = result["closed_loop"]["off"]["branches"]
    assert [b["lambda"] for b in off] == [b["lambda"] for b in result["branches"]]


@pytest.mark.parametrize("argv, says", [
    (["--eta", "3", "1"], "increase strictly"),
    (["--eta", "-1"], ">= 0"),
    (["--scheme", "bogus"], "--scheme takes"),
    (["--plane", "sideways"], "--plane must be"),
    (["--count", "0"], "--count must be"),
    (["--count", "201"], "--count must be at most 48"),
    (["--plant", "fe", "fe"], "more than once"),
    (["--elements", "1"], "--elements must be"),
])
def test_bad_input_is_one_line(argv, says, capsys):
    assert main(["campbell", *argv]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1
