"""The harness: plant protocol conformance, closed-loop runs, recordings, commands, bad input."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.output.recording import read_scalars, write_recording
from harness.closed_loop.runner import run_closed_loop
from harness.closed_loop.scenario import Scenario
from plants.protocol import DEFAULT_CONTROL_PERIOD, NodalField, Plant, PlantDiverged, PlantSpec, TipLoad
from plants.registry import PLANTS, make_plant

ROOT = Path(__file__).resolve().parents[1]


def harness_cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "harness", *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=600)


@pytest.mark.parametrize("name", list(PLANTS))
def test_plant_protocol_conformance(name):
    spec = PlantSpec(damping_ratio=0.02)
    plant = make_plant(name, spec)
    assert isinstance(plant, Plant)
    assert plant.name == name
    steps = spec.control_period / plant.physics_step
    assert abs(steps - round(steps)) < 1e-9 and round(steps) >= 1
    y, info = plant.reset(TipLoad())
    assert y.shape == (1,) and info["time"] == 0.0
    assert 1e-4 < y[0] < 1e-2  # a 10 N tip load deflects the default beam by ~1 mm
    field = plant.nodal_field()
    assert isinstance(field, NodalField)
    for values in (field.w, field.slope, field.w_rate, field.slope_rate):
        assert values.shape == (13,)
    assert field.w[-1] == pytest.approx(y[0], rel=1e-3)
    assert abs(field.w[0]) < 1e-9 and abs(field.slope[0]) < 1e-6  # clamped
    for k in range(1, 4):
        y, info = plant.step(np.array([1.0]))
        assert info["time"] == pytest.approx(k * spec.control_period, rel=1e-12)
    plant.close()


@pytest.mark.parametrize("scheme", ["rotating", "nonrotating", "published"])
def test_designed_schemes_stable_with_damping_on_fe_plant(scheme):
    result = run_closed_loop(Scenario(scheme=scheme, damping=0.02, duration=0.05))
    assert result.spectral_abscissa < -1.0
    summary = result.summary()
    assert summary["stable"] and not summary["diverged"]


def test_control_reduces_tip_response():
    off = run_closed_loop(Scenario(scheme="off", duration=0.3)).summary()
    on = run_closed_loop(Scenario(scheme="rotating", duration=0.3)).summary()
    assert on["tip_rms_last"] < 0.9 * off["tip_rms_last"]
    assert on["peak_force"] > 0 and off["peak_force"] == 0


def test_projection_recovers_modal_plant_state():
    """Projecting the modal plant's own nodal field returns its modal state."""
    result = run_closed_loop(Scenario(plant="modal", duration=0.01))
    plant = make_plant("modal", Scenario(plant="modal").plant_spec())
    plant.reset(TipLoad())
    disp = result.modal_state[0, 6:]
    np.testing.assert_allclose(disp, plant.state[6:], rtol=1e-6, atol=1e-9 * np.abs(disp).max())


def test_recording_round_trip(tmp_path):
    results = [run_closed_loop(Scenario(scheme=s, duration=0.01)) for s in ("rotating", "off")]
    path = write_recording(tmp_path / "run.rrd", results)
    for r in results:
        for kind, values in (("tip", r.tip), ("force", r.force[:, 0]), ("energy/residual", r.residual_energy)):
            steps, logged = read_scalars(path, f"/{kind}/fe/{r.scenario.scheme}")
            np.testing.assert_array_equal(steps, np.arange(len(r.time)))
            np.testing.assert_array_equal(logged[:, 0], values)
        _, error = read_scalars(path, "/observer_error/fe/" + r.scenario.scheme)
        np.testing.assert_array_equal(error, r.observer_error)
    rerun = Path(sys.executable).with_name("rerun")
    verify = subprocess.run([str(rerun), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    assert "verified without error" in verify.stdout + verify.stderr


def test_divergence_keeps_what_ran(tmp_path):
    scenario = Scenario(duration=0.01)
    plant = make_plant("fe", scenario.plant_spec())
    real_step = plant.step

    def failing_step(force):
        if plant.steps_taken == 50:
            raise PlantDiverged("fe", plant.time, "test")
        return real_step(force)

    plant.step = failing_step
    result = run_closed_loop(scenario, plant=plant)
    assert result.diverged is not None and result.steps == 50  # every completed step is kept
    summary = result.summary()
    assert summary["diverged"] and not summary["stable"] and summary["diverged_at"] == pytest.approx(50 * DEFAULT_CONTROL_PERIOD)
    write_recording(tmp_path / "partial.rrd", [result])
    assert read_scalars(tmp_path / "partial.rrd", "/tip/fe/rotating")[1].shape == (51, 1)


def test_interrupted_run_keeps_what_ran():
    scenario = Scenario(duration=0.01)
    plant = make_plant("fe", scenario.plant_spec())
    real_step = plant.step

    def interrupting_step(force):
        if plant.steps_taken == 20:
            raise KeyboardInterrupt
        return real_step(force)

    plant.step = interrupting_step
    result = run_closed_loop(scenario, plant=plant)
    assert result.interrupted and result.steps == 20 and not result.summary()["stable"]


def test_run_command_json(tmp_path):
    out = harness_cli("run", "--plant", "fe", "--scheme", "rotating", "--duration", "0.02", "--out", str(tmp_path), "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    for key in ("plant", "scheme", "damping", "damping_model", "stable", "linear", "spectral_abscissa", "physics_abscissa",
                "integrator_decides", "growth_rate", "growth_resolution", "verdicts_disagree", "diverged", "tip_rms_first",
                "tip_rms_last", "peak_force", "residual_energy_last", "controlled_energy_last", "sim_s", "wall_s", "rrd"):
        assert key in summary
    assert Path(summary["rrd"]).exists()
    assert summary["sim_s"] == pytest.approx(0.02)


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "--plant", "ansys"], "plant must be one of"),
        (["run", "--scheme", "magic"], "scheme must be one of"),
        (["run", "--duration", "-1"], "duration must be > 0"),
        (["run", "--damping", "-0.1"], "damping must be in [0, 1)"),
        (["run", "--damping-model", "rayleigh"], "damping model must be one of modal, kelvin-voigt, mass"),
        (["run", "--plant", "modal", "--damping-model", "kelvin-voigt", "--duration", "0.001"], "bending modes of the FE model oscillate"),
        (["modes", "--damping-model", "viscous"], "damping model must be one of"),
        (["modes", "--damping", "1.5"], "damping ratio must be in [0, 1)"),
        (["validate", "--damping-model", "none"], "damping model must be one of"),
        (["run", "--initial", "mode:9"], "initial condition must be"),
        (["run", "--plant", "mujoco", "--physics-step", "3e-5"], "not an integer multiple"),
        (["run", "--plant", "exudyn", "--physics-step", "3e-5"], "not an integer multiple"),
        (["run", "--plant", "fe", "--physics-step", "1e-5"], "exudyn and mujoco plants only"),
        (["run", "--out", "/proc/forbidden"], "output folder"),
        (["validate", "--plants", "fe", "abaqus"], "--plants takes"),
        (["modes", "--elements", "0"], "--elements"),
    ],
)
def test_bad_input_is_one_line_exit_2(args, message, tmp_path):
    out = harness_cli(*args, cwd=tmp_path)
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], out.stderr
    assert "Traceback" not in out.stderr


@pytest.mark.crosssim
def test_independent_plants_give_their_own_linear_verdict(tmp_path):
    """`run --plant P --scheme rotating --damping 0 --json`: finite abscissae from each plant's own
    linearisation, with FE's verdict (unstable: mode 6 grows), as integrated and as physics."""
    verdicts = {}
    for name in ("fe", "mujoco", "exudyn"):
        out = harness_cli("run", "--plant", name, "--scheme", "rotating", "--damping", "0", "--duration", "0.005",
                          "--out", str(tmp_path), "--json")
        assert out.returncode == 0, out.stderr
        verdicts[name] = json.loads(out.stdout)
    fe = verdicts.pop("fe")
    for mine in verdicts.values():
        assert np.isfinite(mine["spectral_abscissa"]) and np.isfinite(mine["physics_abscissa"])
        assert mine["stable"] == fe["stable"] is False and not mine["integrator_decides"]
        assert mine["spectral_abscissa"] == pytest.approx(fe["spectral_abscissa"], rel=0.25)


def test_every_command_has_help():
    top = harness_cli("--help")
    assert top.returncode == 0
    for command in ("modes", "gains", "paper", "run", "validate", "sweep", "golden"):
        assert command in top.stdout
        assert harness_cli(command, "--help").returncode == 0
