"""Linear plants from the in-house FE model: the full-order FE plant and the m-mode modal plant.

Both are x' = A x + B F, stepped by the exact zero-order-hold discretisation over one control
period (matrix exponential), so they add no integration error. The full-order plant also has a
time-stepping path for a prescribed spin-up Omega(t) (Newmark average-acceleration substeps, with
the Coriolis, Euler-force and angular-acceleration terms; geometric stiffness of the quasi-static
axial force).
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
from scipy import linalg

from plants import hermite
from plants.beam import DESIGN_ELEMENTS, Layout
from plants.fe_model import FEModel, assemble, damping_matrix, natural_frequencies, planar_modes, spd_solve, spin_pieces, state_matrix
from plants.linear import LinearPlant
from plants.linearisation import mode_damping
from plants.modal import ModalModel, modal_model
from plants.protocol import Impulse, InitialCondition, Linearisation, PlantSpec, TipLoad, check_finite, mode_table

FE_PLANT_ELEMENTS = 24  # twice the design mesh: more modes and true spillover, as a real structure has


def _fe_field_rows(fe: FEModel, field_x: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    W = np.stack([fe.point_vector(x) for x in field_x])
    S = np.stack([fe.point_vector(x, slope=True) for x in field_x])
    return W, S


def fe_load(fe: FEModel, x: float) -> np.ndarray:
    """Input column of a unit transverse force at x for the state [e'; e]: [M^-1 b(x); 0]."""
    return np.concatenate([spd_solve(fe.M, fe.point_vector(x)), np.zeros(fe.size)])


def fe_state_space(fe: FEModel, damping: np.ndarray, layout: Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of the FE beam with material damping D_e for the layout's actuators and sensors
    (state [e'; e], eq. 21): the one builder of the FE plant's matrices, also for the stability sweeps."""
    A = state_matrix(fe.M, fe.G + damping, fe.K)
    B = np.stack([fe_load(fe, x) for x in layout.actuator_x], -1)
    C = np.hstack([np.zeros((len(layout.sensor_x), fe.size)), np.stack([fe.point_vector(x) for x in layout.sensor_x])])
    return A, B, C


def fe_reduced_state_space(fe: FEModel, damping: np.ndarray, layout: Layout, modes: int,
                           planar: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of the FE beam on its first ``modes`` planar modes of (K, M) (``planar``:
    fe_model.planar_modes(fe), if at hand), state [q'; q]: fe_state_space in those co-ordinates with
    the modes above dropped. With every mode kept it is that system exactly (a change of basis); a
    truncation's error is the caller's to measure (the stability map's: benches/bench_stability_map.py)."""
    phi = (planar_modes(fe) if planar is None else planar)[1][:, :modes]
    # eq. 21 with M = I (mass-normalised modes), so without state_matrix's solves (most of its cost here)
    A = np.block([[-(phi.T @ (fe.G + damping) @ phi), -(phi.T @ fe.K @ phi)], [np.eye(modes), np.zeros((modes, modes))]])
    b = np.stack([fe.point_vector(x) for x in layout.actuator_x], -1)
    c = np.stack([fe.point_vector(x) for x in layout.sensor_x])
    return A, np.vstack([phi.T @ b, np.zeros((modes, b.shape[1]))]), np.hstack([np.zeros((c.shape[0], modes)), c @ phi])


def _shape_to_dofs(fe: FEModel, field_x: tuple[float, ...], shape: np.ndarray) -> np.ndarray:
    """(w, w') at the design nodes -> FE DOF vector, Hermite-interpolated, u = 0."""
    w, slope = hermite.interpolate(np.asarray(field_x), shape[:, 0], shape[:, 1], fe.node_x[1:])
    e = np.zeros(fe.size)
    e[fe.w_dofs], e[fe.slope_dofs] = w, slope
    return e


class FEPlant(LinearPlant):
    """Full-order FE plant: all DOFs (axial on), Coriolis and spin softening, material damping by
    the run's damping law (modal: the ratio in every planar mode); ``elements`` elements, so it differs from the
    12-element 6-mode design model as a real structure would (more modes, true spillover)."""

    def __init__(self, spec: PlantSpec, *, elements: int = FE_PLANT_ELEMENTS, spinup_substeps: int = 4) -> None:
        beam, spin = spec.beam, spec.spin
        self.fe = fe = assemble(beam, spin.omega, elements, axial=True)
        n = fe.size
        self.D_e = damping_matrix(fe, zeta=spec.damping_ratio, model=spec.damping_model)
        W, S = _fe_field_rows(fe, spec.layout.field_x)
        Z = np.zeros_like(W)
        field = np.block([[Z, W], [Z, S], [W, Z], [S, Z]])
        A, _, C = fe_state_space(fe, self.D_e, spec.layout)

        def from_field(shape: np.ndarray) -> np.ndarray:
            return np.concatenate([np.zeros(n), _shape_to_dofs(fe, spec.layout.field_x, shape)])

        super().__init__("fe", spec, A, functools.partial(fe_load, fe), C, field, from_field)
        if not spin.constant:
            self._nodal_force = np.stack([fe.point_vector(x) for x in spec.layout.actuator_x], -1)
            self._spinup = _SpinUpIntegrator(beam, elements, self.D_e, spin, spec.control_period, spinup_substeps)
            self.physics_step = spec.control_period / spinup_substeps

    def initial_state(self, initial: InitialCondition) -> np.ndarray:
        """Static and impulsive starts solved with K and M directly: the state matrix holds
        M^-1 K (condition ~1e14), which would leave ~1e-8 of round-off in the start."""
        n, spinning_up = self.fe.size, not self.spec.spin.constant
        if spinning_up:
            self._spinup.acceleration = None  # recomputed from the new state on the first step
        if isinstance(initial, TipLoad):  # spin-up starts at rest: the unstretched beam's stiffness
            K = self._spinup.K0 if spinning_up else self.fe.K
            return np.concatenate([np.zeros(n), spd_solve(K, self.fe.point_vector(self.spec.beam.length) * initial.force)])
        if isinstance(initial, Impulse):
            return np.concatenate([spd_solve(self.fe.M, self.fe.point_vector(initial.x) * initial.impulse), np.zeros(n)])
        return super().initial_state(initial)

    def linearise(self) -> Linearisation:
        """At the final spin rate; the spin-up path steps a time-varying model, so not exact."""
        return replace(super().linearise(), exact=self.spec.spin.constant)

    def step(self, force: np.ndarray) -> tuple[np.ndarray, dict]:
        if self.spec.spin.constant:
            return super().step(force)
        self.state = self._spinup.advance(self.state, self.time, self._nodal_force @ force)
        self.steps_taken += 1
        y = self.C @ self.state
        check_finite(self.name, self.time, y, self.spec.divergence_bound)
        return y, {"time": self.time}


class _SpinUpIntegrator:
    """Newmark average acceleration (trapezoidal, unconditionally stable) on
    M e'' + (G + D_e) e' + K e = f with Omega(t): K = K_0 + Omega^2 (K_r1 - M_s) + alpha (S^T - S),
    G = 2 Omega (S^T - S), f = Omega^2 f_centrifugal - alpha f_euler + b F. The second-order form
    keeps the solves well conditioned (the first-order state matrix holds M^-1 K ~ 1e12)."""

    def __init__(self, beam, elements: int, D_e: np.ndarray, spin, period: float, substeps: int) -> None:
        pieces = spin_pieces(beam, elements)
        rest = pieces.rest
        self.M, self.D_e, self.K0, self.K_spin = rest.M, D_e, rest.K, pieces.K_spin
        self.skew = pieces.G_unit / 2.0  # S^T - S
        self.spin, self.h, self.substeps = spin, period / substeps, substeps
        self.n = rest.size
        # Consistent loads of the distributed rho A (r + x): along u (centrifugal) and w (Euler force).
        l = beam.length / elements
        s, weights = np.polynomial.legendre.leggauss(4)
        self.f_centrifugal = np.zeros(self.n)
        self.f_euler = np.zeros(self.n)
        for e in range(elements):
            for s_g, w_g in zip(0.5 * (s + 1), 0.5 * weights * l):
                x = (e + s_g) * l
                q = beam.rho_A * (beam.hub_radius + x) * w_g
                self.f_euler += q * rest.point_vector(x)
                for node, shape in ((e, 1 - s_g), (e + 1, s_g)):
                    if node > 0:
                        self.f_centrifugal[rest.u_dofs[node - 1]] += q * shape
        self.acceleration: np.ndarray | None = None

    def _matrices(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        omega, alpha = self.spin.rate(t), self.spin.acceleration(t)
        D = 2 * omega * self.skew + self.D_e
        K = self.K0 + omega**2 * self.K_spin + alpha * self.skew
        return D, K, omega**2 * self.f_centrifugal - alpha * self.f_euler

    def advance(self, x: np.ndarray, t: float, force: np.ndarray) -> np.ndarray:
        """One control period from state [e'; e] at t under the held nodal force vector."""
        h, n = self.h, self.n
        v, u = x[:n].copy(), x[n:].copy()
        if self.acceleration is None:  # first step after reset: a from the equation of motion
            D, K, f = self._matrices(t)
            self.acceleration = linalg.solve(self.M, f + force - D @ v - K @ u, assume_a="pos")
        a = self.acceleration
        for k in range(self.substeps):
            D, K, f = self._matrices(t + (k + 1) * h)
            predicted_v, predicted_u = v + 0.5 * h * a, u + h * v + 0.25 * h * h * a
            a = linalg.solve(self.M + 0.5 * h * D + 0.25 * h * h * K, f + force - D @ predicted_v - K @ predicted_u)
            v, u = predicted_v + 0.5 * h * a, predicted_u + 0.25 * h * h * a
        self.acceleration = a
        return np.concatenate([v, u])


class ModalPlant(LinearPlant):
    """The paper's plant (section 4): the first ``modes`` bending modes of the 12-element model
    (complex reduction, modal damping), so modes beyond the controlled ones are residual modes
    driven by the same force and seen by the same sensor (control and observation spillover)."""

    def __init__(self, spec: PlantSpec, *, modes: int = 6, elements: int = DESIGN_ELEMENTS) -> None:
        fe = assemble(spec.beam, spec.spin.omega, elements, axial=True)
        D = damping_matrix(fe, zeta=spec.damping_ratio, model=spec.damping_model)
        self.model: ModalModel = modal_model(
            fe, modes, inputs_x=spec.layout.actuator_x, outputs_x=spec.layout.sensor_x, damping=D
        )
        self._fe = fe
        m = modes
        W, S = _fe_field_rows(fe, spec.layout.field_x)
        Wp, Sp = W @ self.model.shapes, S @ self.model.shapes
        Z = np.zeros_like(Wp)
        field = np.block([[Z, Wp], [Z, Sp], [Wp, Z], [Sp, Z]])
        M_shapes = fe.M @ self.model.shapes

        def load(x: float) -> np.ndarray:
            return modal_model(fe, m, inputs_x=(x,), outputs_x=(x,), damping=D).B[:, 0]

        def from_field(shape: np.ndarray) -> np.ndarray:
            return np.concatenate([np.zeros(m), M_shapes.T @ _shape_to_dofs(fe, spec.layout.field_x, shape)])

        super().__init__("modal", spec, self.model.A, load, self.model.C, field, from_field)


def fe_modes(spec: PlantSpec, count: int = 6, *, elements: int = FE_PLANT_ELEMENTS, axial: bool = True) -> dict:
    """Frequencies of the full-order FE plant (complex modes: Coriolis included) and each bending
    mode's damping ratio under the spec's damping law, from the damped state matrix; exact ZOH,
    so the integrator adds nothing. ``axial`` False: the inextensible model."""
    lam, axial_lam = natural_frequencies(spec.beam, spec.spin.omega, elements=elements, axial=axial, count=count)
    fe = assemble(spec.beam, spec.spin.omega, elements, axial=axial)
    D = damping_matrix(fe, zeta=spec.damping_ratio, model=spec.damping_model)
    return _exact_modes(spec, lam, axial_lam, linalg.eigvals(state_matrix(fe.M, fe.G + D, fe.K)))


def modal_modes(spec: PlantSpec, count: int = 6, *, modes: int = 6, elements: int = DESIGN_ELEMENTS) -> dict:
    """Frequencies and damping ratios of the m-mode modal plant (its kept modes only)."""
    fe = assemble(spec.beam, spec.spin.omega, elements, axial=True)
    D = damping_matrix(fe, zeta=spec.damping_ratio, model=spec.damping_model)
    model = modal_model(fe, modes, inputs_x=spec.layout.actuator_x, outputs_x=spec.layout.sensor_x, damping=D)
    undamped = modal_model(fe, modes, inputs_x=spec.layout.actuator_x, outputs_x=spec.layout.sensor_x)
    return _exact_modes(spec, undamped.omega[:count] / spec.beam.frequency_scale, np.zeros(0), linalg.eigvals(model.A))


def _exact_modes(spec: PlantSpec, lam: np.ndarray, axial: np.ndarray, poles: np.ndarray) -> dict:
    scale = spec.beam.frequency_scale
    return mode_table(lam, axial, scale, **mode_damping(lam * scale, poles))
