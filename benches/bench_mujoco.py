"""MuJoCo plant speed: wall time per simulated second at the default N and physics step (zero
force through the plant protocol), and the wrapper's overhead as ratios to bare mj_step calls on
the same model and duration. ``--study`` also prints the measurements behind the defaults:
frequency convergence vs the FE model, integrator/step study, damping calibration, hub drive."""

from __future__ import annotations

import argparse
import math

import mujoco
import numpy as np
from timing import best_of

from plants.beam import Beam, Spin
from plants.damping import DAMPING_MODELS
from plants.fe_model import natural_frequencies
from plants.mujoco import MuJoCoPlant, chain_modes, modes
from plants.mujoco.analysis import STABILITY_BOUND
from plants.protocol import PlantSpec, TipLoad

BEAM = Beam()
SCALE = BEAM.frequency_scale


def fmt(values: np.ndarray, spec: str) -> str:
    return " ".join(f"{v:{spec}}" for v in values)


def stepping_times(plant: MuJoCoPlant, seconds: float, repeat: int = 3) -> tuple[float, float, float]:
    """Wall seconds for `seconds` of simulation: through plant.step, a Python loop of
    mj_step(m, d, substeps) per control period, and one mj_step(m, d, all substeps) call."""
    periods = round(seconds / plant.spec.control_period)
    m, u = plant.model, np.zeros(len(plant.spec.layout.actuator_x))
    plant.reset(TipLoad())
    plant.step(u)  # sets the hub drive in ctrl
    bare = mujoco.MjData(m)
    bare.qpos[:], bare.qvel[:], bare.ctrl[:] = plant.data.qpos, plant.data.qvel, plant.data.ctrl

    def wrapped() -> None:
        plant.reset(TipLoad())
        for _ in range(periods):
            plant.step(u)

    def loop() -> None:
        for _ in range(periods):
            mujoco.mj_step(m, bare, plant.substeps)

    def once() -> None:
        mujoco.mj_step(m, bare, periods * plant.substeps)

    return best_of(wrapped, repeat), best_of(loop, repeat), best_of(once, repeat)


def timing(seconds: float) -> None:
    plant = MuJoCoPlant(PlantSpec())
    wrapped, loop, once = stepping_times(plant, seconds)
    print(
        f"MuJoCo plant, N = {plant.chain.segments}, {plant.integrator}, h = {plant.physics_step * 1e6:.3f} us "
        f"({plant.substeps} substeps per {plant.spec.control_period * 1e6:g} us period), {seconds:g} s simulated, best of 3"
    )
    print(f"  wall per simulated second : {wrapped / seconds:.3f} s  (real-time factor {seconds / wrapped:.3f})")
    print(f"  per physics step          : {wrapped / (seconds / plant.physics_step) * 1e6:.2f} us")
    print(f"  wrapper / bare mj_step loop per period : {wrapped / loop:.3f}")
    print(f"  wrapper / one bare mj_step call        : {wrapped / once:.3f}")


def one_step_map(plant: MuJoCoPlant, eps: float = 1e-7) -> np.ndarray:
    """Central-difference Jacobian of one physics step in [q_beam, qvel] about the spinning
    equilibrium (mjd_transitionFD has no RK4, so the same code serves every integrator)."""
    m, d = plant.model, plant.data
    plant.reset(TipLoad(0.0))
    plant.step(np.zeros(len(plant.spec.layout.actuator_x)))  # hub drive into ctrl
    plant.reset(TipLoad(0.0))
    qpos0, qvel0 = d.qpos.copy(), d.qvel.copy()
    n = m.nv - 1

    def advance(x: np.ndarray) -> np.ndarray:
        d.qpos[:], d.qvel[:] = qpos0, qvel0
        d.qpos[1:] += x[:n]
        d.qvel[:] += x[n:]
        mujoco.mj_step(m, d, 1)
        return np.concatenate([d.qpos[1:], d.qvel])

    size = 2 * n + 1
    A = np.empty((size, size))
    for i in range(size):
        e = np.zeros(size)
        e[i] = eps
        A[:, i] = (advance(e) - advance(-e)) / (2 * eps)
    return A


def map_modes(plant: MuJoCoPlant, count: int = 6) -> tuple[float, np.ndarray, np.ndarray]:
    """Spectral radius, |s_k| / omega_k - 1 and zeta_k of the step map's oscillatory modes."""
    z = np.linalg.eigvals(one_step_map(plant))
    s = np.log(z.astype(complex)) / plant.physics_step
    s = s[s.imag > 1e-6]
    s = s[np.argsort(s.imag)][:count]
    omega = chain_modes(plant.linearisation)[0][:count]
    return float(np.max(np.abs(z))), np.abs(s) / omega - 1, -s.real / np.abs(s)


def convergence() -> None:
    print("\nConvergence of lambda_1..6 vs the inextensible FE model (200 elements); error in %")
    for eta in (0.0, 3.0):
        ref, _ = natural_frequencies(BEAM, eta * SCALE, elements=200, axial=False, count=6)
        print(f" eta = {eta:g}: FE {np.array2string(ref, precision=4)}")
        errors = {}
        for n in (12, 24, 48, 96):
            lam = np.array(modes(PlantSpec(spin=Spin(eta * SCALE)), 6, segments=n)["lambda"])
            errors[n] = lam / ref - 1
            print(
                f"  N = {n:3d}: {np.array2string(lam, precision=4)}  err {np.array2string(100 * errors[n], precision=3)}"
            )
        for n in (12, 24, 48):
            order = np.log2(errors[n] / errors[2 * n])
            print(f"  order {n}->{2 * n}: {np.array2string(order, precision=2)}")


def integrators() -> None:
    spec = PlantSpec()
    print("\nIntegrator study, N = 24, eta = 3, undamped: one-step Jacobian about the spinning equilibrium")
    print(
        f" {'integrator':12s} {'h [us]':>7s} {'wmax h':>7s} {'rho - 1':>9s}  freq err modes 1-4 [%]      zeta_num modes 1-6 [%]  wall/sim s"
    )
    for integrator, substeps in (
        ("Euler", (5, 7, 8)),
        ("implicitfast", (7, 8)),
        ("RK4", (4, 5, 6)),
        ("discrete", (1, 2, 5)),
    ):
        for n in substeps:
            plant = MuJoCoPlant(spec, integrator=integrator, physics_step=spec.control_period / n)
            omega_max = chain_modes(plant.linearisation)[0][-1]
            rho, freq, zeta = map_modes(plant)
            stable = rho < 1 + 1e-9
            wall = stepping_times(plant, 0.02, repeat=1)[0] / 0.02 if stable else math.nan
            print(
                f" {integrator:12s} {plant.physics_step * 1e6:7.3f} {omega_max * plant.physics_step:7.3f} {rho - 1:9.1e}  "
                f"{fmt(100 * freq[:4], '+.4f')}  {fmt(100 * zeta, '.1e')}  {wall:.2f}"
            )
    print(f" stability bounds omega_max h: {STABILITY_BOUND}")


def damping() -> None:
    print("\nDamping laws at zeta = 2 % (each mode's ratio in the chain's own linearisation, %; wall per 50 ms)")
    for eta in (0.0, 3.0):
        for model in DAMPING_MODELS:
            spec = PlantSpec(spin=Spin(eta * SCALE), damping_ratio=0.02, damping_model=model)
            zeta = np.array(modes(spec, 8)["zeta"])
            wall = stepping_times(MuJoCoPlant(spec), 0.05, repeat=1)[0]
            print(f" eta = {eta:g}, {model:>12}: zeta 1-8 = {np.array2string(100 * zeta, precision=2)}  {wall:.2f} s")


def hub() -> None:
    spec = PlantSpec()
    plant = MuJoCoPlant(spec)
    _, _, zeta = map_modes(plant)
    plant.reset(TipLoad())
    error = 0.0
    for _ in range(round(0.1 / spec.control_period)):
        plant.step(np.zeros(1))
        error = max(error, abs(plant.data.qvel[0] - spec.spin.omega))
    print("\nHub drive (C_HUB = 1e8 N m s, armature 1e6 kg m^2)")
    print(f" constant Omega, 0.1 s free response from TipLoad: max |hub rate - Omega| = {error:.2e} rad/s")
    print(f" spurious damping on modes 1-6 (Euler map, no material damping): {fmt(zeta, '.1e')}")
    for ramp in (0.05, 0.3):
        spin = Spin(3 * SCALE, ramp_time=ramp)
        plant = MuJoCoPlant(PlantSpec(spin=spin))
        h = plant.physics_step
        plant.reset(TipLoad(0.0))
        rate, angle = 0.0, 0.0
        for _ in range(round((ramp + 0.05) / spec.control_period)):
            t = plant.step(np.zeros(1))[1]["time"]
            rate = max(rate, abs(plant.data.qvel[0] - spin.rate(t - h / 2)))
            angle = max(angle, abs(plant.data.qpos[0] - spin.angle(t)))
        print(
            f" quintic spin-up over {ramp:g} s (peak {1.875 * spin.omega / ramp:.0f} rad/s^2): "
            f"max |rate - Omega(t - h/2)| = {rate:.2e} rad/s, max |angle - theta(t)| = {angle:.2e} rad"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=0.25, help="simulated time per timing run")
    parser.add_argument("--study", action="store_true", help="also print the studies behind the defaults (~1 min)")
    args = parser.parse_args()
    timing(args.seconds)
    if args.study:
        convergence()
        integrators()
        damping()
        hub()


if __name__ == "__main__":
    main()
