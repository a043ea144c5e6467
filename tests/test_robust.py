"""Robustness margins (harness.robust): each margin against an independent computation, the worst
case replayed, the delay through the modified hold, bad input, the simulators on a real Dask cluster."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq

from controllers.statespace import StateSpace
from controllers.margins import loop_margins
from harness.cli import main
from harness.closed_loop.delayed import abscissa_and_pole, delayed_hold, delayed_loop
from harness.closed_loop.runner import run_closed_loop
from harness.model.scenario import Scenario
from harness.robust.analysis import replay_scale_task, replay_task
from harness.robust.bench import Bench, fe_model
from harness.robust.margins import parameter_margins
from harness.robust.parameters import unit_ranges
from harness.robust.worst import worst_case
from plants.fe_model import assemble, bending_fraction, planar_modes
from plants.linear import zoh

T = 5e-5


@pytest.fixture(scope="module")
def bench():
    return Bench(Scenario(), ("rotating", "published"))


def test_actuator_gain_margin_is_the_loops_gain_margin_and_equals_the_sensor_gain_margin(bench):
    """Root-finding on the abscissa against controllers.margins' exact phase-crossover gain, both schemes."""
    actuator, sensor = parameter_margins(bench, "actuator_gain"), parameter_margins(bench, "sensor_gain")
    A, B, C = fe_model(bench.scenario)
    Phi, Gamma = zoh(A, B, T)
    for scheme in bench.schemes:
        margins, _, _ = loop_margins(Phi, Gamma, C, bench.controllers[scheme])
        k_up = 10 ** (margins.gain_margin_db / 20)
        assert actuator[scheme].upper.value == pytest.approx(k_up, rel=1e-9)
        k_down = 10 ** (margins.gain_margin_down_db / 20)  # -inf dB: no lower limit
        assert (actuator[scheme].lower.value or 0.0) == pytest.approx(k_down, abs=1e-12)
        # one actuator, one sensor: the loop gain is their product, so the two margins are one
        assert sensor[scheme].upper.value == pytest.approx(actuator[scheme].upper.value, rel=1e-10)
        assert sensor[scheme].lower.value == actuator[scheme].lower.value
        # the mode going unstable sits at the phase crossover
        assert 2 * math.pi * actuator[scheme].upper.mode["frequency_hz"] == pytest.approx(margins.phase_crossover_rad_s, rel=1e-4)


def one_mode(omega=60.0, zeta=0.01, gain=2e4):
    """A unit-mass oscillator (state [velocity; displacement]) with velocity feedback F_k = -gain y_{k-1}
    (the controller's own sample of delay): a loop with a gain crossover, so a delay margin."""
    A = np.array([[-2 * zeta * omega, -omega**2], [1.0, 0.0]])
    B, C = np.array([[1.0], [0.0]]), np.array([[1.0, 0.0]])
    controller = SimpleNamespace(linear=lambda: StateSpace(np.zeros((1, 1)), np.ones((1, 1)), -gain * np.ones((1, 1)), np.zeros((1, 1))))
    return A, B, C, controller, gain


def test_delay_margin_of_a_one_mode_loop_against_its_phase():
    """The delay at which the sampled loop goes unstable, from the abscissa's zero, against the
    analytic phase: P(s) = s / (s^2 + 2 zeta omega s + omega^2), L(s) = g P(s) e^{-s (T + T/2 + tau)}
    (the controller's sample and the hold's half sample), |L(j w_c)| = 1, tau = PM / w_c - 3T/2.
    The continuous phase is exact to O((w_c T)^2) (the hold's e^{-sT/2} is a first-order Pade of it):
    at w_c T = 0.02 the two agree to 2e-4, a bound of 5 (w_c T)^2 relative."""
    A, B, C, controller, gain = one_mode()
    period = 1e-6

    def abscissa(tau):
        return abscissa_and_pole(delayed_loop(delayed_hold(A, B, period, tau), C, controller), period)[0]

    w_c = brentq(lambda w: gain * w / abs(complex(60.0**2 - w * w, 2 * 0.01 * 60.0 * w)) - 1, 61.0, 1e6)
    phase = math.pi / 2 - math.atan2(2 * 0.01 * 60.0 * w_c, 60.0**2 - w_c**2)  # angle of P(j w_c)
    margin = math.pi + phase  # the negative feedback's -1 and P's phase: PM = pi + angle(P) (no delay)
    margin = (margin + math.pi) % (2 * math.pi) - math.pi
    expected = margin / w_c - 1.5 * period
    found = brentq(abscissa, 0.0, 2 * expected)
    assert abscissa(0.0) < 0 < abscissa(1.01 * found)
    assert found == pytest.approx(expected, rel=5 * (w_c * period) ** 2 + 1e-9)


@pytest.mark.parametrize("delay_periods", [0.0, 2.0, 2.3])
def test_a_loops_spectrum_depends_on_the_gains_product_only(delay_periods):
    """What the bench's memo rests on (one loop per gain product): with feedthrough and a delay queue,
    (actuator 2.0, sensor 0.7) and (1.4, 1.0) are one spectrum, and the bench returns one point for both."""
    A, B, C, _, _ = one_mode()
    rng = np.random.default_rng(3)
    model = StateSpace(0.5 * rng.standard_normal((3, 3)) / 3, rng.standard_normal((3, 1)), rng.standard_normal((1, 3)), np.array([[0.8]]))
    controller = SimpleNamespace(linear=lambda: model)
    hold = delayed_hold(A, B, T, delay_periods * T)
    spectra = [np.sort_complex(np.linalg.eigvals(delayed_loop(hold, C, controller, a, s))) for a, s in ((2.0, 0.7), (1.4, 1.0))]
    assert np.allclose(*spectra, rtol=0, atol=1e-13)
    bench = Bench(Scenario(), ("rotating",))
    trial = {"delay": delay_periods * T}
    assert bench.evaluate(trial | {"actuator_gain": 2.0, "sensor_gain": 0.7}) == bench.evaluate(trial | {"actuator_gain": 1.4})


def test_fractional_delay_joins_the_whole_periods_continuously():
    """The modified hold at f -> 0 and f -> T is the plain hold with d and d + 1 whole periods."""
    A, B, C, controller, _ = one_mode(gain=50.0)
    poles = {}
    for tau in (T, T * (1 - 1e-9), 2 * T, 2 * T * (1 - 1e-9) + T * 1e-9):
        z = np.linalg.eigvals(delayed_loop(delayed_hold(A, B, T, tau), C, controller))
        poles[tau] = np.sort_complex(z[np.abs(z) > 1e-6])
    assert np.allclose(poles[T], poles[T * (1 - 1e-9)], atol=1e-6)


def nodes_of(mode: int, scenario: Scenario) -> np.ndarray:
    """Zero crossings of the FE plant's bending mode ``mode`` (undamped, rotating stiffness) along the beam."""
    spec = scenario.plant_spec()
    fe = assemble(spec.beam, spec.spin.omega, 24, axial=True)
    _, shapes = planar_modes(fe)
    bending = shapes[:, bending_fraction(fe, shapes) > 0.5]
    x = np.linspace(0, spec.beam.length, 4001)[1:]
    w = np.array([fe.point_vector(xi) for xi in x]) @ bending[:, mode - 1]
    i = np.flatnonzero(np.sign(w[:-1]) != np.sign(w[1:]))
    return x[i] - w[i] * (x[i + 1] - x[i]) / (w[i + 1] - w[i])


def test_a_sensor_moved_onto_a_node_of_a_controlled_mode_is_found():
    """At little damping (1e-4) the tip sensor, moved inward, loses the loop just past the outermost
    node of a controlled mode (its measured sign flips there): the limit lies within 1 % of the
    length beyond that node, and the mode reported unstable is that mode."""
    scenario = Scenario(damping=1e-4)
    bench = Bench(scenario, ("rotating",))
    margin = parameter_margins(bench, "sensor_offset")["rotating"]
    assert margin.upper.value is None  # the tip sensor cannot move outward
    x = scenario.layout().sensor_x[0] + margin.lower.value
    mode = margin.lower.mode["mode"]
    assert mode <= 6  # a controlled mode
    node = nodes_of(mode, scenario).max()
    assert 0 < node - x < 0.01 * scenario.layout().length, (x, node, mode)


def test_the_worst_combination_replayed_is_unstable_in_time(monkeypatch):
    """The smallest destabilising box (two parameters: the damping and the actuator gain), its
    combination replayed on the FE plant as a run: the linear verdict and the simulation both unstable;
    the box's statistical statement (20 uniform points here, SAMPLE in a real search) the one-sided
    Clopper-Pearson bound of its count."""
    from scipy.stats import beta

    import harness.robust.worst as worst_module

    monkeypatch.setattr(worst_module, "SAMPLE", 20)
    scenario = Scenario(duration=0.1)
    names = ("damping", "actuator_gain")
    ranges = unit_ranges(scenario)
    bench = Bench(scenario, ("rotating",))
    axis = {n: (m.lower.value, m.upper.value) for n, m in ((n, parameter_margins(bench, n)["rotating"]) for n in names)}
    worst = worst_case(bench, "rotating", names, ranges, axis)
    from harness.robust.parameters import normalised

    axis_size = min(abs(normalised(scenario, n, v, ranges)) for n, pair in axis.items() for v in pair if v is not None)
    assert worst.size is not None and worst.size <= axis_size * (1 + 1e-12)  # the one-parameter limits bound it
    assert bench.abscissa("rotating", worst.combination) == pytest.approx(0.0, abs=1e-6)
    assert worst.abscissa > 0
    sample = worst.sample
    assert sample["points"] == 20 and sample["box_size"] == worst.size and 0 <= sample["unstable"] <= 20
    assert sample["unstable_fraction_below"] == pytest.approx(
        beta.ppf(sample["confidence"], sample["unstable"] + 1, 20 - sample["unstable"]) if sample["unstable"] < 20 else 1.0)
    replay = replay_scale_task(scenario, "rotating", names, ranges, worst)
    run = replay_task(scenario, "rotating", replay["combination"], "fe")
    assert replay["fe_linear_abscissa"] > 10 / scenario.duration  # scaled until the growth shows within the run
    assert not run["stable"] and run["spectral_abscissa"] > 0
    assert run["diverged"] or (run["growth_rate"] is not None and run["growth_rate"] > 0), run


def test_fused_run_with_a_delay_matches_the_stepped_run():
    """The exact modified hold in the fused loop against the plant stepped with its commands queued
    (a whole period, so both paths can run it; the saturation, far above the force, selects stepping)."""
    scenario = Scenario(duration=0.02, delay=T, actuator_gain=1.3)
    fused = run_closed_loop(scenario)
    stepped = run_closed_loop(replace(scenario, saturation=1e6))
    assert np.allclose(fused.tip, stepped.tip, rtol=0, atol=1e-12 * np.abs(fused.tip).max())
    assert fused.spectral_abscissa == pytest.approx(stepped.spectral_abscissa, abs=1e-9)
    half = run_closed_loop(replace(scenario, delay=T / 2))  # a fraction of a period: fe only, between the two
    assert not np.allclose(half.tip, fused.tip)


@pytest.mark.parametrize("argv, message", [
    (["robust", "--parameters", "stiffness"], "--parameters takes"),
    (["robust", "--scheme", "lqg"], "--scheme takes"),
    (["robust", "--scheme", "off"], "no loop to perturb"),
    (["robust", "--damping", "-0.1"], "--damping must be"),
    (["run", "--delay", "1"], "--delay-samples 1"),
    (["run", "--delay=-1e-5"], "delay must be in [0"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys, tmp_path):
    code = exit_code(argv + ["--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err


def exit_code(argv: list[str]) -> int:
    """main()'s status, or argparse's (it exits on an option its type refuses)."""
    try:
        return main(argv)
    except SystemExit as exit:
        return exit.code


@pytest.mark.parametrize("table, message", [
    ("ei_factor = [1.2, 0.8]", "empty or inverted range"),
    ("damping = [0.02, 0.02]", "empty or inverted range"),
    ("delay = [-1e-5, 1e-5]", "must lie within"),
    ("spin_error = [0.01, 0.05]", "must contain the nominal"),
    ("stiffness = [0.9, 1.1]", "robustness"),
])
def test_bad_robustness_ranges_are_one_line_and_exit_2(table, message, capsys, tmp_path):
    study = tmp_path / "study.toml"
    study.write_text(f"[robustness]\n{table}\n")
    code = exit_code(["robust", str(study), "--parameters", "damping", "--workers", "1", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err


@pytest.mark.crosssim
def test_simulator_margins_on_a_real_dask_cluster_are_cached_by_trial(tmp_path, capsys):
    """`robust --plant mujoco --scheduler ADDR`: MuJoCo rebuilt and linearised per trial on a real
    `dask scheduler` + `dask worker` (127.0.0.1); a rerun reads every trial from the cache (no file
    rewritten) and gives the same margins; the damping limit is MuJoCo's own, near the FE plant's."""
    pytest.importorskip("mujoco")
    from test_sweep import dask_cluster

    argv = ["robust", "--plant", "mujoco", "--scheme", "rotating", "--parameters", "damping", "sensor_gain",
            "--no-worst-case", "--out", str(tmp_path / "out"), "--json"]
    with dask_cluster(tmp_path, threads=1) as address:
        assert main(argv + ["--scheduler", address]) == 0
        first = json.loads(capsys.readouterr().out)
        trials = sorted((tmp_path / "out" / "trials").glob("*/*.npz"))
        stamps = [p.stat().st_mtime_ns for p in trials]
        assert len(trials) > 10
        assert main(argv + ["--scheduler", address]) == 0
        second = json.loads(capsys.readouterr().out)
    assert [p.stat().st_mtime_ns for p in sorted((tmp_path / "out" / "trials").glob("*/*.npz"))] == stamps
    assert second["schemes"] == first["schemes"]
    damping = first["schemes"]["rotating"]["margins"]["damping"]
    fe = Bench(Scenario(), ("rotating",))
    fe_limit = parameter_margins(fe, "damping")["rotating"].lower.value
    assert damping["upper"] is None and damping["lower"] == pytest.approx(fe_limit, rel=0.1)
    assert first["schemes"]["rotating"]["worst_case"] is None


@pytest.mark.long
def test_validate_robustness_section_has_every_plants_table(tmp_path):
    """validate --robustness's section (what `make validate` writes): FE, Exudyn and MuJoCo margin
    tables, the worst case replayed on each, the simulators' share of the margin."""
    from harness.model.study import Study
    from harness.robust.validate import robustness_section

    text, payload = robustness_section(Study(), ["fe", "exudyn", "mujoco"], tmp_path, workers=2)
    for plant in ("fe", "exudyn", "mujoco"):
        assert f"**{plant} plant, scheme rotating**" in text
        assert payload["plants"][plant]["schemes"]["rotating"]["stable_at_nominal"]
    for scheme, row in payload["plants"]["fe"]["schemes"].items():
        runs = row["worst_case"]["replay"]["runs"]
        assert set(runs) == {"fe", "exudyn", "mujoco"} and not runs["fe"]["stable"], (scheme, runs)
    assert set(payload["share"]) == {"exudyn", "mujoco"}
    # the headline numbers of docs/verification.md (measured spread across BLAS kernels ~1e-9; the worst case's search is seeded)
    fe = payload["plants"]["fe"]["schemes"]
    for scheme, gain, damping, size in (("rotating", 820.90, 2.373e-7, 1.955), ("nonrotating", 786.19, 2.323e-7, 1.955),
                                        ("published", 568.72, 6.693e-7, 1.913)):
        assert fe[scheme]["margins"]["actuator_gain"]["upper"] == pytest.approx(gain, abs=0.01)
        assert fe[scheme]["margins"]["damping"]["lower"] == pytest.approx(damping, rel=1e-3)
        assert fe[scheme]["worst_case"]["size"] == pytest.approx(size, abs=1e-3)
