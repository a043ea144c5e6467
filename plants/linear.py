"""Linear plants: the exact zero-order hold and a state-space plant behind the plant protocol."""

from __future__ import annotations

import functools

import numpy as np
from scipy import linalg

from plants.protocol import (
    Impulse,
    InitialCondition,
    Linearisation,
    ModalDisplacement,
    NodalField,
    PlantSpec,
    TipDeflection,
    TipLoad,
    check_finite,
    start_info,
    tip_force_for,
)


def zoh(A: np.ndarray, B: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of x' = A x + B u with u held over ``period``.

    The block matrix is balanced first: velocities and displacements differ in scale by
    omega_max (~1e6 1/s for the FE plant), and unbalanced expm loses ~1e-9 per step."""
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    balanced, (scale, _) = linalg.matrix_balance(block * period, permute=False, separate=True)
    E = linalg.expm(balanced) * scale[:, None] / scale[None, :]
    return E[:n, :n], E[:n, n:]


class LinearPlant:
    """A linear state-space plant behind the plant protocol.

    ``field`` maps the state to (w, w', w_rate, w'_rate) stacked at the design nodes;
    ``load(x)`` gives the input column of a unit transverse force at x; ``from_field`` maps a
    (w, w') nodal shape at the design nodes to a state with zero rates."""

    physics_step: float

    def __init__(self, name: str, spec: PlantSpec, A: np.ndarray, load, C: np.ndarray, field: np.ndarray, from_field) -> None:
        self.name = name
        self.spec = spec
        self.A = A
        self._load = functools.cache(load)  # a start or an actuator at the same x reuses it
        self.B = np.stack([self._load(x) for x in spec.layout.actuator_x], -1)
        self.C = C
        self.field = field
        self._from_field = from_field
        self.physics_step = spec.control_period
        self.Phi, self.Gamma = zoh(A, self.B, spec.control_period)
        self.state = np.zeros(A.shape[0])
        self.steps_taken = 0

    def initial_state(self, initial: InitialCondition) -> np.ndarray:
        if isinstance(initial, TipLoad):  # static: A x + b F = 0
            return -linalg.solve(self.A, self._load(self.spec.beam.length) * initial.force)
        if isinstance(initial, Impulse):  # x jumps by b J
            return self._load(initial.x) * initial.impulse
        if isinstance(initial, ModalDisplacement):
            return self._from_field(np.asarray(initial.shape, float))
        if isinstance(initial, TipDeflection):
            return self.initial_state(TipLoad(self.start_force(initial)))
        raise TypeError(f"unknown initial condition {initial!r}")

    def start_force(self, initial: InitialCondition) -> float | None:
        """The tip force holding a static start [N] (for a tip deflection, by the plant's own static
        solution); None for the other starts."""
        if isinstance(initial, TipDeflection):
            return tip_force_for(lambda f: self.tip_deflection(self.initial_state(TipLoad(f))), initial.deflection, self.name)
        return float(initial.force) if isinstance(initial, TipLoad) else None

    def reset(self, initial: InitialCondition, *, seed: int | None = None) -> tuple[np.ndarray, dict]:
        self.state = self.initial_state(initial)
        self.steps_taken = 0
        return self.C @ self.state, start_info(self.start_force(initial))

    def step(self, force: np.ndarray) -> tuple[np.ndarray, dict]:
        self.state = self.Phi @ self.state + self.Gamma @ force
        self.steps_taken += 1
        y = self.C @ self.state
        check_finite(self.name, self.time, y, self.spec.divergence_bound)
        return y, {"time": self.time}

    def tip_deflection(self, state: np.ndarray) -> float:
        """Transverse deflection of the tip (the last design node) in ``state`` [m]."""
        return float(self.field[self.field.shape[0] // 4 - 1] @ state)

    @property
    def time(self) -> float:
        return self.steps_taken * self.spec.control_period

    def snapshot(self) -> np.ndarray:
        return self.state.copy()

    def nodal_fields(self, snapshots: np.ndarray) -> NodalField:
        return NodalField.stacked(snapshots @ self.field.T)

    def linearise(self) -> Linearisation:
        """Exact: the plant is its own linear model, stepped by its exact ZOH."""
        return Linearisation(Phi=self.Phi, Gamma=self.Gamma, C=self.C, A=self.A, B=self.B, exact=True)

    def close(self) -> None:
        pass
