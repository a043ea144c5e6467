"""Numbers printed in the paper (../shared/paper/), as printed; see its README for how to read them."""

import numpy as np

PAPER_DAMPING = 0.02  # "2 % modal damping in all modes"
PAPER_MODES = 6  # "the first six modes": the paper's plant, 4 controlled and 2 residual

# Table 1: lambda = omega / sqrt(EI/(rho A L^4)) of the fixed-free beam.
TABLE1_ETA0 = np.array([3.515, 22.033, 61.697, 120.905, 199.875, 298.609, 417.137, 555.510, 713.803, 892.129])
TABLE1_ETA3 = np.array([4.6488, 23.292, 62.976, 122.235, 201.237, 299.993, 418.537, 556.921, 715.223, 893.556])

# Table 2: per scheme, observer gain G_e (8 x 1) and controller gain G_c (1 x 8, printed transposed),
# for the state [velocities of modes 1-4; displacements of modes 1-4], SI units, rho A = 1 kg/m.
TABLE2 = {
    "rotating": {
        "observer_gain": np.array([64.78, -448.98, 2008.62, -8317.52, 17.26, -14.16, 33.64, -49.37]),
        "controller_gain": np.array([43.898, 21.918, 34.080, 38.723, 17.945, 50.089, 27.916, 64.624]),
    },
    "nonrotating": {
        "observer_gain": np.array([62.36, -509.43, 2001.84, -8112.37, 21.62, -16.81, 28.91, -47.22]),
        "controller_gain": np.array([43.735, 26.824, 32.126, 36.427, 15.371, 49.963, 31.229, 58.026]),
    },
}
