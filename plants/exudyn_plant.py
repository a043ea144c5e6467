"""Exudyn plant: the beam as fully nonlinear ANCF cable elements on a spinning hub.

At constant spin the beam is integrated in the frame rotating with the hub. ANCF coordinates are
positions and slope vectors and the mass matrix M is constant, so rotating the frame adds exact
linear terms: M (q'' + 2 Omega J q' - Omega^2 q) + f_el(q) = f, J the 90-degree rotation of
every 2-vector. They enter as constant matrices of one generic object, the root is clamped by
coordinate constraints and the actuators push along the frame's fixed transverse axis: no Python
runs inside Newton's loop. During a spin-up the beam lives in the inertial frame instead; its root
is clamped to a rigid hub whose centre is fixed and whose angle follows the Spin's theta(t) at
position level (a symbolic, i.e. C++, user function), and the actuator direction turns with it.
The rotating form is also the more accurate at the default step: over a 20 ms loop (TipLoad start,
50 N sine, 2 % modal) its 25 us tip history is 1.0e-4 (rms) from the converged one (2.5 us; the
two forms converge to the same, 1.2e-5 apart), the inertial form's 1.2e-3: integrating the large
rotation costs generalized-alpha an O(h^2) error the rotating frame does not make.

The static solve of the rotating model is the centrifugally stretched equilibrium (mapped to the
inertial frame at theta = 0 with rigid-rotation velocities Omega J q for a spin-up); its complex
eigenvalues are the plant's modes.

Material damping (plants.damping), from the rotating-frame tangent model (M, K) and the cable's
material stiffness K_m (its damping matrix at unit Kelvin-Voigt factor): ``kelvin-voigt`` is the
cable's own bendingDamping = beta EI, axialDamping = beta EA; ``modal`` and ``mass`` are the law's
damping matrix D applied to the cable's strain rates (plants.damping_strain: D exactly in the
linearisation, no force for any rigid motion, so no damping of the large rotations and the
foreshortening of a large deflection). In the rotating frame the force splits exactly into its
linearisation -D q' (q' the rates relative to the frame, which carry all of the strain rate),
a constant damping matrix of the generic object, and the remainder f + D q', second order in the
deflection, evaluated once per control period from the state at its start and held as a force
vector (1e-6 of the tip history in the loop above). In the inertial frame (spin-up) the whole
force and its velocity Jacobian are Python functions evaluated at each Newton iteration. The
linearisations carry D itself.

Stepping: one SolveSteps call per control period continues the integration, state and
generalized-alpha history included; the actuator force is a named symbolic value read by a C++
load function. When the held force changes, the start-of-step acceleration is made consistent
with it (a zero-order hold jumps there): otherwise generalized-alpha carries the old force's
acceleration into the new period, an O(h) lag that raises the undamped loop's growth by 37 %.
SolveSteps refreshes the Jacobian per call; the rotating model's is a dense block (the generic
object, the modal law's D), so it is factorised densely.

Linearisation (the protocol's), about the stretched steady state in the rotating frame, on the
free ANCF co-ordinates: as physics, Exudyn's ComputeLinearizedSystem (M, D, K) of the rotating
model with the same damping; as integrated, generalized-alpha's own step on that model with the
solver's parameters (state [q; v; a]), over the substeps with the force held: at constant spin the
plant's own integration, but for the remainder and the plant's exact object Jacobian (which only
steers Newton).
"""

from __future__ import annotations

import functools
import itertools
import math
import os

os.environ.setdefault("EXUDYN_NO_USER_SETTINGS", "1")  # a user's ~/.exudyn/config.json must not change results

import exudyn as exu
import numpy as np
from scipy import linalg
from exudyn.advancedUtilities import CreateSymbolicUserFunction
from exudyn.itemInterface import (
    LoadForceVector,
    MarkerBodyPosition,
    MarkerBodyRigid,
    MarkerNodeCoordinate,
    MarkerNodePosition,
    MarkerNodeRigid,
    NodePoint2DSlope1,
    NodePointGround,
    NodeRigidBody2D,
    ObjectANCFCable2D,
    ObjectConnectorCoordinate,
    ObjectGenericODE2,
    ObjectJointGeneric,
    ObjectRigidBody2D,
)

from plants import hermite, protocol
from plants.beam import Beam, InputError, Spin, check_elements
from plants.damping import damping_matrix, proportional_factor
from plants.damping_strain import StrainRateDamping
from plants.linearisation import GeneralizedAlpha, generalized_alpha_period, mode_damping, second_order
from plants.protocol import (
    Impulse,
    InitialCondition,
    ModalDisplacement,
    NodalField,
    PlantDiverged,
    PlantSpec,
    TipDeflection,
    TipLoad,
    check_finite,
    mode_table,
    start_info,
    substeps_per_period,
    tip_force_for,
)
from plants.paper_data import PAPER_MODES
from plants.registry import PLANTS

NAME = "exudyn"
DEFAULT_ELEMENTS = 12  # ANCF cable elements
DEFAULT_PHYSICS_STEP = 25e-6  # s; mode-4 period error ~ -(omega h)^2/12 = -0.24 % at eta = 3
# generalized-alpha: 1.0 blows up with index-3 joints on the spinning hub; 0.9 damps mode 6 by
# -0.08 1/s, twenty times the undamped loop's growth; 0.99 leaves -7e-5 1/s (its linearisation).
SPECTRAL_RADIUS = 0.99
CLAMP = (0, 1, 3)  # root node coordinates fixed in the rotating frame: x, y, y' (the stretch x' stays free)
esym = exu.symbolic
exu.config.printToConsole = False  # Exudyn's solver banners; failures still raise or return False


def _settings() -> exu.SimulationSettings:
    """Quiet settings (no solution or sensor files, no console output) for every solver here."""
    s = exu.SimulationSettings()
    s.solution.file.write = False
    s.solution.sensors.active = False
    s.timeIntegration.verboseMode = 0
    s.staticSolver.verboseMode = 0
    s.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    ti = s.timeIntegration
    ti.generalizedAlpha.spectralRadius = SPECTRAL_RADIUS
    ti.adaptiveStep = False  # a failed Newton must fail the step, not shrink it towards a hang
    ti.automaticStepSize = False
    ti.newton.useModifiedNewton = True
    ti.newton.modifiedNewtonContractivity = 0.1
    ti.newton.relativeTolerance = 1e-7
    ti.newton.absoluteTolerance = 1e-6  # a spin-up starts at rest: with 1e-10 the residual ~0 never converges
    # a slow spin's centrifugal load is small against the round-off floor of its residual (~EA * 1e-15 N)
    s.staticSolver.newton.absoluteTolerance = 1e-6
    return s


def _require_constant_flapwise(spec: PlantSpec) -> None:
    refusal = PLANTS[NAME].refusal(not spec.spin.constant, spec.beam.plane)
    if refusal:
        raise InputError(refusal)


def _node_x(beam: Beam, elements: int) -> np.ndarray:
    """ANCF node positions along the beam from the root [m]."""
    return np.linspace(0.0, beam.length, elements + 1)


def _reference(beam: Beam, elements: int) -> np.ndarray:
    """Reference ANCF coordinates (x, y, x', y') per node of the straight beam, rotating frame."""
    q = np.zeros((elements + 1, 4))
    q[:, 0] = beam.hub_radius + _node_x(beam, elements)
    q[:, 2] = 1.0
    return q.ravel()


def element_properties(beam: Beam, elements: int) -> np.ndarray:
    """(rho A, EI, EA) of each cable element, (elements, 3): an ANCF cable is uniform, so spanwise
    sections enter piecewise constant at the element resolution, each the element's mean (4-point
    Gauss; its exact mass where rho A is linear over it): O(h^2) in the frequencies."""
    if beam.uniform:
        return np.tile([beam.rho_A, beam.EI, beam.EA], (elements, 1))
    s, w = np.polynomial.legendre.leggauss(4)
    le = beam.length / elements
    x = (np.arange(elements)[:, None] + 0.5 * (s + 1)) * le
    return np.stack([f @ (w / 2) for f in beam.span(x)], -1)


def tip_body_mass(beam: Beam) -> np.ndarray:
    """Constant mass matrix of the tip body on the tip node's ANCF (x, y, x', y'): its centre at
    r + d r' (r' the unit slope vector: exact for the unstretched cable), inertia J on the slope
    vector's turning. T = 1/2 m |r_t + d r'_t|^2 + 1/2 J |r'_t|^2 in the inertial frame."""
    m, d, J = beam.tip_mass, beam.tip_offset, beam.tip_inertia
    return np.kron(np.array([[m, m * d], [m * d, m * d * d + J]]), np.eye(2))


def _add_beam(mbs: exu.MainSystem, beam: Beam, elements: int, beta: float) -> tuple[list, list]:
    """Nodes and elements of the straight beam along x; Kelvin-Voigt damping beta*EI, beta*EA;
    the tip body as a constant mass on the tip node."""
    check_elements(elements)  # before Exudyn allocates (it crashes on what it cannot hold)
    q0 = _reference(beam, elements).reshape(-1, 4)
    nodes = [mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=list(r))) for r in q0]
    le = beam.length / elements
    cables = [
        mbs.AddObject(
            ObjectANCFCable2D(
                nodeNumbers=[a, b],
                length=le,
                massPerLength=rho_A,
                bendingStiffness=EI,
                axialStiffness=EA,
                bendingDamping=beta * EI,
                axialDamping=beta * EA,
            )
        )
        for (a, b), (rho_A, EI, EA) in zip(itertools.pairwise(nodes), element_properties(beam, elements).tolist())
    ]
    if beam.has_tip_body:
        zero = np.zeros((4, 4))
        mbs.AddObject(ObjectGenericODE2(nodeNumbers=[nodes[-1]], massMatrix=tip_body_mass(beam), stiffnessMatrix=zero,
                                        dampingMatrix=zero, forceVector=np.zeros(4)))
    return nodes, cables


@functools.lru_cache(maxsize=16)
def _mass_matrix(beam: Beam, elements: int) -> np.ndarray:
    """Exudyn's (constant) ANCF mass matrix of the free beam (read-only)."""
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    _add_beam(mbs, beam, elements, 0.0)
    mbs.Assemble()
    mass = np.array(mbs.ComputeLinearizedSystem(_settings())[0])
    mass.setflags(write=False)
    return mass


def _skew(n: int) -> np.ndarray:
    """J: rotation by +90 degrees of every (x, y) pair of an ANCF coordinate vector."""
    return np.kron(np.eye(n // 2), [[0.0, -1.0], [1.0, 0.0]])


def _no_jacobian_terms(n: int):
    """A Jacobian user function adding nothing to the generic object's constant K and D: given
    one, Exudyn adds those matrices directly; without one it differentiates the object
    numerically, 0.6 ms of each Jacobian at 12 elements (15 times this Python call)."""
    zero = np.zeros((n, n))

    def jacobian(mbs, t, itemNumber, q, q_t, fODE2, fODE2_t):
        return zero

    return jacobian


def _add_rotating_beam(mbs: exu.MainSystem, beam: Beam, omega: float, elements: int, beta: float,
                       damping: np.ndarray | None = None, stepping: bool = False) -> tuple[list, list, object]:
    """The beam clamped in the frame rotating at constant omega, inertial terms exact, with a
    damping matrix on the relative motion (all ANCF co-ordinates). In-plane:
    the model's plane is the plane of rotation, so -Omega^2 M q acts on every co-ordinate and
    the Coriolis term 2 Omega M J q' couples x and y. Flapwise: the model's plane holds the beam
    and the spin axis (model y = flap), so the centrifugal term acts on the x components only (it
    stretches and stiffens, and does not soften the flap co-ordinate) and there is no Coriolis
    term (the flap velocity is along the spin axis); the chordwise motion is left out.
    ``stepping``: the plant's own model, whose Newton gets the generic object's exact Jacobian
    (_no_jacobian_terms); the static, eigen and linearisation models keep Exudyn's numerical one,
    which moves their eigenvalues by 2e-9 relative (the golden values were made with it).
    Returns the nodes, the cables and the generic object of the inertial and damping terms (None
    when there are none)."""
    nodes, cables = _add_beam(mbs, beam, elements, beta)
    generic = None
    if omega > 0.0 or damping is not None:
        mass = _mass_matrix(beam, elements)
        n = mass.shape[0]
        spun = np.eye(n) if beam.plane == "inplane" else np.diag(np.tile([1.0, 0.0], n // 2))  # co-ordinates Omega acts on
        generic = mbs.AddObject(
            ObjectGenericODE2(
                nodeNumbers=nodes,
                massMatrix=np.zeros((n, n)),
                stiffnessMatrix=-(omega**2) * mass @ spun,
                forceVector=omega**2 * mass @ spun @ _reference(beam, elements),  # node coordinates are displacements
                dampingMatrix=(2.0 * omega * mass @ _skew(n) if beam.plane == "inplane" else np.zeros((n, n)))
                + (0.0 if damping is None else damping),
                jacobianUserFunction=_no_jacobian_terms(n) if stepping else 0,
            )
        )
    ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=mbs.AddNode(NodePointGround()), coordinate=0))
    for c in CLAMP:
        root = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=c))
        mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[ground, root]))
    return nodes, cables, generic


def _rotating_model(beam: Beam, omega: float, elements: int, beta: float, tip_force: float,
                    damping: np.ndarray | None = None) -> tuple[exu.SystemContainer, exu.MainSystem]:
    """Beam clamped in the frame rotating at constant omega (see _add_rotating_beam), with a
    transverse tip force; the container owns the system, so keep both."""
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    nodes = _add_rotating_beam(mbs, beam, omega, elements, beta, damping)[0]
    if tip_force:
        tip = mbs.AddMarker(MarkerNodePosition(nodeNumber=nodes[-1]))
        mbs.AddLoad(LoadForceVector(markerNumber=tip, loadVector=[0.0, tip_force, 0.0]))
    mbs.Assemble()
    return sc, mbs


def _solve_static(mbs: exu.MainSystem, settings: exu.SimulationSettings) -> None:
    try:
        converged = mbs.SolveStatic(settings, updateInitialValues=True)
    except RuntimeError as error:  # exu.SolverError: Newton failed outright
        raise PlantDiverged(NAME, 0.0, f"static solve of the steady state failed: {str(error).strip()}") from None
    if not converged:
        raise PlantDiverged(NAME, 0.0, "static solve of the steady state did not converge")


@functools.lru_cache(maxsize=32)
def _static_state(beam: Beam, omega: float, elements: int, tip_force: float) -> np.ndarray:
    """Absolute ANCF coordinates of the static equilibrium in the rotating frame (read-only)."""
    q = _reference(beam, elements)
    if omega > 0.0 or tip_force:  # unloaded and at rest the straight beam is the solution
        _sc, mbs = _rotating_model(beam, omega, elements, 0.0, tip_force)
        _solve_static(mbs, _settings())
        q = q + mbs.systemData.GetODE2Coordinates()
    q.setflags(write=False)
    return q


@functools.lru_cache(maxsize=32)
def _eigen(beam: Beam, omega: float, elements: int) -> tuple[np.ndarray, np.ndarray]:
    """Complex eigenvalues of the undamped beam (one per oscillating pair, Im > 0, ascending |s|)
    and the fraction of each mode's kinetic energy that is axial, linearised about the stretched
    state (read-only)."""
    _sc, mbs = _rotating_model(beam, omega, elements, 0.0, 0.0)
    settings = _settings()
    if omega > 0.0:
        _solve_static(mbs, settings)
    # the clamp is projected out with Exudyn's SVD nullspace (its constrainedCoordinates path
    # mis-sizes the complex problem in 1.13.6); eigenvectors come back as N^T x (1 + s)
    values, vectors = mbs.ComputeODE2Eigenvalues(settings, computeComplexEigenvalues=True, useAbsoluteValues=False)
    values, vectors = np.asarray(values), np.asarray(vectors)
    keep = values.imag > 1e-3 * np.abs(values)  # one of each pair
    order = np.argsort(np.abs(values[keep]))
    values, vectors = values[keep][order], vectors[:, keep][:, order]
    # kinetic energy in the x (axial) and y (transverse) components; M = M^ (x) I2 does not couple them
    mass = _mass_matrix(beam, elements)
    x, y = np.arange(0, mass.shape[0], 2), np.arange(1, mass.shape[0], 2)

    def energy(i: np.ndarray) -> np.ndarray:
        return np.real(np.sum(vectors[i].conj() * (mass[np.ix_(i, i)] @ vectors[i]), axis=0))

    axial = energy(x) / (energy(x) + energy(y))
    values.setflags(write=False)
    axial.setflags(write=False)
    return values, axial


def _free(elements: int) -> np.ndarray:
    """ANCF co-ordinates left free by the clamp (rotating frame)."""
    return np.setdiff1d(np.arange(4 * (elements + 1)), CLAMP)


def _linearised(mbs: exu.MainSystem, omega: float, elements: int) -> list[np.ndarray]:
    """Exudyn's (M, K, D) of a rotating-frame model about its stretched state, free co-ordinates."""
    settings = _settings()
    if omega > 0.0:
        _solve_static(mbs, settings)
    free = _free(elements)
    return [np.asarray(a)[np.ix_(free, free)] for a in mbs.ComputeLinearizedSystem(settings)]


@functools.lru_cache(maxsize=32)
def _tangent(beam: Beam, omega: float, elements: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, K, K_m) of the undamped rotating-frame model: the cable's material stiffness K_m is its
    damping matrix at unit Kelvin-Voigt factor (strain rates only; the Coriolis part removed)."""
    M, K, coriolis = _linearised(_rotating_model(beam, omega, elements, 0.0, 0.0)[1], omega, elements)
    unit = _linearised(_rotating_model(beam, omega, elements, 1.0, 0.0)[1], omega, elements)[2]
    return M, K, unit - coriolis


@functools.lru_cache(maxsize=32)
def _law(beam: Beam, omega: float, elements: int, model: str, zeta: float) -> tuple[float, np.ndarray | None]:
    """The damping law in Exudyn's terms: the cables' Kelvin-Voigt factor beta [s], or the damping
    matrix on all ANCF co-ordinates of the rotating frame (read-only), applied as generalised forces."""
    if zeta == 0.0:
        return 0.0, None
    M, K, K_m = _tangent(beam, omega, elements)
    if model == "kelvin-voigt":
        return proportional_factor(model, zeta, M, K, K_m), None
    free = _free(elements)
    D = np.zeros((4 * (elements + 1),) * 2)
    D[np.ix_(free, free)] = damping_matrix(model, zeta, M, K)
    D.setflags(write=False)
    return 0.0, D


def kelvin_voigt_beta(spec: PlantSpec, *, elements: int = DEFAULT_ELEMENTS) -> float:
    """The cables' Kelvin-Voigt factor beta [s] (0 unless the spec's law is kelvin-voigt)."""
    return _law(spec.beam, spec.spin.omega, elements, spec.damping_model, spec.damping_ratio)[0]


@functools.lru_cache(maxsize=16)
def _linear(spec: PlantSpec, elements: int, physics_step: float, substeps: int) -> tuple[protocol.Linearisation, np.ndarray]:
    """The protocol's linearisation (see the module docstring) and generalized-alpha's one-step map."""
    beam, omega = spec.beam, spec.spin.omega
    beta, D = _law(beam, omega, elements, spec.damping_model, spec.damping_ratio)
    M, K, damping = _linearised(_rotating_model(beam, omega, elements, beta, 0.0, D)[1], omega, elements)
    free = _free(elements)
    b = np.stack([_transverse_load_vector(beam, elements, x)[free] for x in spec.layout.actuator_x], -1)
    c = np.stack([_transverse_load_vector(beam, elements, x)[free] for x in spec.layout.sensor_x])
    A, B, C_physics = second_order(M, damping, K, b, c)
    alpha = GeneralizedAlpha.from_spectral_radius(SPECTRAL_RADIUS)
    Phi, Gamma, step = generalized_alpha_period(M, damping, K, b, physics_step, substeps, alpha)
    C = np.hstack([c, np.zeros((c.shape[0], 2 * c.shape[1]))])
    return protocol.Linearisation(Phi=Phi, Gamma=Gamma, C=C, A=A, B=B, C_physics=C_physics), step


def modes(spec: PlantSpec, count: int = PAPER_MODES, *, elements: int = DEFAULT_ELEMENTS, physics_step: float | None = None) -> dict:
    """In-plane modes from Exudyn's eigen solver, linearised about the stretched state at
    spec.spin.omega in the rotating frame (Coriolis and -Omega^2 M included, complex modes).
    Bending and axial modes are told apart by their shapes, not by index.

    Frequencies are undamped; "zeta" holds each bending mode's damping ratio under the spec's law
    (1.0 where a mode no longer oscillates), "zeta_integrated", "integrator_decay_rate" [1/s] and
    "integrator_frequency_error" the same mode in generalized-alpha's step at the physics step."""
    if not (isinstance(count, int) and count >= 1):
        raise InputError(f"count must be an integer >= 1, got {count!r}")
    beam = spec.beam
    values, axial = _eigen(beam, spec.spin.omega, elements)
    available = int(np.sum(axial < 0.5))
    if count > available:
        raise InputError(f"count must be an integer in 1..{available} (bending modes of {elements} ANCF elements), got {count!r}")
    omega_n = values[axial < 0.5][:count].imag
    h = DEFAULT_PHYSICS_STEP if physics_step is None else float(physics_step)
    lin, step = _linear(spec, elements, h, substeps_per_period(NAME, spec.control_period, h))
    scale = beam.frequency_scale
    damping = mode_damping(omega_n, linalg.eigvals(lin.A), linalg.eigvals(step), h)
    return mode_table(omega_n / scale, values[axial >= 0.5][:count].imag / scale, scale, **damping)


class _Symbolic:
    """The operations Spin's profiles are written with, as Exudyn symbolic (C++-evaluated) functions."""

    min, max, sin, cos = esym.min, esym.max, esym.sin, esym.cos


def _actuator_function(spin: Spin, force: esym.Real):
    """Load vector user function: the force perpendicular to the undeformed beam, (-sin, cos) theta(t)."""

    def load(mbs, t, loadVector):
        theta = spin.angle(t, _Symbolic)
        return [-force * esym.sin(theta), force * esym.cos(theta), 0.0]

    return load


def _transverse_load_vector(beam: Beam, elements: int, x: float) -> np.ndarray:
    """Generalized force of a unit transverse (rotating-frame y) point force at x: the ANCF
    cable's cubic Hermite shape functions, evaluated on the element holding x."""
    e, le, xi = hermite.locate(_node_x(beam, elements), x)
    load = np.zeros(4 * (elements + 1))
    load[4 * e[0] + np.array([1, 3, 5, 7])] = hermite.shape(xi, le)[0]
    return load


class ExudynPlant:
    """The beam as ``elements`` ANCF cable elements on a hub with prescribed rotation (in the frame
    turning with it at constant spin), integrated by Exudyn (generalized-alpha, spectral radius
    0.99) at ``physics_step``; material damping by the run's damping law (modal, Kelvin-Voigt or
    mass-proportional) on the cable's strain rates.

    ``beta``: the cables' Kelvin-Voigt factor [s] under the kelvin-voigt law. See the module docstring."""

    name = NAME

    def __init__(self, spec: PlantSpec, *, elements: int = DEFAULT_ELEMENTS, physics_step: float | None = None) -> None:
        if not (isinstance(elements, int) and elements >= 1):
            raise InputError(f"elements must be an integer >= 1, got {elements!r}")
        self.spec = spec
        self.elements = elements
        self.physics_step = DEFAULT_PHYSICS_STEP if physics_step is None else float(physics_step)
        self._substeps = substeps_per_period(NAME, spec.control_period, self.physics_step)
        beam = spec.beam
        _require_constant_flapwise(spec)
        for x in (*spec.layout.actuator_x, *spec.layout.sensor_x):
            if not 0.0 <= x <= beam.length:
                raise InputError(f"actuator/sensor position {x:g} m is outside the beam [0, {beam.length:g}] m")
        self.beta, self._damping = _law(beam, spec.spin.omega, elements, spec.damping_model, spec.damping_ratio)
        self._x = _node_x(beam, elements)
        self._q_ref = _reference(beam, elements)
        self._sensor_map = hermite.interpolation_matrices(self._x, spec.layout.sensor_x)[0]
        self._field_maps = hermite.interpolation_matrices(self._x, spec.layout.field_x)
        self._settings = _settings()
        self._settings.timeIntegration.numberOfSteps = self._substeps
        self._settings.timeIntegration.endTime = spec.control_period  # fixes the step size
        free = _free(elements)
        mass = _mass_matrix(beam, elements)[np.ix_(free, free)]
        loads = np.stack([_transverse_load_vector(beam, elements, x)[free] for x in spec.layout.actuator_x], -1)
        self._force_acceleration = np.zeros((self._q_ref.size, loads.shape[1]))  # rotating frame, per newton
        self._force_acceleration[free] = linalg.solve(mass, loads, assume_a="pos")
        self._force_acceleration_turned = _skew(self._q_ref.size) @ self._force_acceleration  # R(theta) a = cos a + sin J a
        # the modal or mass law on the cables' strain rates: objective at any deflection, D itself
        # in the linearisation about the steady state at the final spin (plants.damping_strain)
        self._strain = None if self._damping is None else StrainRateDamping(
            self._damping, _static_state(beam, spec.spin.omega, elements, 0.0), elements, beam.length, CLAMP)
        if spec.spin.constant:  # the generic object and the modal law's D make the Jacobian a dense block
            self._settings.linearSolver.solverType = exu.LinearSolverType.EigenDense
        self._build()
        self._solver: exu.MainSolverImplicitSecondOrder | None = None
        self._steps = 0
        self._held = np.zeros(loads.shape[1])

    def _build(self) -> None:
        sc = exu.SystemContainer()
        mbs = sc.AddSystem()
        self._user_functions = []  # symbolic functions must outlive the system that calls them
        self._remainder_object = None  # rotating frame: the generic object whose force vector holds the remainder
        if self.spec.spin.constant:  # rotating frame: the actuator direction is fixed in it
            nodes, cables, generic = _add_rotating_beam(mbs, self.spec.beam, self.spec.spin.omega, self.elements,
                                                        self.beta, self._damping, stepping=True)
            self._add_actuators(mbs, cables, Spin(0.0))
            if self._strain is not None:
                self._remainder_object = generic
            hub = None
        else:
            nodes, cables, hub = self._add_hub_and_beam(mbs)
            self._add_actuators(mbs, cables, self.spec.spin)
        mbs.Assemble()
        self._sc, self._mbs = sc, mbs
        if self._remainder_object is not None:
            self._centrifugal_force = np.array(mbs.GetObjectParameter(self._remainder_object, "forceVector"))
        self._hub = None if hub is None else mbs.GetNodeODE2Index(hub)
        first = mbs.GetNodeODE2Index(nodes[0])
        self._beam = slice(first, first + self._q_ref.size)

    def _add_hub_and_beam(self, mbs: exu.MainSystem) -> tuple[list, list, int]:
        """Spin-up: the beam in the inertial frame, clamped to the hub driven along theta(t)."""
        spec, beam = self.spec, self.spec.beam
        hub = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, 0.0]))
        hub_body = mbs.AddObject(ObjectRigidBody2D(nodeNumber=hub, mass=beam.rho_A * beam.length, inertia=beam.rho_A * beam.length**3 / 3))
        nodes, cables = _add_beam(mbs, beam, self.elements, self.beta)
        self._add_strain_rate_damping(mbs, nodes)
        ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=mbs.AddNode(NodePointGround()), coordinate=0))
        for c in (0, 1):  # hub centre fixed
            centre = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=hub, coordinate=c))
            mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[ground, centre]))
        hub_angle = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=hub, coordinate=2))

        def angle(mbs, t, itemNumber, lOffset):
            return spec.spin.angle(t, _Symbolic)

        def rate(mbs, t, itemNumber, lOffset):
            return spec.spin.rate(t, _Symbolic)

        drive = [
            CreateSymbolicUserFunction(mbs, f, name, itemTypeName="ObjectConnectorCoordinate")
            for f, name in ((angle, "offsetUserFunction"), (rate, "offsetUserFunction_t"))
        ]
        mbs.AddObject(
            ObjectConnectorCoordinate(markerNumbers=[ground, hub_angle], offsetUserFunction=drive[0], offsetUserFunction_t=drive[1])
        )
        self._user_functions += drive
        mbs.AddObject(
            ObjectJointGeneric(
                markerNumbers=[
                    mbs.AddMarker(MarkerBodyRigid(bodyNumber=hub_body, localPosition=[beam.hub_radius, 0.0, 0.0])),
                    mbs.AddMarker(MarkerNodeRigid(nodeNumber=nodes[0])),
                ],
                constrainedAxes=[1, 1, 0, 0, 0, 1],  # position and slope direction; the root stretch stays free
            )
        )
        return nodes, cables, hub

    def _add_strain_rate_damping(self, mbs: exu.MainSystem, nodes: list) -> None:
        """Inertial frame: the modal or mass law's strain-rate force as a Python force and
        velocity Jacobian of a generic object, evaluated at every Newton iteration."""
        if self._strain is None:
            return
        law, q_ref = self._strain, self._q_ref

        def force(mbs, t, itemNumber, q, q_t):
            return law.force(q_ref + np.asarray(q), np.asarray(q_t))

        def jacobian(mbs, t, itemNumber, q, q_t, fODE2, fODE2_t):  # of the left-hand side -f; see the law
            return fODE2_t * law.velocity_jacobian(q_ref + np.asarray(q))

        zero = np.zeros_like(self._damping)
        mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, massMatrix=zero, stiffnessMatrix=zero, dampingMatrix=zero,
                                        forceVector=np.zeros(len(zero)), forceUserFunction=force,
                                        jacobianUserFunction=jacobian))

    def _add_actuators(self, mbs: exu.MainSystem, cables: list, frame_spin: Spin) -> None:
        """Point forces perpendicular to the undeformed beam, whose frame turns by frame_spin's
        angle; each force a named symbolic value, set once per control period and read by C++."""
        self._forces = []
        le = self.spec.beam.length / self.elements
        for i, x in enumerate(self.spec.layout.actuator_x):
            e = min(int(x / le), self.elements - 1)
            marker = mbs.AddMarker(MarkerBodyPosition(bodyNumber=cables[e], localPosition=[x - e * le, 0.0, 0.0]))
            force = esym.Real(f"force{i}", 0.0)
            load = mbs.AddLoad(LoadForceVector(markerNumber=marker, loadVector=[0.0, 0.0, 0.0]))
            self._user_functions.append(
                CreateSymbolicUserFunction(mbs, _actuator_function(frame_spin, force), "loadVectorUserFunction", load)
            )
            mbs.SetLoadParameter(load, "loadVectorUserFunction", self._user_functions[-1])
            self._forces.append(force)

    def _initial_state(self, initial: InitialCondition) -> tuple[np.ndarray, np.ndarray, float]:
        """Absolute ANCF coordinates and their rates in the rotating frame at t = 0, and the tip force."""
        beam, omega0 = self.spec.beam, self.spec.spin.rate(0.0)
        tip_force = float(initial.force) if isinstance(initial, TipLoad) else 0.0
        if isinstance(initial, TipDeflection):  # y of the tip node in its own (geometrically exact) static solution
            tip_force = tip_force_for(lambda f: _static_state(beam, omega0, self.elements, f)[-3], initial.deflection, NAME)
        q = np.array(_static_state(beam, omega0, self.elements, tip_force))
        rates = np.zeros_like(q)
        if isinstance(initial, ModalDisplacement):
            shape = np.asarray(initial.shape, float)
            field_x = np.asarray(self.spec.layout.field_x)
            if shape.shape != (field_x.size, 2):
                raise InputError(f"modal shape must have shape ({field_x.size}, 2), got {shape.shape}")
            w, slope = hermite.interpolate(field_x, shape[:, 0], shape[:, 1], self._x)
            q[5::4] += w[1:]  # y and y' of nodes 1..N; the clamp keeps the root at w = w' = 0
            q[7::4] += slope[1:]
        elif isinstance(initial, Impulse):
            if not 0.0 < initial.x <= beam.length:
                raise InputError(f"impulse position must be in (0, {beam.length:g}] m, got {initial.x!r}")
            free = np.setdiff1d(np.arange(q.size), CLAMP)
            mass = _mass_matrix(beam, self.elements)
            load = initial.impulse * _transverse_load_vector(beam, self.elements, initial.x)
            rates[free] = np.linalg.solve(mass[np.ix_(free, free)], load[free])
        elif not isinstance(initial, (TipLoad, TipDeflection)):
            raise InputError(f"unknown initial condition {initial!r}")
        return q, rates, tip_force

    def reset(self, initial: InitialCondition, *, seed: int | None = None) -> tuple[np.ndarray, dict]:
        """Steady spinning state plus ``initial``; the plant is deterministic, ``seed`` is unused."""
        if self._mbs is None:
            raise RuntimeError("the exudyn plant is closed")
        q_rot, rates_rot, tip_force = self._initial_state(initial)
        omega0 = self.spec.spin.rate(0.0)
        sd = self._mbs.systemData
        q, v = np.zeros(sd.ODE2Size()), np.zeros(sd.ODE2Size())
        q[self._beam] = q_rot - self._q_ref  # theta(0) = 0: the frames coincide
        if self._hub is None:  # the model is the rotating frame
            v[self._beam] = rates_rot
        else:
            v[self._beam] = rates_rot + omega0 * _skew(q_rot.size) @ q_rot  # plus the rigid rotation
            v[self._hub + 2] = omega0
        sd.SetODE2Coordinates(q, exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Initial)
        self._strain_remainder(q, v)
        for force in self._forces:
            force.SetValue(0.0)
        self._held[:] = 0.0
        self._steps = 0
        self._solver = exu.MainSolverImplicitSecondOrder()
        self._run(lambda: self._solver.InitializeSolver(self._mbs, self._settings), 0.0)
        static = isinstance(initial, (TipLoad, TipDeflection))
        return self._sensor_map @ self._rotating_field(self._mbs.systemData.GetODE2Coordinates())[0], \
            start_info(tip_force if static else None)

    def step(self, force: np.ndarray) -> tuple[np.ndarray, dict]:
        """Advance one control period with the actuator forces [N] held constant."""
        if self._solver is None:
            raise RuntimeError("reset the exudyn plant before stepping it")
        values = [float(f) for f in np.ravel(force)]
        if len(values) != len(self._forces):
            raise InputError(f"expected {len(self._forces)} actuator forces, got {len(values)}")
        time = (self._steps + 1) * self.spec.control_period
        if not all(map(math.isfinite, values)):
            raise PlantDiverged(NAME, time, "non-finite actuator force")
        for variable, value in zip(self._forces, values, strict=True):
            variable.SetValue(value)
        self._hold(np.array(values))
        self._strain_remainder()
        # SolveSteps continues the integration (state and generalized-alpha history) over
        # [startTime, endTime]; the solver's own time is startTime + index * step, so both are set.
        it = self._solver.it  # a copy: modify, then assign back
        it.startTime, it.endTime = self._steps * self.spec.control_period, time
        self._solver.it = it
        self._run(lambda: self._solver.SolveSteps(self._mbs, self._settings), time)
        self._steps += 1
        value = self._rotating_field(self._mbs.systemData.GetODE2Coordinates())[0]
        check_finite(NAME, time, value[0::2], self.spec.divergence_bound)
        return self._sensor_map @ value, {"time": time}

    def _strain_remainder(self, q: np.ndarray | None = None, v: np.ndarray | None = None) -> None:
        """Rotating frame, at the start of a control period with ODE2 coordinates q and rates v (by
        default the current ones): the strain-rate force less its linear part -D q' (the generic
        object's), held over the period."""
        if self._remainder_object is None:
            return
        if q is None:
            sd = self._mbs.systemData
            q, v = sd.GetODE2Coordinates(), sd.GetODE2Coordinates_t()
        q, v = q[self._beam], v[self._beam]
        remainder = self._strain.force(self._q_ref + q, v) + self._damping @ v
        self._mbs.SetObjectParameter(self._remainder_object, "forceVector", self._centrifugal_force + remainder)

    def _run(self, solve, time: float) -> None:
        """One solver call; any failure leaves the plant needing a reset."""
        try:
            if solve():
                return
            reason = "Newton iteration did not converge"
        except RuntimeError as error:  # exu.SolverError, also for errors raised in user functions
            reason = f"solver error: {error}"
        except SystemError as error:  # Ctrl-C inside the C++ solver arrives wrapped like this
            if isinstance(error.__context__, KeyboardInterrupt):
                raise KeyboardInterrupt from None
            raise
        self._solver = None
        raise PlantDiverged(NAME, time, reason)

    def _rotating_field(self, q: np.ndarray, v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """Nodal (w, w') pairs, interleaved, in the rotating (hub) frame, of ODE2 coordinates q
        (..., n) and, with their rates v, the rates too (at constant spin the model is the rotating
        frame: the transverse components themselves)."""
        r = self._q_ref + q[..., self._beam]  # alternate position and slope vectors
        if self._hub is None:
            return r[..., 1::2], None if v is None else v[..., self._beam][..., 1::2]
        theta = q[..., self._hub + 2, None]
        c, s = np.cos(theta), np.sin(theta)
        value = -s * r[..., 0::2] + c * r[..., 1::2]
        if v is None:
            return value, None
        dr = v[..., self._beam]
        theta_rate = v[..., self._hub + 2, None]
        return value, -s * dr[..., 0::2] + c * dr[..., 1::2] - theta_rate * (c * r[..., 0::2] + s * r[..., 1::2])

    def snapshot(self) -> np.ndarray:
        """[q; q_t]: the ODE2 coordinates and their rates (rotating frame, inertial in a spin-up)."""
        sd = self._mbs.systemData
        return np.concatenate([sd.GetODE2Coordinates(), sd.GetODE2Coordinates_t()])

    def nodal_fields(self, snapshots: np.ndarray) -> NodalField:
        """w, w' and their rates at the design nodes (rotating frame), Hermite-interpolated from the
        ANCF nodes, which is exact: the cable's position field is cubic Hermite in x."""
        q, v = np.split(snapshots, 2, axis=-1)
        value, rate = self._rotating_field(q, v)
        w_map, slope_map = self._field_maps
        return NodalField(w=value @ w_map.T, slope=value @ slope_map.T, w_rate=rate @ w_map.T, slope_rate=rate @ slope_map.T)

    def _hold(self, values: np.ndarray) -> None:
        """The force jumps to ``values`` now: so does the acceleration, M^-1 b dF in the rotating
        frame, turned to the inertial one in a spin-up (the zero-order hold, which
        generalized-alpha's stored start-of-step acceleration would otherwise smear over the next
        step)."""
        change = values - self._held
        self._held = values
        if not change.any():
            return
        sd = self._mbs.systemData
        turned = self._force_acceleration  # constant spin: the model is the rotating frame
        if self._hub is not None:
            theta = sd.GetODE2Coordinates()[self._hub + 2]
            turned = math.cos(theta) * turned + math.sin(theta) * self._force_acceleration_turned
        acceleration = sd.GetODE2Coordinates_tt()
        acceleration[self._beam] += turned @ change
        sd.SetODE2Coordinates_tt(acceleration, exu.ConfigurationType.Current)

    def linearise(self) -> protocol.Linearisation:
        """About the spinning steady state, rotating frame (see the module docstring): state
        [q; v; a] of the free ANCF co-ordinates as integrated, [q'; q] as physics."""
        return _linear(self.spec, self.elements, self.physics_step, self._substeps)[0]

    def physics_mass(self) -> tuple[np.ndarray, np.ndarray]:
        """Mass matrix of linearise()'s physics co-ordinates (the free ANCF ones: x, y, x', y' per
        node, x along the beam) and its axial part."""
        free = _free(self.elements)
        mass = _mass_matrix(self.spec.beam, self.elements)[np.ix_(free, free)]
        return mass, protocol.masked(mass, np.flatnonzero(free % 2 == 0))

    def close(self) -> None:
        self._solver = None
        self._mbs = self._sc = None
        self._user_functions, self._forces = [], []
