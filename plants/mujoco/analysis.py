"""The chain's prescribed-hub linearisation (MuJoCo's inverse dynamics, differenced), its undamped
modes and the default physics step (plants.mujoco)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from plants.damping import undamped_modes
from plants.mujoco.calls import _UNDAMPED

STEP_MARGIN = 0.9  # default physics step keeps omega_max * h at 90 % of the stability bound
# Largest omega*h on the imaginary axis: joint stiffness is explicit in all but "discrete".
STABILITY_BOUND = {
    "Euler": 2.0,
    "implicitfast": 2.0,
    "implicit": 2.0,
    "RK4": 2.0 * math.sqrt(2.0),
    "discrete": math.inf,
}
_FD_EPS = 1e-6  # rad, rad/s: central differences of MuJoCo's forces


def _set_relative_state(data: mujoco.MjData, qpos: np.ndarray, qvel: np.ndarray, omega: float) -> None:
    """Hub at angle 0 turning at omega; beam joints at (qpos, qvel) relative to it."""
    data.qpos[0], data.qvel[0] = 0.0, omega
    data.qpos[1:], data.qvel[1:] = qpos, qvel
    data.qacc[:] = 0.0


def _beam_forces(
    model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray, qvel: np.ndarray, omega: float, calls=None
) -> np.ndarray:
    """Generalised force the beam joints need for zero acceleration with the hub at omega:
    MuJoCo's inverse dynamics (bias - passive) on the beam rows; ``calls`` a _Calls (default:
    no passive damping matrix: build's linearisation is the undamped chain's, and statics have
    no velocity)."""
    _set_relative_state(data, qpos, qvel, omega)
    with calls or _UNDAMPED:
        mujoco.mj_inverse(model, data)
    return data.qfrc_inverse[1:].copy()


@dataclass(frozen=True)
class ChainLinearisation:
    """Prescribed-hub linearisation in the beam joints: M q'' + C q' + K q = Q."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    hub_inertia: float  # hub-axis inertia of hub + armature + straight beam [kg m^2]


def linearise(model: mujoco.MjModel, omega: float, calls=None) -> ChainLinearisation:
    """Central differences of MuJoCo's inverse dynamics about the straight beam at rest relative
    to the hub at omega (through ``calls``, see _beam_forces). The hub speed is prescribed (its
    row and column dropped), so the hub-drive settings do not enter."""
    data = mujoco.MjData(model)
    n = model.nv - 1
    K, C = np.empty((n, n)), np.empty((n, n))
    q0 = zero = np.zeros(n)
    for i in range(n):
        d = np.zeros(n)
        d[i] = _FD_EPS
        K[:, i] = _beam_forces(model, data, q0 + d, zero, omega, calls) - _beam_forces(model, data, q0 - d, zero, omega, calls)
        C[:, i] = _beam_forces(model, data, q0, d, omega, calls) - _beam_forces(model, data, q0, -d, omega, calls)
    _set_relative_state(data, q0, zero, omega)
    with _UNDAMPED:
        mujoco.mj_forward(model, data)
    full = np.empty((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    return ChainLinearisation(full[1:, 1:], C / (2 * _FD_EPS), K / (2 * _FD_EPS), float(full[0, 0]))


def chain_modes(lin: ChainLinearisation) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies [rad/s] ascending and mass-normalised shapes of the chain's (K, M)."""
    return undamped_modes(lin.M, lin.K)


def default_physics_step(control_period: float, omega_max: float, integrator: str, zeta_max: float = 0.0) -> float:
    """Largest step dividing the control period with omega_max h <= STEP_MARGIN * bound; explicit
    damping of ratio zeta_max on the top mode lowers Euler's bound to 2 (sqrt(1 + zeta^2) - zeta)."""
    bound = STABILITY_BOUND[integrator]
    if integrator == "Euler":
        bound *= math.sqrt(1 + zeta_max**2) - zeta_max
    n = max(1, math.ceil(control_period * omega_max / (STEP_MARGIN * bound)))
    return control_period / n
