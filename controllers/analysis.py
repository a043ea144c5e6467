"""Closed loops of a linear plant with a controller, and the paper's energy measures (eqs. 42-45).

The plant is anything with A, B, C (a ModalModel, a LinearPlant): x' = A x + B F, y = C x.
Continuous loop (design, eq. 34 with F = -G_c u_hat), state [x; u_hat]:

    [x; u_hat]' = [[A, -B G_c], [G_e C, A_s - B_s G_c - G_e C_s]] [x; u_hat]

Discrete loop (DigitalController at its period T, plant by exact ZOH), state
[x_k; xhat_k; pending forces], with the runtime's convention (see controllers.runtime).
Saturation is not part of these linear loops. A null controller (scheme "off") adds no states:
its internal model never leaves zero, so its loop is the plant alone.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from scipy import linalg

from controllers.design import Design, match_poles, modal_poles
from controllers.runtime import DigitalController
from plants.fe_plant import zoh
from plants.modal import ModalModel


class LinearSystem(Protocol):
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray


def continuous_closed_loop(plant: LinearSystem, design: Design) -> np.ndarray:
    """State matrix of plant + continuous observer-controller (spillover included)."""
    K, L = design.controller_gain, design.observer_gain
    if not (K.any() or L.any()):
        return plant.A
    return np.block(
        [
            [plant.A, -plant.B @ K],
            [L @ plant.C, design.A_s - design.B_s @ K - L @ design.C_s],
        ]
    )


def discrete_closed_loop(plant: LinearSystem, controller: DigitalController) -> np.ndarray:
    """Transition matrix of the ZOH plant + DigitalController over one control period."""
    Phi, Gamma = zoh(plant.A, plant.B, controller.control_period)
    K, Ad, Bd, Ld, C_s = controller.K, controller.Ad, controller.Bd, controller.Ld, controller.C
    n, s, a, d = Phi.shape[0], Ad.shape[0], K.shape[0], controller.delay_samples
    if not (K.any() or Ld.any()):
        return Phi
    if d == 0:
        return np.block([[Phi, -Gamma @ K], [Ld @ plant.C, Ad - Bd @ K - Ld @ C_s]])
    size = n + s + d * a
    T = np.zeros((size, size))
    q1 = slice(n + s, n + s + a)  # the force applied now
    T[:n, :n], T[:n, q1] = Phi, Gamma
    T[n : n + s, :n], T[n : n + s, n : n + s], T[n : n + s, q1] = Ld @ plant.C, Ad - Ld @ C_s, Bd
    for j in range(d - 1):  # the queue moves one place per period
        T[n + s + j * a : n + s + (j + 1) * a, n + s + (j + 1) * a : n + s + (j + 2) * a] = np.eye(a)
    T[n + s + (d - 1) * a :, n : n + s] = -K  # newest command, applied d periods later
    return T


def continuous_poles(plant: LinearSystem, design: Design) -> np.ndarray:
    return linalg.eigvals(continuous_closed_loop(plant, design))


def discrete_poles(plant: LinearSystem, controller: DigitalController) -> np.ndarray:
    """Closed-loop z-plane poles; zero poles of the force queue are dropped when a delay is set."""
    z = linalg.eigvals(discrete_closed_loop(plant, controller))
    return z if controller.delay_samples == 0 else z[np.abs(z) > 1e-12]


def equivalent_s(z: np.ndarray, period: float) -> np.ndarray:
    """s = log(z) / T (principal branch: valid below Nyquist)."""
    return np.log(z.astype(complex)) / period


def residual_poles(plant: ModalModel, controlled: int, poles: np.ndarray) -> np.ndarray:
    """Closed-loop poles continuing the plant's residual modes s+1..m (nearest match to the
    open-loop residual poles)."""
    open_loop = modal_poles(plant.A)[controlled:]
    return match_poles(open_loop, poles)


def controller_response(design: Design, omega: np.ndarray) -> np.ndarray:
    """Continuous controller's frequency response F/y at s = j omega, (len(omega), n_act, n_sensors)."""
    K, L = design.controller_gain, design.observer_gain
    A = design.A_s - design.B_s @ K - L @ design.C_s
    eye = np.eye(A.shape[0])
    return np.stack([-K @ linalg.solve(1j * w * eye - A, L) for w in np.atleast_1d(omega)])


def spillover_shift(plant: ModalModel, design: Design) -> np.ndarray:
    """First-order shift of each residual pole s+1..m by the loop (SISO): a residual mode
    b c / (s^2 + omega^2) closed by the controller H(s) moves by b c H(j omega) / (2 j omega)."""
    s, m = design.controlled, plant.modes
    modes = np.arange(s, m)
    bc = plant.B[modes, 0] * plant.C[0, m + modes]
    omega = plant.omega[modes]
    return bc * controller_response(design, omega)[:, 0, 0] / (2j * omega)


def max_real(poles: np.ndarray) -> float:
    return float(np.max(np.real(poles)))


def energy_parameters(model: ModalModel, states: np.ndarray, controlled: int) -> tuple[np.ndarray, np.ndarray]:
    """R_s and R_r (eqs. 44-45) of modal states (..., 2m): per-mode (omega^2 u^2 + u_dot^2) / omega^2
    summed over modes 1..s and s+1..m (eq. 45's lower limit m-k is read as m-k+1, no overlap)."""
    terms = model.energy_terms(states)
    return terms[..., :controlled].sum(-1), terms[..., controlled:].sum(-1)


def energy_index(model: ModalModel, initial: np.ndarray, samples: int = 4096) -> np.ndarray:
    """mu_E (eq. 42) for each split s = 1..m-1: time-average kinetic energy of modes s+1..m over
    that of modes 1..s, over tau_1 (period of mode 1) of the free response from ``initial``.
    Small mu_E(s): modes above s carry little energy and can be left residual."""
    m = model.modes
    tau = 2 * np.pi / model.omega[0]
    step = linalg.expm(model.A * (tau / samples))
    x = np.empty((samples, 2 * m))
    x[0] = initial
    for k in range(1, samples):
        x[k] = step @ x[k - 1]
    kinetic = 0.5 * np.mean(x[:, :m] ** 2, axis=0)  # rectangle rule, many samples per shortest period
    cumulative = np.cumsum(kinetic)
    return (cumulative[-1] - cumulative[:-1]) / cumulative[:-1]
