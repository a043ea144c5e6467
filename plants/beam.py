"""Physical description of the beam and its spin: the only data every plant shares."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

PLANES = ("inplane", "flapwise")
DEFAULT_ETA = 3.0  # the paper's example spin, Omega / sqrt(EI / (rho A L^4))
DESIGN_ELEMENTS = 12  # the paper's design mesh


class InputError(ValueError):
    """A user-supplied value outside its allowed range (reported as one line, exit status 2)."""


def require_positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Beam:
    """Uniform cantilever clamped to a rigid hub.

    Defaults are the paper's example: steel, L = 1 m, section 36.96 mm deep in the plane of
    rotation and 3.447 mm thick, so rho*A ~ 1.0 kg/m and sqrt(EI/(rho A L^4)) = 55.2 1/s.
    ``bending_stiffness``, ``axial_stiffness`` and ``mass_per_length`` override the values
    derived from the section when given.
    """

    length: float = 1.0
    youngs_modulus: float = 210e9
    density: float = 7850.0
    depth: float = 0.03696  # in the plane of rotation (lead-lag bending uses depth^3)
    thickness: float = 0.003447  # along the spin axis (flapwise bending uses thickness^3)
    hub_radius: float = 0.0
    bending_stiffness: float | None = None  # EI for the chosen plane [N m^2]
    axial_stiffness: float | None = None  # EA [N]
    mass_per_length: float | None = None  # rho*A [kg/m]
    plane: str = "inplane"

    def __post_init__(self) -> None:
        for name in ("length", "youngs_modulus", "density", "depth", "thickness"):
            require_positive(name, getattr(self, name))
        for name in ("bending_stiffness", "axial_stiffness", "mass_per_length"):
            if getattr(self, name) is not None:
                require_positive(name, getattr(self, name))
        if not (math.isfinite(self.hub_radius) and self.hub_radius >= 0):
            raise InputError(f"hub_radius must be a finite number >= 0, got {self.hub_radius!r}")
        if self.plane not in PLANES:
            raise InputError(f"plane must be one of {', '.join(PLANES)}, got {self.plane!r}")

    @property
    def area(self) -> float:
        return self.depth * self.thickness

    @property
    def second_moment(self) -> float:
        """Second moment of area for bending in the chosen plane [m^4]."""
        bent, other = (self.depth, self.thickness) if self.plane == "inplane" else (self.thickness, self.depth)
        return other * bent**3 / 12.0

    @property
    def EI(self) -> float:
        return self.bending_stiffness if self.bending_stiffness is not None else self.youngs_modulus * self.second_moment

    @property
    def EA(self) -> float:
        return self.axial_stiffness if self.axial_stiffness is not None else self.youngs_modulus * self.area

    @property
    def rho_A(self) -> float:
        return self.mass_per_length if self.mass_per_length is not None else self.density * self.area

    @property
    def frequency_scale(self) -> float:
        """sqrt(EI / (rho A L^4)) [1/s]: lambda = omega / scale, eta = Omega / scale."""
        return math.sqrt(self.EI / (self.rho_A * self.length**4))

    def with_plane(self, plane: str) -> Beam:
        return replace(self, plane=plane)


def smoothstep5(s: float) -> tuple[float, float, float]:
    """Quintic ramp 0 -> 1 on s in [0, 1] and its first two derivatives (C2 at both ends)."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    return (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3)


@dataclass(frozen=True)
class Spin:
    """Hub rotation about the fixed axis: constant ``omega`` [rad/s], or a quintic spin-up
    from rest to ``omega`` over ``ramp_time`` seconds (theta, Omega and alpha continuous)."""

    omega: float
    ramp_time: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.omega) and self.omega >= 0):
            raise InputError(f"spin rate must be a finite number >= 0 rad/s, got {self.omega!r}")
        if not (math.isfinite(self.ramp_time) and self.ramp_time >= 0):
            raise InputError(f"spin-up ramp time must be a finite number >= 0 s, got {self.ramp_time!r}")

    @property
    def constant(self) -> bool:
        return self.ramp_time == 0.0

    def rate(self, t: float) -> float:
        """Omega(t) [rad/s]."""
        return self.omega if self.constant else self.omega * smoothstep5(t / self.ramp_time)[0]

    def acceleration(self, t: float) -> float:
        """dOmega/dt [rad/s^2]."""
        return 0.0 if self.constant else self.omega * smoothstep5(t / self.ramp_time)[1] / self.ramp_time

    def angle(self, t: float) -> float:
        """theta(t) [rad] with theta(0) = 0; while ramping, the integral of the quintic rate."""
        if self.constant:
            return self.omega * t
        s = min(max(t / self.ramp_time, 0.0), 1.0)
        ramped = self.ramp_time * (2.5 * s**4 - 3 * s**5 + s**6)
        return self.omega * (ramped + max(t - self.ramp_time, 0.0))


def spin_from(beam: Beam, *, eta: float | None = None, rpm: float | None = None, omega: float | None = None) -> Spin:
    """Spin given by exactly one of eta (nondimensional), rpm or omega [rad/s]; default DEFAULT_ETA."""
    given = [v is not None for v in (eta, rpm, omega)]
    if sum(given) > 1:
        raise InputError("give only one of --eta, --rpm, --omega")
    if rpm is not None:
        return Spin(rpm * 2 * math.pi / 60)
    if omega is not None:
        return Spin(omega)
    value = DEFAULT_ETA if eta is None else eta
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"eta must be a finite number >= 0, got {value!r}")
    return Spin(value * beam.frequency_scale)


@dataclass(frozen=True)
class Layout:
    """Where the actuators, sensors and design-mesh nodes sit (positions x from the root [m]).

    Defaults: the paper's 12-element design mesh, actuator at node 3 (x = L/6), tip sensor
    (node 13)."""

    length: float = 1.0
    design_elements: int = DESIGN_ELEMENTS
    actuator_nodes: tuple[int, ...] = (3,)
    sensor_nodes: tuple[int, ...] = (13,)

    def node_x(self, node: int) -> float:
        """Paper node numbering: node 1 at the clamp, node design_elements+1 at the tip."""
        return self.length * (node - 1) / self.design_elements

    @property
    def actuator_x(self) -> tuple[float, ...]:
        return tuple(self.node_x(n) for n in self.actuator_nodes)

    @property
    def sensor_x(self) -> tuple[float, ...]:
        return tuple(self.node_x(n) for n in self.sensor_nodes)

    @property
    def field_x(self) -> tuple[float, ...]:
        """Design-mesh node positions, clamp included."""
        return tuple(self.node_x(n) for n in range(1, self.design_elements + 2))
