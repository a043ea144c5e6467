"""Vectorised closed-loop stability of many points of the linear plants, without time simulation.

Per point the closed-loop matrix is formed and all of a batch's eigenvalues come from one
``np.linalg.eigvals`` over the stacked (N, n, n) array. Two loops (the sweep file's ``loop``):

* ``continuous``: plant + continuous observer-controller, eq. 34 with F = -G_c u_hat
  (controllers.analysis.continuous_closed_loop), the loop the paper analyses; no matrix
  exponential per point; abscissa = max Re(s).
* ``sampled``: the DigitalController's loop at its period on the exact ZOH plant, one-sample
  delay included (controllers.analysis.discrete_closed_loop), the loop whose abscissa the
  time-simulation path reports; abscissa = max log|z| / T. One expm per point.

The FE plant's model comes from spin pieces assembled once (FEPieces) and its matrices from the
FE plant's own builder (plants.fe_plant.fe_state_space). The modal plant is built as the harness
builds it (cached per plant configuration). The gain mismatches scale B and C.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass, replace
from types import SimpleNamespace

import numpy as np

from controllers.analysis import continuous_closed_loop, discrete_closed_loop
from controllers.runtime import DigitalController
from harness.closed_loop.runner import STABILITY_MARGIN, design_for
from harness.closed_loop.scenario import Scenario
from harness.sweep.spec import Point
from plants.beam import Beam
from plants.fe_model import FEModel, SpinPieces, damping_matrix, spin_pieces
from plants.fe_plant import FE_PLANT_ELEMENTS, ModalPlant, fe_state_space

CACHE_SIZE = 64  # plant configurations / designs kept per process


class LRU(OrderedDict):
    """A small least-recently-used cache: get(key, make) builds a missing entry with make()."""

    def __init__(self, size: int = CACHE_SIZE, on_evict=None) -> None:
        super().__init__()
        self.size, self.on_evict = size, on_evict

    def get_or_make(self, key, make):
        if key in self:
            self.move_to_end(key)
            return self[key]
        value = self[key] = make()
        if len(self) > self.size:
            _, old = self.popitem(last=False)
            if self.on_evict:
                self.on_evict(old)
        return value


_CONTROLLERS = LRU()
_MODAL = LRU()
_PIECES = LRU(4)


def controller_for(s: Scenario) -> DigitalController:
    key = (s.scheme, s.design_beam(), s.design_spin(), s.control_period, s.delay_samples)
    return _CONTROLLERS.get_or_make(key, lambda: DigitalController(design_for(s), s.control_period, s.delay_samples))


@dataclass(frozen=True)
class FEPieces:
    """The nominal FE beam's spin pieces, from which the FE model of any (eta, EI, rho A) plant is
    formed without re-assembly: with EI, EA scaled by e and rho A by r, M = r M0,
    K = e K_l + r Omega^2 K_spin and G = r Omega G_1."""

    pieces: SpinPieces

    @classmethod
    def assemble(cls, beam: Beam, elements: int = FE_PLANT_ELEMENTS) -> FEPieces:
        return cls(spin_pieces(beam, elements))

    def model(self, scenario: Scenario) -> FEModel:
        """The FE model FEPlant(scenario.plant_spec()) assembles, at constant spin."""
        spec, nominal = scenario.plant_spec(), scenario.design_beam()
        e, r = spec.beam.EI / nominal.EI, spec.beam.rho_A / nominal.rho_A
        omega, rest = spec.spin.omega, self.pieces.rest
        return replace(rest, beam=spec.beam, omega=omega, M=r * rest.M, K=e * rest.K + r * omega**2 * self.pieces.K_spin,
                       G=r * omega * self.pieces.G_unit, K_elastic=e * rest.K_elastic)


def plant_matrices(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of the linear plant the harness would build for ``scenario`` (gains not applied)."""
    if scenario.plant == "fe":
        pieces = _PIECES.get_or_make(scenario.design_beam(), lambda: FEPieces.assemble(scenario.design_beam()))
        fe = pieces.model(scenario)
        return fe_state_space(fe, damping_matrix(fe, zeta=scenario.damping, model=scenario.damping_model), scenario.plant_spec().layout)
    spec = scenario.plant_spec()
    plant = _MODAL.get_or_make(spec, lambda: ModalPlant(spec))
    return plant.A, plant.B, plant.C


def loop_matrix(point: Point) -> np.ndarray:
    """The point's closed-loop matrix (continuous state matrix or sampled transition matrix)."""
    s = point.scenario
    A, B, C = plant_matrices(s)
    loop = SimpleNamespace(A=A, B=B * s.actuator_gain, C=s.sensor_gain * C)  # what the controller sees
    if point.method == "continuous":
        return continuous_closed_loop(loop, design_for(s))
    return discrete_closed_loop(loop, controller_for(s))


def abscissae(matrices: list[np.ndarray], methods: list[str], periods: list[float]) -> np.ndarray:
    """Spectral abscissa [1/s] of each matrix; same-size matrices share one batched eigvals call."""
    out = np.empty(len(matrices))
    by_size: dict[int, list[int]] = {}
    for i, m in enumerate(matrices):
        by_size.setdefault(m.shape[0], []).append(i)
    for index in by_size.values():
        values = np.linalg.eigvals(np.stack([matrices[i] for i in index]))
        with np.errstate(divide="ignore"):  # a delay's zero poles: log 0 = -inf never sets the max
            for row, i in enumerate(index):
                v = values[row]
                out[i] = v.real.max() if methods[i] == "continuous" else np.log(np.abs(v)).max() / periods[i]
    return out


def stability_rows(points: list[Point]) -> list[dict]:
    """One result row per point; a point whose design or plant fails is a row with its error."""
    started = time.perf_counter()
    rows, matrices, ok = [], [], []
    for point in points:
        row = point.columns() | {"error": None}
        try:
            matrices.append(loop_matrix(point))
            ok.append(len(rows))
        except Exception as error:  # noqa: BLE001 - isolated per point, reported in its row
            row["error"] = f"{type(error).__name__}: {error}"
        rows.append(row)
    values = abscissae(matrices, [points[i].method for i in ok], [points[i].scenario.control_period for i in ok])
    for i, value in zip(ok, values, strict=True):
        rows[i] |= {"spectral_abscissa": float(value), "stable": bool(value <= STABILITY_MARGIN)}
    share = (time.perf_counter() - started) / max(len(points), 1)
    for row in rows:
        row["wall_s"] = share
    return rows
