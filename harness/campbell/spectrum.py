"""A plant's modes at one spin rate from its own linearisation: poles, shapes, mass, axial share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from plants.protocol import Plant

AXIAL = 0.5  # a mode whose kinetic energy is more than this share axial is an axial mode


@dataclass(frozen=True)
class Coordinates:
    """What the displacement half of a plant's physics state means: its mass matrix (for the MAC)
    and the part of it on axial motion (for telling axial from bending modes)."""

    mass: np.ndarray
    axial_mass: np.ndarray


def coordinates(plant: Plant) -> Coordinates:
    """The plant's physics co-ordinates q (its linearisation's state is [q'; q])."""
    return Coordinates(*plant.physics_mass())


@dataclass(frozen=True)
class Spectrum:
    """Oscillating modes (Im s > 0) ascending in |s|: poles [1/s], displacement shapes (columns,
    complex, mass-normalised), each mode's axial share of kinetic energy."""

    poles: np.ndarray
    shapes: np.ndarray
    axial: np.ndarray
    coordinates: Coordinates

    def mac(self, shapes: np.ndarray) -> np.ndarray:
        """|a^H M b|^2 / (a^H M a b^H M b) between this spectrum's shapes (rows) and ``shapes`` (columns)."""
        return mac(self.shapes, shapes, self.coordinates.mass)


def mac(a: np.ndarray, b: np.ndarray, mass: np.ndarray) -> np.ndarray:
    cross = a.conj().T @ mass @ b
    na = np.real(np.einsum("ik,ij,jk->k", a.conj(), mass, a))
    nb = np.real(np.einsum("ik,ij,jk->k", b.conj(), mass, b))
    return np.abs(cross) ** 2 / np.outer(na, nb)


def spectrum(A: np.ndarray, coords: Coordinates, rows: slice | None = None) -> Spectrum:
    """The oscillating modes of the state matrix A whose state holds [q'; q] (``rows``: where q
    sits in A's state, default its second half)."""
    values, vectors = linalg.eig(A)
    return from_eigen(values, vectors[rows if rows is not None else slice(A.shape[0] // 2, None)], coords)


def from_eigen(values: np.ndarray, shapes: np.ndarray, coords: Coordinates) -> Spectrum:
    keep = values.imag > 0
    values, shapes = values[keep], shapes[:, keep]
    order = np.argsort(np.abs(values))
    values, shapes = values[order], shapes[:, order]
    mass, axial_mass = coords.mass, coords.axial_mass
    norm = np.real(np.einsum("ik,ij,jk->k", shapes.conj(), mass, shapes))
    shapes = shapes / np.sqrt(np.where(norm > 0, norm, 1.0))
    axial = np.real(np.einsum("ik,ij,jk->k", shapes.conj(), axial_mass, shapes))
    return Spectrum(values, shapes, axial, coords)
