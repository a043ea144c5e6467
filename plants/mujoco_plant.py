"""MuJoCo plant: the beam as a hinge chain of rigid segments on a prescribed-speed hub.

Discretisation (rigid-finite-element split): N equal divisions of length l = L/N; a torsional
spring k = EI/l sits at the middle of each division, x_j = (j + 1/2) l, and the rigid bodies run
from spring to spring, so a half division stays welded to the hub (it is left out: a prescribed
hub makes it inert) and the last body is a half division ending at the tip. Each body carries
its share of rho*A: mass rho*A*len, centre at its middle, I_zz = m len^2/12 (Euler-Bernoulli, no
section rotary inertia, as the FE model). This split converges as O(1/N^2), from above; a
spring at the start of every division would carry a whole division of root compliance and
converge only as O(1/N). For in-plane (lead-lag) bending all hinges turn about the spin axis z;
for beam.plane == "flapwise" about the hub-frame -y axis. The segments are axially rigid
(inextensible: no Coriolis coupling at linear order).

Hub: a hinge about z with huge damping C_HUB and armature J_HUB, driven by the torque
C_HUB * Omega(t) + J * dOmega/dt: a flywheel whose speed loop (time constant J_HUB / C_HUB =
10 ms, C_HUB h / J_HUB ~ 1e-3, stable explicit or implicit) holds the hub within 5e-8 rad/s of
Omega and adds < 1e-7 damping to mode 1 (a soft speed servo would damp it by percents). The beam
starts on the exact relative equilibrium: straight, hub at Omega(0), zero relative velocities.

Interface: one site actuator per actuator position with refsite on the hub and gear along the
hub-frame transverse axis (y in-plane, z flapwise: perpendicular to the undeformed beam in the
rotating frame), one framepos sensor per sensor position relative to the hub site; its
transverse component is the deflection.

Material damping (plants.damping, built from the chain's own prescribed-hub linearisation: joint
mass matrix M, tangent stiffness K, joint springs diag(k) as the material stiffness), relative
to the hub, so it acts in every physics step on the motion relative to the rotating frame:
``kelvin-voigt`` as joint damping c_j = beta k_j (implicit in Euler); ``modal`` and ``mass`` as the
full damping matrix D in MuJoCo's passive forces, qfrc_passive -= D qvel on the beam joints,
added at the end of mj_passive by a passive-force callback (mjcb_passive). This module installs
it around its own stepping, inverse-dynamics and mjd_transitionFD calls only (MuJoCo refuses to
compile any model while a Python callback is installed; these calls and compiles take turns
across threads, see _MUJOCO), and it acts inside them only: a mj_step called on the model from
outside the plant runs undamped. Explicit in Euler
(joint damping is implicit); the default step keeps the damped bound. It replaces one fixed
tendon per eigenvector of D, the same force to round-off: MuJoCo spends about 0.6 us per tendon
and step, so 24 tendons made the step 2.3 times the Kelvin-Voigt one at N = 24; the callback
costs about 4 us per step (benches/bench_damping.py measures both).
Without material damping there is none at all (no numerical damping either: symplectic Euler).

Linearisation (the protocol's): as integrated, MuJoCo's own one-step Jacobian (mjd_transitionFD)
composed over the substeps with the force held; as physics, the continuous prescribed-hub model
M q'' + (C + D) q' + K q = J^T F from central differences of MuJoCo's inverse dynamics.
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy import linalg

from plants import hermite, protocol
from plants.beam import MAX_SEGMENTS, Beam, InputError, require_positive
from plants.damping import damping_matrix
from plants.paper_data import PAPER_MODES
from plants.registry import PLANTS
from plants.linearisation import hold, mode_damping, second_order
from plants.protocol import (
    Impulse,
    InitialCondition,
    ModalDisplacement,
    NodalField,
    PlantDiverged,
    PlantSpec,
    TipDeflection,
    TipLoad,
    check_finite,
    mode_table,
    start_info,
    substeps_per_period,
    tip_force_for,
)

DEFAULT_SEGMENTS = 24  # modes 1-4 within +0.34 % of the FE model at eta = 0 and 3 (convergence study)
DEFAULT_INTEGRATOR = "Euler"  # symplectic, no numerical damping, cheapest per step (integrator study)
C_HUB = 1e8  # N m s: hub speed-loop gain (as damping)
J_HUB = 1e6  # kg m^2: hub armature, a flywheel against the beam's reaction torque
_EULERDAMP = int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
STEP_MARGIN = 0.9  # default physics step keeps omega_max * h at 90 % of the stability bound

INTEGRATORS = {name: getattr(mujoco.mjtIntegrator, f"mjINT_{name.upper()}") for name in PLANTS["mujoco"].integrators}
# Largest omega*h on the imaginary axis: joint stiffness is explicit in all but "discrete".
STABILITY_BOUND = {
    "Euler": 2.0,
    "implicitfast": 2.0,
    "implicit": 2.0,
    "RK4": 2.0 * math.sqrt(2.0),
    "discrete": math.inf,
}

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
_FD_EPS = 1e-6  # rad, rad/s: central differences of MuJoCo's forces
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
    # The hub motor's gear is C_HUB so that ctrl ~ Omega stays below MuJoCo's 1e10 "bad ctrl" limit.
    return f"""<mujoco model="rotating_beam">
  <compiler angle="radian"/>
  <option timestep="{spec.control_period!r}" integrator="{integrator}" gravity="0 0 0">
    <flag contact="disable" autoreset="disable"/>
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
class Linearisation:
    """Prescribed-hub linearisation in the beam joints: M q'' + C q' + K q = Q."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    hub_inertia: float  # hub-axis inertia of hub + armature + straight beam [kg m^2]


def linearise(model: mujoco.MjModel, omega: float, calls=None) -> Linearisation:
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
    return Linearisation(full[1:, 1:], C / (2 * _FD_EPS), K / (2 * _FD_EPS), float(full[0, 0]))


def undamped_modes(lin: Linearisation) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies [rad/s] ascending and mass-normalised shapes of (K, M)."""
    lam, phi = linalg.eigh(0.5 * (lin.K + lin.K.T), lin.M)
    return np.sqrt(np.maximum(lam, 0.0)), phi


def default_physics_step(control_period: float, omega_max: float, integrator: str, zeta_max: float = 0.0) -> float:
    """Largest step dividing the control period with omega_max h <= STEP_MARGIN * bound; explicit
    damping of ratio zeta_max on the top mode lowers Euler's bound to 2 (sqrt(1 + zeta^2) - zeta)."""
    bound = STABILITY_BOUND[integrator]
    if integrator == "Euler":
        bound *= math.sqrt(1 + zeta_max**2) - zeta_max
    n = max(1, math.ceil(control_period * omega_max / (STEP_MARGIN * bound)))
    return control_period / n


_current = threading.local()  # .entry: (D on the beam joints, D qvel) of the thread's damped call, or None


def _passive(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """mjcb_passive: the damping matrix of the calling thread's damped call (MuJoCo calls it in
    the thread that steps) on the beam joints, none elsewhere (MuJoCo's own products: 1.4 us less
    per step than numpy's). Read per thread, not per model address: a freed model's address is
    reused by the next one, and its finaliser may run after that one is made."""
    entry = getattr(_current, "entry", None)
    if entry is not None:
        D, force = entry
        mujoco.mju_mulMatVec(force, D, data.qvel[1:])
        mujoco.mju_subFrom(data.qfrc_passive[1:], force)


# mjcb_passive is one per process, and a multi-threaded Dask worker steps several plants at once.
# Measured: with the callback installed while another thread builds a plant (compile, then its
# linearisation's inverse dynamics), a damped run in a third thread drifts by 1e-4 of its tip
# history, although every call saw its own data and the counts of installs balanced. So this
# module's MuJoCo calls that run mj_passive, and its compiles (MuJoCo refuses to compile while a
# Python callback is installed), take turns in the process: one at a time, the callback installed
# for a damped call only and removed before the next.
_MUJOCO = threading.Lock()


class _Calls:
    """Context for MuJoCo calls that run mj_passive (step, forward, inverse, transition
    derivatives), one at a time in the process (_MUJOCO): with ``passive`` (a damping matrix on the beam joints) in the
    passive forces, or none (then no idle Python call per physics step either: 8 % at N = 24).
    Never nested. Reusable, and cheap enough for every control period."""

    __slots__ = ("entry",)

    def __init__(self, passive: np.ndarray | None = None) -> None:
        self.entry = None if passive is None else (np.ascontiguousarray(passive), np.empty(len(passive)))

    def __enter__(self) -> None:
        _MUJOCO.acquire()
        if self.entry is not None:
            _current.entry = self.entry
            mujoco.set_mjcb_passive(_passive)

    def __exit__(self, *exc) -> None:
        if self.entry is not None:
            mujoco.set_mjcb_passive(None)
            _current.entry = None
        _MUJOCO.release()


_UNDAMPED = _Calls()


@dataclass(frozen=True)
class ChainModel:
    """A compiled chain, its material damping and its linearisation at spec.spin.omega."""

    chain: Chain
    model: mujoco.MjModel
    linearisation: Linearisation  # material damping included in C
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
        omega, phi = undamped_modes(lin)
        explicit = float(phi[:, -1] @ D @ phi[:, -1] / (2 * omega[-1]))
    if not model.dof_damping[1:].any():
        # Only the hub is damped then, and C_HUB h / J_HUB ~ 1e-3 is stable explicitly: skipping
        # Euler's implicit-damping factorisation of M + h D saves 20 % (N = 24) to 33 % (N = 48).
        model.opt.disableflags |= _EULERDAMP
    damped = Linearisation(lin.M, lin.C + D, lin.K, lin.hub_inertia)
    return ChainModel(chain, model, damped, D, explicit, passive)


class MuJoCoPlant:
    """The rotating beam as a MuJoCo hinge chain of ``segments`` rigid segments with midpoint
    springs, integrated at ``physics_step``; material damping by the run's damping law (modal,
    Kelvin-Voigt or mass-proportional) on the motion relative to the hub.

    See the module docstring."""

    name = "mujoco"

    def __init__(
        self,
        spec: PlantSpec,
        *,
        segments: int = DEFAULT_SEGMENTS,
        integrator: str = DEFAULT_INTEGRATOR,
        physics_step: float | None = None,
    ) -> None:
        self.spec = spec
        self.integrator = integrator
        built = build(spec, segments, integrator)
        self.chain = built.chain
        self.model = built.model
        self.linearisation = built.linearisation
        self.damping = built.damping
        if physics_step is None:
            physics_step = default_physics_step(
                spec.control_period, float(undamped_modes(self.linearisation)[0][-1]), integrator, built.explicit_ratio
            )
        self.physics_step = require_positive("physics step", physics_step)
        self.substeps = substeps_per_period(self.name, spec.control_period, self.physics_step)
        self.model.opt.timestep = self.physics_step
        self.data = mujoco.MjData(self.model)
        self._calls = _Calls(built.passive)
        self._warning_count = self.data.warning.number  # a view: indexing it is cheap, d.warning[w] is not
        # Euler's velocity is the half-step one, v_n ~ Omega(t_n - h/2). An implicit hub damper
        # settles v_n on the mean command less h alpha, an explicit one on the mean command: so
        # the explicit one gets the command h late (measured rate error / alpha: 6e-6 s -> 3e-7 s).
        explicit_damper = integrator == "Euler" and self.model.opt.disableflags & _EULERDAMP
        self._command_delay = self.physics_step if explicit_damper else 0.0
        sensor_ids = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, f"y{i}") for i in range(len(spec.layout.sensor_x))
        ]
        self._direction = TRANSVERSE[spec.beam.plane][0]
        self._sensor_w = self.model.sensor_adr[sensor_ids] + self._direction  # framepos in the hub frame
        field_x = np.asarray(spec.layout.field_x)
        self._field_levers = self.chain.levers(field_x)
        self._field_body = np.array([self.chain.locate(x)[0] for x in field_x])
        self._steps = 0

    @property
    def time(self) -> float:
        return self._steps * self.spec.control_period

    def reset(self, initial: InitialCondition, *, seed: int | None = None) -> tuple[np.ndarray, dict]:
        """Straight beam on the spinning relative equilibrium plus the initial condition;
        ``seed`` is unused (the plant is deterministic)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._steps = 0
        omega0 = self.spec.spin.rate(0.0)
        zero = np.zeros(m.nv - 1)
        force = None
        if isinstance(initial, TipLoad):
            force = float(initial.force)
            qpos, qvel = self._static_deflection(force, omega0), zero
        elif isinstance(initial, TipDeflection):  # the tip force from the chain's own static balance
            tip = self.chain.levers(np.array([self.chain.length]))[0]
            force = tip_force_for(lambda f: float(tip @ np.sin(np.cumsum(self._static_deflection(f, omega0)))),
                                  initial.deflection, self.name)
            qpos, qvel = self._static_deflection(force, omega0), zero
        elif isinstance(initial, ModalDisplacement):
            qpos, qvel = self._joint_angles(initial.shape), zero
        elif isinstance(initial, Impulse):
            qpos, qvel = zero, self._impulse_velocity(initial.x, initial.impulse, omega0)
        else:
            raise InputError(f"unknown initial condition {initial!r}")
        _set_relative_state(d, qpos, qvel, omega0)
        self._drive_hub()
        with self._calls:
            mujoco.mj_forward(m, d)
        # MuJoCo prints, and writes MUJOCO_LOG.TXT, only on a warning's first occurrence:
        # counting each once here keeps the log out of the working directory; _check sees > 1.
        self._warning_count[_BAD_STATE] = 1
        return self._measure(), start_info(force)

    def step(self, force: np.ndarray) -> tuple[np.ndarray, dict]:
        """Advance one control period with the actuator forces held (zero-order hold)."""
        u = np.asarray(force, float)
        if u.shape != (len(self.spec.layout.actuator_x),):
            raise InputError(f"force must have shape ({len(self.spec.layout.actuator_x)},), got {u.shape}")
        m, d = self.model, self.data
        self._drive_hub()
        d.ctrl[1:] = u
        with self._calls:
            mujoco.mj_step(m, d, self.substeps)
        self._steps += 1
        # mj_step leaves position-derived quantities one substep stale: refresh for the sensors.
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_sensorPos(m, d)
        y = self._measure()
        self._check(y)
        return y, {"time": self.time}

    def snapshot(self) -> np.ndarray:
        """[qpos; qvel] of the chain (hub joint first)."""
        return np.concatenate([self.data.qpos, self.data.qvel])

    def nodal_fields(self, snapshots: np.ndarray) -> NodalField:
        """(w, w') at the design nodes from the chain: w is the rotating-frame y of the material
        point x on the rigid body holding it, w' that body's angle. With N a multiple of the
        design elements every node is a body centre, where the body angle is the midpoint-rule
        estimate of the slope (O(l^2)); the clamp node is on the welded half division: zero."""
        qpos, qvel = np.split(snapshots, [self.model.nq], axis=-1)
        phi = np.cumsum(qpos[..., 1:], axis=-1)
        phi_rate = np.cumsum(qvel[..., 1:], axis=-1)
        body, inside = self._field_body, self._field_body >= 0
        return NodalField(
            w=np.sin(phi) @ self._field_levers.T,
            slope=np.where(inside, phi[..., body], 0.0),
            w_rate=(np.cos(phi) * phi_rate) @ self._field_levers.T,
            slope_rate=np.where(inside, phi_rate[..., body], 0.0),
        )

    def physics_mass(self) -> tuple[np.ndarray, np.ndarray]:
        """Mass matrix of linearise()'s physics co-ordinates (the hinge angles) and its axial part:
        none, the chain is inextensible."""
        return self.linearisation.M, np.zeros_like(self.linearisation.M)

    def linearise(self) -> protocol.Linearisation:
        """About the spinning steady state: as integrated (MuJoCo's one-step Jacobian, composed
        over the substeps with the force held; state [beam qpos; hub and beam qvel], the hub
        angle left out: nothing depends on it) and as physics (prescribed hub, state [q'; q])."""
        return self._linear[0]

    @functools.cached_property
    def _linear(self) -> tuple[protocol.Linearisation, np.ndarray]:
        """The protocol's linearisation and the full one-physics-step map (computed once, on a
        MjData of its own: the plant's is never touched)."""
        m, nv = self.model, self.model.nv
        data = mujoco.MjData(m)
        _set_relative_state(data, np.zeros(nv - 1), np.zeros(nv - 1), self.spec.spin.omega)
        data.ctrl[0] = self.spec.spin.omega  # the hub command at constant spin
        step, inputs = np.zeros((2 * nv, 2 * nv)), np.zeros((2 * nv, m.nu))
        with self._calls:
            mujoco.mj_forward(m, data)
            mujoco.mjd_transitionFD(m, data, _STEP_EPS, True, step, inputs, None, None)
        Phi, Gamma = hold(step, inputs[:, 1:], self.substeps)
        keep = np.arange(1, 2 * nv)  # drop the hub angle
        lay = self.spec.layout
        sensors = np.stack([self._transverse_row(x, data) for x in lay.sensor_x])
        actuators = np.stack([self._transverse_row(x, data) for x in lay.actuator_x], -1)
        lin = self.linearisation
        A, B, C_physics = second_order(lin.M, lin.C, lin.K, actuators, sensors)
        C = np.hstack([sensors, np.zeros((len(lay.sensor_x), nv))])
        return protocol.Linearisation(Phi=Phi[np.ix_(keep, keep)], Gamma=Gamma[keep], C=C, A=A, B=B, C_physics=C_physics), step

    def close(self) -> None:
        self.model = None
        self.data = None

    def _drive_hub(self) -> None:
        """Hub torque C_HUB (Omega + J alpha / C_HUB) at mid-period: balances the damper at
        Omega(t) and feeds the hub-axis inertia forward, so the damper only trims the error."""
        t_mid = self.time + 0.5 * self.spec.control_period - self._command_delay
        spin = self.spec.spin
        self.data.ctrl[0] = spin.rate(t_mid) + self.linearisation.hub_inertia / C_HUB * spin.acceleration(t_mid)

    def _measure(self) -> np.ndarray:
        return self.data.sensordata[self._sensor_w].copy()

    def _check(self, y: np.ndarray) -> None:
        """MuJoCo's own checks run every substep (NaN, Inf or > 1e10 in qpos, qvel, qacc, ctrl);
        then the protocol's NaN / deflection-bound check on the measurement."""
        for w in _BAD_STATE:
            if self._warning_count[w] > 1:
                info = self.data.warning[w].lastinfo
                raise PlantDiverged(self.name, self.time, mujoco.mju_warningText(w, info).strip())
        check_finite(self.name, self.time, y, self.spec.divergence_bound)

    def _transverse_row(self, x: float, data: mujoco.MjData | None = None) -> np.ndarray:
        """d w(x) / d q_beam at the kinematics of ``data`` (default the plant's): MuJoCo's point
        Jacobian on the transverse hub axis."""
        j, offset = self.chain.locate(x)
        if j < 0:
            return np.zeros(self.model.nv - 1)
        d = self.data if data is None else data
        body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"b{j}")
        point = d.xpos[body] + d.xmat[body].reshape(3, 3)[:, 0] * offset
        jacp = np.empty((3, self.model.nv))
        mujoco.mj_jac(self.model, d, jacp, None, point, body)
        hub = d.xmat[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "hub")].reshape(3, 3)
        return hub[:, self._direction] @ jacp[:, 1:]

    def _static_deflection(self, force: float, omega: float) -> np.ndarray:
        """Solve MuJoCo's own static balance at spin, forces(q) = J(q)^T F e_transverse, by Newton with
        the tangent stiffness at the straight beam (geometric nonlinearity: a few iterations)."""
        m, d = self.model, self.data
        K = self.linearisation.K if omega == self.spec.spin.omega else linearise(m, omega).K
        zero = np.zeros(m.nv - 1)
        q = zero.copy()
        for _ in range(50):
            residual = _beam_forces(m, d, q, zero, omega) - force * self._transverse_row(self.chain.length)
            dq = linalg.solve(K, residual)
            q -= dq
            if np.max(np.abs(dq)) <= _NEWTON_TOL * max(np.max(np.abs(q)), 1e-300):
                return q
        raise PlantDiverged(
            self.name, 0.0, f"static tip-load solve did not converge (last update {np.max(np.abs(dq)):.3g} rad)"
        )

    def _joint_angles(self, shape: np.ndarray) -> np.ndarray:
        """Joint angles giving each body the slope of the Hermite interpolant of (w, w') at its
        centre: the inverse of nodal_fields' slope rule (measured round trip at N = 24 for the
        12-element design modes 1-3: slope 0.003 / 0.03 / 0.13 %, w 0.06 / 0.5 / 1.5 %, the w
        error being the welded root half division)."""
        field_x = np.asarray(self.spec.layout.field_x)
        shape = np.asarray(shape, float)
        if shape.shape != (len(field_x), 2):
            raise InputError(f"modal shape must have shape ({len(field_x)}, 2), got {shape.shape}")
        centres = self.chain.spring_x + self.chain.body_length / 2
        _, slope = hermite.interpolate(field_x, shape[:, 0], shape[:, 1], centres)
        return np.diff(np.arctan(slope), prepend=0.0)

    def _impulse_velocity(self, x: float, impulse: float, omega: float) -> np.ndarray:
        """Relative velocities M_bb^-1 J^T p: the hub is prescribed, so only the beam block."""
        _set_relative_state(self.data, np.zeros(self.model.nv - 1), np.zeros(self.model.nv - 1), omega)
        mujoco.mj_fwdPosition(self.model, self.data)  # mj_jac needs the com-based quantities too
        return linalg.solve(self.linearisation.M, self._transverse_row(x) * impulse, assume_a="pos")


def modes(spec: PlantSpec, count: int = PAPER_MODES, *, segments: int = DEFAULT_SEGMENTS, **plant_options) -> dict:
    """Bending frequencies of the chain from MuJoCo's prescribed-hub linearisation at
    spec.spin.omega: lambda = omega_k / sqrt(EI/(rho A L^4)), ascending; inextensible, so no
    axial modes. "zeta": each mode's damping ratio in the continuous physics (the spec's damping
    law); "zeta_integrated", "integrator_decay_rate" [1/s] and "integrator_frequency_error": the
    same mode in MuJoCo's one-step map at the plant's physics step."""
    check_segments(segments)
    if not (isinstance(count, (int, np.integer)) and 1 <= count <= segments):
        raise InputError(f"count must be an integer in 1..{segments} (the chain's modes), got {count!r}")
    plant = MuJoCoPlant(spec, segments=segments, **plant_options)
    omega = undamped_modes(plant.linearisation)[0][:count]
    damping = mode_damping(omega, linalg.eigvals(plant.linearise().A), linalg.eigvals(plant._linear[1]), plant.physics_step)
    scale = spec.beam.frequency_scale
    return mode_table(omega / scale, np.zeros(0), scale, **damping)
