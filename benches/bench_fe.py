"""Assemble-and-solve time of the FE model for 12, 48 and 192 elements, as a ratio to a plain
scipy.linalg.eigh on the same assembled (K, M): the assembly and classification overhead."""

from scipy import linalg
from timing import best_of

from plants.beam import Beam
from plants.fe_model import assemble, natural_frequencies


def main() -> None:
    beam = Beam()
    print(f"{'elements':>8} {'assemble [ms]':>14} {'modes, non-rot [ms]':>20} {'eigh only [ms]':>15} {'ratio':>7} "
          f"{'modes, eta=3 complex [ms]':>26}")
    for elements in (12, 48, 192):
        fe = assemble(beam, 0.0, elements)
        t_assemble = best_of(lambda n=elements: assemble(beam, 0.0, n), repeat=5)
        t_modes = best_of(lambda n=elements: natural_frequencies(beam, 0.0, elements=n, count=4), repeat=5)
        t_eigh = best_of(lambda fe=fe: linalg.eigh(fe.K, fe.M), repeat=5)
        t_complex = best_of(lambda n=elements: natural_frequencies(beam, 3 * beam.frequency_scale, elements=n, count=4), repeat=2)
        print(f"{elements:>8} {t_assemble * 1e3:>14.2f} {t_modes * 1e3:>20.2f} {t_eigh * 1e3:>15.2f} {t_modes / t_eigh:>7.2f} "
              f"{t_complex * 1e3:>26.1f}")


if __name__ == "__main__":
    main()
