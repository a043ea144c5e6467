"""Real rotating members (issue 27): a tip body and spanwise sections, against references the
project did not write: Bir (2010) Table 5 (Wright et al. 1982's rotating blade with a tip mass
equal to its own mass), an independent Chebyshev solution of the rotating beam ODE
(tests/beam_reference.py), and the uniform beam itself given as a section table."""

from __future__ import annotations

import beam_reference
import numpy as np
import pytest

from plants.beam import Beam, InputError, Sections
from plants.fe_model import assemble, natural_frequencies

# Bir (2010), "Verification of BModes: Rotary Beam and Tower Modal Analysis Code", NREL/CP-500-47953,
# Table 5 (Wright et al. 1982's closed-form values, flapwise): uniform blade L = 31.623 m,
# m = 100 kg/m, EI_flap = 1e8 N m^2 (so sqrt(EI/(m L^4)) = 1.0 1/s: Omega in rad/s is eta), tip mass
# 3162.3 kg = the blade's mass; Omega [rad/s], flap modes 1 and 2 [rad/s]. Transcribed as in
# pyBModes' tests/fem/test_rotating_blade_with_tip_mass.py; the independent reference below
# reproduces every entry within 0.034 %.
BIR_TABLE_5 = (
    (0.0, 1.557, 16.25), (1.0, 1.902, 16.76), (2.0, 2.670, 18.19), (3.0, 3.582, 20.35), (4.0, 4.543, 23.03),
    (5.0, 5.522, 26.04), (6.0, 6.509, 29.29), (7.0, 7.501, 32.70), (8.0, 8.495, 36.21), (9.0, 9.490, 39.80),
    (10.0, 10.49, 43.45), (11.0, 11.48, 47.14), (12.0, 12.48, 50.86),
)
BIR_BLADE = Beam(length=31.623, mass_per_length=100.0, bending_stiffness=1e8, axial_stiffness=1e10, plane="flapwise",
                 tip_mass=3162.3)


def _constant(value: float):
    return lambda x: np.full_like(x, value)


def _reference(beam: Beam, spin: float, count: int = 2, **kw) -> np.ndarray:
    return beam_reference.frequencies(beam.length, _constant(beam.rho_A), _constant(beam.EI), spin=spin, plane=beam.plane,
                                      tip_mass=beam.tip_mass, tip_offset=beam.tip_offset, tip_inertia=beam.tip_inertia,
                                      count=count, **kw)


def test_reference_reproduces_published_tables():
    """The independent reference against what it must reproduce: the clamped-free roots, Wright's
    bare rotating blade (references.md) and, to its last printed digit, Bir's Table 5."""
    one = _constant(1.0)
    assert beam_reference.frequencies(1.0, one, one, count=3) == pytest.approx([3.5160152, 22.0344916, 61.6972144], rel=1e-7)
    assert beam_reference.frequencies(1.0, one, one, spin=12.0, count=3) == pytest.approx([13.1702, 37.6031, 79.6145], abs=1e-4)
    for spin, f1, f2 in BIR_TABLE_5:
        # the table prints 4 digits: within 0.54 of a last-digit unit (0.034 % at most, 10.49 for
        # 10.4864) but at Omega = 4, mode 2: 23.03 for 23.0227 (0.73 unit; the FE model gives 23.0226)
        assert _reference(BIR_BLADE, spin) == pytest.approx([f1, f2], rel=4e-4), spin


@pytest.mark.parametrize("spin, f1, f2", BIR_TABLE_5)
def test_bir_tip_mass_fe(spin, f1, f2):
    """Done-when: the FE model (24 elements, axial DOFs) within 0.1 % of Bir's Table 5, modes 1-2,
    and within 2e-5 of the independent reference (the table rounds to 3-4 digits: up to 3.5e-4)."""
    lam, _ = natural_frequencies(BIR_BLADE, spin, elements=24, count=2)
    fe = lam * BIR_BLADE.frequency_scale
    assert fe == pytest.approx([f1, f2], rel=1e-3)
    assert fe == pytest.approx(_reference(BIR_BLADE, spin), rel=2e-5)


@pytest.mark.parametrize("plane", ["flapwise", "inplane"])
@pytest.mark.parametrize("eta", [0.0, 3.0, 8.0])
def test_tip_body_offset_and_inertia(plane, eta):
    """A tip body with an offset centre and rotary inertia (FE without axial DOFs, 48 elements) against
    the independent reference: every term of the body (its mass, the offset's moment and the
    centrifugal pull that aligns it, the rotary inertia and, flapwise, its spin stiffness) enters
    the boundary conditions there; measured agreement 5e-6 (modes 1-3)."""
    beam = Beam(plane=plane, tip_mass=0.5, tip_offset=0.05, tip_inertia=2e-3)
    scale = beam.frequency_scale
    lam, _ = natural_frequencies(beam, eta * scale, elements=48, count=3, axial=False)
    assert lam * scale == pytest.approx(_reference(beam, eta * scale, count=3), rel=2e-5)


def test_uniform_sections_equal_uniform_beam():
    """The paper's beam given as a two- and a four-station section table: the same matrices to round-off."""
    beam = Beam()
    for x in ((0.0, 1.0), (0.0, 0.1, 0.55, 1.0)):
        n = len(x)
        table = Beam(sections=Sections(x, (beam.rho_A,) * n, (beam.EI,) * n, (beam.EA,) * n))
        assert table.frequency_scale == beam.frequency_scale
        for omega in (0.0, 3 * beam.frequency_scale):
            a, b = assemble(beam, omega, 12), assemble(table, omega, 12)
            for name in ("M", "K", "G", "K_elastic"):
                A, B = getattr(a, name), getattr(b, name)
                assert np.max(np.abs(A - B)) <= 1e-14 * np.max(np.abs(A)), name
        lam = natural_frequencies(beam, 3 * beam.frequency_scale, count=6)
        assert natural_frequencies(table, 3 * beam.frequency_scale, count=6)[0] == pytest.approx(lam[0], rel=1e-9)


@pytest.mark.parametrize("eta", [0.0, 3.0])
def test_tapered_cantilever(eta):
    """Flapwise, depth (chord) tapering linearly to 50 % (rho A and EI_flap both to half), 24 elements
    against the independent reference: modes 1-3 within 1e-5 (measured 1e-7, 9e-7, 7.6e-6)."""
    beam = Beam(plane="flapwise")
    half = Sections((0.0, 1.0), (beam.rho_A, beam.rho_A / 2), (beam.EI, beam.EI / 2), (beam.EA, beam.EA / 2))
    tapered = Beam(plane="flapwise", sections=half)
    scale = tapered.frequency_scale
    lam, _ = natural_frequencies(tapered, eta * scale, elements=24, count=3)
    taper = lambda v: (lambda x: v * (1 - x / 2))  # noqa: E731
    ref = beam_reference.frequencies(1.0, taper(beam.rho_A), taper(beam.EI), spin=eta * scale, count=3) / scale
    assert lam == pytest.approx(ref, rel=1e-5)
    assert lam[0] > 3.516015 * (1 if eta == 0 else 1.2)  # lighter towards the tip: stiffer than uniform


@pytest.mark.parametrize("kwargs, message", [
    ({"tip_mass": -1.0}, "tip_mass must be a finite number >= 0"),
    ({"tip_offset": float("nan")}, "tip_offset must be a finite number >= 0"),
    ({"sections": Sections((0.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0))}, None),
])
def test_beam_inputs(kwargs, message):
    if message is None:
        Beam(**kwargs)
        return
    with pytest.raises(InputError, match=message):
        Beam(**kwargs)


@pytest.mark.parametrize("x, message", [((0.0, 0.5), "run from 0 to 1"), ((0.0, 0.6, 0.6, 1.0), "strictly increasing"),
                                        ((0.0,), "at least two")])
def test_section_stations_refused(x, message):
    n = len(x)
    with pytest.raises(InputError, match=message):
        Sections(x, (1.0,) * n, (1.0,) * n, (1.0,) * n)


def _spec(beam: Beam, omega: float):
    from plants.beam import Layout, Spin
    from plants.protocol import PlantSpec
    return PlantSpec(beam=beam, spin=Spin(omega), layout=Layout(length=beam.length))


@pytest.mark.crosssim
def test_bir_tip_mass_every_plant(capsys):
    """Done-when: Bir's Table 5 on every plant, modes 1-2, every spin rate: FE (24 elements) and Exudyn
    (its default 12 ANCF elements, the tip mass on the tip node: the frequencies `modes --plant exudyn`
    reports) within 0.1 %, MuJoCo (its default 24 segments, the tip mass a body welded to the last
    one) within 1 % (measured: FE 0.034 %, Exudyn 0.041 % (both the table's rounding), MuJoCo +0.02 %
    to +0.38 % (mode 2 at 12 rad/s), always above: the chain's 1/N^2 stiffening, which the tip mass's
    tension raises). Prints the table (pytest -s)."""
    from plants import mujoco as mujoco_plant
    from plants.exudyn import analysis, model
    rows = []
    for spin, f1, f2 in BIR_TABLE_5:
        fe = natural_frequencies(BIR_BLADE, spin, elements=24, count=2)[0] * BIR_BLADE.frequency_scale
        values, axial = analysis._eigen(BIR_BLADE, spin, model.DEFAULT_ELEMENTS)
        exudyn = values[axial < 0.5][:2].imag
        mujoco = np.asarray(mujoco_plant.modes(_spec(BIR_BLADE, spin), 2)["lambda"]) * BIR_BLADE.frequency_scale
        rows.append((spin, (f1, f2), fe, exudyn, mujoco))
    with capsys.disabled():
        print("\nOmega [rad/s] | Bir mode 1 | FE | Exudyn | MuJoCo | Bir mode 2 | FE | Exudyn | MuJoCo   (rad/s; error %)")
        for spin, ref, *plants in rows:
            cells = [f"{ref[k]:.4g} | " + " | ".join(f"{p[k]:.4f} ({100 * (p[k] / ref[k] - 1):+.3f})" for p in plants)
                     for k in range(2)]
            print(f"{spin:4.0f} | {cells[0]} | {cells[1]}")
    for spin, ref, fe, exudyn, mujoco in rows:
        assert fe == pytest.approx(ref, rel=1e-3) and exudyn == pytest.approx(ref, rel=1e-3), spin
        assert mujoco == pytest.approx(ref, rel=1e-2), spin
    table = analysis.modes(_spec(BIR_BLADE, 12.0), 2)  # the full path once: the same frequencies
    assert np.asarray(table["lambda"]) * BIR_BLADE.frequency_scale == pytest.approx(rows[-1][3], rel=1e-12)


@pytest.mark.crosssim
@pytest.mark.parametrize("plane", ["flapwise", "inplane"])
def test_tip_body_simulators(plane):
    """The offset, inertial tip body on the simulators against the FE model at eta = 3: MuJoCo's rigid
    body (48 segments, inextensible: FE without axial DOFs) within 0.05 % (measured 0.012-0.043 %);
    Exudyn's mass point with inertia on the ANCF tip node (24 elements) within 0.01 % flapwise
    (measured 0.0014 %) and 0.3 % in-plane (measured -0.14/-0.19/-0.25 %: the body's offset and inertia ride on
    the tip slope vector, whose centrifugal stretch and Coriolis-coupled stretch rate they follow;
    with EA x 100 the gap closes to 1e-5)."""
    from plants import mujoco as mujoco_plant
    from plants.exudyn import analysis
    from plants.fe_model import natural_frequencies
    beam = Beam(plane=plane, tip_mass=0.5, tip_offset=0.05, tip_inertia=2e-3)
    scale = beam.frequency_scale
    spec = _spec(beam, 3 * scale)
    chain = mujoco_plant.build(spec, 48)
    fe_inextensible = natural_frequencies(beam, 3 * scale, elements=48, count=3, axial=False)[0]
    assert mujoco_plant.chain_modes(chain.linearisation)[0][:3] / scale == pytest.approx(fe_inextensible, rel=5e-4)
    values, axial = analysis._eigen(beam, 3 * scale, 24)
    fe = natural_frequencies(beam, 3 * scale, elements=48, count=3)[0]
    assert values[axial < 0.5][:3].imag / scale == pytest.approx(fe, rel=1e-4 if plane == "flapwise" else 3e-3)


@pytest.mark.crosssim
def test_tapered_simulators_converge():
    """The 50 % taper on the simulators, each at its stated resolution, against the FE model (48
    elements) at eta = 3, modes 1-3: Exudyn's piecewise-constant cables (element means) and MuJoCo's
    chain (division compliance and body inertia integrated) both converge as 1/N^2: measured Exudyn
    -0.11/-0.16/-0.16 % at 12 elements, -0.03/-0.04/-0.04 % at 24; MuJoCo +0.04/+0.14/+0.23 % at 24
    segments, +0.01/+0.03/+0.06 % at 48."""
    from plants import mujoco as mujoco_plant
    from plants.exudyn import analysis
    from plants.fe_model import natural_frequencies
    beam = Beam(plane="flapwise")
    tapered = Beam(plane="flapwise", sections=Sections((0.0, 1.0), (beam.rho_A, beam.rho_A / 2), (beam.EI, beam.EI / 2),
                                                       (beam.EA, beam.EA / 2)))
    scale = tapered.frequency_scale
    fe = natural_frequencies(tapered, 3 * scale, elements=48, count=3)[0]
    errors = {}
    for n in (12, 24):
        values, axial = analysis._eigen(tapered, 3 * scale, n)
        errors["exudyn", n] = values[axial < 0.5][:3].imag / scale / fe - 1
    for n in (24, 48):
        chain = mujoco_plant.build(_spec(tapered, 3 * scale), n)
        errors["mujoco", n] = mujoco_plant.chain_modes(chain.linearisation)[0][:3] / scale / fe - 1
    assert np.all(np.abs(errors["exudyn", 12]) < 2e-3) and np.all(np.abs(errors["mujoco", 24]) < 3e-3)
    for plant, coarse, fine in (("exudyn", 12, 24), ("mujoco", 24, 48)):
        ratio = errors[plant, coarse] / errors[plant, fine]
        assert np.all((ratio > 3.5) & (ratio < 4.5)), (plant, ratio)  # halving the step quarters the error


# ---- the study schema, the command line and `modes` ----------------------------------------------

def _study(tmp_path, text: str):
    from harness.model.study import load_study
    path = tmp_path / "s.toml"
    path.write_text(text)
    return load_study(path)


def test_sections_table_from_dimensions(tmp_path):
    """[beam.sections] by rectangular dimensions per station: rho A, EI_flap, EA from the beam's E and rho."""
    study = _study(tmp_path, '[beam]\nplane = "flapwise"\ntip_mass = 0.5\n[beam.sections]\nx = [0.0, 1.0]\n'
                             'depth = [0.03696, 0.01848]\n')
    beam, paper = study.beam.beam(), Beam(plane="flapwise")
    assert beam.tip_mass == 0.5 and beam.EI == paper.EI and beam.rho_A == paper.rho_A
    mass, bending, axial = beam.span(np.array([0.0, 0.5, 1.0]))
    assert mass == pytest.approx(paper.rho_A * np.array([1.0, 0.75, 0.5]), rel=1e-12)
    assert bending == pytest.approx(paper.EI * np.array([1.0, 0.75, 0.5]), rel=1e-12)
    assert axial == pytest.approx(paper.EA * np.array([1.0, 0.75, 0.5]), rel=1e-12)
    assert study.scenario().design_beam() == beam  # through the scenario's setup JSON unchanged


@pytest.mark.parametrize("text, key", [
    ("[beam.sections]\nx = [0.0, 1.0]\nmass_per_length = [1.0]\n", "one value per station"),
    ("[beam.sections]\nx = [0.0, 0.5]\n", "run from 0 to 1"),
    ("[beam.sections]\nx = [0.0, 1.5]\n", r"beam.sections.x\[1\] = 1.5"),
    ("[beam]\nmass_per_length = 1.0\n[beam.sections]\nx = [0.0, 1.0]\n", "not both"),
    ("[beam]\ntip_mass = -1.0\n", "beam.tip_mass"),
    ("[beam.sections]\nx = [0.0, 1.0]\nwidth = [1.0, 1.0]\n", "unknown key"),
])
def test_bad_sections_one_line(tmp_path, text, key):
    with pytest.raises(InputError, match=key) as error:
        _study(tmp_path, text)
    assert "\n" not in str(error.value)


def test_command_line_tip_body(tmp_path):
    """--tip-mass on a study command replaces the study's (as run), checked; bad values one line, exit 2."""
    import json
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    env = {"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin", "OPENBLAS_NUM_THREADS": "1"}

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "harness", *args], capture_output=True, text=True, cwd=root,
                              env=env, timeout=300)

    done = cli("run", "--tip-mass", "1.0", "--duration", "0.01", "--json", "--out", str(tmp_path / "run"))
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["stable"]
    bad = cli("run", "--tip-offset", "-1", "--duration", "0.01", "--out", str(tmp_path / "bad"))
    assert bad.returncode == 2 and bad.stderr.strip().endswith("--tip-offset must be a finite number >= 0, got -1.0")
    modes = cli("modes", "--plane", "flapwise", "--tip-mass", "1.000098792", "--count", "2", "--json")
    table = json.loads(modes.stdout)
    assert table["lambda"] == pytest.approx([3.5823, 20.350], rel=2e-4)  # Bir's 3.582, 20.35 at eta = 3
    # the discretisation error: the plant's mesh against twice as many elements (FE converges as h^4;
    # measured 1.1e-6, 5.7e-6 at 12 elements: from above, growing with the mode)
    assert table["discretisation_elements"] == 2 * table["elements"]
    first, second = table["discretisation_error"]
    assert 0 < first < 3e-6 and first < second < 3e-5


def _margins(plant_scenario, *design_scenarios, scheme: str = "rotating"):
    """(gain margins, abscissa) of the FE plant of plant_scenario closed by each design's controller."""
    from controllers.margins import loop_margins
    from controllers.scheduling import controller_for
    from harness.closed_loop.runner import design_for, loop_abscissae
    from plants.registry import make_plant

    lin = make_plant("fe", plant_scenario.plant_spec()).linearise()
    rows = []
    for design in design_scenarios:
        controller = controller_for(design_for(design, scheme), plant_scenario.control_period, 0)
        rows += [loop_margins(lin.Phi, lin.Gamma, lin.C, controller)[0], loop_abscissae(plant_scenario, lin, controller)[0]]
    return rows


def test_tip_body_margins_of_the_paper_controller(capsys):
    """What a tip body does to the paper's controller (scheme 1, rotating LQG, 2 % damping, FE plant
    24 elements): designed for the bare beam and run with a payload of mu times the beam's mass
    (unmodelled), and redesigned with it. The loop's upward gain margin (controllers.margins; |L| < 1
    at every frequency: no gain crossover, no phase margin) and the closed loop's spectral abscissa.
    Measured (eta = 3): bare design GM 58.3 dB, abscissa -8.61 1/s; with an unmodelled payload mu = 1
    GM 71.8 dB and -2.15 1/s (the controller still adds damping, less: mode 1 moved from its design
    frequency 207 to 106 rad/s); redesigned GM 51.9 dB, -4.51 1/s."""
    from harness.model.study import Study
    from harness.model.tables import BeamTable
    bare = Study().scenario(damping=0.02)
    rows = []
    for mu in (0.0, 0.1, 0.5, 1.0):
        tip = Study(beam=BeamTable(tip_mass=mu * Beam().rho_A * Beam().length)).scenario(damping=0.02)
        rows.append((mu, *_margins(tip, bare, tip)))
    print("\nmu  GM unmodelled [dB]  abscissa [1/s]  GM redesigned [dB]  abscissa [1/s]")
    for mu, m1, a1, m2, a2 in rows:
        print(f"{mu:4.2f} {m1.gain_margin_db:10.2f} {a1:12.3f} {m2.gain_margin_db:14.2f} {a2:12.3f}")
    bare_margin, bare_abscissa = rows[0][1].gain_margin_db, rows[0][2]
    assert bare_margin == pytest.approx(58.29, abs=0.05) and bare_abscissa == pytest.approx(-8.614, abs=0.01)
    for _mu, m1, a1, m2, a2 in rows[1:]:
        assert m1.stable and m2.stable and a1 < 0 and a2 < 0
        assert m1.gain_margin_db > bare_margin > m2.gain_margin_db > 45  # the heavier tip takes the gain less...
        assert bare_abscissa < a2 < 0 and a2 < a1  # ... and the redesign damps it better than the bare design
    assert rows[-1][1].gain_margin_db == pytest.approx(71.82, abs=0.05) and rows[-1][2] == pytest.approx(-2.154, abs=0.01)
    assert rows[-1][3].gain_margin_db == pytest.approx(51.93, abs=0.05) and rows[-1][4] == pytest.approx(-4.509, abs=0.01)


@pytest.mark.parametrize("sections", [False, True])
def test_spin_up_loads_carry_the_tip_body(sections):
    """A spin-up's Euler and centrifugal loads (fe_plant.spin_loads) are the mass matrix times the rigid
    rotation's field, the tip body included: w = r + x, w' = 1 per unit angular acceleration, u = r + x
    (the body's centre at r + L + d) per unit Omega^2 (Gauss quadrature is exact here), with a tapered beam too. Measured on the
    simulators (run studies/spin_up.toml --tip-mass 0.5 --tip-offset 0.02 --tip-inertia 1e-4 --scheme
    off --duration 0.35 --plant P): tip_rms_first (the ramp's first mode-1 period) 16.470 mm (fe),
    16.459 mm (exudyn), 16.458 mm (mujoco)."""
    from plants.fe_plant import spin_loads
    paper = Beam()
    profile = Sections((0.0, 0.4, 1.0), (paper.rho_A, 0.8 * paper.rho_A, 0.5 * paper.rho_A), (paper.EI,) * 3, (paper.EA,) * 3)
    beam = Beam(hub_radius=0.1, tip_mass=0.5, tip_offset=0.02, tip_inertia=1e-4, sections=profile if sections else None)
    fe = assemble(beam, 0.0, 12)
    centrifugal, euler = spin_loads(fe)
    x = fe.node_x[1:] + beam.hub_radius
    rigid = np.zeros(fe.size)
    rigid[fe.w_dofs], rigid[fe.slope_dofs] = x, 1.0
    # rows of the nodes beyond the first free one: they do not couple to the clamped root node
    rows = np.setdiff1d(np.arange(fe.size), [fe.u_dofs[0], fe.w_dofs[0], fe.slope_dofs[0]])
    assert euler[rows] == pytest.approx((fe.M @ rigid)[rows], rel=1e-12, abs=1e-12 * np.max(np.abs(euler)))
    stretch = np.zeros(fe.size)
    stretch[fe.u_dofs] = x
    expected = fe.M @ stretch
    expected[fe.u_dofs[-1]] += beam.tip_mass * beam.tip_offset  # the body's centre is d further out than the tip's u
    assert centrifugal[rows] == pytest.approx(expected[rows], rel=1e-12, abs=1e-12 * np.max(np.abs(centrifugal)))
