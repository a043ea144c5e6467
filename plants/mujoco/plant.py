"""The MuJoCo plant: reset, stepping, read-out and its own modal analysis (plants.mujoco)."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
from scipy import linalg

from plants import hermite, protocol
from plants.beam import InputError, require_positive
from plants.linearisation import hold, mode_damping, second_order
from plants.mujoco.analysis import _beam_forces, _set_relative_state, chain_modes, default_physics_step, linearise
from plants.mujoco.calls import _Calls
from plants.mujoco.model import (
    _BAD_STATE,
    _EULERDAMP,
    _NEWTON_TOL,
    _STEP_EPS,
    C_HUB,
    DEFAULT_INTEGRATOR,
    DEFAULT_SEGMENTS,
    TRANSVERSE,
    build,
    check_segments,
)
from plants.paper_data import PAPER_MODES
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
                spec.control_period, float(chain_modes(self.linearisation)[0][-1]), integrator, built.explicit_ratio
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
        self._force_shape = (len(spec.layout.actuator_x),)  # a layout property: computed, 3 us per call
        # views: the attributes make a new one per access
        self._sensordata, self._ctrl = self.data.sensordata, self.data.ctrl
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
        if u.shape != self._force_shape:
            raise InputError(f"force must have shape {self._force_shape}, got {u.shape}")
        m, d = self.model, self.data
        self._drive_hub()
        self._ctrl[1:] = u
        with self._calls:
            mujoco.mj_step(m, d, self.substeps)
        self._steps += 1
        # mj_step leaves position-derived quantities one substep stale: refresh the kinematics
        # the frame sensors read (the rest of mj_fwdPosition would cost 3.5 us more).
        mujoco.mj_kinematics(m, d)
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
        self._ctrl[0] = spin.rate(t_mid) + self.linearisation.hub_inertia / C_HUB * spin.acceleration(t_mid)

    def _measure(self) -> np.ndarray:
        return self._sensordata[self._sensor_w]  # fancy indexing: a copy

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
    omega = chain_modes(plant.linearisation)[0][:count]
    damping = mode_damping(omega, linalg.eigvals(plant.linearise().A), linalg.eigvals(plant._linear[1]), plant.physics_step)
    scale = spec.beam.frequency_scale
    return mode_table(omega / scale, np.zeros(0), scale, **damping)
