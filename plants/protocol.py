"""The one small protocol every plant implements; the harness knows nothing else of a plant.

A plant is constructed from a :class:`PlantSpec` (beam, spin, control period, damping, layout),
``reset(initial)`` puts it on the spinning steady state plus the initial condition, and
``step(force)`` advances exactly one control period with the actuator forces held constant
(zero-order hold), applied perpendicular to the undeformed beam in the rotating frame.
Both return ``(measurement, info)`` in the Gymnasium manner: ``measurement`` holds the
transverse deflection at each sensor position in the rotating frame [m], ``info`` at least
``{"time": t}`` (reset's also ``"tip_force"`` [N] for a static start). ``snapshot()`` copies the
plant's state (a flat vector in the plant's own co-ordinates: cheap, the runner records one per
control step) and ``nodal_fields(snapshots)`` maps stacked snapshots to the transverse
displacement, slope and their rates at the design-mesh nodes (``spec.layout.field_x``) in the
rotating frame, for modal projection, after the run in one call. ``linearise()`` returns the
plant's own linear model about its spinning steady state (at the final spin rate of a spin-up), as
it integrates and as continuous physics (:class:`Linearisation`), from which the harness takes its
stability verdict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from plants.beam import DEFAULT_ETA, Beam, InputError, Layout, Spin
from plants.damping import DEFAULT_DAMPING_MODEL, check_damping_model

DEFAULT_CONTROL_PERIOD = 5e-5  # 20 kHz: Nyquist above every controlled mode at eta = 3
DEFAULT_TIP_LOAD = 10.0  # N; static tip load released at t = 0 (the paper's kind of start)
DIVERGENCE_BOUND = 0.5  # of the beam length, as a deflection: surely not linear any more


class PlantDiverged(RuntimeError):
    """The plant's state went non-finite, beyond the deflection bound, or its solver failed."""

    def __init__(self, plant: str, time: float, reason: str) -> None:
        super().__init__(f"{plant} plant diverged at t = {time:.6g} s: {reason}")
        self.plant = plant
        self.time = time
        self.reason = reason

    def __reduce__(self):  # pickled with its own arguments: a diverged run comes back from a worker process
        return type(self), (self.plant, self.time, self.reason)


@dataclass(frozen=True)
class PlantSpec:
    """Everything a plant is built from: physical data and interface, nothing of a controller."""

    beam: Beam = field(default_factory=Beam)
    spin: Spin = field(default_factory=lambda: Spin(DEFAULT_ETA * Beam().frequency_scale))
    control_period: float = DEFAULT_CONTROL_PERIOD
    damping_ratio: float = 0.0  # material damping ratio: in every mode, or on mode 1 (see damping_model)
    damping_model: str = DEFAULT_DAMPING_MODEL  # plants.damping.DAMPING_MODELS
    layout: Layout | None = None  # None: the default layout of this beam (fractions of its length)
    divergence_bound: float | None = None  # m; None: DIVERGENCE_BOUND times the beam length

    def __post_init__(self) -> None:
        if self.layout is None:
            object.__setattr__(self, "layout", Layout(length=self.beam.length))
        if not math.isclose(self.layout.length, self.beam.length, rel_tol=1e-12):
            raise InputError(f"the layout is for a {self.layout.length:g} m beam, the beam is {self.beam.length:g} m long")
        if self.divergence_bound is None:
            object.__setattr__(self, "divergence_bound", DIVERGENCE_BOUND * self.beam.length)
        if not (math.isfinite(self.control_period) and self.control_period > 0):
            raise InputError(f"control period must be a finite number > 0 s, got {self.control_period!r}")
        if not (math.isfinite(self.damping_ratio) and 0 <= self.damping_ratio < 1):
            raise InputError(f"damping ratio must be in [0, 1), got {self.damping_ratio!r}")
        check_damping_model(self.damping_model)
        self.beam.check_spin(self.spin)


@dataclass(frozen=True)
class TipLoad:
    """Static deflection under a transverse tip force, released at t = 0 (on top of the
    centrifugally stretched steady state). Each plant solves its own static problem."""

    force: float = DEFAULT_TIP_LOAD


@dataclass(frozen=True)
class TipDeflection:
    """Static deflection with the tip displaced ``deflection`` [m] transversely (rotating frame),
    held by a transverse tip force and released at t = 0. Each plant finds the force from its own
    static problem (linear or geometrically exact), so every plant starts from the same tip
    deflection and large ones show how the plants differ."""

    deflection: float


@dataclass(frozen=True)
class ModalDisplacement:
    """Initial displacement along a design mode: ``shape`` holds (w, w') at ``Layout.field_x``
    (shape (n_nodes, 2), metres and radians), zero initial rates. Plants interpolate it."""

    mode: int
    shape: np.ndarray


@dataclass(frozen=True)
class Impulse:
    """A transverse impulse [N s] at position x: initial velocities M^-1 * (J at x), each plant
    with its own mass matrix, zero initial displacement relative to the steady state."""

    x: float
    impulse: float = 0.01


InitialCondition = TipLoad | TipDeflection | ModalDisplacement | Impulse
TIP_FORCE_TOLERANCE = 1e-10  # relative tip-deflection error at which tip_force_for stops


def start_info(tip_force: float | None) -> dict:
    """reset()'s info: the time, and the tip force [N] holding a static start."""
    return {"time": 0.0} if tip_force is None else {"time": 0.0, "tip_force": tip_force}


def tip_force_for(deflection_under, target: float, plant: str) -> float:
    """The transverse tip force whose static tip deflection, ``deflection_under(force)`` from the
    plant's own static solution, is ``target`` [m]: secant iteration from the linear estimate."""
    if target == 0.0:
        return 0.0
    f0, f1 = 0.0, 1.0  # N; a secant step from these is the linear estimate
    y0, y1 = deflection_under(f0), deflection_under(f1)
    for _ in range(40):
        if y1 == y0:
            break
        f0, f1 = f1, f1 + (target - y1) * (f1 - f0) / (y1 - y0)
        y0, y1 = y1, deflection_under(f1)
        if abs(y1 - target) <= TIP_FORCE_TOLERANCE * abs(target):
            return float(f1)
    raise PlantDiverged(plant, 0.0, f"no static tip force found for a tip deflection of {target:g} m (reached {y1:g} m)")


@dataclass
class NodalField:
    """Transverse displacement w [m], slope w' [rad] and their rates at the design nodes,
    in the rotating frame, relative to the undeformed (straight) beam: arrays (..., n_nodes),
    one row per snapshot."""

    w: np.ndarray
    slope: np.ndarray
    w_rate: np.ndarray
    slope_rate: np.ndarray

    @classmethod
    def stacked(cls, values: np.ndarray) -> NodalField:
        """From (..., 4 n_nodes) rows [w, w', w_rate, w'_rate]."""
        return cls(*np.split(values, 4, axis=-1))

    def stack(self) -> np.ndarray:
        """(..., 4, n_nodes): w, w', w_rate, w'_rate."""
        return np.stack([self.w, self.slope, self.w_rate, self.slope_rate], -2)


def nodal_field(plant: Plant) -> NodalField:
    """The plant's nodal field now (one snapshot), arrays (n_nodes,)."""
    field = plant.nodal_fields(plant.snapshot()[None])
    return NodalField(field.w[0], field.slope[0], field.w_rate[0], field.slope_rate[0])


@dataclass(frozen=True)
class Linearisation:
    """A plant about its spinning steady state, in the plant's own state co-ordinates x.

    As integrated, over one control period with the force held: x_{k+1} = Phi x_k + Gamma F_k,
    y_k = C x_k. Where the plant has it, the continuous physics x' = A x + B F, y = C_physics x
    as well (its exact zero-order hold is what an ideal integrator would give; C_physics None: the
    same C). ``exact``: step() is the exact hold of that physics on the state snapshot() returns,
    with nothing else (no integrator, no nonlinearity, no time-varying spin), so a closed loop
    around the plant may run as one recurrence."""

    Phi: np.ndarray
    Gamma: np.ndarray
    C: np.ndarray
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    C_physics: np.ndarray | None = None
    exact: bool = False

    @property
    def output_physics(self) -> np.ndarray:
        return self.C if self.C_physics is None else self.C_physics


def mode_table(lam: np.ndarray, axial_lam: np.ndarray, scale: float, zeta: np.ndarray | None = None, **per_mode) -> dict:
    """The one format of every plant's modes(): bending lambda ascending, axial lambda apart,
    omega [rad/s], f [Hz], (where the plant knows it) the damping ratio of each bending mode and
    further per-mode values (e.g. what the integrator adds)."""
    lam = np.asarray(lam, float)
    omega = lam * scale
    table = {"lambda": lam.tolist(), "axial_lambda": np.asarray(axial_lam, float).tolist(),
             "omega_rad_s": omega.tolist(), "hz": (omega / (2 * math.pi)).tolist()}
    if zeta is not None:
        table["zeta"] = np.asarray(zeta, float).tolist()
    for key, values in per_mode.items():
        table[key] = [None if not np.isfinite(v) else float(v) for v in np.asarray(values, float)]
    return table


def masked(mass: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``mass`` on ``rows`` (and their columns) only: the part of a mass matrix on those co-ordinates."""
    keep = np.zeros(mass.shape[0], bool)
    keep[rows] = True
    return mass * np.outer(keep, keep)


@runtime_checkable
class Plant(Protocol):
    name: str
    spec: PlantSpec
    physics_step: float  # s; equals control_period for plants discretised exactly per period

    def reset(self, initial: InitialCondition, *, seed: int | None = None) -> tuple[np.ndarray, dict]: ...

    def step(self, force: np.ndarray) -> tuple[np.ndarray, dict]: ...

    def snapshot(self) -> np.ndarray: ...

    def nodal_fields(self, snapshots: np.ndarray) -> NodalField: ...

    def linearise(self) -> Linearisation: ...

    def physics_mass(self) -> tuple[np.ndarray, np.ndarray]: ...  # of linearise()'s q, and its axial part

    def close(self) -> None: ...


MAX_SEED = 2**63 - 1  # results store seeds as 64-bit integers (Parquet int64)
# Physics steps per control period at most: finer than 5 ns at the default 50 us period gains
# nothing over round-off, and a run's work is this many plant steps per control step.
MAX_SUBSTEPS = 10_000


def substeps_per_period(plant: str, control_period: float, physics_step: float) -> int:
    """Integer number of physics steps in one control period (dm_control's rule), checked once."""
    ratio = control_period / physics_step
    if not ratio <= MAX_SUBSTEPS:
        raise InputError(f"physics step {physics_step:g} s is {ratio:.3g} steps per control period "
                         f"{control_period:g} s; at most {MAX_SUBSTEPS} are allowed (physics step >= "
                         f"{control_period / MAX_SUBSTEPS:g} s)")
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise InputError(
            f"control period {control_period:g} s is not an integer multiple of the {plant} plant's "
            f"physics step {physics_step:g} s (ratio {ratio:.6g})"
        )
    return n


def check_finite(plant: str, time: float, deflection: np.ndarray, bound: float) -> None:
    """Raise PlantDiverged on NaN/Inf or a deflection beyond the bound. This runs every control
    step: on Python floats (0.3 us against numpy's reduction's 2.2 us); bound >= NaN is False."""
    if all(map(float(bound).__ge__, map(abs, np.asarray(deflection).ravel().tolist()))):
        return
    peak = np.abs(deflection).max()
    reason = "non-finite state" if not np.isfinite(peak) else f"deflection {peak:.3g} m beyond the bound {bound:g} m"
    raise PlantDiverged(plant, time, reason)
