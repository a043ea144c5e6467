"""FE spin-up path: wall seconds per simulated second on the 24-element plant at the default
control rate (the issue-12 target is <= 5 s/s), and its ratio to the same plant stepped at
constant spin (exact zero-order hold, one matrix product per step), in one process. The case is
the issue's: 0.15 s with a 0.1 s quintic spin-up from rest, zero force."""

import time

import numpy as np

from plants.beam import Beam, Spin
from plants.fe_plant import FEPlant
from plants.protocol import PlantSpec, TipLoad

DURATION, RAMP = 0.15, 0.1


def seconds_per_simulated_second(spin: Spin) -> float:
    plant = FEPlant(PlantSpec(spin=spin, damping_ratio=0.02))
    plant.reset(TipLoad(0.0))
    zero = np.zeros(1)
    steps = round(DURATION / plant.spec.control_period)
    started = time.perf_counter()
    for _ in range(steps):
        plant.step(zero)
    return (time.perf_counter() - started) / DURATION


def main() -> None:
    omega = 3 * Beam().frequency_scale
    constant = seconds_per_simulated_second(Spin(omega))
    spin_up = seconds_per_simulated_second(Spin(omega, ramp_time=RAMP))
    print(f"{'path':>22} {'wall [s per simulated s]':>25} {'ratio to constant spin':>23}")
    print(f"{'constant spin (ZOH)':>22} {constant:>25.3f} {1.0:>23.2f}")
    print(f"{'spin-up':>22} {spin_up:>25.3f} {spin_up / constant:>23.2f}")


if __name__ == "__main__":
    main()
