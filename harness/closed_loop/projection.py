"""Modal projection of any plant's nodal field onto design modes, and the modal energies.

The same code serves every plant: the field (w, w' and rates at the design-mesh nodes) is put
on the design mesh's transverse DOFs and projected M-orthogonally onto the transverse part of
the given modes: eta = (Phi^T M Phi)^-1 Phi^T M e (exact for a field in their span)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plants.modal import ModalModel


@dataclass(frozen=True)
class ModalProjector:
    """Maps stacked nodal fields to modal states [eta_dot; eta] of ``model``'s modes."""

    projection: np.ndarray  # (m, 2 n_free): least-squares projection of [w1, w1', ..., wN, wN']
    omega: np.ndarray
    stiffness: np.ndarray  # transverse K of the design mesh, for the vibration energy
    mass: np.ndarray

    @classmethod
    def for_model(cls, model: ModalModel) -> ModalProjector:
        fe = model.fe
        t = fe.transverse_dofs
        M_t = fe.M[np.ix_(t, t)]
        phi = model.shapes[t]
        projection = np.linalg.solve(phi.T @ M_t @ phi, phi.T @ M_t)
        return cls(projection=projection, omega=model.omega, stiffness=fe.K[np.ix_(t, t)], mass=M_t)

    @staticmethod
    def dofs(w: np.ndarray, slope: np.ndarray) -> np.ndarray:
        """(..., n_nodes) fields incl. the clamp node -> (..., 2 n_free) [w1, w1', w2, ...]."""
        stacked = np.stack([w[..., 1:], slope[..., 1:]], -1)
        return stacked.reshape(*stacked.shape[:-2], -1)

    def modal_state(self, w, slope, w_rate, slope_rate) -> np.ndarray:
        """[eta_dot; eta] for fields of shape (..., n_nodes)."""
        disp = self.dofs(np.asarray(w), np.asarray(slope)) @ self.projection.T
        vel = self.dofs(np.asarray(w_rate), np.asarray(slope_rate)) @ self.projection.T
        return np.concatenate([vel, disp], -1)

    def vibration_energy(self, w, slope, w_rate, slope_rate) -> np.ndarray:
        """Kinetic plus strain energy of the transverse motion on the design mesh [J]."""
        e = self.dofs(np.asarray(w), np.asarray(slope))
        v = self.dofs(np.asarray(w_rate), np.asarray(slope_rate))
        return 0.5 * (np.einsum("...i,ij,...j->...", v, self.mass, v) + np.einsum("...i,ij,...j->...", e, self.stiffness, e))
