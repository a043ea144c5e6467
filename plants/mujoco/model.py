"""The chain: its discretisation (rigid-finite-element split), its MJCF, the compiled model with
its material damping (plants.mujoco)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from plants.beam import MAX_SEGMENTS, Beam, InputError
from plants.damping import damping_matrix
from plants.mujoco.analysis import ChainLinearisation, chain_modes, linearise
from plants.mujoco.calls import _MUJOCO
from plants.protocol import (
    PlantSpec,
)
from plants.registry import PLANTS

DEFAULT_SEGMENTS = 24  # modes 1-4 within +0.34 % of the FE model at eta = 0 and 3 (convergence study)
DEFAULT_INTEGRATOR = "Euler"  # symplectic, no numerical damping, cheapest per step (integrator study)
C_HUB = 1e8  # N m s: hub speed-loop gain (as damping)
J_HUB = 1e6  # kg m^2: hub armature, a flywheel against the beam's reaction torque
_EULERDAMP = int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)

INTEGRATORS = {name: getattr(mujoco.mjtIntegrator, f"mjINT_{name.upper()}") for name in PLANTS["mujoco"].integrators}

_BAD_STATE = [
    int(w)
    for w in (
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADQACC,
        mujoco.mjtWarning.mjWARN_BADCTRL,  # MuJoCo would zero all ctrl, the hub drive included
    )
]
# Bending plane -> (hub-frame axis of the transverse deflection, beam hinge axis): a positive
# joint angle deflects the beam along +that axis; the spin is about z either way.
TRANSVERSE = {"inplane": (1, "0 0 1"), "flapwise": (2, "0 -1 0")}
_STEP_EPS = 1e-7  # mjd_transitionFD's perturbation of the one-step map (centred)
_NEWTON_TOL = 1e-12  # relative joint-angle update that ends the static solve


def check_segments(segments) -> int:
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)) or not 2 <= segments <= MAX_SEGMENTS:
        raise InputError(f"segment count must be an integer in 2..{MAX_SEGMENTS}, got {segments!r}")
    return int(segments)


@dataclass(frozen=True)
class Chain:
    """Geometry of the RFE chain: spring positions and rigid-body lengths from the root."""

    length: float
    spring_x: np.ndarray  # (N,) x of joint j, where body j starts
    body_length: np.ndarray  # (N,) l, ..., l, l/2
    stiffness: np.ndarray  # (N,) EI / l

    @classmethod
    def rfe(cls, spec: PlantSpec, segments: int) -> Chain:
        check_segments(segments)
        beam = spec.beam
        L = beam.length
        l = L / segments
        spring_x = (np.arange(segments) + 0.5) * l
        if beam.uniform:
            stiffness = np.full(segments, beam.EI / l)
        else:  # division j's compliance int dx / EI(x) in one spring: the divisions in series
            stiffness = 1.0 / _integrate(lambda x: 1.0 / beam.span(x)[1], np.arange(segments) * l, l)
        return cls(L, spring_x, np.diff(np.append(spring_x, L)), stiffness)

    def inertia(self, beam: Beam) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each body's mass, centre of mass from its joint and I_zz about that centre, from the
        beam's rho A (a uniform rod's m l^2 / 12 where it is uniform)."""
        ln = self.body_length
        if beam.uniform:
            mass = beam.rho_A * ln
            return mass, ln / 2, mass * ln**2 / 12
        x0 = self.spring_x

        def rho_A(x):
            return beam.span(x)[0]

        mass = _integrate(rho_A, x0, ln)
        centre = _integrate(lambda x: rho_A(x) * x, x0, ln) / mass - x0
        second = _integrate(lambda x: rho_A(x) * x**2, x0, ln) / mass - (x0 + centre) ** 2
        return mass, centre, mass * second

    @property
    def segments(self) -> int:
        return len(self.spring_x)

    def locate(self, x: float) -> tuple[int, float]:
        """Body holding material point x and x's offset from that body's joint; body -1 is the
        half division welded to the hub."""
        if not (0.0 <= x <= self.length * (1 + 1e-12)):
            raise InputError(f"position x = {x!r} m lies outside the beam [0, {self.length:g}] m")
        j = int(np.searchsorted(self.spring_x, x, side="right")) - 1
        return j, float(x - self.spring_x[j] if j >= 0 else x)

    def levers(self, x: np.ndarray) -> np.ndarray:
        """(len(x), N) with w(x) = levers @ sin(phi), phi the bodies' angles in the rotating frame."""
        rows = np.zeros((len(x), self.segments))
        for k, xk in enumerate(x):
            j, offset = self.locate(float(xk))
            if j >= 0:
                rows[k, :j] = self.body_length[:j]
                rows[k, j] = offset
        return rows


def _integrate(f, start: np.ndarray, length: np.ndarray | float, points: int = 8) -> np.ndarray:
    """int_start^(start + length) f(x) dx per interval, 8-point Gauss on each of 4 equal pieces
    (section tables are piecewise linear: a body or division crossing a station is not exact)."""
    s, w = np.polynomial.legendre.leggauss(points)
    pieces = 4
    start, length = np.broadcast_arrays(np.asarray(start, float), np.asarray(length, float))
    h = length / pieces
    x = start[:, None, None] + h[:, None, None] * (np.arange(pieces)[None, :, None] + 0.5 * (s + 1)[None, None, :])
    return np.sum(f(x) * (0.5 * w), axis=(1, 2)) * h


def _tip_body(beam: Beam, tip: float) -> str:
    """The tip body, welded to the last segment at its end ``tip`` [m from its joint]: mass, centre
    tip_offset beyond the tip, inertia tip_inertia about both axes across the beam and none along it
    (Beam's convention)."""
    if not beam.has_tip_body:
        return ""
    J = float(beam.tip_inertia)
    return (f'<body name="tip" pos="{tip!r} 0 0"><inertial pos="{float(beam.tip_offset)!r} 0 0" '
            f'mass="{float(beam.tip_mass)!r}" diaginertia="{0.0!r} {J!r} {J!r}"/></body>')


def _mjcf(spec: PlantSpec, chain: Chain, integrator: str) -> str:
    """MJCF of hub + chain generated from the beam data; beam damping is set afterwards."""
    lay = spec.layout
    direction, hinge = TRANSVERSE[spec.beam.plane]
    gear = " ".join("1" if i == direction else "0" for i in range(6))
    points = {f"act{i}": x for i, x in enumerate(lay.actuator_x)}
    points |= {f"sen{i}": x for i, x in enumerate(lay.sensor_x)}
    sites: dict[int, str] = {}
    for name, x in points.items():
        j, offset = chain.locate(x)
        sites[j] = sites.get(j, "") + f'<site name="{name}" pos="{offset!r} 0 0"/>'

    bodies = ""
    masses, centres, inertias = chain.inertia(spec.beam)
    for j in reversed(range(chain.segments)):  # build inside out: each body wraps its successors
        ln = float(chain.body_length[j])
        mass, centre = float(masses[j]), float(centres[j])
        inertia = float(inertias[j])  # isotropic: only the hinge axis's acts, and it passes MuJoCo's triangle check
        pos = float(spec.beam.hub_radius + chain.spring_x[0] if j == 0 else chain.body_length[j - 1])
        if j == chain.segments - 1:
            bodies = _tip_body(spec.beam, ln)
        bodies = (
            f'<body name="b{j}" pos="{pos!r} 0 0">'
            f'<joint name="j{j}" type="hinge" axis="{hinge}" stiffness="{float(chain.stiffness[j])!r}"/>'
            f'<inertial pos="{centre!r} 0 0" mass="{mass!r}" diaginertia="{inertia!r} {inertia!r} {inertia!r}"/>'
            f"{sites.get(j, '')}{bodies}</body>"
        )
    actuators = "".join(
        f'<general name="u{i}" site="act{i}" refsite="hubref" gear="{gear}"/>' for i in range(len(lay.actuator_x))
    )
    sensors = "".join(
        f'<framepos name="y{i}" objtype="site" objname="sen{i}" reftype="site" refname="hubref"/>'
        for i in range(len(lay.sensor_x))
    )
    # No contacts, limits or equalities: the constraint stage is disabled (2.5 % of a step).
    # The hub motor's gear is C_HUB so that ctrl ~ Omega stays below MuJoCo's 1e10 "bad ctrl" limit.
    return f"""<mujoco model="rotating_beam">
  <compiler angle="radian"/>
  <option timestep="{spec.control_period!r}" integrator="{integrator}" gravity="0 0 0">
    <flag contact="disable" constraint="disable" autoreset="disable"/>
  </option>
  <worldbody>
    <body name="hub">
      <joint name="hub" type="hinge" axis="0 0 1" damping="{C_HUB!r}" armature="{J_HUB!r}"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <site name="hubref"/>{sites.get(-1, "")}
      {bodies}
    </body>
  </worldbody>
  <actuator><motor name="spin" joint="hub" gear="{C_HUB!r}" ctrllimited="false"/>{actuators}</actuator>
  <sensor>{sensors}</sensor>
</mujoco>"""


@dataclass(frozen=True)
class ChainModel:
    """A compiled chain, its material damping and its linearisation at spec.spin.omega."""

    chain: Chain
    model: mujoco.MjModel
    linearisation: ChainLinearisation  # material damping included in C
    damping: np.ndarray  # D of the spec's damping law in the beam joints [N m s]
    explicit_ratio: float  # modal ratio of the explicitly integrated (passive-force) damping on the top mode
    passive: np.ndarray | None  # D where it acts in the passive forces (a matrix law); None: joint damping or none


def build(spec: PlantSpec, segments: int = DEFAULT_SEGMENTS, integrator: str = DEFAULT_INTEGRATOR) -> ChainModel:
    if integrator not in INTEGRATORS:
        raise InputError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    chain = Chain.rfe(spec, segments)
    with _MUJOCO:
        model = mujoco.MjModel.from_xml_string(_mjcf(spec, chain, integrator))
    lin = linearise(model, spec.spin.omega)
    D = damping_matrix(spec.damping_model, spec.damping_ratio, lin.M, lin.K, np.diag(chain.stiffness))
    explicit, passive = 0.0, None
    if spec.damping_model == "kelvin-voigt":
        model.dof_damping[1:] = np.diag(D)  # diagonal: beta k_j
    elif D.any():
        passive = D
        omega, phi = chain_modes(lin)
        explicit = float(phi[:, -1] @ D @ phi[:, -1] / (2 * omega[-1]))
    if not model.dof_damping[1:].any():
        # Only the hub is damped then, and C_HUB h / J_HUB ~ 1e-3 is stable explicitly: skipping
        # Euler's implicit-damping factorisation of M + h D saves 20 % (N = 24) to 33 % (N = 48).
        model.opt.disableflags |= _EULERDAMP
    damped = ChainLinearisation(lin.M, lin.C + D, lin.K, lin.hub_inertia)
    return ChainModel(chain, model, damped, D, explicit, passive)
