"""Material damping laws, written once and applied by every plant in its own co-ordinates.

A plant hands in its undamped model about the spinning steady state, relative to the rotating
frame: mass M, tangent stiffness K (elastic + geometric - Omega^2 M_s) and the material stiffness
K_m whose rate of strain the material resists (the elastic part of K). It gets back the damping
matrix D of the named law (paper sections 2.3 and 4):

* ``modal``: the ratio zeta in every mode of (K, M), D = M Phi diag(2 zeta omega) Phi^T M with
  mass-normalised Phi ("2 % modal damping in all modes", the paper's and the default law);
* ``kelvin-voigt``: stiffness-proportional, D = beta K_m, beta giving mode 1 the ratio zeta
  (material strain-rate damping: zeta grows about as omega);
* ``mass``: mass-proportional, D = alpha M, alpha = 2 zeta omega_1 (zeta falls as 1/omega).

Ratios are the modal ratios phi_k^T D phi_k / (2 omega_k) of the undamped modes (the Coriolis
coupling left out, as in eq. 13); a plant's measured ratios (complex eigenvalues of its own
linearisation) differ from them only by that coupling.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg

from plants.beam import InputError

DAMPING_MODELS = ("modal", "kelvin-voigt", "mass")
DEFAULT_DAMPING_MODEL = "modal"


def check_damping_model(model: object) -> str:
    if model not in DAMPING_MODELS:
        raise InputError(f"damping model must be one of {', '.join(DAMPING_MODELS)}, got {model!r}")
    return str(model)


def undamped_modes(M: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies [rad/s] ascending and mass-normalised shapes of (K, M), K symmetrised
    (a finite-differenced tangent stiffness is symmetric only to round-off)."""
    lam, phi = linalg.eigh(0.5 * (K + K.T), M)
    return np.sqrt(np.maximum(lam, 0.0)), phi


def damping_matrix(model: str, zeta: float, M: np.ndarray, K: np.ndarray, K_material: np.ndarray | None = None,
                   modes: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """D of ``model`` with ratio ``zeta`` (in every mode, or on mode 1) for the model (M, K, K_m);
    ``modes``: undamped_modes(M, K), if already at hand."""
    check_damping_model(model)
    _check_ratio(zeta)
    if zeta == 0:
        return np.zeros_like(M)
    if model == "modal":
        omega, phi = undamped_modes(M, K) if modes is None else modes
        Mphi = M @ phi
        return Mphi @ np.diag(2 * zeta * omega) @ Mphi.T
    factor = proportional_factor(model, zeta, M, K, K_material, modes=modes)
    return factor * (M if model == "mass" else K_material)


def proportional_factor(model: str, zeta: float, M: np.ndarray, K: np.ndarray, K_material: np.ndarray | None = None,
                        modes: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """alpha [1/s] of D = alpha M (``mass``) or beta [s] of D = beta K_m (``kelvin-voigt``) giving
    mode 1 of (K, M) the modal ratio zeta: 2 zeta omega_1 / (phi_1^T (M or K_m) phi_1)."""
    _check_ratio(zeta)
    if model not in ("mass", "kelvin-voigt"):
        raise InputError(f"a proportional damping model is mass or kelvin-voigt, got {model!r}")
    if model == "kelvin-voigt" and K_material is None:
        raise InputError("the kelvin-voigt law needs the plant's material stiffness")
    omega, phi = undamped_modes(M, K) if modes is None else modes
    weight = M if model == "mass" else K_material
    return 2 * zeta * omega[0] / float(phi[:, 0] @ weight @ phi[:, 0])


def _check_ratio(zeta: float) -> None:
    if not (np.isfinite(zeta) and 0 <= zeta < 1):
        raise InputError(f"damping ratio must be in [0, 1), got {zeta!r}")


def modal_ratios(M: np.ndarray, K: np.ndarray, D: np.ndarray) -> np.ndarray:
    """phi_k^T D phi_k / (2 omega_k) for the undamped modes of (K, M), ascending."""
    omega, phi = undamped_modes(M, K)
    return np.einsum("ik,ij,jk->k", phi, D, phi) / (2 * omega)


def law_ratios(model: str, zeta: float, omega: np.ndarray) -> np.ndarray:
    """zeta(omega) of each law for a structure whose stiffness is all material (no spin):
    zeta, zeta omega / omega_1 and zeta omega_1 / omega; omega ascending, omega[0] = omega_1."""
    omega = np.asarray(omega, float)
    check_damping_model(model)
    if model == "modal":
        return np.full_like(omega, zeta)
    return zeta * (omega / omega[0] if model == "kelvin-voigt" else omega[0] / omega)
