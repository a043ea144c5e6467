"""Forming and reading a plant's linearisation (plants.protocol.Linearisation).

Every plant linearises itself about its spinning steady state twice: as it integrates (the
discrete map of one control period with the force held, built from its integrator's own step)
and as continuous physics (A, B, C). The difference between the two is numerical: per mode, the
integrator adds a decay rate Re(log z / h) - Re(s) and a frequency error, read here from the map
of one physics step (below its Nyquist frequency pi/h every mode is resolved, unlike the
control period's map, where modes above pi/T alias).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from plants.linear import zoh
from plants.protocol import Linearisation

OSCILLATING = 0.01  # a damped pole belongs to an undamped mode when | |s| / omega - 1 | is below this


def hold(step: np.ndarray, force: np.ndarray, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of ``substeps`` physics steps x+ = step x + force F with F held:
    Phi = step^n, Gamma = sum_{i<n} step^i force."""
    Phi, Gamma = np.eye(step.shape[0]), np.zeros_like(force)
    for _ in range(substeps):
        Phi, Gamma = step @ Phi, step @ Gamma + force
    return Phi, Gamma


def second_order(M: np.ndarray, D: np.ndarray, K: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of M q'' + D q' + K q = b F, y = c q, for the state [q'; q] (the FE plant's order)."""
    n = M.shape[0]
    A = np.block([[-linalg.solve(M, D), -linalg.solve(M, K)], [np.eye(n), np.zeros((n, n))]])
    B = np.vstack([linalg.solve(M, b), np.zeros_like(b)])
    return A, B, np.hstack([np.zeros_like(c), c])


@dataclass(frozen=True)
class GeneralizedAlpha:
    """Generalized-alpha parameters (Chung-Hulbert / Arnold-Bruls), as Exudyn's solver reports them."""

    alpha_m: float
    alpha_f: float
    beta: float
    gamma: float

    @classmethod
    def from_spectral_radius(cls, rho: float) -> GeneralizedAlpha:
        alpha_m, alpha_f = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
        gamma = 0.5 + alpha_f - alpha_m
        return cls(alpha_m, alpha_f, 0.25 * (gamma + 0.5) ** 2, gamma)


def generalized_alpha(M: np.ndarray, D: np.ndarray, K: np.ndarray, b: np.ndarray, h: float,
                      p: GeneralizedAlpha) -> tuple[np.ndarray, np.ndarray]:
    """One step of generalized-alpha on M q'' + D q' + K q = b F as a linear map of the state
    [q; v; a; q''] (a: the algorithmic acceleration), the force F acting at the step's end:

        (1 - alpha_m) a+ + alpha_m a = (1 - alpha_f) q''+ + alpha_f q''
        q+ = q + h v + h^2 (1/2 - beta) a + h^2 beta a+,   v+ = v + h (1 - gamma) a + h gamma a+
        M q''+ + D v+ + K q+ = b F."""
    n = M.shape[0]
    eye, zero = np.eye(n), np.zeros((n, n))
    am, af, beta, gamma = p.alpha_m, p.alpha_f, p.beta, p.gamma
    k = (1 - af) / (1 - am)  # a+ = k q''+ + [alpha_f q'' - alpha_m a] / (1 - alpha_m)
    a_old = np.hstack([zero, zero, -am / (1 - am) * eye, af / (1 - am) * eye])
    q_pred = np.hstack([eye, h * eye, h * h * (0.5 - beta) * eye, zero]) + h * h * beta * a_old
    v_pred = np.hstack([zero, eye, h * (1 - gamma) * eye, zero]) + h * gamma * a_old
    effective = M + h * gamma * k * D + h * h * beta * k * K
    solved = linalg.solve(effective, np.hstack([-(D @ v_pred + K @ q_pred), b]))
    acc_x, acc_f = solved[:, : 4 * n], solved[:, 4 * n :]
    step = np.vstack([q_pred + h * h * beta * k * acc_x, v_pred + h * gamma * k * acc_x, a_old + k * acc_x, acc_x])
    force = np.vstack([h * h * beta * k * acc_f, h * gamma * k * acc_f, k * acc_f, acc_f])
    return step, force


def generalized_alpha_period(M: np.ndarray, D: np.ndarray, K: np.ndarray, b: np.ndarray, h: float, substeps: int,
                             p: GeneralizedAlpha) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, Gamma, one-step map) of a control period on the state [q; v; a]: at the period's start
    q'' is made consistent with the newly held force (as the Exudyn plant does), then ``substeps``
    generalized-alpha steps."""
    n = M.shape[0]
    step, force = generalized_alpha(M, D, K, b, h, p)
    eye, zero = np.eye(n), np.zeros((n, n))
    consistent = np.vstack([np.hstack([eye, zero, zero]), np.hstack([zero, eye, zero]), np.hstack([zero, zero, eye]),
                            np.hstack([-linalg.solve(M, K), -linalg.solve(M, D), zero])])
    Phi, Gamma = hold(step, force, substeps)
    start = np.vstack([np.zeros((3 * n, b.shape[1])), linalg.solve(M, b)])
    return (Phi @ consistent)[: 3 * n], (Phi @ start + Gamma)[: 3 * n], step


def physics_period(lin: Linearisation, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(Phi, Gamma, C) of the continuous physics over ``period``: its exact zero-order hold."""
    if lin.A is None:
        return None
    if lin.exact:
        return lin.Phi, lin.Gamma, lin.C
    Phi, Gamma = zoh(lin.A, lin.B, period)
    return Phi, Gamma, lin.output_physics


def mode_damping(omega: np.ndarray, poles: np.ndarray, step_values: np.ndarray | None = None, h: float = 0.0) -> dict:
    """Per undamped mode omega_k [rad/s], from the continuous poles of the damped physics and, for
    a plant with an integrator, the eigenvalues of its one-physics-step map:

    * ``zeta``: -Re s / |s| of the pole with |s| within OSCILLATING of omega_k (1.0: overdamped);
    * ``zeta_integrated``: the same of that mode in the step map, s_h = log z / h, z nearest exp(s h);
    * ``integrator_decay_rate`` = Re s_h - Re s [1/s] (negative: numerical damping) and
      ``integrator_frequency_error`` = Im s_h / Im s - 1: what the integrator adds.

    Without a step map (exact zero-order hold) the integrator adds nothing. NaN where the mode does
    not oscillate or lies above the step's Nyquist frequency."""
    poles = poles[poles.imag > 0]
    n = len(omega)
    zeta, matched = np.ones(n), np.full(n, np.nan, complex)
    for k, w in enumerate(omega):
        if poles.size:
            nearest = poles[np.argmin(np.abs(np.abs(poles) - w))]
            if abs(abs(nearest) / w - 1) < OSCILLATING:
                zeta[k], matched[k] = -nearest.real / abs(nearest), nearest
    if step_values is None:
        oscillating = np.isfinite(matched)
        return {"zeta": zeta, "zeta_integrated": zeta, "integrator_decay_rate": np.where(oscillating, 0.0, np.nan),
                "integrator_frequency_error": np.where(oscillating, 0.0, np.nan)}
    with np.errstate(divide="ignore"):
        s_step = np.log(step_values.astype(complex)) / h
    s_step = s_step[s_step.imag > 0]
    s_h = np.full(n, np.nan, complex)
    for k, s in enumerate(matched):
        if np.isfinite(s) and s_step.size and s.imag * h < np.pi:
            s_h[k] = s_step[np.argmin(np.abs(s_step - s))]
    with np.errstate(invalid="ignore"):
        return {"zeta": zeta, "zeta_integrated": np.where(np.isfinite(s_h), -s_h.real / np.abs(s_h), zeta),
                "integrator_decay_rate": (s_h - matched).real, "integrator_frequency_error": s_h.imag / matched.imag - 1}
