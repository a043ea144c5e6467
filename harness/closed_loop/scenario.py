"""A scenario: everything one closed-loop run is made from, as plain values (hashable for sweeps).

The design is always made from the nominal model; the mismatch factors perturb the plant only."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields, replace

from controllers.design import PLANT_MODES, SCHEMES
from plants.beam import DEFAULT_ETA, Beam, InputError, Layout, Spin
from plants.damping import DEFAULT_DAMPING_MODEL, check_damping_model
from plants.protocol import DEFAULT_CONTROL_PERIOD, DEFAULT_TIP_LOAD, Impulse, InitialCondition, ModalDisplacement, PlantSpec, TipLoad
from plants.registry import PLANTS



@dataclass(frozen=True)
class Scenario:
    plant: str = "fe"
    scheme: str = "rotating"
    damping: float = 0.02  # plant material damping ratio
    damping_model: str = DEFAULT_DAMPING_MODEL  # modal | kelvin-voigt | mass (plants.damping)
    duration: float = 0.5  # s
    initial: str = "tip-load"  # tip-load[:F] | mode:K | impulse:NODE
    eta: float = DEFAULT_ETA
    spin_up: float = 0.0  # s of quintic spin-up from rest (0: constant spin)
    control_period: float = DEFAULT_CONTROL_PERIOD
    physics_step: float | None = None  # Exudyn and MuJoCo only; None: the plant's default
    delay_samples: int = 0
    saturation: float | None = None  # N
    sensor_noise: float = 0.0  # m RMS, white, seeded
    ei_factor: float = 1.0  # plant EI / design EI
    rho_a_factor: float = 1.0  # plant rho A / design rho A
    spin_error: float = 0.0  # plant Omega = (1 + spin_error) * design Omega
    actuator_gain: float = 1.0
    sensor_gain: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise InputError(f"plant must be one of {', '.join(PLANTS)}, got {self.plant!r}")
        if self.scheme not in SCHEMES:
            raise InputError(f"scheme must be one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        _check(self.damping >= 0 and self.damping < 1, "damping", self.damping, "in [0, 1)")
        check_damping_model(self.damping_model)
        _check(self.duration > 0, "duration", self.duration, "> 0 s")
        _check(self.eta >= 0, "eta", self.eta, ">= 0")
        _check(self.spin_up >= 0, "spin-up time", self.spin_up, ">= 0 s")
        _check(self.control_period > 0, "control period", self.control_period, "> 0 s")
        _check(self.physics_step is None or self.physics_step > 0, "physics step", self.physics_step, "> 0 s")
        if self.physics_step is not None and self.plant in ("fe", "modal"):
            raise InputError(f"a physics step applies to the exudyn and mujoco plants only; "
                             f"the {self.plant} plant is exact per control period")
        _check(self.delay_samples in (0, 1), "delay samples", self.delay_samples, "0 or 1")
        _check(self.saturation is None or self.saturation > 0, "saturation", self.saturation, "> 0 N (or none)")
        _check(self.sensor_noise >= 0, "sensor noise", self.sensor_noise, ">= 0 m")
        for name in ("ei_factor", "rho_a_factor", "actuator_gain", "sensor_gain"):
            _check(getattr(self, name) > 0, name.replace("_", " "), getattr(self, name), "> 0")
        _check(self.spin_error > -1, "spin error", self.spin_error, "> -1")
        self.initial_condition()  # parse now: bad input fails before any work

    @property
    def steps(self) -> int:
        return max(1, round(self.duration / self.control_period))

    def design_beam(self) -> Beam:
        return Beam()

    def design_spin(self) -> Spin:
        return Spin(self.eta * self.design_beam().frequency_scale)

    def plant_spec(self) -> PlantSpec:
        nominal = self.design_beam()
        beam = replace(nominal, bending_stiffness=nominal.EI * self.ei_factor, mass_per_length=nominal.rho_A * self.rho_a_factor,
                       axial_stiffness=nominal.EA * self.ei_factor)
        spin = Spin(self.design_spin().omega * (1 + self.spin_error), ramp_time=self.spin_up)
        return PlantSpec(beam=beam, spin=spin, control_period=self.control_period, damping_ratio=self.damping,
                         damping_model=self.damping_model, layout=Layout())

    def initial_condition(self) -> InitialCondition:
        kind, _, value = self.initial.partition(":")
        layout = Layout()
        try:
            if kind == "tip-load":
                return TipLoad(float(value) if value else DEFAULT_TIP_LOAD)
            if kind == "impulse":
                node = int(value)
                if not 2 <= node <= layout.design_elements + 1:
                    raise ValueError
                return Impulse(x=layout.node_x(node))
            if kind == "mode":
                mode = int(value)
                if not 1 <= mode <= PLANT_MODES:
                    raise ValueError
                return ModalDisplacement(mode=mode, shape=mode_shape(self.design_beam(), self.design_spin(), mode))
        except ValueError:
            pass
        raise InputError(
            f"initial condition must be tip-load[:FORCE_N], mode:K (K in 1..{PLANT_MODES}) or "
            f"impulse:NODE (NODE in 2..{layout.design_elements + 1}), "
            f"got {self.initial!r}"
        )

    def plant_options(self) -> dict:
        return {} if self.physics_step is None else {"physics_step": self.physics_step}

    def key(self) -> dict:
        """Every field by name (flat values: no deep copy, as asdict makes; a sweep row per point)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _check(ok: bool, name: str, value, allowed: str) -> None:
    if not ok or (isinstance(value, float) and not math.isfinite(value)):
        raise InputError(f"{name} must be {allowed}, got {value!r}")


MODE_TIP_DEFLECTION = 1e-3  # m: a mode:K start has this tip deflection


@functools.lru_cache(maxsize=32)
def mode_shape(beam: Beam, spin: Spin, mode: int):
    """(w, w') of rotating design mode K at the design nodes, scaled to a 1 mm tip deflection
    (cached: a scenario parses its initial condition when made and again when run)."""
    import numpy as np

    from controllers.design import design_model

    layout = Layout()
    model = design_model(beam, spin.omega, layout, PLANT_MODES, layout.design_elements)
    fe = model.fe
    phi = model.shapes[:, mode - 1]
    w = np.concatenate([[0.0], phi[fe.w_dofs]])
    slope = np.concatenate([[0.0], phi[fe.slope_dofs]])
    scale = MODE_TIP_DEFLECTION / w[-1]
    shape = np.stack([w * scale, slope * scale], -1)
    shape.setflags(write=False)  # shared by every scenario with this start
    return shape
